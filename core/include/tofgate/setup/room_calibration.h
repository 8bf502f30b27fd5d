#pragma once
// Room calibration (issue 33 §2): camera_from_room - the ToF camera's pose in the IEC 61217
// fixed system, origin at the isocentre - from a chessboard lying at the isocentre, aligned
// with the room lasers, or from a tracked tool at the isocentre.
//
// The board: inner corners cols along room X (patient left for HFS), rows along room Y
// (towards the gantry), the first corner at origin_room_mm (the board's surface at the
// isocentre's height gives origin Z = 0); the square diagonally outside the first corner is
// black. Its corners are found in the ToF amplitude image (tofgate_stereo's detector; pixel
// coordinates arrive here), the board plane is fitted to the depth inside the corner grid
// (robust least squares, 3 sigma), each corner is the intersection of its pixel ray with that
// plane, and camera_from_room is the rigid fit of the corners' room positions onto them
// (Horn). Of the four orders the detector may report the corners in (either end, either
// row direction), the ones that put the camera below the board are impossible and the
// remaining two differ by 180 degrees about the board normal: the square outside the first
// corner is black in one only (cols + rows odd: the colour of the opposite outer corner
// differs). Units: pixels in, metres in camera_from_room, mm in the residual.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/setup/setup_files.h"

namespace tofgate::setup {

struct BoardPlacement {
  int cols = 8, rows = 5;  ///< inner corners (cols + rows odd, so that the origin is unambiguous)
  double square_mm = 50;
  Eigen::Vector3d origin_room_mm = Eigen::Vector3d(-175, -100, 0);  ///< the first inner corner
};

struct BoardRoomFit {
  RoomCalibration room;     ///< residual_mm: RMS of the corners after the fit
  double plane_rms_mm = 0;  ///< the depth's RMS about the fitted board plane
  size_t plane_pixels = 0;
  double max_corner_residual_mm = 0;
};

/// corners_px: the detector's corners (cols*rows, by id row*cols+col, pixels of f). f: one
/// (averaged) frame with depth and amplitude. Throws SetupError for a wrong corner count, too
/// few depth pixels on the board, an ambiguous board (cols + rows even), or no order with the
/// camera above the board.
BoardRoomFit roomFromBoard(const Frame& f, const std::vector<Eigen::Vector2d>& corners_px, const BoardPlacement& b);

/// From the tracker: camera_from_tracker (the ToF-tracker calibration, metres) and the tool's
/// poses tracker_from_tool (metres; several samples averaged) of a tool at the isocentre whose
/// axes are aligned with the lasers, and the tool's origin in the room (mm; usually zero).
/// residual_mm: the RMS spread of the samples' origins about their mean. Throws SetupError
/// on no samples.
RoomCalibration roomFromTrackedTool(const Eigen::Isometry3d& camera_from_tracker_m,
                                    const std::vector<Eigen::Isometry3d>& tracker_from_tool_m,
                                    const Eigen::Vector3d& tool_origin_room_mm = Eigen::Vector3d::Zero());

}  // namespace tofgate::setup
