#include "tofgate/engine/fault_injection.h"
#include "tofgate/enum_names.h"

#include <algorithm>
#include <cmath>

#include "tofgate/numbers.h"

namespace tofgate {

namespace {
constexpr EnumName<FaultKind> kFaultKinds[] = {{FaultKind::Stall, "stall"}, {FaultKind::Nan, "nan"},
                                               {FaultKind::Drop, "drop"},   {FaultKind::ClockJump, "clock-jump"},
                                               {FaultKind::Burst, "burst"}, {FaultKind::Unplug, "unplug"}};
static_assert(std::size(kFaultKinds) == static_cast<size_t>(FaultKind::Unplug) + 1);
}  // namespace

const char* toString(FaultKind k) { return enumName(kFaultKinds, k); }
bool parseFaultKind(const std::string& s, FaultKind* out) { return parseEnumName(kFaultKinds, s, out); }

double defaultFaultAmount(FaultKind k) {
  switch (k) {
    case FaultKind::Drop: return 3;
    case FaultKind::Burst: return 6;
    case FaultKind::Unplug: return 2;
    default: return 1;
  }
}

std::vector<GateReason> expectedReasons(FaultKind k) {
  switch (k) {
    case FaultKind::Stall: return {GateReason::SourceStalled};
    case FaultKind::Nan:
      return {GateReason::RoiEmpty, GateReason::TooFewPoints, GateReason::InvalidSample, GateReason::RoiMissing};
    case FaultKind::Drop: return {GateReason::FrameDropped};
    case FaultKind::ClockJump: return {GateReason::ClockJump};
    case FaultKind::Burst: return {GateReason::SourceStalled, GateReason::FrameDropped};
    case FaultKind::Unplug: return {GateReason::SourceLost};
  }
  return {};
}

bool parseFaultSpec(const std::string& text, FaultSpec* out, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error)
      *error =
          "fault '" + text + "': " + why + " (FAULT@T[:D], FAULT one of stall, nan, drop, clock-jump, burst, unplug)";
    return false;
  };
  const auto at = text.find('@');
  if (at == std::string::npos) return fail("no @T");
  FaultSpec s;
  if (!parseFaultKind(text.substr(0, at), &s.kind)) return fail("unknown fault");
  const std::string rest = text.substr(at + 1);
  const auto colon = rest.find(':');
  if (!parseNumber(rest.substr(0, colon), &s.at_s) || !(s.at_s >= 0)) return fail("T must be seconds >= 0");
  s.amount = defaultFaultAmount(s.kind);
  if (colon != std::string::npos && !parseNumber(rest.substr(colon + 1), &s.amount)) return fail("D is not a number");
  const bool frames = s.kind == FaultKind::Drop || s.kind == FaultKind::Burst;
  if (frames && !(s.amount >= 1 && s.amount <= 1000 && s.amount == std::floor(s.amount)))
    return fail("D must be a whole number of frames 1..1000");
  if (s.kind == FaultKind::ClockJump && !(std::fabs(s.amount) > 0 && std::fabs(s.amount) <= 3600))
    return fail("D must be a jump of seconds, 0 < |D| <= 3600");
  if (!frames && s.kind != FaultKind::ClockJump && !(s.amount > 0 && s.amount <= 3600))
    return fail("D must be seconds within (0, 3600]");
  *out = s;
  return true;
}

FaultInjectingSource::FaultInjectingSource(DepthSource& inner, std::vector<FaultSpec> schedule)
    : inner_(inner), schedule_(std::move(schedule)) {
  std::stable_sort(schedule_.begin(), schedule_.end(),
                   [](const FaultSpec& a, const FaultSpec& b) { return a.at_s < b.at_s; });
}

FaultInjectingSource::~FaultInjectingSource() { stop(); }

bool FaultInjectingSource::doOpen(std::string* error) {
  if (!inner_.start([this](FramePtr f) { onInnerFrame(std::move(f)); })) {
    if (error) *error = inner_.status().message;
    return false;
  }
  return true;
}

void FaultInjectingSource::doClose() {
  inner_.stop();
  std::lock_guard<std::mutex> lk(fmu_);
  queue_.clear();
  burst_.clear();
}

void FaultInjectingSource::begin(const FaultSpec& s, double now) {
  FaultEvent e;
  e.spec = s;
  e.started_steady_s = now;
  const std::size_t idx = events_.size();
  const double last = std::isfinite(last_delivery_) ? last_delivery_ : now;
  // For the kinds whose "detectable" is the last frame before the fault: a frame that came in
  // before the fault but is still queued moves it on when delivered (doGrab).
  if (s.kind == FaultKind::Stall || s.kind == FaultKind::Unplug || s.kind == FaultKind::Burst) waiting_.push_back(idx);
  switch (s.kind) {
    case FaultKind::Stall:
      stall_until_ = now + s.amount;
      e.detectable_steady_s = last;
      break;
    case FaultKind::Unplug:
      unplug_until_ = now + s.amount;
      e.detectable_steady_s = last;
      cv_.notify_all();  // doGrab reports the loss at once
      break;
    case FaultKind::Burst:
      burst_target_ = static_cast<std::size_t>(s.amount);
      e.detectable_steady_s = last;
      break;
    case FaultKind::Nan:
      nan_until_ = now + s.amount;
      pending_detect_.push_back(idx);
      break;
    case FaultKind::Drop:
      drop_left_ += static_cast<int>(s.amount);
      pending_detect_.push_back(idx);
      break;
    case FaultKind::ClockJump:
      clock_offset_s_ += s.amount;
      pending_detect_.push_back(idx);
      break;
  }
  events_.push_back(e);
}

