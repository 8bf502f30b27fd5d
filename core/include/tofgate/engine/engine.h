#pragma once
// Engine: the session pipeline on its own thread (DESIGN.md "Data flow and threads").
//   DepthSource thread -> DropOldestRing (capacity 4) -> engine thread: SignalPipeline ->
//   immutable ResultPtr, published as latest() (the GUI polls it on a timer, coalescing) and
//   passed to the result listener (recorder, gating output) on the engine thread.
// The engine never blocks on the source: a source that stops delivering shows as
// status().source_state == Lost and as results that stop arriving; the GUI shows it.
// ROI changes (setRois) apply from the next frame.
#include <atomic>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

#include "tofgate/depth_source.h"
#include "tofgate/engine/pipeline.h"
#include "tofgate/engine/result_output.h"
#include "tofgate/engine/ring_buffer.h"
#include "tofgate/gating/gate_output.h"
#include "tofgate/recording.h"
#include "tofgate/tracker/tracker_csv.h"

namespace tofgate {

struct EngineStatus {
  SourceStatus source;
  std::uint64_t frames_processed = 0;
  std::uint64_t frames_dropped = 0;
  double processing_ms_last = NAN;
  double latency_ms_last = NAN;
  double fps_measured = 0;
  bool recording = false;
  std::string recording_dir;
  std::uint64_t recorded_frames = 0;
  /// Set when a write error (disk full, EIO, file too large) stopped the recording: no frame
  /// is written after it, the frames before stay readable; recording stays true until
  /// stopRecording() (the operator sees the reason, and acknowledges it by stopping).
  std::string recording_error;
  std::uint64_t recorded_tracker_samples = 0;  ///< tracker.csv beside the frames
  /// Frames of this recording lost because the recorder's queue (512 frames, 20 s at 25 fps)
  /// overflowed: a disk slower than the camera for that long. Shown, never silent.
  std::uint64_t recording_dropped_frames = 0;
  /// Frames waiting in the recorder's queue now (0 when the disk keeps up), and the slowest
  /// frame write (file, fdatasync, rename) of this recording in ms: a disk falling behind shows
  /// here before any frame is dropped.
  std::uint64_t recording_queued_frames = 0;
  double recording_write_ms_max = 0;
  /// Times this recording handed the heap back to the system after a backlog of 32+ queued
  /// frames drained (glibc keeps freed memory for reuse: a drained backlog stayed resident).
  std::uint64_t recording_heap_returns = 0;
  /// Camera time of the recording's first frame (its frames are written from t = 0); NaN before.
  double recording_start_camera_s = NAN;
  double stall_timeout_ms = NAN;  ///< the timeout in force (from the measured frame interval)
  /// The horizon of the predicted-signal gating (GateConfig::predict): beam latency + the
  /// measured frame-to-gate latency, ms.
  double prediction_horizon_ms = NAN;
  BeamState beam;  ///< the last gate decision
  std::uint64_t gate_decisions = 0;
  bool has_tracker = false;
  SourceStatus tracker;
};

class Engine {
 public:
  explicit Engine(PipelineConfig cfg = {}, size_t ring_capacity = 4);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  /// Attaches a source (the engine does not own it) and starts both threads.
  bool start(DepthSource* source);
  /// Stops the source and the engine thread (joins). Safe to call twice.
  void stop();
  bool running() const { return running_; }

  ResultPtr latest() const;
  EngineStatus status() const;
  void setRois(std::vector<Roi> rois);
  void setTableCalibration(std::optional<Plane> table);
  /// Gate settings per ROI name (see GatingStage); applies from the next frame.
  void setGating(std::map<std::string, GateConfig> settings);
  /// The position tolerances on the motion monitor's deviation (PipelineConfig::monitor); from
  /// the next frame.
  void setTolerances(const ToleranceConfig& t);
  /// Starts (a reference, the room, the start pose) or stops (nullptr) the motion monitor
  /// (PipelineConfig::monitor); from the next frame.
  void setMonitor(std::shared_ptr<const setup::MonitorSetup> monitor);
  std::map<std::string, GateConfig> gating() const;
  /// Every gate decision (each frame, and every stall_check_s while frames are missing) is
  /// published to these on the engine thread.
  void addGateOutput(std::shared_ptr<GateOutput> out);
  /// Every result, on the engine thread, after the gate outputs (result_output.h).
  void addResultOutput(std::shared_ptr<ResultOutput> out);
  /// A missing frame closes the gate (source-stalled / source-lost) after the stall timeout:
  /// by default max(2 x the measured frame interval, 50 ms) (StallWatch, issue 16 §2); s > 0
  /// fixes it instead (the bench's baseline: the former fixed 250 ms). 0: measured again.
  void setStallTimeout(double s) { stall_override_s_ = s; }
  /// The linac's beam-on/off latency, ms (default 100): with the measured frame-to-gate latency
  /// it is the horizon a channel gated on the predicted signal looks ahead.
  void setBeamLatency(double ms) { beam_latency_ms_ = ms; }
  double beamLatencyMs() const { return beam_latency_ms_; }
  /// Called on the engine thread with every result; keep it short.
  void setResultListener(std::function<void(const ResultPtr&)> fn);

