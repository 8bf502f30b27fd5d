#include "tofgate/tracker/marker_source.h"

#include <chrono>
#include <cmath>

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

MarkerSource::~MarkerSource() {
  stop_ = true;
  stop_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void MarkerSource::setState(SourceState s, const std::string& msg) {
  std::lock_guard<std::mutex> lk(mu_);
  status_.state = s;
  status_.message = msg;
}

SourceStatus MarkerSource::status() const {
  std::lock_guard<std::mutex> lk(mu_);
  return status_;
}

MarkerSourceCounters MarkerSource::counters() const {
  std::lock_guard<std::mutex> lk(mu_);
  return MarkerSourceCounters{filter_.invalidPoses(), filter_.timeReversals()};
}

bool MarkerSource::open() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (status_.state != SourceState::Closed && status_.state != SourceState::Error) return true;
  }
  std::string err;
  if (!doOpen(&err)) {
    setState(SourceState::Error, err.empty() ? "cannot open " + name() : err);
    return false;
  }
  setState(SourceState::Ready, "");
  return true;
}

bool MarkerSource::start(TrackerSink sink) {
  if (thread_.joinable()) return true;
  if (!open()) return false;
  sink_ = std::move(sink);
  stop_ = false;
  setState(SourceState::Streaming, "");
  thread_ = std::thread([this] { run(); });
  return true;
}

void MarkerSource::stop() {
  stop_ = true;
  stop_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (status().state != SourceState::Closed) {
    doClose();
    setState(SourceState::Closed, "");
  }
}

bool MarkerSource::filter(TrackerSample& s) {
  std::lock_guard<std::mutex> lk(mu_);
  const bool keep = filter_.apply(s);
  if (keep) ++status_.frames_delivered;
  return keep;
}

TrackerSamplePtr MarkerSource::grabNow() {
  if (!open()) return nullptr;
  for (int tries = 0; tries < 1000; ++tries) {
    auto s = std::make_shared<TrackerSample>();
    std::string err;
    switch (doGrab(*s, &err)) {
      case GrabResult::Sample:
        if (!filter(*s)) continue;
        return s;
      case GrabResult::Again: continue;
      case GrabResult::Lost: setState(SourceState::Lost, err); return nullptr;
      case GrabResult::End: setState(SourceState::Finished, err); return nullptr;
    }
  }
  return nullptr;
}

void MarkerSource::run() {
  using namespace std::chrono_literals;
  double last_sample = steadyNowS();
  while (!stop_) {
    auto s = std::make_shared<TrackerSample>();
    std::string err;
    const GrabResult r = doGrab(*s, &err);
    if (r == GrabResult::Sample) {
      if (!filter(*s)) continue;
      last_sample = steadyNowS();
      {
        std::lock_guard<std::mutex> lk(mu_);
        if (status_.state == SourceState::Lost) {
          ++status_.reconnects;
          status_.message = "reconnected";
        }
        status_.state = SourceState::Streaming;
      }
      if (sink_) sink_(std::move(s));
    } else if (r == GrabResult::Again) {
      if (steadyNowS() - last_sample > stale_s && status().state == SourceState::Streaming)
        setState(SourceState::Lost, "no tracker data for " + std::to_string(static_cast<int>(stale_s * 1000)) + " ms");
    } else if (r == GrabResult::Lost) {
      setState(SourceState::Lost, err.empty() ? name() + " stopped delivering samples" : err);
      std::unique_lock<std::mutex> lk(mu_);
      stop_cv_.wait_for(lk, 200ms, [this] { return stop_.load(); });
      last_sample = steadyNowS();
    } else {
      setState(SourceState::Finished, err.empty() ? "end of tracker recording" : err);
      std::unique_lock<std::mutex> lk(mu_);
      stop_cv_.wait_for(lk, 100ms, [this] { return stop_.load(); });
    }
  }
}

}  // namespace tofgate
