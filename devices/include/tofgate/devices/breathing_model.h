#pragma once
// Ground-truth breathing for the simulated patient: thoracic and abdominal anterior
// displacement (mm, anterior positive) as deterministic functions of time for a given seed.
//
// Each breath cycle k has its own period (base 4 s, +-15 % random walk) and amplitude scale
// (+-12 %); the waveform is Lujan's sin^(2n)(pi*phase) with n = 1.5 (longer dwell at
// end-exhale). Irregularity: slow baseline drift (~1 mm/min), an occasional cough (0.4 s,
// +5 mm) and breath-hold at end-inhale (6-10 s). A real trace may replace the waveform.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "tofgate/respiratory_trace.h"

namespace tofgate {

enum class BreathingPattern { Abdominal, Thoracic, Mixed, Switch };
bool parseBreathingPattern(const std::string& s, BreathingPattern* out);
const char* toString(BreathingPattern p);

struct BreathingConfig {
  BreathingPattern pattern = BreathingPattern::Mixed;
  std::uint64_t seed = 1;
  bool irregular = true;  ///< period/amplitude variation, drift, coughs, breath-holds
  bool breathing = true;  ///< false: static patient (no motion at all)
  double period_s = 4.0;
  double amplitude_scale = 1.0;  ///< scales the breathing (not the drift or the step): shallow breathing
  /// From this time on (s; < 0: never) the breathing is scaled by amplitude_scale_after instead:
  /// a patient who switches to shallower (or deeper) breathing, e.g. while the camera is unplugged.
  double amplitude_change_s = -1;
  double amplitude_scale_after = 1.0;
  double switch_time_s = -1;                      ///< Switch pattern: time of the change (default: 30 s)
  std::shared_ptr<const RespiratoryTrace> trace;  ///< drives the waveform when set
  /// Drives the abdomen when set (then `trace` drives the thorax only): two real markers of one
  /// session, each with its own slow drift.
  std::shared_ptr<const RespiratoryTrace> trace_abdomen;
  // Slow motion added to any pattern, also to a static patient (breathing false): a linear
  // drift per region and a step of the whole surface (DC fidelity tests).
  double drift_thorax_mm_per_s = 0.0;
  double drift_abdomen_mm_per_s = 0.0;
  double step_mm = 0.0;
  double step_time_s = 0.0;
};

struct BreathingSample {
  double thorax_mm = 0;
  double abdomen_mm = 0;
  double phase = 0;  ///< cycle phase in [0,1), 0 = end-exhale
};

class BreathingModel {
 public:
  explicit BreathingModel(BreathingConfig cfg);
  BreathingSample at(double t_s) const;
  /// Thoracic and abdominal amplitude (mm, peak) of the pattern at time t.
  void patternAmplitudes(double t_s, double* thorax_mm, double* abdomen_mm) const;
  const BreathingConfig& config() const { return cfg_; }

 private:
  struct Cycle {
    double start_s, period_s, scale, hold_s;
    bool cough;
  };
  BreathingConfig cfg_;
  std::vector<Cycle> cycles_;
  double trace_p95_ = 1.0, trace_abdomen_p95_ = 1.0;
  BreathingSample breathingAt(double t_s) const;
  double drift_phase_ = 0;
};

}  // namespace tofgate
