#include "tofgate/depth_source.h"

namespace tofgate {

double steadyNowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

const char* toString(SourceState s) {
  switch (s) {
    case SourceState::Closed: return "closed";
    case SourceState::Ready: return "ready";
    case SourceState::Streaming: return "streaming";
    case SourceState::Lost: return "lost";
    case SourceState::Finished: return "finished";
    case SourceState::Error: return "error";
  }
  return "?";
}

DepthSource::~DepthSource() {
  // Derived classes must call stop() in their destructor; this only joins as a last resort.
  stop_ = true;
  stop_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void DepthSource::setState(SourceState s, const std::string& msg) {
  std::lock_guard<std::mutex> lk(mu_);
  status_.state = s;
  status_.message = msg;
}

SourceStatus DepthSource::status() const {
  std::lock_guard<std::mutex> lk(mu_);
  return status_;
}

bool DepthSource::open() {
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

bool DepthSource::start(FrameSink sink) {
  if (thread_.joinable()) return true;
  if (!open()) return false;
  sink_ = std::move(sink);
  stop_ = false;
  setState(SourceState::Streaming, "");
  thread_ = std::thread([this] { run(); });
  return true;
}

void DepthSource::stop() {
  stop_ = true;
  stop_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  SourceState s = status().state;
  if (s != SourceState::Closed) {
    doClose();
    setState(SourceState::Closed, "");
  }
}

FramePtr DepthSource::grabNow() {
  if (!open()) return nullptr;
  for (int tries = 0; tries < 1000; ++tries) {
    auto f = std::make_shared<Frame>();
    std::string err;
    switch (doGrab(*f, &err)) {
      case GrabResult::Frame: {
        std::lock_guard<std::mutex> lk(mu_);
        ++status_.frames_delivered;
        return f;
      }
      case GrabResult::Again: continue;
      case GrabResult::Lost: setState(SourceState::Lost, err); return nullptr;
      case GrabResult::End: setState(SourceState::Finished, err); return nullptr;
    }
  }
  return nullptr;
}

void DepthSource::run() {
  using namespace std::chrono_literals;
  while (!stop_) {
    auto f = std::make_shared<Frame>();
    std::string err;
    GrabResult r = doGrab(*f, &err);
    if (r == GrabResult::Frame) {
      f->capture_steady_s = steadyNowS();
      {
        std::lock_guard<std::mutex> lk(mu_);
        if (status_.state == SourceState::Lost) {
          ++status_.reconnects;
          status_.message = "reconnected";
        }
        status_.state = SourceState::Streaming;
        ++status_.frames_delivered;
      }
      if (sink_) sink_(std::move(f));
    } else if (r == GrabResult::Lost) {
      setState(SourceState::Lost, err.empty() ? name() + " stopped delivering frames" : err);
      // Try to reconnect every 200 ms until stopped.
      std::unique_lock<std::mutex> lk(mu_);
      stop_cv_.wait_for(lk, 200ms, [this] { return stop_.load(); });
    } else if (r == GrabResult::End) {
      setState(SourceState::Finished, err.empty() ? "end of recording" : err);
      // A player may be seeked back; poll rather than park forever.
      std::unique_lock<std::mutex> lk(mu_);
      stop_cv_.wait_for(lk, 100ms, [this] { return stop_.load(); });
    }
  }
}

}  // namespace tofgate
