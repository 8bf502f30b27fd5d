#pragma once
// The state machine every source shares (DepthSource, MarkerSource; MITK-IGT style, PLUS's
// public non-virtual start/stop wrapping protected do* hooks):
//   Closed -> (open) -> Ready -> (start) -> Streaming
//   Streaming -> Lost (the device stopped delivering) -> Streaming (reconnected, counted)
//   Streaming -> Finished (a recording reached its end); Error (cannot open)
// The base owns the device thread, the state and its lock; a source type adds its delivery
// loop (runLoop) and sink.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

namespace tofgate {

enum class SourceState { Closed, Ready, Streaming, Lost, Finished, Error };
const char* toString(SourceState s);

struct SourceStatus {
  SourceState state = SourceState::Closed;
  std::uint64_t frames_delivered = 0;  ///< frames or samples
  std::uint64_t reconnects = 0;
  std::string message;  ///< last error or state explanation, for the operator
};

class SourceBase {
 public:
  virtual ~SourceBase();
  SourceBase(const SourceBase&) = delete;
  SourceBase& operator=(const SourceBase&) = delete;

  virtual std::string name() const = 0;
  /// Opens the device. Returns false with status().message set on failure.
  bool open();
  /// Stops the thread (joins) and closes the device. Safe to call twice.
  void stop();
  SourceStatus status() const;
  /// Paused by the operator (a recording's playback): no frames, on purpose. The engine holds
  /// the beam with "playback paused" instead of "camera stalled".
  virtual bool paused() const { return false; }

 protected:
  SourceBase() = default;
  virtual bool doOpen(std::string* error) = 0;
  virtual void doClose() = 0;
  /// The device thread's loop: runs until stopping().
  virtual void runLoop() = 0;
  /// Opens if needed and starts the thread (Streaming). False if it cannot open.
  bool startThread();
  bool stopping() const { return stop_; }
  bool threadRunning() const { return thread_.joinable(); }
  /// Sleeps up to d, returning early when stopped.
  void pause(std::chrono::milliseconds d);
  void setState(SourceState s, const std::string& msg = {});
  /// A delivery: Lost -> Streaming counts a reconnect; the delivered count goes up.
  void delivered();
  mutable std::mutex mu_;
  SourceStatus status_;

 private:
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::condition_variable stop_cv_;
};

}  // namespace tofgate
