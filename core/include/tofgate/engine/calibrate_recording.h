#pragma once
// The ToF-tracker calibration of a recording with a tracker stream (issue 14 §6), in one place:
// the CLI's `calibrate` and the workstation's calibration panel both call it.
//
// The recording's frames go through the signal pipeline (its ROI signals at camera times); the
// lag is estimated first with each marker against the ROI signal it follows best, then
// camera_from_tracker from the marker sheets of every `every`-th frame (estimateCameraFromTracker),
// then the lag again with each marker against the ROI beneath it (roisBeneath), and the spatial
// calibration once more with that lag. The methods are in tofgate/tracker/calibrate.h.
#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "tofgate/signal/roi.h"
#include "tofgate/surface/plane_detection.h"
#include "tofgate/tracker/calibrate.h"
#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate {

struct CalibrateOptions {
  double fps = 20.0;  ///< for recordings without timestamps.csv
  HeadDirection head = HeadDirection::Up;
  int every = 5;               ///< every N-th frame's sheets are paired (the lag uses every frame)
  std::vector<Roi> rois;       ///< empty: the automatic thorax / abdomen ROIs
  std::optional<Plane> table;  ///< an empty-table calibration, if the operator has one
};

struct CalibrateResult {
  TrackerCalibration calibration;  ///< camera_from_tracker, lag_s, fre_mm, tre_mm, markers_used
  LagEstimate lag;                 ///< the lag used (refined when lag_refined_by_roi)
  bool lag_refined_by_roi = false;
  std::string lag_note;  ///< why it was not refined
  SpatialEstimate spatial;
  size_t frames = 0, frames_used = 0;  ///< all frames; frames whose sheets were paired
};

/// Throws std::runtime_error (no tracker.csv, no ROI signal, either estimate failing, cancelled)
/// and RecordingError. progress (0..1) is called from the calling thread; cancel is polled per
/// frame.
CalibrateResult calibrateRecording(const std::string& dir, const CalibrateOptions& opt,
                                   const std::atomic<bool>* cancel = nullptr,
                                   const std::function<void(double)>& progress = {});

}  // namespace tofgate
