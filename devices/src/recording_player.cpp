#include "tofgate/devices/recording_player.h"

#include <algorithm>
#include <cmath>
#include <thread>

namespace tofgate {

RecordingPlayer::RecordingPlayer(const std::string& directory, RecordingPlayerOptions opt)
    : reader_(directory, opt.default_fps), opt_(opt) {}

RecordingPlayer::~RecordingPlayer() { stop(); }

std::string RecordingPlayer::name() const { return "Recording " + reader_.info().directory; }

void RecordingPlayer::setPaused(bool p) {
  if (p) paused_gen_ = seek_gen_.load();  // pausing alone shows nothing new
  paused_ = p;
  reanchor_ = true;
}
void RecordingPlayer::seek(size_t frame) {
  pos_ = std::min(frame, reader_.size() ? reader_.size() - 1 : 0);
  ++seek_gen_;  // a frame being paced for the old position is not delivered
  reanchor_ = true;
}
double RecordingPlayer::positionS() const {
  const auto& ts = reader_.info().timestamps_s;
  if (ts.empty()) return 0.0;
  return ts[std::min<size_t>(pos_, ts.size() - 1)] - ts.front();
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
  // Paused: nothing, unless a seek came since - its frame is shown once, unpaced.
  bool step = false;
  if (paused_) {
    const std::uint64_t g = seek_gen_;
    if (g == paused_gen_) {
      pause(milliseconds(20));
      return GrabResult::Again;
    }
    paused_gen_ = g;
    step = true;
  }
  const std::uint64_t gen = seek_gen_;
  size_t k = pos_;
  if (k >= reader_.size()) {
    if (!opt_.loop) return GrabResult::End;
    // Back to the start: a new segment after a gap, as a seek (time never runs backwards).
    const double t0 = reader_.info().timestamps_s.front();
    time_offset_s_ = std::isfinite(last_out_t_)
                         ? last_out_t_ + kSeekGapS - t0
                         : time_offset_s_ + reader_.info().durationS() + 1.0 / reader_.info().fps;
    pos_ = k = 0;
    reanchor_ = true;
  }
  const double t = reader_.info().timestamps_s[k];
  if (opt_.realtime && !step) {
    if (reanchor_) {
      anchor_wall_ = steady_clock::now();
      anchor_t_ = t;
      reanchor_ = false;
    }
    const auto due =
        anchor_wall_ + duration_cast<steady_clock::duration>(duration<double>((t - anchor_t_) / opt_.speed));
    // Paced in slices: a seek, a pause or stop() during the wait takes effect now (the wait
    // ignored them and then overwrote a seek's position: seeking while playing snapped back).
    for (auto now = steady_clock::now(); now < due; now = steady_clock::now()) {
      if (stopping() || paused_ || seek_gen_ != gen) return GrabResult::Again;
      pause(std::min(milliseconds(20), duration_cast<milliseconds>(due - now) + milliseconds(1)));
    }
    if (seek_gen_ != gen || paused_) return GrabResult::Again;
  }
  if (gen != delivered_gen_) {
    // After a seek the stream's time goes on from the last delivered frame plus a gap longer
    // than the analysis' restart threshold: time never runs backwards for the engine, and the
    // breathing analysis and the curves start a new segment (a seek is a discontinuity).
    if (std::isfinite(last_out_t_)) time_offset_s_ = last_out_t_ + kSeekGapS - t;
    delivered_gen_ = gen;
  }
  size_t expected = k;
  pos_.compare_exchange_strong(expected, k + 1);  // unless a seek moved it meanwhile
  try {
    out = reader_.read(k);
    out.timestamp_s = t + time_offset_s_;
    last_out_t_ = out.timestamp_s;
  } catch (const RecordingError& e) {
    if (error) *error = e.what();
    return GrabResult::Again;
  }
  return GrabResult::Frame;
}

}  // namespace tofgate
