#pragma once
// GateTransitionLog: a GateOutput that logs every change of the beam decision (on/off or the
// closure reason) as one line "t_s,beam,reason,roi" - the audit trail of why the beam was
// held. Writes to a FILE* (stderr by default) and optionally appends to a CSV file.
#include <cstdio>
#include <mutex>
#include <string>

#include "tofgate/gating/gate_output.h"

namespace tofgate {

class GateTransitionLog : public GateOutput {
 public:
  explicit GateTransitionLog(std::FILE* out = stderr, const std::string& csv_path = {});
  ~GateTransitionLog() override;
  std::string name() const override { return "gate transition log"; }
  void publish(const GateSample& s) override;
  size_t transitions() const;

 private:
  std::FILE* out_;
  std::FILE* csv_ = nullptr;
  mutable std::mutex mu_;
  bool have_last_ = false;
  bool last_on_ = false;
  GateReason last_reason_ = GateReason::Off;
  size_t transitions_ = 0;
};

}  // namespace tofgate
