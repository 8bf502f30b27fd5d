#include "tofgate/engine/engine.h"

#include <algorithm>
#include <cmath>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "tofgate/engine/stall_watch.h"

namespace tofgate {

using namespace std::chrono_literals;

namespace {

constexpr size_t kTrimBacklog = 32;  // frames (about 13 MB of SR4000 frames)

void releaseFreeHeap() {
#if defined(__GLIBC__)
  ::malloc_trim(0);
#endif
}

}  // namespace

Engine::Engine(PipelineConfig cfg, size_t ring_capacity)
    : cfg_(std::move(cfg)), pipeline_(std::make_unique<SignalPipeline>(cfg_)), ring_(ring_capacity) {}

Engine::~Engine() { stop(); }

bool Engine::start(DepthSource* source) {
  if (running_) return true;
  {
    std::lock_guard<std::mutex> lk(mu_);
    source_ = source;
    const bool recording = stats_.recording;
    stats_ = EngineStatus{};  // counters are per session (per source)
    stats_.recording = recording;
    latest_.reset();
  }
  ring_.reopen();
  pipeline_->reset();
  gating_.reset();
  running_ = true;
  thread_ = std::thread([this] { run(); });
  if (!source_->start([this](FramePtr f) { ring_.push(std::move(f)); })) {
    running_ = false;
    ring_.close();
    thread_.join();
    std::lock_guard<std::mutex> lk(mu_);
    stats_.source = source_->status();
    source_ = nullptr;  // the caller may destroy a source that did not start
    return false;
  }
  return true;
}

bool Engine::attachTracker(MarkerSource* tracker) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    tracker_ = tracker;
  }
  return tracker->start([this](TrackerSamplePtr s) {
    tracker_stage_.onSample(s, std::isfinite(s->delivered_steady_s) ? s->delivered_steady_s : steadyNowS());
    if (rec_tracker_on_) rec_tracker_ring_.push(s);  // written by the recorder thread
  });
}

void Engine::detachTracker() {
  MarkerSource* trk = nullptr;
  {
    std::lock_guard<std::mutex> lk(mu_);
    trk = tracker_;
    tracker_ = nullptr;
  }
  if (trk) trk->stop();
}

void Engine::stop() {
  MarkerSource* trk = nullptr;
  {
    std::lock_guard<std::mutex> lk(mu_);
    trk = tracker_;
  }
  if (trk) trk->stop();
  if (source_) source_->stop();
  running_ = false;
  ring_.close();
  if (thread_.joinable()) thread_.join();
  stopRecording();
  std::lock_guard<std::mutex> lk(mu_);
  if (source_) stats_.source = source_->status();
  source_ = nullptr;  // the engine never owned it; it may be destroyed now
  if (tracker_) stats_.tracker = tracker_->status();
  tracker_ = nullptr;
}

ResultPtr Engine::latest() const {
  std::lock_guard<std::mutex> lk(mu_);
  return latest_;
}

EngineStatus Engine::status() const {
  std::lock_guard<std::mutex> lk(mu_);
  EngineStatus s = stats_;
  if (source_) s.source = source_->status();  // source_ is only changed under mu_
  s.has_tracker = tracker_ != nullptr;
  if (tracker_) s.tracker = tracker_->status();
  s.frames_dropped = ring_.dropped();
  return s;
}

void Engine::setRois(std::vector<Roi> rois) {
  std::lock_guard<std::mutex> lk(mu_);
  pending_rois_ = std::move(rois);
}

void Engine::setTableCalibration(std::optional<Plane> table) {
  std::lock_guard<std::mutex> lk(mu_);
  pending_table_set_ = true;
  pending_table_ = table;
}

void Engine::setGating(std::map<std::string, GateConfig> settings) {
  std::lock_guard<std::mutex> lk(mu_);
  gate_settings_ = std::move(settings);
  pending_gating_ = true;
}

void Engine::setTolerances(const ToleranceConfig& t) {
  std::lock_guard<std::mutex> lk(mu_);
  tolerances_ = t;
  pending_tolerances_ = true;
}

