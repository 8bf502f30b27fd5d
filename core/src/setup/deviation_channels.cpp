// The deviation channels' contract (issue 34 §2; DESIGN.md "Deviation channels"): the monitor's
// states, the seven column names and each channel's value of a sample.
#include "tofgate/setup/motion_monitor.h"

namespace tofgate::setup {

double poseValue(const Pose6& p, int k) {
  switch (k) {
    case 0: return p.lat_mm;
    case 1: return p.long_mm;
    case 2: return p.vert_mm;
    case 3: return p.pitch_deg;
    case 4: return p.roll_deg;
    default: return p.yaw_deg;
  }
}

void setPoseValue(Pose6& p, int k, double v) {
  switch (k) {
    case 0: p.lat_mm = v; break;
    case 1: p.long_mm = v; break;
    case 2: p.vert_mm = v; break;
    case 3: p.pitch_deg = v; break;
    case 4: p.roll_deg = v; break;
    default: p.yaw_deg = v; break;
  }
}

const char* toString(MonitorState s) {
  switch (s) {
    case MonitorState::Starting: return "starting";
    case MonitorState::Learning: return "learning";
    case MonitorState::Tracking: return "tracking";
    case MonitorState::NotMatched: return "not-matched";
  }
  return "?";
}

const std::vector<std::string>& deviationColumns() {
  static const std::vector<std::string> c = {"dev_lat_mm",   "dev_long_mm", "dev_vert_mm", "dev_pitch_deg",
                                             "dev_roll_deg", "dev_yaw_deg", "dev_mag_mm"};
  return c;
}

double deviationValue(const DeviationSample& s, int k) {
  if (!s.valid) return NAN;
  return k < 6 ? poseValue(s.deviation, k) : s.mag_mm;
}

}  // namespace tofgate::setup
