#include "tofgate/tracker/marker_source.h"

#include <chrono>
#include <cmath>

#include "tofgate/frame.h"

namespace tofgate {

void TrackerSampleFilter::reset() {
  last_t_ = -1e300;
  last_update_.clear();
}

bool TrackerSampleFilter::apply(TrackerSample& s) {
  if (!std::isfinite(s.t_s) || s.t_s < last_t_) {
    ++time_reversals_;
    return false;
  }
  last_t_ = s.t_s;
  for (ToolPose& p : s.tools) {
    if (p.ok() && (!p.p_mm.allFinite() || !std::isfinite(p.q.norm()) || std::fabs(p.q.norm() - 1.0) > 1e-3)) {
      ++invalid_poses_;
      p.status = ToolStatus::Missing;
      p.p_mm.setConstant(NAN);
      p.q = Eigen::Quaterniond::Identity();
    }
    last_update_[p.tool] = s.t_s;
  }
  for (const auto& [tool, t] : last_update_)
    if (!s.find(tool) && s.t_s - t > watchdog_s_) {
      ToolPose p;
      p.tool = tool;
      p.status = ToolStatus::OutOfView;
      s.tools.push_back(p);
    }
  return true;
}

MarkerSourceCounters MarkerSource::counters() const {
  std::lock_guard<std::mutex> lk(mu_);
  return MarkerSourceCounters{filter_.invalidPoses(), filter_.timeReversals()};
}

bool MarkerSource::start(TrackerSink sink) {
  if (threadRunning()) return true;
  sink_ = std::move(sink);
  return startThread();
}

bool MarkerSource::filter(TrackerSample& s) {
  std::lock_guard<std::mutex> lk(mu_);
  return filter_.apply(s);
}

TrackerSamplePtr MarkerSource::grabNow() {
  if (!open()) return nullptr;
  for (int tries = 0; tries < 1000; ++tries) {
    auto s = std::make_shared<TrackerSample>();
    std::string err;
    switch (doGrab(*s, &err)) {
      case GrabResult::Sample:
        if (!filter(*s)) continue;
        delivered();
        return s;
      case GrabResult::Again: continue;
      case GrabResult::Lost: setState(SourceState::Lost, err); return nullptr;
      case GrabResult::End: setState(SourceState::Finished, err); return nullptr;
    }
  }
  return nullptr;
}

void MarkerSource::runLoop() {
  using namespace std::chrono_literals;
  double last_sample = steadyNowS();
  while (!stopping()) {
    auto s = std::make_shared<TrackerSample>();
    std::string err;
    const GrabResult r = doGrab(*s, &err);
    if (r == GrabResult::Sample) {
      s->delivered_steady_s = steadyNowS();
      if (!filter(*s)) continue;
      last_sample = steadyNowS();
      delivered();
      if (sink_) sink_(std::move(s));
    } else if (r == GrabResult::Again) {
      if (steadyNowS() - last_sample > stale_s && status().state == SourceState::Streaming)
        setState(SourceState::Lost, "no tracker data for " + std::to_string(static_cast<int>(stale_s * 1000)) + " ms");
    } else if (r == GrabResult::Lost) {
      setState(SourceState::Lost, err.empty() ? name() + " stopped delivering samples" : err);
      pause(200ms);
      last_sample = steadyNowS();
    } else {
      setState(SourceState::Finished, err.empty() ? "end of tracker recording" : err);
      pause(100ms);
    }
  }
}

}  // namespace tofgate
