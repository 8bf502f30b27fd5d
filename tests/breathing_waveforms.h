#pragma once
// Test helpers for the breathing-analysis and gating tests: Lujan-type breathing with a known
// phase, and the gate transitions of a run compared with an ideal gate.
#include <cmath>
#include <vector>

#include "tofgate/signal/breathing_analyzer.h"  // wrapPhase
#include "tofgate/stats.h"                      // meanOf

namespace tofgate::test {

inline constexpr double kPi = M_PI;

// Lujan-type breathing with known phase: base + lujan(t, A, T) = base + A |sin(pi t / T)|^3
// (0 at end-exhale, A at end-inhale at T/2), phase = 2 pi t / T exactly.
struct Lujan {
  double A = 12, T = 4, base = 180;
  double phase(double t) const { return wrapPhase(2 * kPi * t / T); }
};

inline double lujan(double t, double A, double T) { return A * std::pow(std::fabs(std::sin(kPi * t / T)), 3.0); }

struct Transition {
  double t;
  bool opening;
};
inline std::vector<Transition> transitions(const std::vector<double>& t, const std::vector<int>& g) {
  std::vector<Transition> out;
  for (size_t i = 1; i < g.size(); ++i)
    if (g[i] != g[i - 1]) out.push_back({t[i], g[i] == 1});
  return out;
}

// Each ideal transition is matched with the nearest actual transition of the same direction;
// returns actual - ideal (s).
inline std::vector<double> transitionErrors(const std::vector<Transition>& ideal,
                                            const std::vector<Transition>& actual) {
  std::vector<double> err;
  for (auto& i : ideal) {
    double best = INFINITY;
    for (auto& a : actual)
      if (a.opening == i.opening && std::fabs(a.t - i.t) < std::fabs(best)) best = a.t - i.t;
    err.push_back(best);
  }
  return err;
}

// A gate run sampled beside its ideal gate (1 open, 0 closed).
struct GateRun {
  std::vector<double> t;
  std::vector<int> ideal, gate;
  double dutyIdeal() const { return meanOf(std::vector<double>(ideal.begin(), ideal.end())); }
  double duty() const { return meanOf(std::vector<double>(gate.begin(), gate.end())); }
};

}  // namespace tofgate::test
