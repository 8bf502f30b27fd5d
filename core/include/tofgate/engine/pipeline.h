#pragma once
// SignalPipeline: the per-frame analysis of the engine, synchronous and deterministic
// (the engine thread runs it; the CLI runs it directly on every frame of a recording).
//   frame -> planes (normals, histogram, flood fill) -> table (calibrated or detected and
//   locked after the settle frames) -> patient segmentation -> ROI planes -> signals (mm) ->
//   breathing-type ratio.
// ROIs: empty = automatic (the paper's two halves, fixed once the patient is first seen).
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/gating/gating_stage.h"
#include "tofgate/gating/tolerance_gate.h"
#include "tofgate/setup/motion_monitor.h"
#include "tofgate/signal/breathing_ratio.h"
#include "tofgate/signal/roi.h"
#include "tofgate/signal/roi_signal.h"
#include "tofgate/surface/plane_detection.h"
#include "tofgate/surface/table.h"
#include "tofgate/tracker/tracker_stage.h"

namespace tofgate {

struct PipelineConfig {
  PlaneDetectionParams planes;
  TableDetectionParams table;
  PatientSegmentationParams patient;
  RoiSignalParams roi_signal;
  HeadDirection head = HeadDirection::Up;
  std::optional<Plane> table_calibration;  ///< from an empty-table capture
  int table_settle_frames = 10;            ///< detections averaged before the table locks
  double ratio_window_s = 20.0;
  /// Once the table is locked the signals no longer need the plane detection (it only feeds
  /// the display of the planes): it runs on every N-th frame (1 = every frame, 0 = never);
  /// the other frames carry the last detected planes.
  int plane_detect_interval = 10;
  /// Intrafraction motion monitoring (issue 34): with a reference, every frame's 6-DoF deviation
  /// (EngineResult::deviation) by a MotionMonitor, after the signals.
  std::shared_ptr<const setup::MonitorSetup> monitor;
};

/// Settling: the table is being locked, or the ROI signals are learning their references
/// (RoiMeasurement::settling, 1-3 s; no valid signal yet) - state_message says which.
enum class PipelineState { NoData, Settling, NoTable, NoPatient, Tracking };
const char* toString(PipelineState s);

struct RoiSample {
  std::string name;
  std::uint32_t color_rgb = 0;
  RoiMeasurement m;
};

struct StageTimings {
  double planes_ms = 0, table_ms = 0, patient_ms = 0, signals_ms = 0, monitor_ms = 0, total_ms = 0;
};

/// One immutable engine result per frame.
struct EngineResult {
  FramePtr frame;
  std::int64_t frame_index = 0;
  double t_s = 0;
  PipelineState state = PipelineState::NoData;
  std::string state_message;
  std::vector<DetectedPlane> planes;  ///< without pixel lists (dropped to keep results light)
  std::optional<Plane> table;
  std::shared_ptr<const std::vector<std::uint8_t>> patient_mask;
  size_t patient_points = 0;
  std::vector<Roi> rois;  ///< the ROI set used for this frame
  std::uint64_t roi_version = 0;
  std::vector<RoiSample> samples;  ///< one per ROI, same order
  double abdominal_ratio = NAN;    ///< 0..1 over the last 20 s
  double valid_fraction = 0;
  StageTimings timings;
  double latency_ms = NAN;           ///< capture (device) to result, when known
  std::uint64_t dropped_frames = 0;  ///< by the engine's ring buffer so far
  // The tracker at this frame's time (filled by the engine when a MarkerSource is attached).
  bool has_tracker = false;
  SourceStatus tracker;              ///< the tracker's state (TRACKING = Streaming, Lost, ...)
  std::vector<MarkerValue> markers;  ///< one per tool seen so far
  // Gating (filled by the engine's GatingStage; empty when the pipeline runs alone).
  std::vector<RoiGating> gating;  ///< one per ROI, same order as samples
  BeamState beam;
  bool frameless = false;        ///< published because frames stopped (stall / loss)
  double gate_latency_ms = NAN;  ///< frame capture to gate decision, when known
  /// The patient's 6-DoF deviation from the planning reference (PipelineConfig::monitor).
  std::optional<setup::DeviationSample> deviation;
  /// The tolerance gate's decision on it (GatingStage, when tolerances are set).
  std::optional<ToleranceDecision> tolerance;
  const RoiGating* gatingFor(const std::string& name) const {
    for (auto& g : gating)
      if (g.roi == name) return &g;
    return nullptr;
  }
  const RoiSample* sample(const std::string& name) const {
    for (auto& s : samples)
      if (s.name == name) return &s;
    return nullptr;
  }
};
using ResultPtr = std::shared_ptr<const EngineResult>;

class SignalPipeline {
 public:
  explicit SignalPipeline(PipelineConfig cfg = {});
  ~SignalPipeline();
  SignalPipeline(const SignalPipeline&) = delete;
  SignalPipeline& operator=(const SignalPipeline&) = delete;
  std::shared_ptr<EngineResult> process(const FramePtr& frame);
  /// Replaces the ROI set (empty: automatic). Applies from the next frame. An ROI whose name and
  /// outline are unchanged keeps its signal (its reference surface, its history): an edit
  /// restarts only the ROIs it drew, moved, resized or renamed (issue 30 §2 - editing one ROI
  /// held the beam on the gated one for 6-7.5 s).
  void setRois(std::vector<Roi> rois);
  std::vector<Roi> rois() const { return rois_; }
  std::uint64_t roiVersion() const { return roi_version_; }
  void setTableCalibration(std::optional<Plane> table);
  std::optional<Plane> table() const;
  /// Starts (a reference) or stops (nullptr) the motion monitor; from the next frame.
  void setMonitor(std::shared_ptr<const setup::MonitorSetup> monitor);
  const PipelineConfig& config() const { return cfg_; }
  void reset();

 private:
  PipelineConfig cfg_;
  PlaneDetector detector_;
  TableEstimator table_est_;
  std::optional<Plane> locked_table_;
  std::vector<Roi> rois_;
  bool auto_rois_ = true;
  std::uint64_t roi_version_ = 0;
  std::vector<std::vector<std::uint8_t>> roi_masks_;
  int mask_w_ = 0, mask_h_ = 0;
  std::vector<RoiSignal> signals_;
  std::vector<DetectedPlane> last_planes_;
  std::int64_t frames_since_planes_ = 0;
  ReferenceSurface reference_;
  BreathingRatio ratio_;
  std::unique_ptr<setup::MotionMonitor> monitor_;
  std::shared_ptr<EngineResult> processSignals(const FramePtr& frame);
};

/// Table plane from an empty-table recording: the table detected in every frame, averaged.
/// Throws std::runtime_error if no table is found.
Plane calibrateTable(const std::vector<FramePtr>& frames, const PipelineConfig& cfg = {});

}  // namespace tofgate
