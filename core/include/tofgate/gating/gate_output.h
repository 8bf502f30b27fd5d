#pragma once
// Gate output interface: every gate decision of the engine goes to each attached
// GateOutput on the engine thread (keep publish() short and non-blocking). Implementations:
// the loopback TCP line stream (devices/tcp_gate_stream.h); a hardware beam-hold backend
// (serial RTS/DTR line, USB relay) implements the same interface and drives its line from
// beamOn(); it must also drop the beam on its own when publish() stops being called
// (a watchdog), since a hung engine cannot tell it to.
#include <string>

#include "tofgate/gating/gate.h"

namespace tofgate {

struct GateSample {
  double t_s = 0;          ///< seconds from the session start
  std::string roi;         ///< the gating ROI
  double value_mm = NAN;   ///< its signal (mm, anterior positive)
  double phase_rad = NAN;  ///< RPM convention, [0, 2pi)
  bool beam_on = false;
  GateReason reason = GateReason::Off;
  bool predicting = false;    ///< the ROI gates on its predicted signal: the line gains pred_mm
  double predicted_mm = NAN;  ///< its prediction for t + the system latency
};

class GateOutput {
 public:
  virtual ~GateOutput() = default;
  virtual std::string name() const = 0;
  virtual void publish(const GateSample& s) = 0;
};

/// The stream's line format: "t_s,roi,value_mm,phase_rad,gate,reason\n", e.g.
/// "12.340000,abdomen,183.2510,1.2345,1,open" (NaN values are empty fields). While the ROI
/// gates on its predicted signal (latency compensation) a seventh field follows: pred_mm, its
/// prediction for t + the system latency ("...,1,open,183.9012").
std::string formatGateLine(const GateSample& s);
/// The header line the stream sends first: "# t_s,roi,value_mm,phase_rad,gate,reason", with
/// ",pred_mm" when the gating ROI predicts.
const char* gateLineHeader(bool with_prediction = false);

}  // namespace tofgate
