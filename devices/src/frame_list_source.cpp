#include "tofgate/devices/frame_list_source.h"

#include <thread>

namespace tofgate {

FrameListSource::FrameListSource(std::vector<FramePtr> frames, int count, double fps, bool paced, double speed)
    : frames_(std::move(frames)),
      count_(count),
      fps_(fps > 0 ? fps : 25.0),
      speed_(speed > 0 ? speed : 1.0),
      paced_(paced) {}

FrameListSource::~FrameListSource() { stop(); }

int FrameListSource::width() const { return frames_.empty() ? 0 : frames_[0]->width; }
int FrameListSource::height() const { return frames_.empty() ? 0 : frames_[0]->height; }

bool FrameListSource::doOpen(std::string* error) {
  if (frames_.empty()) {
    if (error) *error = "no frames to deliver";
    return false;
  }
  k_ = 0;
  return true;
}

DepthSource::GrabResult FrameListSource::doGrab(Frame& out, std::string*) {
  const int k = k_;
  if (k >= count_) return GrabResult::End;
  if (k == 0) t0_ = std::chrono::steady_clock::now();
  else if (paced_) std::this_thread::sleep_until(t0_ + std::chrono::duration<double>(k / (fps_ * speed_)));
  out = *frames_[static_cast<size_t>(k) % frames_.size()];
  out.index = k;
  out.timestamp_s = k / fps_;
  out.capture_steady_s = NAN;  // delivered now (a listed frame may carry an old stamp)
  k_ = k + 1;
  return GrabResult::Frame;
}

}  // namespace tofgate
