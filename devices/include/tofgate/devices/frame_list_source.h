#pragma once
// FrameListSource: a DepthSource that delivers frames held in memory - `count` frames, cycling
// through the list, re-indexed 0, 1, ... and stamped at the nominal rate. Paced at that rate
// (a camera's cadence, for latency measurements) or unpaced (as fast as the consumer takes
// them, for tests of back-pressure), or paced `speed` times faster than the camera time it
// stamps (a time-compressed soak: camera time at fps, delivered at speed x fps). Then it
// reports Finished.
#include <chrono>
#include <vector>

#include "tofgate/depth_source.h"

namespace tofgate {

class FrameListSource : public DepthSource {
 public:
  FrameListSource(std::vector<FramePtr> frames, int count, double fps = 25.0, bool paced = true, double speed = 1.0);
  ~FrameListSource() override;
  std::string name() const override { return "frame list"; }
  int width() const override;
  int height() const override;
  double nominalFps() const override { return fps_; }

 protected:
  bool doOpen(std::string* error) override;
  GrabResult doGrab(Frame& out, std::string* error) override;
  void doClose() override {}

 private:
  std::vector<FramePtr> frames_;
  int count_;
  int k_ = 0;
  double fps_, speed_;
  bool paced_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace tofgate
