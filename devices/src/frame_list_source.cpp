#include "tofgate/devices/frame_list_source.h"

#include <thread>

namespace tofgate {

FrameListSource::FrameListSource(std::vector<FramePtr> frames, int count, double fps, bool paced)
    : frames_(std::move(frames)), count_(count), fps_(fps > 0 ? fps : 25.0), paced_(paced) {}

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
  if (k_ >= count_) return GrabResult::End;
  if (k_ == 0) t0_ = std::chrono::steady_clock::now();
  else if (paced_) std::this_thread::sleep_until(t0_ + std::chrono::duration<double>(k_ / fps_));
  out = *frames_[static_cast<size_t>(k_) % frames_.size()];
  out.index = k_;
  out.timestamp_s = k_ / fps_;
  ++k_;
  return GrabResult::Frame;
}

}  // namespace tofgate