void Engine::setMonitor(std::shared_ptr<const setup::MonitorSetup> monitor) {
  std::lock_guard<std::mutex> lk(mu_);
  pending_monitor_ = std::move(monitor);
  pending_monitor_set_ = true;
}

std::map<std::string, GateConfig> Engine::gating() const {
  std::lock_guard<std::mutex> lk(mu_);
  return gate_settings_;
}

void Engine::addGateOutput(std::shared_ptr<GateOutput> out) {
  std::lock_guard<std::mutex> lk(mu_);
  gate_outputs_.push_back(std::move(out));
}

void Engine::addResultOutput(std::shared_ptr<ResultOutput> out) {
  std::lock_guard<std::mutex> lk(mu_);
  result_outputs_.push_back(std::move(out));
}

void Engine::publish(const ResultPtr& cr) {
  std::function<void(const ResultPtr&)> listener;
  std::vector<std::shared_ptr<GateOutput>> outs;
  std::vector<std::shared_ptr<ResultOutput>> result_outs;
  {
    std::lock_guard<std::mutex> lk(mu_);
    latest_ = cr;
    if (!cr->frameless) {
      ++stats_.frames_processed;
      stats_.processing_ms_last = cr->timings.total_ms;
      stats_.latency_ms_last = cr->latency_ms;
    }
    stats_.beam = cr->beam;
    ++stats_.gate_decisions;
    listener = listener_;
    outs = gate_outputs_;
    result_outs = result_outputs_;
  }
  if (!outs.empty()) {
    GateSample g;
    g.t_s = cr->t_s;
    g.roi = cr->beam.roi;
    g.value_mm = cr->beam.value_mm;
    g.phase_rad = cr->beam.phase_rad;
    g.beam_on = cr->beam.on;
    g.reason = cr->beam.reason;
    g.predicting = cr->beam.predicting;
    g.predicted_mm = cr->beam.predicted_mm;
    for (auto& o : outs) o->publish(g);
  }
  for (auto& o : result_outs) o->publish(cr);
  if (listener) listener(cr);
}

void Engine::setResultListener(std::function<void(const ResultPtr&)> fn) {
  std::lock_guard<std::mutex> lk(mu_);
  listener_ = std::move(fn);
}

