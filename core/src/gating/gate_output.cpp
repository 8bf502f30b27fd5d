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
  line += std::string(",") + (s.beam_on ? "1" : "0") + ',' + toString(s.reason) + '\n';
  return line;
}

const char* gateLineHeader() { return "# t_s,roi,value_mm,phase_rad,gate,reason\n"; }

}  // namespace tofgate
