#include "tofgate/gating/gate_output.h"
#include "tofgate/numbers.h"

#include <cmath>
#include <cstdio>

namespace tofgate {

std::string formatGateLine(const GateSample& s) {
  // A '.' decimal point whatever the locale (a beam-control client parses these lines).
  std::string line = formatFixed(s.t_s, 6) + ',' + s.roi + ',';
  if (std::isfinite(s.value_mm)) line += formatFixed(s.value_mm, 4);
  line += ',';
  if (std::isfinite(s.phase_rad)) line += formatFixed(s.phase_rad, 4);
  line += std::string(",") + (s.beam_on ? "1" : "0") + ',' + toString(s.reason);
  if (s.predicting) {
    line += ',';
    if (std::isfinite(s.predicted_mm)) line += formatFixed(s.predicted_mm, 4);
  }
  line += '\n';
  return line;
}

const char* gateLineHeader(bool with_prediction) {
  return with_prediction ? "# t_s,roi,value_mm,phase_rad,gate,reason,pred_mm\n"
                         : "# t_s,roi,value_mm,phase_rad,gate,reason\n";
}

}  // namespace tofgate
