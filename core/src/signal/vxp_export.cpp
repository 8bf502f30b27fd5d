#include "tofgate/signal/vxp_export.h"

#include <cmath>
#include <utility>

#include "tofgate/numbers.h"
#include "tofgate/signal/breathing_analyzer.h"
#include "tofgate/stats.h"

namespace tofgate {

VxpExport vxpFromSignal(const std::vector<double>& t, const std::vector<double>& v, const std::vector<double>& gate,
                        const std::string& patient_id, const std::string& date) {
  VxpExport out;
  VxpFile& f = out.file;
  f.crlf = true;
  if (t.empty()) throw VxpError("VXP export: no samples");
  BreathingAnalyzer an;
  std::vector<std::pair<double, std::string>> marks;
  for (size_t i = 0; i < t.size(); ++i) {
    const auto& s = an.update(t[i], v[i]);
    VxpSample x;
    const bool ok = std::isfinite(v[i]);
    x.amplitude_cm = ok ? std::round(v[i] * 1e4) / 1e5 : 0.0;  // mm -> cm, 0.1 um resolution
    x.phase_rad = std::isfinite(s.phase_rad) ? std::round(s.phase_rad * 1e4) / 1e4 : 0.0;
    x.timestamp_ms = std::round((t[i] - t.front()) * 1e3);
    x.validflag = ok ? 0 : -1;
    x.ttlin = 0;
    x.ttlout = i < gate.size() && gate[i] == 1.0 ? 1 : 0;
    f.samples.push_back(x);
    if (s.event == BreathEvent::EndExhale) marks.emplace_back(s.event_t_s, "Z");
    if (s.event == BreathEvent::EndInhale) marks.emplace_back(s.event_t_s, "P");
  }
  // Marks go on the row nearest each extreme (detected later, placed where it happened).
  for (auto& [te, m] : marks) {
    size_t best = 0;
    for (size_t i = 0; i < t.size(); ++i)
      if (std::fabs(t[i] - te) < std::fabs(t[best] - te)) best = i;
    f.samples[best].mark = m;
    ++(m == "Z" ? out.end_exhale_marks : out.end_inhale_marks);
  }
  std::vector<double> dts;
  for (size_t i = 1; i < t.size(); ++i) dts.push_back(t[i] - t[i - 1]);
  f.setHeader("CRC", "0");
  f.setHeader("Version", "1.6");
  f.setHeader("Data_layout", "amplitude,phase,timestamp,validflag,ttlin,mark,ttlout");
  f.setHeader("Patient_ID", patient_id);
  f.setHeader("Date", date);
  f.setHeader("Total_study_time", formatFixed(t.back() - t.front(), 3));
  f.setHeader("Samples_per_second", dts.empty() ? "0" : std::to_string(std::lround(1.0 / medianOf(dts))));
  f.setHeader("Scale_factor", "10.0");
  f.setHeader("CRC", std::to_string(vxpDataCrc(f)));
  return out;
}

}  // namespace tofgate
