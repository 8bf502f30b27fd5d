#pragma once
// Pinhole camera with Brown-Conrady lens distortion (the model of OpenCV's calib3d, so that a
// calibration made there is used here unchanged), and a calibrated stereo rig.
//
// Frames: each camera's frame as in PCL/OpenCV (x right, y down, z forward). A rig's left
// camera frame is the reference frame of everything the rig measures. right_from_left maps a
// point in the left camera's frame into the right camera's (x_R = R x_L + T, OpenCV's R, T).
// Units: pixels in images; the rig's translation is in `units` (mm when the board's square
// size was given at calibration, else in board squares). Pure Eigen: no OpenCV here.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <stdexcept>
#include <string>
#include <vector>

namespace tofgate::stereo {

class StereoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Intrinsics K and distortion (k1, k2, p1, p2, k3, k4, k5, k6; the rational model when any of
/// k4..k6 is non-zero). Pixel coordinates: (0, 0) is the centre of the top-left pixel.
struct CameraModel {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 8> dist{};  ///< k1 k2 p1 p2 k3 k4 k5 k6

  bool valid() const { return width > 0 && height > 0 && fx > 0 && fy > 0; }
  /// Normalised image coordinates (x/z, y/z) -> distorted pixel.
  Eigen::Vector2d distortNormalized(const Eigen::Vector2d& xn) const;
  /// Distorted pixel -> normalised image coordinates (fixed-point inverse, as OpenCV's
  /// undistortPoints; converges to < 1e-9 for the distortions of real lenses).
  Eigen::Vector2d undistortPixel(const Eigen::Vector2d& px) const;
  /// A point in this camera's frame -> distorted pixel (z must be > 0).
  Eigen::Vector2d project(const Eigen::Vector3d& Xc) const;
  /// Distorted pixel -> unit ray direction in this camera's frame.
  Eigen::Vector3d ray(const Eigen::Vector2d& px) const;
};

struct StereoRig {
  CameraModel left, right;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< right_from_left rotation
  Eigen::Vector3d T = Eigen::Vector3d::Zero();      ///< right_from_left translation, `units`
  std::string units = "mm";                         ///< "mm" or "squares"
  double square_size = 1.0;                         ///< board square in `units` (1 for squares)
  // Quality of the calibration that produced it (NaN when unknown).
  double mono_rms_px[2] = {NAN, NAN};
  double stereo_rms_px = NAN;
  double epipolar_mean_px = NAN;
  int pairs = 0, pairs_used = 0;
  std::vector<std::string> skipped;  ///< "file: reason" per pair not used

  /// Centre of the right camera in the left camera's frame (-R^T T).
  Eigen::Vector3d rightCentre() const { return -R.transpose() * T; }
  double baseline() const { return T.norm(); }
  /// Metres per rig unit (1e-3 for mm; NaN for squares of unknown size).
  double metresPerUnit() const { return units == "mm" ? 1e-3 : NAN; }
};

/// stereo.json (DESIGN.md "Stereo"): both cameras' intrinsics and distortion, image size,
/// right_from_left and the right camera's pose in the left frame (4x4, `units`), RMS figures.
std::string stereoRigJson(const StereoRig& rig);
/// Throws StereoError naming the file for missing/ill-formed members.
StereoRig readStereoRig(const std::string& path);
void writeStereoRig(const std::string& path, const StereoRig& rig);

/// Symmetric epipolar distance of one correspondence (pixels): the mean of the distance of the
/// right point to the epipolar line of the left point and vice versa, in undistorted pixel
/// coordinates of each camera.
double epipolarDistancePx(const StereoRig& rig, const Eigen::Vector2d& left_px, const Eigen::Vector2d& right_px);

}  // namespace tofgate::stereo
