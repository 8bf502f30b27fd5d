#include "tofgate/session/source_session.h"

#include <cmath>
#include <filesystem>

namespace tofgate {

bool simSettingsDiffer(const SimSettings& a, const SimSettings& b) {
  return a.pattern != b.pattern || std::fabs(a.noise_mm - b.noise_mm) > 0.05 || std::fabs(a.fps - b.fps) > 0.5;
}

StartPlan planStart(const std::string& kind, const std::string& dir, const std::string& camera_id,
                    const std::vector<CameraEntry>& cameras) {
  StartPlan p;
  if (kind == "recording") {
    std::error_code ec;
    if (!dir.empty() && std::filesystem::is_directory(dir, ec)) {
      p.kind = StartPlan::Kind::Recording;
      p.recording_dir = dir;
      return p;
    }
    p.note = "The last recording (" + dir + ") is gone: simulated patient instead";
  } else if (kind == "camera") {
    for (const CameraEntry& c : cameras)
      if (c.id == camera_id && c.openable) {
        p.kind = StartPlan::Kind::Camera;
        p.camera = c;
        return p;
      }
    p.note = "the last camera (" + camera_id + ") is not connected";
    p.camera_missing = true;
  }
  return p;
}

SourceSession::~SourceSession() {
  disconnectTracker();
  stop();
}

SourceHandle SourceSession::openSimulated(const SimSettings& s, std::string* error) const {
  SourceHandle h = factory_.simulated ? factory_.simulated(s, error) : SourceHandle{};
  if (!h.source && error->empty()) *error = "not available";
  return h;
}

SourceHandle SourceSession::openRecording(const std::string& dir, std::string* error) const {
  SourceHandle h = factory_.recording ? factory_.recording(dir, error) : SourceHandle{};
  if (!h.source && error->empty()) *error = "recordings cannot be played in this build";
  return h;
}

SourceHandle SourceSession::openCamera(const CameraEntry& c, std::string* error) const {
  if (!c.openable) {
    *error = "needs the " + c.backend + " backend, not built";
    return {};
  }
  SourceHandle h = factory_.camera ? factory_.camera(c, error) : SourceHandle{};
  if (!h.source && error->empty()) *error = "no camera backend";
  return h;
}

bool SourceSession::start(SourceHandle h, std::string* error, std::optional<SimSettings> sim) {
  stop();
  if (!h.source) {
    *error = "no source";
    return false;
  }
  source_ = std::move(h);
  if (source_.set_marker_sheets && !tracker_sheets_.empty()) source_.set_marker_sheets(tracker_sheets_);
  DepthSource* feed = source_.source.get();
  if (fault_injection_) {
    injector_ = std::make_unique<FaultInjectingSource>(*source_.source);
    feed = injector_.get();
  }
  if (!engine_.start(feed)) {
    *error = feed->status().message;
    injector_.reset();
    source_ = SourceHandle{};
    return false;
  }
  if (tracker_) engine_.attachTracker(tracker_.get());  // the tracker goes on beside the new source
  sim_running_ = std::move(sim);
  return true;
}

void SourceSession::stop() {
  engine_.stop();
  injector_.reset();  // stopped with the engine; it wraps source_, so it goes first
  source_ = SourceHandle{};
  sim_running_.reset();
}

bool SourceSession::enableFaultInjection() {
  if (fault_injection_) return false;
  fault_injection_ = true;
  return hasSource();
}

bool SourceSession::inject(FaultKind kind, double amount) {
  if (!injector_) return false;
  injector_->injectNow(kind, amount);
  return true;
}

bool SourceSession::connectTracker(TrackerChoice c, const SimSettings& sim, std::string* error, std::string* what) {
  disconnectTracker();
  if (const ResultPtr r = engine_.latest()) c.start_camera_s = r->t_s;  // a simulated tracker joins the camera's time
  TrackerHandle h = factory_.tracker ? factory_.tracker(c, sim, error) : TrackerHandle{};
  if (what) *what = h.source ? h.what : std::string();
  if (!h.source) {
    if (error->empty()) *error = "no tracker backend";
    return false;
  }
  if (h.calibration) engine_.setTrackerCalibration(h.calibration);
  tracker_ = std::move(h.source);
  tracker_sheets_ = h.sheets;
  if (source_.set_marker_sheets) source_.set_marker_sheets(tracker_sheets_);
  if (!engine_.attachTracker(tracker_.get())) {
    *error = tracker_->status().message;
    tracker_.reset();
    tracker_sheets_.clear();
    if (source_.set_marker_sheets) source_.set_marker_sheets({});
    return false;
  }
  return true;
}

void SourceSession::disconnectTracker() {
  if (!tracker_) return;
  engine_.detachTracker();
  tracker_.reset();
  tracker_sheets_.clear();
  if (source_.set_marker_sheets) source_.set_marker_sheets({});
}

}  // namespace tofgate