void Engine::run() {
  double last_t = NAN;
  double fps_ema = 0;
  double gate_latency_ema_ms = NAN;  // frame capture to gate decision, smoothed
  // Stall detection (issue 16 §2): the timeout follows the measured frame interval, and the
  // loop waits for a frame only until the deadline, so the hold is published at it.
  StallWatch watch;             // its override is (re)read at the top of every iteration
  watch.arrived(steadyNowS());  // the session's start: no frame within the timeout is a stall too
  bool nominal_set = false;
  double last_stall_publish = -INFINITY;
  double prev_cam_t = NAN, prev_capture = NAN;
  StallWatch camera_clock;  // the camera's own frame spacing (playback may run faster or slower)
  std::uint64_t dropped_seen = ring_.dropped();
  while (running_) {
    watch.setOverride(stall_override_s_);
    const double wait_s = std::clamp(watch.deadlineS() - steadyNowS(), 0.001, 0.020);
    auto f = ring_.pop(std::chrono::milliseconds(static_cast<long>(std::ceil(wait_s * 1e3))));
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (pending_rois_) {
        pipeline_->setRois(std::move(*pending_rois_));
        pending_rois_.reset();
      }
      if (pending_table_set_) {
        pipeline_->setTableCalibration(pending_table_);
        pending_table_set_ = false;
      }
      if (pending_gating_) {
        gating_.setSettings(gate_settings_);
        pending_gating_ = false;
      }
      if (pending_tolerances_) {
        gating_.setTolerances(tolerances_);
        pending_tolerances_ = false;
      }
      if (pending_monitor_set_) {
        pipeline_->setMonitor(std::move(pending_monitor_));
        pending_monitor_.reset();
        pending_monitor_set_ = false;
      }
      stats_.stall_timeout_ms = watch.timeoutS() * 1e3;
    }
    const double now = steadyNowS();
    if (!f) {
      // Fail-safe: frames stopped. Publish a closed gate (and keep re-publishing it, so
      // outputs see a live "beam off" rather than silence).
      const double stalled_for = now - watch.lastArrivalS();
      if (stalled_for >= watch.timeoutS() - 5e-4 && now - last_stall_publish >= 0.1) {
        ResultPtr base = latest();
        EngineResult empty;
        const SourceState st = source_ ? source_->status().state : SourceState::Closed;
        const bool lost = st == SourceState::Lost || st == SourceState::Error || st == SourceState::Finished;
        // Stamped with the last frame's time: camera time stays non-decreasing on the stream
        // (with an 80 ms timeout a late frame can arrive after the hold; a time ahead of it made
        // the stream's t step back). The stall's length is in the next frame's interval.
        const double t = base ? base->t_s : 0.0;
        const bool paused = source_ && source_->paused();
        auto r = gating_.noFrame(base ? *base : empty, t, lost, paused);
        last_stall_publish = now;
        publish(r);
      }
      continue;
    }
    if (!nominal_set && source_) {
      watch.setNominalFps(source_->nominalFps());
      nominal_set = true;
    }
    // The frame's delivery time at the source (not its arrival here: a slow engine queues).
    const double capture = std::isfinite((*f)->capture_steady_s) ? (*f)->capture_steady_s : now;
    const double timeout_before = watch.timeoutS();
    watch.arrived(capture);
    last_stall_publish = -INFINITY;
    auto r = pipeline_->process(*f);
    r->dropped_frames = ring_.dropped();
    tracker_stage_.setTable(r->table, cfg_.head);
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (tracker_) {
        r->has_tracker = true;
        r->tracker = tracker_->status();
      }
    }
    if (r->has_tracker) r->markers = tracker_stage_.at(r->t_s);
    // A frame older than the stall timeout when it is gated (a burst of held-back frames, an
    // overloaded engine) describes the past: it holds the beam like a dropped one.
    const bool late = now - capture > timeout_before;
    // Frames lost before this one: the ring overflowed, or the camera's times skip more than
    // 1.8 of its usual spacings (a driver that lost frames; the gate cannot see this itself
    // when the engine's stall decisions came in between).
    const double cam_period = camera_clock.intervalS();
    const bool skipped =
        std::isfinite(prev_cam_t) && std::isfinite(cam_period) && r->t_s - prev_cam_t > 1.8 * cam_period;
    camera_clock.arrived(r->t_s);
    const bool dropped = r->dropped_frames != dropped_seen || late || skipped;
    dropped_seen = r->dropped_frames;
    // The camera's clock against the delivery clock: a step in the frame times that the
    // deliveries do not show: backwards, or forwards by more than 3 periods and 250 ms beyond the
    // delivery interval (a pause, a stall or an unplug lengthen the delivery interval instead).
    bool clock_jump = false;
    if (std::isfinite(prev_cam_t) && std::isfinite(prev_capture)) {
      const double cam_dt = r->t_s - prev_cam_t, wall_dt = capture - prev_capture;
      const double period = std::isfinite(watch.intervalS()) ? watch.intervalS() : 0.05;
      clock_jump = cam_dt <= 0 || cam_dt - wall_dt > std::max(3 * period, 0.25);
    }
    prev_cam_t = r->t_s;
    prev_capture = capture;
    const bool lost = source_ && source_->status().state == SourceState::Lost;
    // The prediction horizon of the channels gated on the predicted signal: the system latency
    // = the beam's (configured) + frame capture to gate decision (measured), to 10 ms.
    const double latency_ms = beam_latency_ms_ + (std::isfinite(gate_latency_ema_ms) ? gate_latency_ema_ms : 0);
    const double horizon_s = std::round(latency_ms / 10) / 100;
    if (horizon_s > 0 && std::fabs(horizon_s - gating_.predictionHorizonS()) > 0.0195)
      gating_.setPredictionHorizon(horizon_s);
    gating_.process(*r, lost, dropped, clock_jump);
    if (std::isfinite((*f)->capture_steady_s)) {
      r->gate_latency_ms = (steadyNowS() - (*f)->capture_steady_s) * 1e3;
      r->latency_ms = r->gate_latency_ms;
      gate_latency_ema_ms = std::isfinite(gate_latency_ema_ms)
                                ? 0.95 * gate_latency_ema_ms + 0.05 * std::min(r->gate_latency_ms, 1000.0)
                                : r->gate_latency_ms;
    }
    if (std::isfinite(last_t) && r->t_s > last_t) {
      const double inst = 1.0 / (r->t_s - last_t);
      fps_ema = fps_ema > 0 ? 0.9 * fps_ema + 0.1 * inst : inst;
    }
    last_t = r->t_s;
    if (rec_running_ && rec_ring_) rec_ring_->push(*f);
    {
      std::lock_guard<std::mutex> lk(mu_);
      stats_.fps_measured = fps_ema;
      stats_.prediction_horizon_ms = gating_.predictionHorizonS() * 1e3;
    }
    publish(r);
  }
}

