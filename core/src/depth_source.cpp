#include "tofgate/depth_source.h"

namespace tofgate {

double steadyNowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

bool DepthSource::start(FrameSink sink) {
  if (threadRunning()) return true;
  sink_ = std::move(sink);
  return startThread();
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

void DepthSource::runLoop() {
  using namespace std::chrono_literals;
  while (!stopping()) {
    auto f = std::make_shared<Frame>();
    std::string err;
    GrabResult r = doGrab(*f, &err);
    if (r == GrabResult::Frame) {
      // A backend that knows when the frame was produced (a wrapper passing a held-back frame
      // on) stamps it itself; otherwise the delivery is the capture.
      if (!std::isfinite(f->capture_steady_s)) f->capture_steady_s = steadyNowS();
      delivered();
      if (sink_) sink_(std::move(f));
    } else if (r == GrabResult::Lost) {
      setState(SourceState::Lost, err.empty() ? name() + " stopped delivering frames" : err);
      pause(200ms);  // then try to reconnect, until stopped
    } else if (r == GrabResult::End) {
      setState(SourceState::Finished, err.empty() ? "end of recording" : err);
      pause(100ms);  // a player may be seeked back; poll rather than park forever
    }
  }
}

}  // namespace tofgate