  /// The second stream (issue 14): starts the tracker (the engine does not own it) feeding the
  /// TrackerStage on its own thread; every later frame result carries the tools' values at its
  /// time, and latestTracker() each sample's result at once. Call after start(); stop() stops it.
  bool attachTracker(MarkerSource* tracker);
  /// Stops the tracker and forgets it (the ToF stream goes on).
  void detachTracker();
  void setTrackerCalibration(std::optional<TrackerCalibration> c) { tracker_stage_.setCalibration(std::move(c)); }
  std::optional<TrackerCalibration> trackerCalibration() const { return tracker_stage_.calibration(); }
  TrackerResultPtr latestTracker() const { return tracker_stage_.latest(); }
  std::vector<TrackerResultPtr> trackerResultsSince(std::uint64_t after, std::uint64_t* newest) const {
    return tracker_stage_.resultsSince(after, newest);
  }
  /// Starts writing every processed frame to a new recording directory (DESIGN.md layout) on
  /// a writer thread; with a tracker attached also tracker.csv (every sample, fsynced) and,
  /// when calibrated, calibration.json with the lag to the recording's time base. Returns false with *error on failure
  /// (e.g. directory not empty).
  bool startRecording(const std::string& dir, std::string* error);
  /// Layout of the next recordings: Auto (default) writes the compact depth16 layout when the
  /// frames are the pinhole image of the camera's intrinsics, the PCD layout otherwise.
  void setRecordingLayout(RecordingLayout layout) { recording_layout_ = layout; }
  void stopRecording();
  /// QA and tests (issue 16 §5, §6): every recorded frame's write takes `ms` longer - a slow
  /// disk, to see the queue grow, "disk behind", and the heap returned when it drains. 0: off.
  void setRecorderWriteDelay(double ms) { rec_write_delay_ms_ = ms; }

 private:
  void run();
  void recorderLoop();
  PipelineConfig cfg_;
  std::unique_ptr<SignalPipeline> pipeline_;
  DropOldestRing<FramePtr> ring_;
  DepthSource* source_ = nullptr;
  MarkerSource* tracker_ = nullptr;
  TrackerStage tracker_stage_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  mutable std::mutex mu_;
  ResultPtr latest_;
  EngineStatus stats_;
  std::function<void(const ResultPtr&)> listener_;
  std::optional<std::vector<Roi>> pending_rois_;
  bool pending_table_set_ = false;
  std::optional<Plane> pending_table_;
  GatingStage gating_;
  std::map<std::string, GateConfig> gate_settings_;
  ToleranceConfig tolerances_;
  bool pending_tolerances_ = false;
  std::shared_ptr<const setup::MonitorSetup> pending_monitor_;
  bool pending_monitor_set_ = false;
  bool pending_gating_ = false;
  std::vector<std::shared_ptr<GateOutput>> gate_outputs_;
  std::vector<std::shared_ptr<ResultOutput>> result_outputs_;
  std::atomic<double> stall_override_s_{0};
  std::atomic<double> beam_latency_ms_{100.0};
  void publish(const ResultPtr& r);
  // Recorder.
  std::unique_ptr<RecordingWriter> writer_;
  RecordingLayout recording_layout_ = RecordingLayout::Auto;
  std::unique_ptr<DropOldestRing<FramePtr>> rec_ring_;
  DropOldestRing<TrackerSamplePtr> rec_tracker_ring_{4096};  // the tracker sink -> the recorder
  std::atomic<bool> rec_tracker_on_{false};
  std::unique_ptr<TrackerCsvWriter> tracker_writer_;
  std::string rec_dir_;
  std::thread rec_thread_;
  std::atomic<bool> rec_running_{false};
  std::atomic<double> rec_write_delay_ms_{0};
};

}  // namespace tofgate