bool Engine::startRecording(const std::string& dir, std::string* error) {
  if (rec_running_) {
    if (error) *error = "already recording";
    return false;
  }
  RecordingWriterOptions o;
  o.layout = recording_layout_;
  o.source = source_ ? source_->name() : "unknown";
  o.fps = source_ ? source_->nominalFps() : 20.0;
  auto l = latest();
  if (l && l->frame) o.intrinsics = l->frame->intrinsics;
  try {
    writer_ = std::make_unique<RecordingWriter>(dir, o);
  } catch (const RecordingError& e) {
    if (error) *error = e.what();
    return false;
  }
  // Generous queue (about 20 s at 25 fps): a slow disk delays writing, it does not lose frames
  // unless it stalls for longer, and then the drop count is shown (recording_dropped_frames).
  rec_ring_ = std::make_unique<DropOldestRing<FramePtr>>(512);
  rec_dir_ = dir;
  tracker_writer_.reset();
  while (rec_tracker_ring_.pop(0ms)) {
  }  // leftovers of an earlier recording
  bool has_tracker = false;
  {
    std::lock_guard<std::mutex> lk(mu_);
    has_tracker = tracker_ != nullptr;
  }
  if (has_tracker) {
    try {
      tracker_writer_ = std::make_unique<TrackerCsvWriter>(dir + "/tracker.csv");
    } catch (const TrackerFormatError& e) {
      if (error) *error = e.what();
      writer_.reset();
      return false;
    }
    rec_tracker_on_ = true;
  }
  {
    std::lock_guard<std::mutex> lk(mu_);
    stats_.recording = true;
    stats_.recording_start_camera_s = NAN;
    stats_.recording_dir = dir;
    stats_.recorded_frames = 0;
    stats_.recorded_tracker_samples = 0;
    stats_.recording_dropped_frames = 0;
    stats_.recording_queued_frames = 0;
    stats_.recording_write_ms_max = 0;
    stats_.recording_heap_returns = 0;
    stats_.recording_error.clear();
  }
  rec_running_ = true;
  rec_thread_ = std::thread([this] { recorderLoop(); });
  return true;
}

