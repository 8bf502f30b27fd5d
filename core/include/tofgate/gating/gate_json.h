#pragma once
// Gating settings as JSON - the one reader and writer of the format (tofgate-cli monitor
// --gate, the workstation's saved gating). An object with one member per gated ROI (or
// marker channel "<tool>_ap"):
//   {"abdomen": {"mode": "amplitude-percent", "low": 0, "high": 30,
//                "hysteresis_mm": 0.5, "hysteresis_percent": 5, "hysteresis_rad": 0.05,
//                "min_dwell_s": 0.2, "max_hold_s": 20, "max_jump_mm": 4, "require_settled": true,
//                "predict": false, "predict_max_error_mm": 1}}
// "predict": gate on the signal predicted the system latency ahead (gate.h, latency
// compensation); "predict_max_error_mm": its confidence limit.
// "mode" is required (toString(GateMode)); every other member falls back to GateConfig's
// default. Units as in gate.h: mm for amplitude / amplitude-baseline / breath-hold, % of the
// breathing range for amplitude-percent, rad for phase.
#include <map>
#include <string>

#include "tofgate/gating/gate.h"
#include "tofgate/json.h"

namespace tofgate {

/// The first-start gating of the workstation and of monitor without --gate: the abdomen,
/// amplitude 0-30 % of the breathing range (end-exhale).
std::map<std::string, GateConfig> defaultGateSettings();
Json gateSettingsToJson(const std::map<std::string, GateConfig>& settings);
/// Throws JsonError naming the ROI and the member on a malformed or out-of-range entry.
std::map<std::string, GateConfig> gateSettingsFromJson(const Json& j);
std::map<std::string, GateConfig> loadGateSettingsFile(const std::string& path);

}  // namespace tofgate
