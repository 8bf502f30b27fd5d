#pragma once
// Fault injection (issue 16 §1-2): a DepthSource wrapped so that its stream fails on purpose,
// on a schedule (tofgate-cli monitor --inject FAULT@T[:D]) or at once (the workstation's Debug
// menu), and a probe that measures how long each fault takes to close the gate.
//
// Faults, T in seconds from the first frame, D per kind (default in brackets):
//   stall      the source delivers nothing for D s [1]          -> source-stalled
//   nan        every point of the frames is NaN for D s [1]      -> roi-empty (or roi-missing)
//   drop       D frames are lost, the stream goes on [3]         -> frame-dropped
//   clock-jump the frame times jump by D s from T on (+/-) [1]   -> clock-jump
//   burst      D frames held back, then delivered at once [6]    -> source-stalled, frame-dropped
//   unplug     the device is gone for D s (Lost) [2]             -> source-lost
// "Detectable" (FaultEvent): for stall, unplug and burst the last frame delivered before the
// fault (the next one is missing from then on: the hold is due within the stall timeout); for
// nan, drop and clock-jump the delivery of the first frame that shows it (due in that frame).
// Threads: the wrapper's own device thread pulls from the inner source's thread through a
// small queue; inject() and events() may be called from any thread.
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "tofgate/depth_source.h"
#include "tofgate/gating/gate_output.h"

namespace tofgate {

enum class FaultKind { Stall, Nan, Drop, ClockJump, Burst, Unplug };
const char* toString(FaultKind k);
bool parseFaultKind(const std::string& s, FaultKind* out);

struct FaultSpec {
  FaultKind kind = FaultKind::Stall;
  double at_s = 0;    ///< seconds from the first frame (schedule); ignored by injectNow()
  double amount = 1;  ///< seconds (stall, nan, unplug), frames (drop, burst), seconds of jump
};
/// "stall@12.5:0.4", "drop@3" (the kind's default amount). False with *error on bad text.
bool parseFaultSpec(const std::string& text, FaultSpec* out, std::string* error);
double defaultFaultAmount(FaultKind k);
/// The gate reasons that name this fault (the first fail-safe reason expected after it).
std::vector<GateReason> expectedReasons(FaultKind k);

struct FaultEvent {
  FaultSpec spec;
  double started_steady_s = NAN;     ///< when the wrapper began the fault
  double detectable_steady_s = NAN;  ///< see the header comment
};

class FaultInjectingSource : public DepthSource {
 public:
  /// Wraps inner (not owned; it must outlive this). The schedule may be empty.
  explicit FaultInjectingSource(DepthSource& inner, std::vector<FaultSpec> schedule = {});
  ~FaultInjectingSource() override;

  std::string name() const override { return inner_.name(); }
  int width() const override { return inner_.width(); }
  int height() const override { return inner_.height(); }
  double nominalFps() const override { return inner_.nominalFps(); }
  bool paused() const override { return inner_.paused(); }

  /// Starts a fault now (the workstation's Debug menu); amount as in FaultSpec.
  void injectNow(FaultKind kind, double amount);
  /// Every fault begun so far, in order.
  std::vector<FaultEvent> events() const;
  /// A fault is running now (for the display: "fault injection: stall").
  std::string activeFault() const;

 protected:
  bool doOpen(std::string* error) override;
  GrabResult doGrab(Frame& out, std::string* error) override;
  void doClose() override;

 private:
  struct Queued {
    FramePtr frame;
    bool nan = false;
    double clock_offset_s = 0;
    double queued_s = 0;               // steady time it came from the inner source
    std::vector<std::size_t> detects;  // events this frame is the first to show
  };
  void onInnerFrame(FramePtr f);
  void poll(double now);  // starts the scheduled faults that are due (fmu_ held)
  void begin(const FaultSpec& s, double now);
  DepthSource& inner_;
  mutable std::mutex fmu_;
  std::condition_variable cv_;
  std::deque<Queued> queue_;  // from the inner thread, ready to deliver
  std::vector<FaultSpec> schedule_;
  std::vector<FaultEvent> events_;
  double t0_ = NAN;  // steady time of the first frame
  double last_delivery_ = NAN;
  double stall_until_ = -1, nan_until_ = -1, unplug_until_ = -1;
  int drop_left_ = 0;
  std::size_t burst_target_ = 0;
  std::vector<Queued> burst_;  // held back until burst_target_ frames
  double clock_offset_s_ = 0;
  std::vector<std::size_t> pending_detect_;  // events waiting for their first affected frame
  std::vector<std::size_t> waiting_;         // stall/unplug/burst: frames from before still to deliver
};

/// A gate output that timestamps every decision (steady clock) and, per fault event, finds
/// the first decision after it became detectable with one of its expected reasons.
class FaultHoldProbe : public GateOutput {
 public:
  std::string name() const override { return "fault probe"; }
  void publish(const GateSample& s) override;
  struct Result {
    FaultEvent event;
    bool held = false;
    GateReason reason = GateReason::Open;
    double hold_ms = NAN;  ///< detectable -> the decision's publication
  };
  /// Decisions later than window_s after the event do not count (not this fault's hold).
  std::vector<Result> results(const std::vector<FaultEvent>& events, double window_s = 3.0) const;

 private:
  struct Entry {
    double steady_s;
    bool on;
    GateReason reason;
  };
  mutable std::mutex mu_;
  std::vector<Entry> log_;
};

}  // namespace tofgate