void Engine::recorderLoop() {
  double first_t = NAN;
  bool failed = false;
  double t_offset = 0, last_written = NAN, last_dt = 0.04;
  size_t backlog = 0;  // the deepest queue since it was last empty
  auto drainTracker = [&] {
    if (!tracker_writer_) return;
    while (auto s = rec_tracker_ring_.pop(0ms)) {
      try {
        tracker_writer_->append(**s);
        std::lock_guard<std::mutex> lk(mu_);
        stats_.recorded_tracker_samples = tracker_writer_->samples();
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lk(mu_);
        stats_.recording_error = e.what();
      }
    }
  };
  while (true) {
    auto f = rec_ring_->pop(20ms);
    drainTracker();
    if (!f) {
      if (!rec_running_) {
        drainTracker();
        break;  // drained after stopRecording()
      }
      continue;
    }
    if (failed) continue;  // stopped by a write error: the queue drains, nothing is written
    try {
      Frame copy = **f;
      if (!std::isfinite(first_t)) {
        first_t = copy.timestamp_s;
        {
          std::lock_guard<std::mutex> lk(mu_);
          stats_.recording_start_camera_s = first_t;
        }
        // The calibration in the recording's time base (its frames start at t = 0).
        if (tracker_writer_ && tracker_stage_.calibration()) {
          TrackerCalibration c = *tracker_stage_.calibration();
          c.lag_s -= first_t;
          writeTrackerCalibration(rec_dir_ + "/calibration.json", c);
        }
      }
      copy.timestamp_s -= first_t;  // seconds from the recording's start
      copy.timestamp_s += t_offset;
      // A camera clock that stepped back (clock-jump): the recording's time goes on one usual
      // spacing after its last frame instead of refusing every later frame.
      if (std::isfinite(last_written) && !(copy.timestamp_s > last_written)) {
        t_offset += last_written + last_dt - copy.timestamp_s;
        copy.timestamp_s = last_written + last_dt;
      }
      if (std::isfinite(last_written) && copy.timestamp_s - last_written < 1.0)
        last_dt = copy.timestamp_s - last_written;
      last_written = copy.timestamp_s;
      copy.index = static_cast<std::int64_t>(writer_->framesWritten());
      const auto w0 = std::chrono::steady_clock::now();
      writer_->append(copy);
      if (const double delay = rec_write_delay_ms_.load(); delay > 0)
        std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(delay));  // a slow disk (QA)
      const double write_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count();
      const size_t queued = rec_ring_->size();
      backlog = std::max(backlog, queued);
      if (queued == 0) {
        // The disk caught up after a backlog: hand the queue's freed frames back to the system
        // (glibc keeps freed heap for reuse; the soak saw 190 MB stay resident after a drain).
        const bool trim = backlog >= kTrimBacklog;
        if (trim) releaseFreeHeap();
        backlog = 0;
        if (trim) {
          std::lock_guard<std::mutex> lk(mu_);
          ++stats_.recording_heap_returns;
        }
      }
      std::lock_guard<std::mutex> lk(mu_);
      stats_.recorded_frames = writer_->framesWritten();
      stats_.recording_dropped_frames = rec_ring_->dropped();
      stats_.recording_queued_frames = queued;
      stats_.recording_write_ms_max = std::max(stats_.recording_write_ms_max, write_ms);
    } catch (const std::exception& e) {
      // A full disk or a write error (issue 16 §6): the recording stops here, every frame
      // before stays complete (each was written to .part, synced and renamed), and the live
      // signal and the beam go on - the engine thread never waits for this one.
      failed = true;
      std::lock_guard<std::mutex> lk(mu_);
      // The cause first (what the operator reads when the line is elided), then the file.
      const std::string what = e.what();
      const auto colon = what.rfind(": ");
      const std::string cause = colon == std::string::npos ? what : what.substr(colon + 2);
      stats_.recording_error = "recording stopped after " + std::to_string(stats_.recorded_frames) +
                               " frames: " + cause + (cause == what ? "" : " (" + what + ")");
    }
  }
}

void Engine::stopRecording() {
  if (!rec_running_) return;
  rec_tracker_on_ = false;
  rec_running_ = false;
  rec_ring_->close();  // pop() still returns queued frames before reporting closed
  if (rec_thread_.joinable()) rec_thread_.join();
  writer_->close();
  writer_.reset();
  tracker_writer_.reset();
  std::lock_guard<std::mutex> lk(mu_);
  stats_.recording = false;
}

}  // namespace tofgate
