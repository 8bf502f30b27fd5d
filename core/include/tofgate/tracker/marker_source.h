#pragma once
// MarkerSource: the abstract stereo marker tracker (DESIGN.md; issue 14 §1), beside DepthSource
// and with its state machine (SourceState: Closed -> Ready -> Streaming <-> Lost, Finished,
// Error). The base class owns the device thread, the reconnect loop and what every backend
// would otherwise have to get right by itself:
//  - a pose that is not a pose (NaN, a non-unit quaternion) is MISSING, counted;
//  - a sample whose time goes back on the tracker's clock is dropped, counted;
//  - the watchdog: a tool not updated for watchdog_s (0.5 s, tracker clock) is reported
//    OUT_OF_VIEW in every later sample until it comes back (PlusServer simply stops sending a
//    tool it cannot see, and a renamed tool is the old name gone);
//  - no sample for stale_s (1 s, steady clock) while streaming: Lost, "no tracker data".
// Backends implement doOpen / doGrab / doClose. Samples go to one TrackerSink on the device
// thread; the sink must not block.
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "tofgate/source_base.h"
#include "tofgate/tracker/tracker_sample.h"

namespace tofgate {

using TrackerSamplePtr = std::shared_ptr<const TrackerSample>;
using TrackerSink = std::function<void(TrackerSamplePtr)>;

/// The sanitation and watchdog of MarkerSource, usable alone (players, the CLI, tests).
class TrackerSampleFilter {
 public:
  explicit TrackerSampleFilter(double watchdog_s = 0.5) : watchdog_s_(watchdog_s) {}
  /// False: drop the sample (its time went back). Otherwise s is sanitised and completed.
  bool apply(TrackerSample& s);
  std::uint64_t invalidPoses() const { return invalid_poses_; }
  std::uint64_t timeReversals() const { return time_reversals_; }
  void reset();

 private:
  double watchdog_s_;
  double last_t_ = -1e300;
  std::map<std::string, double> last_update_;  // tool -> tracker time of its last sample
  std::uint64_t invalid_poses_ = 0, time_reversals_ = 0;
};

struct MarkerSourceCounters {
  std::uint64_t invalid_poses = 0, time_reversals = 0;
};

class MarkerSource : public SourceBase {
 public:
  bool start(TrackerSink sink);
  MarkerSourceCounters counters() const;
  /// Synchronous use (CLI, tests): the next sample, or nullptr at the end / on loss.
  TrackerSamplePtr grabNow();

  enum class GrabResult { Sample, Again, Lost, End };
  double stale_s = 1.0;

 protected:
  MarkerSource() = default;
  /// The next sample; may block up to about 100 ms (then Again).
  virtual GrabResult doGrab(TrackerSample& out, std::string* error) = 0;

 private:
  void runLoop() override;
  bool filter(TrackerSample& s);
  TrackerSampleFilter filter_;
  TrackerSink sink_;
};

}  // namespace tofgate
