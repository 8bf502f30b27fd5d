#pragma once
// calibration.json (DESIGN.md "Calibration"; issue 14 §6): the ToF-tracker calibration.
//   camera_from_tracker: 4x4 (rows), metres - maps tracker-frame points into the ToF camera frame
//   lag_s: tracker time + lag_s = camera time
//   fre_mm, tre_mm: fiducial and (leave-one-out) target registration errors; markers_used
// The simulator's calibration_truth.json has the same members (and clock_offset_s = -lag_s).
// Read here, in one place, by the CLI, the engine and the GUI.
#include <string>

#include <Eigen/Geometry>

namespace tofgate {

struct TrackerCalibration {
  Eigen::Isometry3d camera_from_tracker = Eigen::Isometry3d::Identity();
  double lag_s = 0;
  double fre_mm = -1, tre_mm = -1;  ///< < 0: not measured (a truth file)
  int markers_used = 0;
};

/// Throws TrackerFormatError naming the file: missing members, not a rigid transform
/// (orthonormal to 1e-6, det +1, last row 0 0 0 1), a translation beyond 10 m (millimetres
/// written as metres), a non-finite lag.
TrackerCalibration readTrackerCalibration(const std::string& path);
/// Atomically. extra_clock_offset: also write clock_offset_s = -lag_s (the simulator's truth).
void writeTrackerCalibration(const std::string& path, const TrackerCalibration& c, bool truth_file = false);

}  // namespace tofgate
