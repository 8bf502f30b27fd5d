#include "tofgate/devices/breathing_model.h"
#include "tofgate/enum_names.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace tofgate {

namespace {
constexpr EnumName<BreathingPattern> kBreathingPatterns[] = {{BreathingPattern::Abdominal, "abdominal"},
                                                             {BreathingPattern::Thoracic, "thoracic"},
                                                             {BreathingPattern::Mixed, "mixed"},
                                                             {BreathingPattern::Switch, "switch"}};
static_assert(std::size(kBreathingPatterns) == static_cast<size_t>(BreathingPattern::Switch) + 1);
}  // namespace

bool parseBreathingPattern(const std::string& s, BreathingPattern* out) {
  return parseEnumName(kBreathingPatterns, s, out);
}
const char* toString(BreathingPattern p) { return enumName(kBreathingPatterns, p, "switch"); }

BreathingModel::BreathingModel(BreathingConfig cfg) : cfg_(std::move(cfg)) {
  if (cfg_.switch_time_s < 0) cfg_.switch_time_s = 30.0;
  std::mt19937_64 rng(cfg_.seed * 0x9E3779B97F4A7C15ull + 17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  double t = -u(rng) * cfg_.period_s;  // random starting phase
  double log_period_dev = 0;
  drift_phase_ = u(rng) * 6.283;
  // Two hours of cycles; at() wraps beyond that.
  while (t < 7200.0) {
    Cycle c{t, cfg_.period_s, 1.0, 0.0, false};
    if (cfg_.irregular) {
      log_period_dev = 0.7 * log_period_dev + 0.08 * g(rng);
      c.period_s = cfg_.period_s * std::exp(std::clamp(log_period_dev, -0.15, 0.15));
      c.scale = std::clamp(1.0 + 0.08 * g(rng), 0.8, 1.2);
      double ev = u(rng);
      if (t > 20.0 && ev < 0.02) c.hold_s = 6.0 + 4.0 * u(rng);
      else if (t > 10.0 && ev < 0.04) c.cough = true;
    }
    cycles_.push_back(c);
    t += c.period_s + c.hold_s;
  }
  auto p95 = [](const std::shared_ptr<const RespiratoryTrace>& tr) {
    if (!tr || tr->value_mm.empty()) return 1.0;
    std::vector<double> v = tr->value_mm;
    size_t k = static_cast<size_t>(0.95 * (v.size() - 1));
    std::nth_element(v.begin(), v.begin() + k, v.end());
    return std::max(1e-3, v[k]);
  };
  trace_p95_ = p95(cfg_.trace);
  trace_abdomen_p95_ = p95(cfg_.trace_abdomen);
}

BreathingSample BreathingModel::at(double t_s) const {
  BreathingSample s = breathingAt(t_s);
  const double scale = cfg_.amplitude_change_s >= 0 && t_s >= cfg_.amplitude_change_s ? cfg_.amplitude_scale_after
                                                                                      : cfg_.amplitude_scale;
  s.thorax_mm *= scale;
  s.abdomen_mm *= scale;
  const double step = (cfg_.step_mm != 0 && t_s >= cfg_.step_time_s) ? cfg_.step_mm : 0.0;
  s.thorax_mm += cfg_.drift_thorax_mm_per_s * t_s + step;
  s.abdomen_mm += cfg_.drift_abdomen_mm_per_s * t_s + step;
  return s;
}

void BreathingModel::patternAmplitudes(double t_s, double* th, double* ab) const {
  auto set = [&](BreathingPattern p, double* a, double* b) {
    switch (p) {
      case BreathingPattern::Abdominal:
        *a = 2.0;
        *b = 10.0;
        break;
      case BreathingPattern::Thoracic:
        *a = 8.0;
        *b = 2.0;
        break;
      default:
        *a = 5.0;
        *b = 8.0;
        break;
    }
  };
  if (cfg_.pattern != BreathingPattern::Switch) {
    set(cfg_.pattern, th, ab);
    return;
  }
  // Abdominal, then thoracic, with a 10 s cross-fade centred on switch_time_s.
  double a1, b1, a2, b2;
  set(BreathingPattern::Abdominal, &a1, &b1);
  set(BreathingPattern::Thoracic, &a2, &b2);
  double w = std::clamp((t_s - cfg_.switch_time_s) / 10.0 + 0.5, 0.0, 1.0);
  w = w * w * (3 - 2 * w);
  *th = a1 + w * (a2 - a1);
  *ab = b1 + w * (b2 - b1);
}

BreathingSample BreathingModel::breathingAt(double t_s) const {
  BreathingSample s;
  if (!cfg_.breathing) return s;
  double th_amp, ab_amp;
  patternAmplitudes(t_s, &th_amp, &ab_amp);
  double drift = 0;
  if (cfg_.irregular) drift = 0.6 * std::sin(2 * M_PI * t_s / 90.0 + drift_phase_) + 0.5 * t_s / 60.0;

  if (cfg_.trace) {
    // Real trace: the trace's own shape, scaled so its 95th percentile equals the pattern
    // amplitude of each region (the trace already carries real irregularity and drift).
    // With a second trace each region follows its own marker.
    double v = cfg_.trace->valueAt(t_s) / trace_p95_;
    const double va = cfg_.trace_abdomen ? cfg_.trace_abdomen->valueAt(t_s) / trace_abdomen_p95_ : v;
    s.thorax_mm = th_amp * v;
    s.abdomen_mm = ab_amp * va;
    return s;
  }
  double period_total =
      cycles_.back().start_s + cycles_.back().period_s + cycles_.back().hold_s - cycles_.front().start_s;
  double tt = t_s;
  if (tt >= cycles_.back().start_s)
    tt = std::fmod(tt - cycles_.front().start_s, period_total) + cycles_.front().start_s;
  auto it =
      std::upper_bound(cycles_.begin(), cycles_.end(), tt, [](double v, const Cycle& c) { return v < c.start_s; });
  const Cycle& c = *(it == cycles_.begin() ? it : it - 1);
  double local = tt - c.start_s;
  // Inhale half, optional hold at the top, then exhale half.
  auto wave = [](double ph) { return std::pow(std::sin(M_PI * ph), 3.0); };
  double ph;
  double value;
  if (c.hold_s > 0 && local >= 0.5 * c.period_s && local < 0.5 * c.period_s + c.hold_s) {
    ph = 0.5;
    value = 1.0;
  } else {
    double l = local >= 0.5 * c.period_s + c.hold_s ? local - c.hold_s : local;
    ph = std::clamp(l / c.period_s, 0.0, 0.999999);
    value = wave(ph);
  }
  s.phase = ph;
  double thorax_lag = cfg_.pattern == BreathingPattern::Mixed ? 0.04 : 0.0;
  double ph_t = ph - thorax_lag;
  double value_t = (c.hold_s > 0 && ph == 0.5) ? 1.0 : wave(ph_t < 0 ? ph_t + 1 : ph_t);
  double cough = 0;
  if (c.cough && local < 0.4) cough = 5.0 * std::sin(M_PI * local / 0.4);
  s.abdomen_mm = ab_amp * c.scale * value + drift + cough;
  s.thorax_mm = th_amp * c.scale * value_t + 0.7 * drift + 0.6 * cough;
  return s;
}

}  // namespace tofgate
