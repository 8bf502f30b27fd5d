#include "tofgate/devices/recording_player.h"

#include <thread>

namespace tofgate {

RecordingPlayer::RecordingPlayer(const std::string& directory, RecordingPlayerOptions opt)
    : reader_(directory, opt.default_fps), opt_(opt) {}

RecordingPlayer::~RecordingPlayer() { stop(); }

std::string RecordingPlayer::name() const { return "Recording " + reader_.info().directory; }

void RecordingPlayer::setPaused(bool p) {
  paused_ = p;
  reanchor_ = true;
}
void RecordingPlayer::seek(size_t frame) {
  pos_ = std::min(frame, reader_.size() ? reader_.size() - 1 : 0);
  reanchor_ = true;
}
void RecordingPlayer::setSpeed(double s) {
  opt_.speed = s > 0 ? s : 1.0;
  reanchor_ = true;
}

bool RecordingPlayer::doOpen(std::string* error) {
  if (reader_.size() == 0) {
    if (error) *error = "recording has no frames";
    return false;
  }
  reanchor_ = true;
  return true;
}

DepthSource::GrabResult RecordingPlayer::doGrab(Frame& out, std::string* error) {
  using namespace std::chrono;
  if (paused_) {
    std::this_thread::sleep_for(milliseconds(20));
    return GrabResult::Again;
  }
  size_t k = pos_;
  if (k >= reader_.size()) {
    if (!opt_.loop) return GrabResult::End;
    loop_offset_s_ += reader_.info().durationS() + 1.0 / reader_.info().fps;
    pos_ = k = 0;
    reanchor_ = true;
  }
  const double t = reader_.info().timestamps_s[k];
  if (opt_.realtime) {
    if (reanchor_) {
      anchor_wall_ = steady_clock::now();
      anchor_t_ = t;
      reanchor_ = false;
    }
    auto due = anchor_wall_ + duration_cast<steady_clock::duration>(
                                  duration<double>((t - anchor_t_) / opt_.speed));
    std::this_thread::sleep_until(due);
  }
  pos_ = k + 1;
  try {
    out = reader_.read(k);
    out.timestamp_s += loop_offset_s_;
  } catch (const RecordingError& e) {
    if (error) *error = e.what();
    return GrabResult::Again;
  }
  return GrabResult::Frame;
}

}  // namespace tofgate
