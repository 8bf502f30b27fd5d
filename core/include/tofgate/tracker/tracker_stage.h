#pragma once
// The tracker in the engine (issue 14 §1, §5): the second stream beside the ToF frames.
//
// TrackerStage runs on the tracker's device thread (MarkerSource's sink): each sample is kept
// in a 2 s history and, at once, turned into a TrackerResult - every tool's position in the
// tracker frame and, with a calibration and the engine's locked table, its AP/SI/RL channels in
// the table frame - published for the GUI and the gating outputs without waiting for the next
// ToF frame (latency: sample delivered -> result published, in the result). For each ToF frame
// the engine asks at(t): the tools' values at the frame's camera time (camera time = tracker
// time + lag), interpolated between the two OK samples around it when they are at most 0.5 s
// apart, else the newest OK sample if it is at most 0.5 s old (a live stream has nothing after
// "now" yet), else no value with the reason: out of view, missing, tracker stale, no tracker.
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "tofgate/signal/roi.h"
#include "tofgate/source_base.h"
#include "tofgate/surface/plane_detection.h"
#include "tofgate/tracker/marker_channels.h"
#include "tofgate/tracker/marker_source.h"
#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate {

struct MarkerValue {
  std::string tool;
  bool valid = false;
  std::string reason;  ///< why not valid
  Eigen::Vector3d p_tracker_mm = Eigen::Vector3d::Constant(NAN);
  bool has_channels = false;  ///< calibration and table known
  double ap_mm = NAN, si_mm = NAN, rl_mm = NAN;
};

struct TrackerResult {
  double t_tracker_s = 0, t_camera_s = NAN;  ///< camera time when calibrated
  std::vector<MarkerValue> markers;
  double latency_ms = NAN;  ///< sample delivered by the source -> this result published
};
using TrackerResultPtr = std::shared_ptr<const TrackerResult>;

class TrackerStage {
 public:
  double max_gap_s = 0.5, history_s = 2.0;
  void setCalibration(std::optional<TrackerCalibration> c);
  void setTable(std::optional<Plane> table, HeadDirection head);
  /// On the tracker thread: keeps the sample, publishes its result.
  void onSample(const TrackerSamplePtr& s, double delivered_steady_s);
  TrackerResultPtr latest() const;
  /// The results published after number `after` (oldest first; the last 256 are kept), for a
  /// display that draws every sample at its own time; *newest gets the newest's number (0: none).
  std::vector<TrackerResultPtr> resultsSince(std::uint64_t after, std::uint64_t* newest) const;
  /// The tools' values at a ToF frame's camera time (see the header).
  std::vector<MarkerValue> at(double t_camera_s) const;
  bool calibrated() const;
  std::optional<TrackerCalibration> calibration() const;

 private:
  void channels(MarkerValue& v) const;  // with mu_ held
  mutable std::mutex mu_;
  std::optional<TrackerCalibration> cal_;
  std::optional<TableFrame> table_;  // from the engine's locked table
  std::deque<TrackerSamplePtr> history_;
  std::vector<std::string> tools_;
  TrackerResultPtr latest_;
  std::deque<TrackerResultPtr> recent_;
  std::uint64_t published_ = 0;  // number of the newest in recent_
};

}  // namespace tofgate
