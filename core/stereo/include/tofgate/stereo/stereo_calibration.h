#pragma once
// Chessboard detection and stereo calibration (seed paper 001, Fig. 4: corners found with
// sub-pixel accuracy in the images of two calibrated monocular cameras). Implemented on
// OpenCV's calib3d in the .cpp only: this header and its users stay OpenCV-free.
//
// Corner ids: a board of cols x rows inner corners numbers them id = row * cols + col in a
// canonical order that does not depend on how the board lies in the image, so that the same
// physical corner has the same id in the left and the right image:
//  1. handedness: the column direction turned by +90 deg (image y down) is the row direction;
//  2. when the board's squares allow it (one of cols+1, rows+1 odd), the square enclosed by
//     corners 0, 1, cols, cols+1 is a dark one (as square (1,1) of a board whose square
//     (0,0) is dark, e.g. tofgate's projected slide).
#include <Eigen/Core>
#include <string>
#include <vector>

#include "tofgate/stereo/camera_model.h"
#include "tofgate/stereo/grey_image.h"

namespace tofgate::stereo {

/// Inner-corner layout and square size (in the calibration's units).
struct BoardSpec {
  int cols = 9, rows = 6;
  double square = 1.0;
  int corners() const { return cols * rows; }
};
/// "9x6" -> cols 9, rows 6. False for anything else (or fewer than 2x2 / more than 64x64).
bool parseBoardSpec(const std::string& s, BoardSpec* out);

/// Reads a PNG/JPEG/PGM/BMP as 8-bit grey. Throws StereoError naming the file when it is
/// missing, unreadable or not an image.
GreyImage readGreyImage(const std::string& path);
/// Writes a PNG (lossless). Throws StereoError naming the file.
void writeGreyImagePng(const std::string& path, const GreyImage& img);

struct BoardDetection {
  bool found = false;
  std::vector<Eigen::Vector2d> corners;  ///< by id (row * cols + col), distorted pixels
  std::string method;                    ///< "classic" (quads + cornerSubPix) or "sector" (SB)
};
/// Finds all inner corners of the board (OpenCV's quad detector, then the sector-based one),
/// refined to sub-pixel: cornerSubPix, then the saddle point of a quadratic fitted to the
/// Gaussian-smoothed image in a window centred on the estimate (0.01 px RMS on exactly
/// anti-aliased synthetic boards, against 0.05 px for cornerSubPix alone). A board partly
/// hidden is not found (found == false): every corner or none, so that ids are unambiguous.
BoardDetection detectBoard(const GreyImage& img, const BoardSpec& board);

struct StereoPairFiles {
  std::string left, right;
};
/// leftNN.* / rightNN.* in DIR, sorted. Throws StereoError naming the left file whose right
/// image is missing (and the reverse), or when DIR holds no pairs.
std::vector<StereoPairFiles> findStereoPairs(const std::string& dir);

/// Calibrates both cameras and the rig from the pairs: per-camera intrinsics and distortion
/// (radial k1 k2; k3 and tangential p1 p2 fixed at 0), then all parameters refined jointly (stereoCalibrate). Pairs
/// whose board is not found in one of the images are listed in StereoRig::skipped. units: "mm" when board.square is in
/// mm, "squares" when the square size is unknown (board.square = 1). Throws StereoError (naming the file) for
/// unreadable images, images of different sizes, or fewer than 3 usable pairs (e.g. a board size that does not match
/// the images).
StereoRig calibrateStereo(const std::vector<StereoPairFiles>& pairs, const BoardSpec& board, const std::string& units);

/// Corners found in both images of a pair, by id, and triangulated (see triangulation.h).
struct BoardPairCorners {
  std::vector<int> ids;
  std::vector<Eigen::Vector2d> left, right;
  std::string left_method, right_method;
};
/// Throws StereoError naming the file when an image cannot be read, or its size is not the
/// calibration's (a calibration from another rig).
BoardPairCorners detectBoardPair(const StereoRig& rig, const std::string& left_path, const std::string& right_path,
                                 const BoardSpec& board);

}  // namespace tofgate::stereo
