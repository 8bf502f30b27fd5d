#include "tofgate/devices/tracker_player.h"

#include <thread>

namespace tofgate {

TrackerPlayer::TrackerPlayer(TrackerRecording rec, double speed, bool loop)
    : rec_(std::move(rec)), speed_(speed), loop_(loop) {}

TrackerPlayer::TrackerPlayer(const std::string& path, double speed, bool loop)
    : TrackerPlayer(readTrackerFile(path), speed, loop) {}

TrackerPlayer::~TrackerPlayer() { stop(); }

bool TrackerPlayer::doOpen(std::string* error) {
  if (rec_.samples.empty()) {
    *error = "the tracker recording has no samples";
    return false;
  }
  next_ = 0;
  pass_ = 0;
  start_ = std::chrono::steady_clock::now();
  return true;
}

MarkerSource::GrabResult TrackerPlayer::doGrab(TrackerSample& out, std::string* error) {
  if (next_ >= rec_.samples.size()) {
    if (!loop_) {
      *error = "end of tracker recording";
      return GrabResult::End;
    }
    next_ = 0;
    ++pass_;
  }
  const double t0 = rec_.samples.front().t_s;
  const double spacing = rec_.samples.size() > 1 ? rec_.durationS() / (rec_.samples.size() - 1) : 0.05;
  const double period = rec_.durationS() + spacing;
  out = rec_.samples[next_++];
  out.t_s += pass_ * period;
  if (speed_ > 0) {
    const auto due = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                  std::chrono::duration<double>((out.t_s - t0) / speed_));
    std::this_thread::sleep_until(due);
  }
  return GrabResult::Sample;
}

}  // namespace tofgate
