#pragma once
// DepthSource: the abstract camera (DESIGN.md). Implementations live in devices/.
//
// State machine (MITK-IGT style): Closed -> (open) -> Ready -> (start) -> Streaming
//                                 Streaming -> Lost (device stopped delivering) -> Streaming
//                                 Streaming -> Finished (a recording reached its end)
// SourceBase owns the state, the device thread and the reconnect loop's pauses (PLUS style:
// public non-virtual start/stop wrapping protected do* hooks).
// Backends implement doOpen / doGrab / doClose only. Frames are delivered to one FrameSink
// on the device thread; the sink must not block (the engine's ring buffer drops the oldest).

#include <functional>
#include <string>

#include "tofgate/frame.h"
#include "tofgate/source_base.h"

namespace tofgate {

using FrameSink = std::function<void(FramePtr)>;

class DepthSource : public SourceBase {
 public:
  /// Nominal frame size and rate (valid after open()).
  virtual int width() const = 0;
  virtual int height() const = 0;
  virtual double nominalFps() const = 0;

  /// Starts the device thread delivering frames to sink. Opens first if needed.
  bool start(FrameSink sink);
  /// Synchronous use without the thread (CLI, tests): the next frame or nullptr at end / loss.
  FramePtr grabNow();

  enum class GrabResult { Frame, Again, Lost, End };

 protected:
  DepthSource() = default;
  /// Produces the next frame; may block up to about one frame period. Pacing is the backend's
  /// (a live camera blocks on the hardware; the simulator sleeps when real-time).
  virtual GrabResult doGrab(Frame& out, std::string* error) = 0;

 private:
  void runLoop() override;
  FrameSink sink_;
};

}  // namespace tofgate
