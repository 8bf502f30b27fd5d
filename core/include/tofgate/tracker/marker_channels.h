#pragma once
// Marker channels (issue 14 §5; DESIGN.md "Marker channels"): each tracker tool's trajectory in
// the table frame, in mm, beside the ROI signals - and the synchronisation of the two streams.
//
// Table frame: AP along the table normal towards the camera (AP = height above the table top);
// SI towards the head (the image direction of HeadDirection, projected onto the table); RL =
// SI x AP (for a camera above the chest with the head up in the image: towards the image's
// right). Origin: the foot of the camera centre on the table.
// Synchronisation: camera time = tracker time + lag_s (calibration.json); the tool's position at
// a ToF frame's time is interpolated linearly between its two nearest OK samples around it,
// when they are at most max_gap_s (0.5 s) apart - otherwise there is no value (a gap, with the
// reason: out of view, missing, or no tracker data near that time).
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "tofgate/registration/nicp.h"
#include "tofgate/signal/roi.h"
#include "tofgate/surface/plane_detection.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_sample.h"

namespace tofgate {

struct TableFrame {
  Eigen::Vector3d ap{0, 0, -1}, si{0, -1, 0}, rl{1, 0, 0};
  Eigen::Vector3d origin_m{0, 0, 0};
  static TableFrame from(const Plane& table, HeadDirection head);
  /// Camera-frame point (m) -> (AP, SI, RL) in mm.
  Eigen::Vector3d apSiRlMm(const Eigen::Vector3d& p_camera_m) const;
};

class TrackerSync {
 public:
  TrackerSync(const TrackerRecording& rec, double lag_s, double max_gap_s = 0.5);
  /// The tool's tracker-frame position (mm) at camera time t; false with the reason otherwise.
  bool at(const std::string& tool, double t_camera_s, Eigen::Vector3d* p_tracker_mm, std::string* why = nullptr) const;

 private:
  const TrackerRecording& rec_;
  double lag_s_, max_gap_s_;
  std::vector<double> t_camera_;
};

/// The tracker's markers at a camera time as registration landmarks (issue 14 §6): camera
/// frame, metres; id = 1 + the tool's index in rec.tools (the same id at every time); tools
/// without a value at that time (out of view, a gap) are left out.
std::vector<Marker> trackerLandmarks(const TrackerRecording& rec, const TrackerCalibration& cal, double t_camera_s);

/// The CSV column names of a tool's channels.
std::vector<std::string> markerChannelColumns(const std::string& tool);

}  // namespace tofgate
