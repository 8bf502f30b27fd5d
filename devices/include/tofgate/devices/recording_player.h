#pragma once
// RecordingPlayer: replays a recording directory (DESIGN.md contract) as a DepthSource,
// either paced by its timestamps (real time x speed) or as fast as possible. Supports pause,
// seek and looping; a frame that fails to load is reported (status message) and skipped.
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <mutex>

#include "tofgate/depth_source.h"
#include "tofgate/recording.h"

namespace tofgate {

struct RecordingPlayerOptions {
  bool realtime = true;
  double speed = 1.0;
  bool loop = false;
  double default_fps = 20.0;
};

class RecordingPlayer : public DepthSource {
 public:
  /// Throws RecordingError when the directory is not a valid recording.
  explicit RecordingPlayer(const std::string& directory, RecordingPlayerOptions opt = {});
  ~RecordingPlayer() override;
  std::string name() const override;
  int width() const override { return reader_.info().width; }
  int height() const override { return reader_.info().height; }
  double nominalFps() const override { return reader_.info().fps; }
  const RecordingInfo& info() const { return reader_.info(); }

  void setPaused(bool p);
  bool paused() const override { return paused_; }
  /// Moves to a frame, while playing or paused: the next delivered frame is that one. The
  /// stream time stays monotonic: it continues kSeekGapS after the last delivered frame.
  /// Paused, the player delivers that one frame and waits again: view, curves and readout move
  /// to the seek together (issue 30 §5: they stayed at the old position until play).
  /// A loop back to the start is a discontinuity too: the stream time goes on kSeekGapS after
  /// the last frame (the curves and the analysis start a new segment, no step inside a curve).
  void seek(size_t frame);
  size_t position() const { return pos_; }
  /// Recording time of the next frame, from the recording's first frame (s).
  double positionS() const;
  double durationS() const { return reader_.info().durationS(); }
  static constexpr double kSeekGapS = 1.5;
  void setSpeed(double s);

 protected:
  bool doOpen(std::string* error) override;
  GrabResult doGrab(Frame& out, std::string* error) override;
  void doClose() override {}

 private:
  RecordingReader reader_;
  RecordingPlayerOptions opt_;
  std::atomic<size_t> pos_{0};
  std::atomic<bool> paused_{false};
  std::atomic<bool> reanchor_{true};
  std::chrono::steady_clock::time_point anchor_wall_;
  double anchor_t_ = 0;
  double time_offset_s_ = 0;  // stream time - recording time (loops, seeks)
  double last_out_t_ = NAN;
  std::atomic<std::uint64_t> seek_gen_{0};
  std::uint64_t delivered_gen_ = 0;
  std::atomic<std::uint64_t> paused_gen_{0};  ///< the seek whose frame a paused player has shown
};

}  // namespace tofgate
