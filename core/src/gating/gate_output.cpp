#include "tofgate/gating/gate_output.h"

#include <cmath>
#include <cstdio>

namespace tofgate {

std::string formatGateLine(const GateSample& s) {
  char v[32] = "", p[32] = "";
  if (std::isfinite(s.value_mm)) std::snprintf(v, sizeof v, "%.4f", s.value_mm);
  if (std::isfinite(s.phase_rad)) std::snprintf(p, sizeof p, "%.4f", s.phase_rad);
  char buf[256];
  std::snprintf(buf, sizeof buf, "%.6f,%s,%s,%s,%d,%s\n", s.t_s, s.roi.c_str(), v, p, s.beam_on ? 1 : 0,
                toString(s.reason));
  return buf;
}

const char* gateLineHeader() { return "# t_s,roi,value_mm,phase_rad,gate,reason\n"; }

}  // namespace tofgate
