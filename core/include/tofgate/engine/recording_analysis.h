#pragma once
// The offline analysis of a recording (issue 13 §1/§3), in one place: `tofgate-cli signals` and
// the workstation's File > Analyse a recording both call it, so both honour the operator's ROIs,
// the table calibration and the tracker stream, and write the same signals CSV (DESIGN.md:
// "t,thorax_mm,abdomen_mm[,<roi>_mm...][,<tool>_ap_mm,_si_mm,_rl_mm...]", t in s of the
// recording's camera time, signals in mm above the table along its normal).
//
// Every frame goes through the SignalPipeline as in the live engine. Marker channels (issue 14
// §5) when the recording has tracker.csv and a calibration (the option, or calibration.json in
// the recording): the tool's position at the frame's camera time (TrackerSync, the calibration's
// lag) in the table frame (AP, SI, RL mm; tofgate/tracker/marker_channels.h).
#include <atomic>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "tofgate/engine/pipeline.h"
#include "tofgate/signal/roi.h"

namespace tofgate {

struct RecordingAnalysisOptions {
  PipelineConfig pipeline;  ///< head direction, table calibration (an empty-table capture)
  std::vector<Roi> rois;    ///< empty: the automatic thorax / abdomen ROIs
  double fps = 20.0;        ///< for recordings without timestamps.csv
  std::string calibration;  ///< tracker calibration JSON; empty: <dir>/calibration.json if any
  /// > 0: a <roi>_pred_mm column per ROI after the others - the prediction made at each frame
  /// for t + this horizon (s), by the predictor of a channel gated on its prediction.
  double predict_horizon_s = 0;
  /// With pipeline.monitor: the tolerance gate on the deviation (enabled: a dev_gate 0/1 column
  /// after the deviation columns).
  ToleranceConfig tolerances;
  const std::atomic<bool>* cancel = nullptr;  ///< polled per frame (a few ms each)
  /// 0..1 after every frame, from the calling thread.
  std::function<void(double fraction)> progress;
  /// Warnings and one progress line every 200 frames, for the CLI's stderr.
  std::function<void(const std::string& line)> log;
};

struct RecordingAnalysis {
  std::vector<std::string>
      columns;      ///< after "t": thorax_mm, abdomen_mm, <roi>_mm..., marker columns[, <roi>_pred_mm...]
  std::string csv;  ///< the signals CSV, header and one row per frame
  size_t frames = 0;
  size_t valid_frames = 0;               ///< frames with at least one valid ROI signal
  double median_ms = NAN, p99_ms = NAN;  ///< the pipeline's time per frame
  double abdominal_ratio = NAN;          ///< the last valid one
  std::string last_state;
  std::optional<Plane> last_table;                 ///< camera frame, metres (the marker channels' table frame)
  std::string calibration;                         ///< the tracker calibration used ("": no marker channels)
  std::vector<std::string> tools;                  ///< the tracker's tools, in the columns' order
  std::vector<unsigned long> marker_valid_frames;  ///< per tool
  // The motion monitor (with pipeline.monitor): dev_lat_mm ... dev_mag_mm after the marker columns.
  size_t deviation_valid_frames = 0;
  double monitor_median_ms = NAN, monitor_p99_ms = NAN;
  double max_mag_mm = NAN;                                 ///< the largest valid dev_mag_mm
  double tolerance_duty = NAN;                             ///< the tolerance gate's open fraction
  BreathHoldStats breath_holds;                            ///< DIBH: the tolerance gate's breath holds
  std::map<std::string, unsigned long> tolerance_reasons;  ///< decisions per reason
  std::string monitor_last_message;
  bool cancelled = false;  ///< csv is then incomplete: do not write it
};

/// Throws RecordingError (unreadable recording or frame), std::runtime_error (a calibration
/// given but no tracker.csv; an unreadable calibration or tracker.csv).
RecordingAnalysis analyseRecording(const std::string& dir, const RecordingAnalysisOptions& opt);

}  // namespace tofgate
