#pragma once
// A tracker recording (tracker.csv or a PLUS .igs.mha) as a MarkerSource: samples at their
// recorded spacing divided by speed (0 = as fast as read), optionally looping (the times of
// each later pass shifted by the recording's duration plus one sample spacing, so the clock
// never goes back).
#include <chrono>
#include <string>

#include "tofgate/tracker/marker_source.h"

namespace tofgate {

class TrackerPlayer : public MarkerSource {
 public:
  TrackerPlayer(TrackerRecording rec, double speed = 1.0, bool loop = false);
  explicit TrackerPlayer(const std::string& path, double speed = 1.0, bool loop = false);
  ~TrackerPlayer() override;
  std::string name() const override { return "tracker recording"; }
  const TrackerRecording& recording() const { return rec_; }

 protected:
  bool doOpen(std::string* error) override;
  GrabResult doGrab(TrackerSample& out, std::string* error) override;
  void doClose() override {}

 private:
  TrackerRecording rec_;
  double speed_;
  bool loop_;
  size_t next_ = 0;
  int pass_ = 0;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace tofgate
