#include "tofgate/gating/gate_log.h"
#include "tofgate/numbers.h"

namespace tofgate {

GateTransitionLog::GateTransitionLog(std::FILE* out, const std::string& csv_path) : out_(out) {
  if (!csv_path.empty()) {
    csv_ = std::fopen(csv_path.c_str(), "a");
    if (csv_ && std::ftell(csv_) == 0) std::fputs("t_s,beam,reason,roi\n", csv_);
  }
}

GateTransitionLog::~GateTransitionLog() {
  if (csv_) std::fclose(csv_);
}

size_t GateTransitionLog::transitions() const {
  std::lock_guard<std::mutex> lk(mu_);
  return transitions_;
}

void GateTransitionLog::publish(const GateSample& s) {
  std::lock_guard<std::mutex> lk(mu_);
  if (have_last_ && s.beam_on == last_on_ && s.reason == last_reason_) return;
  have_last_ = true;
  last_on_ = s.beam_on;
  last_reason_ = s.reason;
  ++transitions_;
  if (out_)
    std::fprintf(out_, "tofgate: t=%.3f s beam %s (%s) roi %s\n", s.t_s, s.beam_on ? "ON" : "HOLD", describe(s.reason),
                 s.roi.empty() ? "-" : s.roi.c_str());
  if (csv_) {
    std::fprintf(csv_, "%s,%d,%s,%s\n", formatFixed(s.t_s, 6).c_str(), s.beam_on ? 1 : 0, toString(s.reason),
                 s.roi.c_str());
    std::fflush(csv_);
  }
}

}  // namespace tofgate
