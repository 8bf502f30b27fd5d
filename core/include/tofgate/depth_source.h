#pragma once
// DepthSource: the abstract camera (DESIGN.md). Implementations live in devices/.
//
// State machine (MITK-IGT style): Closed -> (open) -> Ready -> (start) -> Streaming
//                                 Streaming -> Lost (device stopped delivering) -> Streaming
//                                 Streaming -> Finished (a recording reached its end)
// The base class owns the device thread, the pacing, the reconnect loop and the error
// reporting (PLUS style: public non-virtual start/stop wrapping protected do* hooks).
// Backends implement doOpen / doGrab / doClose only. Frames are delivered to one FrameSink
// on the device thread; the sink must not block (the engine's ring buffer drops the oldest).

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "tofgate/frame.h"

namespace tofgate {

enum class SourceState { Closed, Ready, Streaming, Lost, Finished, Error };
const char* toString(SourceState s);

struct SourceStatus {
  SourceState state = SourceState::Closed;
  std::uint64_t frames_delivered = 0;
  std::uint64_t reconnects = 0;
  std::string message;  ///< last error or state explanation, for the operator
};

using FrameSink = std::function<void(FramePtr)>;

class DepthSource {
 public:
  virtual ~DepthSource();
  DepthSource(const DepthSource&) = delete;
  DepthSource& operator=(const DepthSource&) = delete;

  virtual std::string name() const = 0;
  /// Nominal frame size and rate (valid after open()).
  virtual int width() const = 0;
  virtual int height() const = 0;
  virtual double nominalFps() const = 0;

  /// Opens the device. Returns false with status().message set on failure.
  bool open();
  /// Starts the device thread delivering frames to sink. Opens first if needed.
  bool start(FrameSink sink);
  /// Stops the thread (joins) and closes the device. Safe to call twice.
  void stop();
  SourceStatus status() const;

  /// Synchronous use without the thread (CLI, tests): the next frame or nullptr at end / loss.
  FramePtr grabNow();

  enum class GrabResult { Frame, Again, Lost, End };

 protected:
  DepthSource() = default;
  virtual bool doOpen(std::string* error) = 0;
  /// Produces the next frame; may block up to about one frame period. Pacing is the backend's
  /// (a live camera blocks on the hardware; the simulator sleeps when real-time).
  virtual GrabResult doGrab(Frame& out, std::string* error) = 0;
  virtual void doClose() = 0;
  void setState(SourceState s, const std::string& msg = {});

 private:
  void run();
  mutable std::mutex mu_;
  SourceStatus status_;
  FrameSink sink_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::condition_variable stop_cv_;
};

}  // namespace tofgate
