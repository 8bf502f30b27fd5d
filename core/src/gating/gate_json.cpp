#include "tofgate/gating/gate_json.h"

#include <cmath>

#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"

namespace tofgate {

std::map<std::string, GateConfig> defaultGateSettings() {
  return {{"abdomen", GateConfig::window(GateMode::AmplitudePercent, 0, 30)}};
}

Json gateSettingsToJson(const std::map<std::string, GateConfig>& settings) {
  Json j = Json::object();
  for (const auto& [roi, c] : settings) {
    Json g = Json::object();
    g.set("mode", toString(c.mode));
    g.set("low", c.low);
    g.set("high", c.high);
    g.set("hysteresis_mm", c.hysteresis_mm);
    g.set("hysteresis_percent", c.hysteresis_percent);
    g.set("hysteresis_rad", c.hysteresis_rad);
    g.set("min_dwell_s", c.min_dwell_s);
    g.set("max_hold_s", c.max_hold_s);
    g.set("max_jump_mm", c.max_jump_mm);
    g.set("require_settled", c.require_settled);
    g.set("predict", c.predict);
    g.set("predict_max_error_mm", c.predict_max_error_mm);
    j.set(roi, g);
  }
  return j;
}

std::map<std::string, GateConfig> gateSettingsFromJson(const Json& j) {
  if (!j.isObject()) throw JsonError("gating settings: expected an object {\"ROI\": {\"mode\": ...}, ...}");
  std::map<std::string, GateConfig> out;
  for (const auto& member : j.members()) {
    const std::string& roi = member.first;  // (not a structured binding: the lambda below uses it)
    const Json& g = member.second;
    if (!g.isObject()) throw JsonError("gating settings: \"" + roi + "\" is not an object");
    GateConfig c;
    const Json* mode = g.find("mode");
    if (!mode || !mode->isString() || !parseGateMode(mode->string(), &c.mode))
      throw JsonError("gating settings: \"" + roi +
                      "\": \"mode\" must be one of off, amplitude, amplitude-percent, "
                      "amplitude-baseline, phase, breath-hold");
    auto num = [&](const char* key, double fallback, double lo, double hi) {
      const Json* v = g.find(key);
      if (!v) return fallback;
      if (!v->isNumber() || !std::isfinite(v->number()) || v->number() < lo || v->number() > hi)
        throw JsonError("gating settings: \"" + roi + "\": \"" + key + "\" must be a number in [" +
                        formatGeneral(lo, 6) + ", " + formatGeneral(hi, 6) + "]");
      return v->number();
    };
    c.low = num("low", c.low, -1e4, 1e4);
    c.high = num("high", c.high, -1e4, 1e4);
    c.hysteresis_mm = num("hysteresis_mm", c.hysteresis_mm, 0, 100);
    c.hysteresis_percent = num("hysteresis_percent", c.hysteresis_percent, 0, 100);
    c.hysteresis_rad = num("hysteresis_rad", c.hysteresis_rad, 0, 3.2);
    c.min_dwell_s = num("min_dwell_s", c.min_dwell_s, 0, 60);
    c.max_hold_s = num("max_hold_s", c.max_hold_s, 0.1, 3600);
    c.max_jump_mm = num("max_jump_mm", c.max_jump_mm, 0.01, 1000);
    auto flag = [&](const char* key, bool fallback) {
      const Json* v = g.find(key);
      if (!v) return fallback;
      if (!v->isBool()) throw JsonError("gating settings: \"" + roi + "\": \"" + key + "\" must be true or false");
      return v->boolean();
    };
    c.require_settled = flag("require_settled", c.require_settled);
    c.predict = flag("predict", c.predict);
    c.predict_max_error_mm = num("predict_max_error_mm", c.predict_max_error_mm, 0.01, 100);
    if (c.mode == GateMode::BreathHold && c.high <= 0)
      throw JsonError("gating settings: \"" + roi + "\": breath-hold needs \"high\" (the tolerance, mm) > 0");
    out[roi] = c;
  }
  return out;
}

std::map<std::string, GateConfig> loadGateSettingsFile(const std::string& path) {
  std::string text, err;
  if (!readWholeFile(path, text, &err)) throw JsonError(path + ": " + err);
  try {
    return gateSettingsFromJson(Json::parse(text));
  } catch (const JsonError& e) {
    throw JsonError(path + ": " + e.what());
  }
}

}  // namespace tofgate