void FaultInjectingSource::poll(double now) {
  if (!std::isfinite(t0_)) return;
  while (!schedule_.empty() && schedule_.front().at_s <= now - t0_) {
    begin(schedule_.front(), now);
    schedule_.erase(schedule_.begin());
  }
}

void FaultInjectingSource::injectNow(FaultKind kind, double amount) {
  std::lock_guard<std::mutex> lk(fmu_);
  FaultSpec s;
  s.kind = kind;
  s.amount = amount;
  begin(s, steadyNowS());
  cv_.notify_all();
}

void FaultInjectingSource::onInnerFrame(FramePtr f) {
  const double now = steadyNowS();
  std::lock_guard<std::mutex> lk(fmu_);
  if (!std::isfinite(t0_)) t0_ = now;
  poll(now);
  if (now < stall_until_ || now < unplug_until_) return;  // the device delivers nothing
  if (drop_left_ > 0) {
    --drop_left_;
    return;
  }
  Queued q;
  q.frame = std::move(f);
  q.nan = now < nan_until_;
  q.clock_offset_s = clock_offset_s_;
  q.queued_s = now;
  // The first frame that shows a pending fault: NaN frames for nan, the frame after the lost
  // ones for drop, the first shifted frame for clock-jump.
  for (auto it = pending_detect_.begin(); it != pending_detect_.end();) {
    const FaultKind k = events_[*it].spec.kind;
    if (k != FaultKind::Nan || q.nan) {
      q.detects.push_back(*it);
      it = pending_detect_.erase(it);
    } else {
      ++it;
    }
  }
  if (burst_target_ > 0) {
    burst_.push_back(std::move(q));
    if (burst_.size() < burst_target_) return;
    for (auto& b : burst_) queue_.push_back(std::move(b));  // released at once
    burst_.clear();
    burst_target_ = 0;
  } else {
    queue_.push_back(std::move(q));
    while (queue_.size() > 64) queue_.pop_front();  // never: the wrapper's thread keeps up
  }
  cv_.notify_all();
}

DepthSource::GrabResult FaultInjectingSource::doGrab(Frame& out, std::string* error) {
  std::unique_lock<std::mutex> lk(fmu_);
  cv_.wait_for(lk, std::chrono::milliseconds(100),
               [&] { return !queue_.empty() || steadyNowS() < unplug_until_ || stopping(); });
  const double now = steadyNowS();
  poll(now);
  if (now < unplug_until_) {
    queue_.clear();
    if (error) *error = "fault injection: camera unplugged";
    return GrabResult::Lost;
  }
  if (queue_.empty()) {
    const SourceStatus st = inner_.status();
    if (st.state == SourceState::Lost || st.state == SourceState::Error) {
      if (error) *error = st.message;
      return GrabResult::Lost;
    }
    if (st.state == SourceState::Finished) return GrabResult::End;
    return GrabResult::Again;
  }
  Queued q = std::move(queue_.front());
  queue_.pop_front();
  out = *q.frame;  // the inner frame is shared and immutable: change a copy
  out.timestamp_s += q.clock_offset_s;
  if (q.nan) {
    for (Point3f& p : out.points) p = Point3f{};
    std::fill(out.amplitude.begin(), out.amplitude.end(), 0.0f);
  }
  // The inner source's delivery time stays the capture time: frames held back (a burst)
  // reach the engine late and are seen so.
  out.capture_steady_s = std::isfinite(q.frame->capture_steady_s) ? q.frame->capture_steady_s : now;
  last_delivery_ = now;
  for (std::size_t i : q.detects) events_[i].detectable_steady_s = now;
  for (auto it = waiting_.begin(); it != waiting_.end();) {
    if (q.queued_s < events_[*it].started_steady_s) {
      events_[*it].detectable_steady_s = now;  // this frame predates the fault: still normal
      ++it;
    } else {
      it = waiting_.erase(it);  // a frame from after the fault began: the last normal one was before
    }
  }
  return GrabResult::Frame;
}

std::vector<FaultEvent> FaultInjectingSource::events() const {
  std::lock_guard<std::mutex> lk(fmu_);
  return events_;
}

std::string FaultInjectingSource::activeFault() const {
  std::lock_guard<std::mutex> lk(fmu_);
  const double now = steadyNowS();
  if (now < unplug_until_) return "unplug";
  if (now < stall_until_) return "stall";
  if (now < nan_until_) return "nan";
  if (drop_left_ > 0) return "drop";
  if (burst_target_ > 0) return "burst";
  return {};
}

void FaultHoldProbe::publish(const GateSample& s) {
  const double now = steadyNowS();
  std::lock_guard<std::mutex> lk(mu_);
  log_.push_back(Entry{now, s.beam_on, s.reason});
}

std::vector<FaultHoldProbe::Result> FaultHoldProbe::results(const std::vector<FaultEvent>& events,
                                                            double window_s) const {
  std::lock_guard<std::mutex> lk(mu_);
  std::vector<Result> out;
  for (const FaultEvent& e : events) {
    Result r;
    r.event = e;
    if (std::isfinite(e.detectable_steady_s)) {
      const std::vector<GateReason> want = expectedReasons(e.spec.kind);
      auto first = std::lower_bound(log_.begin(), log_.end(), e.detectable_steady_s,
                                    [](const Entry& x, double t) { return x.steady_s < t; });
      for (auto it = first; it != log_.end() && it->steady_s <= e.detectable_steady_s + window_s; ++it) {
        if (it->on || std::find(want.begin(), want.end(), it->reason) == want.end()) continue;
        r.held = true;
        r.reason = it->reason;
        r.hold_ms = (it->steady_s - e.detectable_steady_s) * 1e3;
        break;
      }
    }
    out.push_back(r);
  }
  return out;
}

}  // namespace tofgate
