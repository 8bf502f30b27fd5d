// Gating and breathing analysis (issue 6): the online analyzer on known and on real breathing,
// every gating mode against its ideal gate, every fail-safe cause, hysteresis against
// chatter, 4D-CT binning, lag recovery, the engine's gating (end to end on the simulator,
// stall and loss) and the loopback TCP stream.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <functional>
#include <random>
#include <thread>

#include "test_util.h"
#include "engine_diag.h"
#include "tofgate/engine/fault_injection.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/engine/stall_watch.h"
#include "tofgate/devices/tcp_gate_stream.h"
#include "tofgate/engine/engine.h"
#include "tofgate/gating/gate.h"
#include "tofgate/gating/gate_json.h"
#include "tofgate/gating/gate_output.h"
#include "tofgate/registration/horn.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/gating/gate_log.h"
#include "tofgate/fs_util.h"
#include "tofgate/respiratory_trace.h"
#include "tofgate/signal/binning.h"
#include "tofgate/signal/roi.h"
#include "tofgate/gating/gating_stage.h"
#include "tofgate/signal/trace_compare.h"
#include "tofgate/stats.h"
#include "tofgate/vxp.h"

namespace tofgate {
namespace {

constexpr double kPi = M_PI;

// Lujan-type breathing with known phase: base + lujan(t, A, T) = base + A |sin(pi t / T)|^3
// (0 at end-exhale, A at end-inhale at T/2), phase = 2 pi t / T exactly.
struct Lujan {
  double A = 12, T = 4, base = 180;
  double phase(double t) const { return wrapPhase(2 * kPi * t / T); }
};

double lujan(double t, double A, double T) { return A * std::pow(std::fabs(std::sin(kPi * t / T)), 3.0); }

struct Transition {
  double t;
  bool opening;
};
std::vector<Transition> transitions(const std::vector<double>& t, const std::vector<int>& g) {
  std::vector<Transition> out;
  for (size_t i = 1; i < g.size(); ++i)
    if (g[i] != g[i - 1]) out.push_back({t[i], g[i] == 1});
  return out;
}

// Each ideal transition is matched with the nearest actual transition of the same direction;
// returns actual - ideal (s).
std::vector<double> transitionErrors(const std::vector<Transition>& ideal, const std::vector<Transition>& actual) {
  std::vector<double> err;
  for (auto& i : ideal) {
    double best = INFINITY;
    for (auto& a : actual)
      if (a.opening == i.opening && std::fabs(a.t - i.t) < std::fabs(best)) best = a.t - i.t;
    err.push_back(best);
  }
  return err;
}

struct GateRun {
  std::vector<double> t;
  std::vector<int> ideal, gate;
  double dutyIdeal() const { return meanOf(std::vector<double>(ideal.begin(), ideal.end())); }
  double duty() const { return meanOf(std::vector<double>(gate.begin(), gate.end())); }
};

// Runs a channel on a noisy waveform from t_from (after settling) and compares with the ideal.
GateRun runGate(const GateConfig& cfg, const std::function<double(double)>& truth,
                const std::function<bool(double)>& ideal, double seconds, double noise_mm = 0.1,
                double fps = 25) {
  GatingChannel ch(cfg);
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, noise_mm);
  GateRun r;
  for (int k = 0; k < seconds * fps; ++k) {
    const double t = k / fps;
    GateInput in;
    in.t_s = t;
    in.value_mm = truth(t) + n(rng);
    const auto d = ch.update(in);
    if (t < 12) continue;  // settling (two breaths) and the percent range
    r.t.push_back(t);
    r.gate.push_back(d.open);
    r.ideal.push_back(ideal(t));
  }
  return r;
}

void expectGateMatches(const GateRun& r, double max_abs_s, const char* what) {
  auto ideal = transitions(r.t, r.ideal), actual = transitions(r.t, r.gate);
  ASSERT_GE(ideal.size(), 8u) << what;
  // No chatter: as many transitions as the ideal gate (+- one at the ends).
  EXPECT_LE(actual.size(), ideal.size() + 1) << what;
  EXPECT_GE(actual.size() + 1, ideal.size()) << what;
  if (getenv("TOFGATE_DEBUG_GATE")) {
    for (auto& x : ideal) std::printf("ideal %.2f %d\n", x.t, x.opening);
    for (auto& x : actual) std::printf("actual %.2f %d\n", x.t, x.opening);
  }
  auto err = transitionErrors(ideal, actual);
  std::vector<double> abs_err;
  for (double e : err) abs_err.push_back(std::fabs(e));
  std::printf("  %s: duty %.3f (ideal %.3f), transition error mean %+.1f ms, sd %.1f ms, max |e| %.1f ms\n", what,
              r.duty(), r.dutyIdeal(), 1e3 * meanOf(err), 1e3 * stddevOf(err),
              1e3 * *std::max_element(abs_err.begin(), abs_err.end()));
  EXPECT_LT(*std::max_element(abs_err.begin(), abs_err.end()), max_abs_s) << what;
  EXPECT_NEAR(r.duty(), r.dutyIdeal(), 0.04) << what;
}

TEST(BreathingAnalyzer, PhaseAndEventsOnKnownBreathing) {
  const double A = 12, T = 4, base = 180;
  BreathingAnalyzer an;
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 0.1);
  std::vector<double> ph_err, ee_err, ei_err;
  for (int k = 0; k < 25 * 60; ++k) {
    const double t = k / 25.0;
    const auto& s = an.update(t, base + lujan(t, A, T) + n(rng));
    if (s.event == BreathEvent::EndExhale) ee_err.push_back(s.event_t_s - T * std::round(s.event_t_s / T));
    if (s.event == BreathEvent::EndInhale)
      ei_err.push_back(s.event_t_s - (T * std::floor(s.event_t_s / T) + T / 2));
    if (t > 15) {
      ASSERT_TRUE(s.settled) << t;
      ph_err.push_back(std::fabs(phaseDifference(s.phase_rad, wrapPhase(2 * kPi * t / T))));
      EXPECT_NEAR(s.period_s, T, 0.1);
      EXPECT_NEAR(s.amplitude_mm, A, 0.5);
      EXPECT_NEAR(s.end_exhale_mm, base, 0.3);
      EXPECT_NEAR(s.inhale_fraction, 0.5, 0.05);
      EXPECT_FALSE(s.baseline_alarm);
    }
  }
  ASSERT_GE(ee_err.size(), 13u);
  ASSERT_GE(ei_err.size(), 13u);
  std::vector<double> abs_ee, abs_ei;
  for (double e : ee_err) abs_ee.push_back(std::fabs(e));
  for (double e : ei_err) abs_ei.push_back(std::fabs(e));
  std::printf("  end-exhale timing |e| p95 %.0f ms, end-inhale %.0f ms, phase |e| mean %.3f p95 %.3f rad\n",
              1e3 * percentileOf(abs_ee, 0.95), 1e3 * percentileOf(abs_ei, 0.95), meanOf(ph_err),
              percentileOf(ph_err, 0.95));
  // The flat end-exhale of sin^3 makes its minimum ill-defined in noise; the peak is sharper.
  EXPECT_LT(percentileOf(abs_ee, 0.95), 0.25);
  EXPECT_LT(percentileOf(abs_ei, 0.95), 0.08);
  EXPECT_LT(meanOf(ph_err), 0.12);
  EXPECT_LT(percentileOf(ph_err, 0.95), 0.35);
}

TEST(BreathingAnalyzer, BaselineDriftAlarmAndGapRestart) {
  BreathingAnalyzer an;
  for (int k = 0; k < 25 * 90; ++k) {
    const double t = k / 25.0;
    const double drift = t > 30 ? (t - 30) * 0.1 : 0;  // 6 mm/min after 30 s
    const auto& s = an.update(t, 100 + drift + lujan(t, 10, 4));
    if (t > 20 && t < 30) {
      EXPECT_FALSE(s.baseline_alarm) << t;
    }
    if (t > 75) {
      EXPECT_TRUE(s.baseline_alarm) << t;
      EXPECT_GT(s.baseline_drift_mm, 3.0);
    }
  }
  EXPECT_TRUE(an.state().settled);
  an.update(95, NAN);
  an.update(96.5, 110);  // 6.5 s after the last valid sample: a gap
  EXPECT_FALSE(an.state().settled);
  EXPECT_TRUE(std::isnan(an.state().phase_rad));
}

// Issue 17 §4, as the operator hit it: 60 s of 10 mm breathing, the camera unplugged for 17 s,
// the patient breathing 2.5 mm when it comes back. The analysis re-learns its scale from the
// new data and settles within 2 breaths or 10 s (it stayed "settling" for 97 s: 25 % of the old
// amplitude was more than the new breaths travel). The same switch without a gap: detection
// resumes and the amplitude follows.
TEST(BreathingAnalyzer, ReLearnsItsScaleAfterUnplugAndShallowerBreathing) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.1);
  for (int with_gap = 1; with_gap >= 0; --with_gap) {
    BreathingAnalyzer an;
    const double t_change = 60, t_back = with_gap ? 77 : 60;
    const double a_after = with_gap ? 2.5 : 2.0;  // without a gap 2.5 mm still (just) reaches 25 % of 10
    double settled_again = NAN, phase_lost = NAN, phase_again = NAN;
    bool lost_settled = false;
    for (int k = 0; k < 25 * 120; ++k) {
      const double t = k / 25.0;
      if (t >= t_change && t < t_back) continue;  // unplugged: no samples at all
      const double a = t < t_change ? 10.0 : a_after;
      const auto& s = an.update(t, 170 + lujan(t, a, 4) + noise(rng));
      if (t < t_change) continue;
      if (!s.settled) lost_settled = true;
      if (s.settled && std::isnan(settled_again) && (lost_settled || !with_gap)) settled_again = t;
      if (!std::isfinite(s.phase_rad) && std::isnan(phase_lost)) phase_lost = t;
      if (std::isfinite(s.phase_rad) && std::isnan(phase_again) && std::isfinite(phase_lost)) phase_again = t;
    }
    const auto& s = an.state();
    std::printf("  %s: settled %.1f s after the return, phase %.1f s, amplitude %.2f mm (true %.1f), re-learnt %d\n",
                with_gap ? "unplug 17 s + shallow" : "shallow, no gap", settled_again - t_back, phase_again - t_back,
                s.amplitude_mm, a_after, s.scale_relearned);
    EXPECT_TRUE(s.settled);
    EXPECT_NEAR(s.amplitude_mm, a_after, 0.4);
    EXPECT_TRUE(std::isfinite(s.phase_rad));
    EXPECT_TRUE(std::isfinite(phase_again));
    if (with_gap) {
      EXPECT_TRUE(lost_settled);
      EXPECT_LE(settled_again - t_back, 10.0);  // 2 breaths of 4 s + the detection delay
    } else {
      EXPECT_GE(s.scale_relearned, 1);
      // The phase is lost 2 periods after the last end-exhale it could see, and back within
      // the stale time (2 periods) + 2 breaths.
      EXPECT_LE(phase_again - t_back, 8.0 + 8.0 + 4.0);
    }
  }
}

// The real RPM export: our online phase from its amplitude against the file's own phase
// column; the file's P marks against our detected end-inhales and against the times our
// phase passes pi (RPM puts P at phase pi, half-way through the cycle in time).
TEST(BreathingAnalyzer, RealRpmPhaseAndEndInhaleMarks) {
  VxpFile f = readVxp(test::dataDir() + "/rpm_PT01_PT09-2_13112021.vxp");
  std::vector<double> t, mm;
  vxpSeries(f, &t, &mm);
  std::vector<double> p_marks, file_phase;
  const double t0 = f.samples.front().timestamp_ms;
  for (auto& s : f.samples) {
    if (s.validflag == -1) continue;
    if (s.mark == "P") p_marks.push_back((s.timestamp_ms - t0) / 1e3);
    file_phase.push_back(s.phase_rad);
  }
  ASSERT_EQ(file_phase.size(), t.size());
  BreathingAnalyzer an;
  std::vector<double> ph_err, ei, pi_cross;
  double prev_phase = NAN;
  for (size_t i = 0; i < t.size(); ++i) {
    const auto& s = an.update(t[i], mm[i]);
    if (s.event == BreathEvent::EndInhale) ei.push_back(s.event_t_s);
    if (getenv("TOFGATE_DEBUG_GATE") && s.event != BreathEvent::None)
      std::printf("event %s at %.2f (detected %.2f) v %.2f h\n", s.event == BreathEvent::EndExhale ? "EE" : "EI",
                  s.event_t_s, t[i], s.event_value_mm);
    if (getenv("TOFGATE_DEBUG_GATE") && f.samples[i].mark != "") std::printf("mark %s at %.2f\n", f.samples[i].mark.c_str(), t[i]);
    if (std::isfinite(s.phase_rad)) {
      ph_err.push_back(std::fabs(phaseDifference(s.phase_rad, file_phase[i])));
      if (std::isfinite(prev_phase) && prev_phase < M_PI && s.phase_rad >= M_PI) pi_cross.push_back(t[i]);
    }
    prev_phase = s.phase_rad;
  }
  auto nearest = [](const std::vector<double>& from, const std::vector<double>& to, size_t* missed) {
    std::vector<double> err;
    for (double p : from) {
      double best = INFINITY;
      for (double e : to)
        if (std::fabs(e - p) < std::fabs(best)) best = e - p;
      if (std::fabs(best) < 1.5) err.push_back(best);
      else ++*missed;
    }
    return err;
  };
  size_t missed_ei = 0, missed_pi = 0;
  auto ei_err = nearest(p_marks, ei, &missed_ei);
  auto pi_err = nearest(p_marks, pi_cross, &missed_pi);
  auto absOf = [](std::vector<double> v) { for (auto& x : v) x = std::fabs(x); return v; };
  std::printf("  RPM export: %zu P marks. Detected end-inhale - P: mean %+.0f ms, |e| p95 %.0f ms (%zu unmatched)."
              " Our phase = pi - P: mean %+.0f ms, |e| mean %.0f ms, p95 %.0f ms (%zu unmatched)."
              " Phase vs the file's phase column: |e| mean %.3f rad, p95 %.3f rad over %zu of %zu samples\n",
              p_marks.size(), 1e3 * meanOf(ei_err), 1e3 * percentileOf(absOf(ei_err), 0.95), missed_ei,
              1e3 * meanOf(pi_err), 1e3 * meanOf(absOf(pi_err)), 1e3 * percentileOf(absOf(pi_err), 0.95), missed_pi,
              meanOf(ph_err), percentileOf(ph_err, 0.95), ph_err.size(), t.size());
  // Retrospective phase (binTrace: linear between detected end-exhales) against the column.
  const BinnedTrace b = binTrace(t, mm, 10);
  std::vector<double> retro_err;
  for (size_t i = 0; i < t.size(); ++i)
    if (std::isfinite(b.phase_rad[i])) retro_err.push_back(std::fabs(phaseDifference(b.phase_rad[i], file_phase[i])));
  std::printf("  RPM export: retrospective phase vs the file's column: |e| mean %.3f rad, p95 %.3f rad\n",
              meanOf(retro_err), percentileOf(retro_err, 0.95));
  // Bounds from the measured figures above with a margin; irregular real breathing (double
  // humps, a 3 mm baseline shift at 24 s) keeps the online phase from matching RPM's
  // (possibly retrospective) phase closely.
  EXPECT_GT(p_marks.size(), 20u);
  EXPECT_LE(missed_ei, 1u);
  EXPECT_LE(missed_pi, 4u);
  EXPECT_LT(meanOf(absOf(pi_err)), 0.5);
  EXPECT_GT(ph_err.size(), t.size() * 8 / 10);
  EXPECT_LT(meanOf(ph_err), 0.8);
  EXPECT_LT(meanOf(retro_err), meanOf(ph_err));
  EXPECT_LT(meanOf(retro_err), 0.4);
}

// Every extmarker volunteer trace (10 Hz, irregular, glitch rows removed): breaths found at a
// plausible rate, settles, phase defined most of the time.
TEST(BreathingAnalyzer, RealExtmarkerTraces) {
  size_t files = 0;
  for (auto& e : std::filesystem::directory_iterator(test::dataDir() + "/extmarker")) {
    if (e.path().extension() != ".csv") continue;
    RespiratoryTrace tr = loadExtmarkerTrace(e.path().string());
    BreathingAnalyzer an;
    size_t phased = 0;
    for (size_t i = 0; i < tr.t_s.size(); ++i) phased += std::isfinite(an.update(tr.t_s[i], tr.value_mm[i]).phase_rad);
    const auto& s = an.state();
    ++files;
    EXPECT_TRUE(s.settled) << e.path();
    EXPECT_GT(s.period_s, 1.5) << e.path();
    EXPECT_LT(s.period_s, 25.0) << e.path();  // one volunteer breathes very slowly
    EXPECT_GT(s.breaths, tr.durationS() / 25) << e.path();
    EXPECT_GT(phased, tr.t_s.size() * 6 / 10) << e.path();
  }
  EXPECT_EQ(files, 27u);
}

TEST(Gate, AmplitudeWindowMatchesIdeal) {
  Lujan w;
  auto truth = [&](double t) { return w.base + lujan(t, w.A, w.T); };
  // Exhale gating: 0..3 mm above the end-exhale level.
  GateRun r = runGate(GateConfig::window(GateMode::Amplitude, 179.0, 183.0), truth,
                      [&](double t) { const double v = truth(t); return v >= 179 && v <= 183; }, 80);
  expectGateMatches(r, 0.12, "amplitude 179..183 mm");
}

TEST(Gate, AmplitudePercentWindowMatchesIdeal) {
  Lujan w;
  auto truth = [&](double t) { return w.base + lujan(t, w.A, w.T); };
  GateRun r = runGate(GateConfig::window(GateMode::AmplitudePercent, 0, 30), truth,
                      [&](double t) { return lujan(t, w.A, w.T) <= 0.3 * w.A; }, 80);
  expectGateMatches(r, 0.12, "amplitude 0..30 %");
  // The percent window follows the patient: the same gate on a signal 20 mm higher.
  GateRun s = runGate(GateConfig::window(GateMode::AmplitudePercent, 0, 30), [&](double t) { return truth(t) + 20; },
                      [&](double t) { return lujan(t, w.A, w.T) <= 0.3 * w.A; }, 80);
  EXPECT_NEAR(s.duty(), r.duty(), 0.01);
}

// Issue 17 §2: an amplitude window entered relative to the end-exhale baseline (-1 .. +3 mm)
// gates like the same absolute window around the reference level, and - anchored at the
// reference, not following the baseline - holds the beam when the patient drifts by 5 mm.
TEST(Gate, AmplitudeBaselineWindowIsAnchoredAtTheReference) {
  GateConfig rel = GateConfig::window(GateMode::AmplitudeBaseline, -1, 3);
  GatingChannel ch(rel);
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0, 0.1);
  int open_before = 0, samples_before = 0, open_drifted = 0, samples_drifted = 0, mismatches = 0;
  for (int k = 0; k < 25 * 90; ++k) {
    const double t = k / 25.0;
    const double drift = t > 50 ? std::min(5.0, (t - 50) * 0.5) : 0.0;  // 5 mm within 10 s
    GateInput in;
    in.t_s = t;
    in.value_mm = 180 + drift + lujan(t, 10, 4) + n(rng);
    const auto d = ch.update(in);
    const double ref = ch.analysis().baseline_reference_mm;
    if (t > 15 && t < 50) {
      ++samples_before;
      open_before += d.open;
      EXPECT_NEAR(ref, 180.0, 0.5);
      EXPECT_NEAR(d.window_low_mm, ref - 1, 1e-9);
      EXPECT_NEAR(d.window_high_mm, ref + 3, 1e-9);
      // Open exactly where the value is inside (hysteresis and dwell aside: near the edges).
      const bool inside = in.value_mm > ref - 1 + 0.6 && in.value_mm < ref + 3 - 0.6;
      const bool outside = in.value_mm < ref - 1 - 0.6 || in.value_mm > ref + 3 + 0.6;
      if ((inside && !d.open && d.reason == GateReason::OutsideWindow) || (outside && d.open)) ++mismatches;
    }
    if (t > 62) {
      ++samples_drifted;
      open_drifted += d.open;
    }
  }
  const double duty_before = double(open_before) / samples_before, duty_drifted = double(open_drifted) / samples_drifted;
  std::printf("  amplitude-baseline -1..+3 mm: duty %.2f before, %.2f after a 5 mm drift (%d mismatches)\n", duty_before,
              duty_drifted, mismatches);
  EXPECT_GT(duty_before, 0.3);
  EXPECT_EQ(mismatches, 0);
  EXPECT_LT(duty_drifted, 0.02);  // the drifted exhale (185 mm) is out of the window: beam held
}

TEST(Gate, PhaseWindowMatchesIdeal) {
  Lujan w;
  auto truth = [&](double t) { return w.base + lujan(t, w.A, w.T); };
  // Late exhale through end-exhale, wrapping through 0: 5.0 rad .. 0.8 rad.
  GateRun r = runGate(GateConfig::window(GateMode::Phase, 5.0, 0.8), truth, [&](double t) {
    const double p = w.phase(t);
    return p >= 5.0 || p <= 0.8;
  }, 80);
  expectGateMatches(r, 0.15, "phase 5.0..0.8 rad");
  GateRun m = runGate(GateConfig::window(GateMode::Phase, 2.0, 4.0), truth, [&](double t) {
    const double p = w.phase(t);
    return p >= 2.0 && p <= 4.0;
  }, 80);
  expectGateMatches(m, 0.15, "phase 2.0..4.0 rad");
}

TEST(Gate, BreathHoldWindowAndTimer) {
  // Free breathing, then a deep-inspiration breath-hold at +15 mm from 30 s to 45 s.
  auto truth = [](double t) {
    if (t >= 30 && t < 45) return 215.0 + 0.3 * std::sin(t);
    return 200.0 + lujan(t, 8, 4);
  };
  GateConfig c = GateConfig::window(GateMode::BreathHold, 215, 2.0);
  c.max_hold_s = 10;
  GatingChannel ch(c);
  double first_open = NAN, last_open = NAN;
  GateReason after_timer = GateReason::Open;
  for (int k = 0; k < 25 * 60; ++k) {
    const double t = k / 25.0;
    GateInput in;
    in.t_s = t;
    in.value_mm = truth(t);
    const auto d = ch.update(in);
    if (d.open && !std::isfinite(first_open)) first_open = t;
    if (d.open) last_open = t;
    if (t > 41 && t < 44.9) after_timer = d.reason;
    if (t < 29.9) {
      EXPECT_FALSE(d.open) << t;
    }
  }
  EXPECT_NEAR(first_open, 30.0, 0.25);     // opens once inside the window (dwell 0.2 s)
  EXPECT_NEAR(last_open, 40.0, 0.1);       // the 10 s hold timer closes it
  EXPECT_EQ(after_timer, GateReason::HoldTooLong);
}

// Issue 17 §6: the duty cycle is the open fraction of the time with data: a paused playback
// holds the beam ("playback paused") but is not counted, a camera stall is (the patient lay
// there untreated), and a settings change starts the count again.
TEST(Gate, DutyCycleExcludesPausesAndRestartsOnNewSettings) {
  GatingChannel ch(GateConfig::window(GateMode::Amplitude, 150, 250));  // always inside
  auto run = [&](double t0, double t1, auto&& apply) {
    GateDecision d;
    for (double t = t0; t < t1 - 1e-9; t += 0.04) {
      GateInput in;
      in.t_s = t;
      in.value_mm = 200 + lujan(t, 10, 4);
      in.roi_points = 500;
      apply(in);
      d = ch.update(in);
    }
    return d;
  };
  auto none = [](GateInput&) {};
  const double settled_duty = run(0, 40, none).duty_cycle;
  EXPECT_GT(settled_duty, 0.5);
  // 60 s paused (the engine's held decisions every 0.1 s carry no value): held, not counted.
  GateDecision d = run(40, 100, [](GateInput& in) {
    in.source_paused = true;
    in.value_mm = NAN;
  });
  EXPECT_EQ(d.reason, GateReason::SourcePaused);
  EXPECT_FALSE(d.open);
  EXPECT_NEAR(d.duty_cycle, settled_duty, 0.01);
  // Playing again: the duty goes on from where it was (the interval across the pause is not
  // counted either), and rises towards 1 while open.
  // (the analysis settles again after the gap: 40 s give the same duty as the first 40 s).
  d = run(100, 140, none);
  EXPECT_NEAR(d.duty_cycle, settled_duty, 0.01);
  d = run(140, 160, none);
  EXPECT_GT(d.duty_cycle, settled_duty + 0.02);
  // A stall of the same length is counted: the beam was held during the session.
  const double before_stall = d.duty_cycle;
  d = run(160, 220, [](GateInput& in) {
    in.source_stalled = true;
    in.value_mm = NAN;
  });
  EXPECT_LT(d.duty_cycle, 0.8 * before_stall);
  // New settings start the count again.
  ch.gate().setConfig(GateConfig::window(GateMode::Amplitude, 150, 250.5));
  d = run(220, 221, none);
  EXPECT_TRUE(std::isnan(d.duty_cycle) || d.duty_cycle < 0.05) << d.duty_cycle;
}

// The gating settings' JSON (monitor --gate): every member round-trips, defaults fill what is
// left out, and a bad entry is refused naming the ROI and the member.
TEST(Gate, SettingsJsonRoundTripsAndRefusesBadEntries) {
  std::map<std::string, GateConfig> s;
  GateConfig a = GateConfig::window(GateMode::AmplitudePercent, 0, 30);
  a.hysteresis_percent = 7.5;
  a.min_dwell_s = 0.35;
  a.require_settled = false;
  GateConfig b = GateConfig::window(GateMode::BreathHold, 182.5, 2.0);
  b.max_hold_s = 25;
  s["abdomen"] = a;
  s["Marker10_ap"] = b;
  const auto back = gateSettingsFromJson(Json::parse(gateSettingsToJson(s).dump()));
  ASSERT_EQ(back.size(), 2u);
  const GateConfig& a2 = back.at("abdomen");
  EXPECT_EQ(a2.mode, GateMode::AmplitudePercent);
  EXPECT_EQ(a2.high, 30);
  EXPECT_EQ(a2.hysteresis_percent, 7.5);
  EXPECT_EQ(a2.min_dwell_s, 0.35);
  EXPECT_FALSE(a2.require_settled);
  EXPECT_EQ(back.at("Marker10_ap").low, 182.5);
  EXPECT_EQ(back.at("Marker10_ap").max_hold_s, 25);
  const auto d = gateSettingsFromJson(Json::parse(R"({"thorax": {"mode": "phase", "low": 5.5, "high": 0.8}})"));
  EXPECT_EQ(d.at("thorax").hysteresis_rad, GateConfig{}.hysteresis_rad);
  for (const char* bad : {R"([1, 2])", R"({"abdomen": {"low": 0}})", R"({"abdomen": {"mode": "amplitude", "low": "x"}})",
                          R"({"abdomen": {"mode": "amplitude", "min_dwell_s": -1}})"}) {
    try {
      gateSettingsFromJson(Json::parse(bad));
      ADD_FAILURE() << "accepted " << bad;
    } catch (const JsonError& e) {
      EXPECT_NE(std::string(e.what()).find("gating settings"), std::string::npos) << e.what();
    }
  }
}

// Each fail-safe cause closes an open gate in the very sample it occurs.
TEST(Gate, EveryFailSafeCauseClosesInTheSameSample) {
  struct Cause {
    const char* name;
    GateReason expect;
    std::function<void(GateInput&)> apply;
  };
  const std::vector<Cause> causes = {
      {"source lost", GateReason::SourceLost, [](GateInput& in) { in.source_lost = true; }},
      {"source stalled", GateReason::SourceStalled, [](GateInput& in) { in.source_stalled = true; }},
      {"playback paused", GateReason::SourcePaused, [](GateInput& in) { in.source_paused = true; }},
      {"frame dropped", GateReason::FrameDropped, [](GateInput& in) { in.frame_dropped = true; }},
      {"time gap", GateReason::FrameDropped, [](GateInput& in) { in.t_s += 0.2; }},
      {"ROI missing", GateReason::RoiMissing, [](GateInput& in) { in.roi_present = false; }},
      {"ROI empty", GateReason::RoiEmpty, [](GateInput& in) { in.roi_points = 0; }},
      {"too few points", GateReason::TooFewPoints, [](GateInput& in) { in.roi_points = 5; }},
      {"NaN sample", GateReason::InvalidSample, [](GateInput& in) { in.value_mm = NAN; }},
      {"outlier jump", GateReason::OutlierJump, [](GateInput& in) { in.value_mm += 12; }},
  };
  for (auto& c : causes) {
    GatingChannel ch(GateConfig::window(GateMode::Amplitude, 150, 250));  // always inside
    bool was_open = false;
    int k = 0;
    for (; k < 25 * 15; ++k) {
      GateInput in;
      in.t_s = k / 25.0;
      in.value_mm = 200 + lujan(in.t_s, 10, 4);
      in.roi_points = 500;
      was_open = ch.update(in).open;
    }
    ASSERT_TRUE(was_open) << c.name;
    GateInput in;
    in.t_s = k / 25.0;
    in.value_mm = 200 + lujan(in.t_s, 10, 4);
    in.roi_points = 500;
    c.apply(in);
    const auto d = ch.update(in);
    EXPECT_FALSE(d.open) << c.name;
    EXPECT_EQ(d.reason, c.expect) << c.name << ": got " << toString(d.reason);
    EXPECT_TRUE(isFailSafe(d.reason)) << c.name;
  }
  // Not settled at the start: closed although inside the window.
  GatingChannel ch(GateConfig::window(GateMode::Amplitude, 150, 250));
  GateInput in;
  in.t_s = 0;
  in.value_mm = 200;
  EXPECT_EQ(ch.update(in).reason, GateReason::NotSettled);
  // Off: never open.
  GatingChannel off;
  EXPECT_EQ(off.update(in).reason, GateReason::Off);
}

TEST(Gate, HysteresisAndDwellStopChatter) {
  // A noisy signal hovering at the upper window edge.
  auto run = [](double hyst, double dwell, double* min_closed_s) {
    GateConfig c = GateConfig::window(GateMode::Amplitude, 90, 100);
    c.hysteresis_mm = hyst;
    c.min_dwell_s = dwell;
    c.require_settled = false;
    GatingChannel ch(c);
    std::mt19937 rng(11);
    std::normal_distribution<double> n(0, 0.3);
    int trans = 0;
    bool prev = false;
    double closed_at = 0;
    *min_closed_s = INFINITY;
    for (int k = 0; k < 25 * 60; ++k) {
      GateInput in;
      in.t_s = k / 25.0;
      in.value_mm = 100 + n(rng);
      const bool open = ch.update(in).open;
      if (open != prev) {
        ++trans;
        if (open) *min_closed_s = std::min(*min_closed_s, in.t_s - closed_at);
        else closed_at = in.t_s;
      }
      prev = open;
    }
    return trans;
  };
  double min_closed_plain, min_closed;
  const int plain = run(0, 0, &min_closed_plain);
  const int damped = run(0.5, 0.5, &min_closed);
  std::printf("  transitions in 60 s at the window edge: %d without, %d with hysteresis 0.5 mm + dwell 0.5 s\n",
              plain, damped);
  EXPECT_GT(plain, 200);
  EXPECT_LT(damped, plain / 5);
  EXPECT_GE(min_closed, 0.5 - 1e-9);
}

TEST(Binning, PhaseBinsOfKnownBreathing) {
  std::vector<double> t, v;
  for (int k = 0; k < 25 * 60; ++k) {
    t.push_back(k / 25.0);
    v.push_back(lujan(t.back(), 10, 4));
  }
  const BinnedTrace b = binTrace(t, v, 10);
  size_t binned = 0, right = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    if (b.phase_bin[i] < 0) continue;
    ++binned;
    const int truth = static_cast<int>(wrapPhase(2 * kPi * t[i] / 4) / (2 * kPi) * 10) % 10;
    right += b.phase_bin[i] == truth || std::abs(b.phase_bin[i] - truth) == 1 || std::abs(b.phase_bin[i] - truth) == 9;
    const double in_cycle = std::fmod(t[i], 4.0);  // inhale during the first half
    if (std::fabs(in_cycle - 2.0) > 0.15 && in_cycle > 0.15 && in_cycle < 3.85) {
      EXPECT_EQ(b.inhale[i], in_cycle < 2.0 ? 1 : 0) << t[i];
    }
    EXPECT_GE(b.amplitude_bin[i], 0);
    EXPECT_LT(b.amplitude_bin[i], 10);
  }
  EXPECT_GT(binned, t.size() * 9 / 10);
  EXPECT_EQ(right, binned);  // never more than one bin off
  // Amplitude bins rise with the value.
  EXPECT_EQ(b.amplitude_bin[0], 0);
  EXPECT_EQ(b.amplitude_bin[50], 9);  // t = 2 s: end-inhale
}

TEST(Compare, RecoversAKnownLag) {
  std::vector<double> st, sv, rt, rv;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 0.2);
  for (int k = 0; k < 25 * 120; ++k) {
    const double t = k / 25.0;
    st.push_back(t);
    sv.push_back(200 + lujan(t, 10, 3.7 + 0.3 * std::sin(t / 20)) + n(rng));
  }
  for (double lag : {0.0, 0.137, -0.45, 1.2}) {
    rt.clear();
    rv.clear();
    for (int k = 0; k < 10 * 120; ++k) {  // a 10 Hz belt in cm-like units with an offset
      const double t = k / 10.0 + 0.033;
      rt.push_back(t);
      rv.push_back(0.5 * (lujan(t - lag, 10, 3.7 + 0.3 * std::sin((t - lag) / 20))) + 3 + 0.1 * n(rng));
    }
    const TraceComparison c = compareTraces(st, sv, rt, rv);
    EXPECT_NEAR(c.lag_s, lag, 0.020) << lag;
    EXPECT_GT(c.pearson_r, 0.98) << lag;
  }
}

TEST(EngineGating, EndToEndGateTimingOnTheSimulator) {
  // Regular breathing (no variation) with known phase: the engine's pipeline and gating
  // stage run frame by frame; gate transitions are compared with the ideal ones computed
  // from the simulator's true abdominal displacement.
  SimulatedPatientConfig sc;
  sc.realtime = false;
  sc.breathing.irregular = false;
  sc.breathing.pattern = BreathingPattern::Abdominal;
  SimulatedPatientCamera cam(sc);
  SignalPipeline pipe;
  GatingStage gating;
  gating.setSettings({{"abdomen", GateConfig::window(GateMode::AmplitudePercent, 0, 40)}});
  std::vector<double> truth_v;
  const int frames = test::quick() ? 25 * 24 : 25 * 40;
  for (int k = 0; k < frames; ++k) truth_v.push_back(cam.truth(k).abdomen_mm);
  const double lo = *std::min_element(truth_v.begin(), truth_v.end());
  const double hi = *std::max_element(truth_v.begin(), truth_v.end());
  GateRun r;
  for (int k = 0; k < frames; ++k) {
    auto f = std::make_shared<const Frame>(cam.render(k));
    auto res = pipe.process(f);
    gating.process(*res, false, false);
    if (res->t_s < 14) continue;
    r.t.push_back(res->t_s);
    r.gate.push_back(res->beam.on);
    r.ideal.push_back(truth_v[k] <= lo + 0.4 * (hi - lo));
    ASSERT_EQ(res->beam.roi, "abdomen");
  }
  auto ideal = transitions(r.t, r.ideal), actual = transitions(r.t, r.gate);
  auto err = transitionErrors(ideal, actual);
  std::vector<double> open_err, close_err;
  for (size_t i = 0; i < ideal.size(); ++i) (ideal[i].opening ? open_err : close_err).push_back(err[i]);
  std::printf("  end to end (simulated SR4000, 25 fps, 0-40 %% window): duty %.3f (ideal %.3f); opening delay "
              "mean %+.0f ms sd %.0f ms; closing delay mean %+.0f ms sd %.0f ms (%zu transitions)\n",
              r.duty(), r.dutyIdeal(), 1e3 * meanOf(open_err), 1e3 * stddevOf(open_err), 1e3 * meanOf(close_err),
              1e3 * stddevOf(close_err), ideal.size());
  ASSERT_GE(ideal.size(), test::quick() ? 4u : 8u);
  EXPECT_LE(actual.size(), ideal.size() + 1);
  for (double e : err) EXPECT_LT(std::fabs(e), 0.1);  // AAPM TG-142: gate timing within 100 ms
  EXPECT_NEAR(r.duty(), r.dutyIdeal(), 0.05);
}

// The threaded engine closes the gate when frames stop (stall, unplug) and streams every
// decision on loopback TCP.
// Issue 17 §4 end to end on the simulated patient: gating on, the camera unplugged for 5 s
// while the patient switches to breathing 4x shallower (8 -> 2 mm at the abdomen), then
// replugged: the beam is back (settled, gating) within 10 s of the first new frame.
TEST(EngineGating, ReplugAfterShallowerBreathingSettlesWithinTenSeconds) {
  SimulatedPatientConfig sc;
  sc.realtime = true;
  sc.breathing.irregular = false;
  sc.breathing.period_s = 3.0;
  sc.breathing.amplitude_change_s = 13.0;  // while unplugged
  sc.breathing.amplitude_scale_after = 0.25;
  SimulatedPatientCamera cam(sc);
  Engine engine;
  engine.setGating({{"abdomen", GateConfig::window(GateMode::Amplitude, 0, 1000)}});  // open once settled
  ASSERT_TRUE(engine.start(&cam));
  {
    const auto w = test::waitForBeamOn(engine, 60);
    ASSERT_TRUE(w.ok) << w.why;
  }
  // Gating before the unplug (a condition, not an instant: under ASan a dropped frame holds the
  // beam for a frame now and then).
  {
    const auto w = test::waitForResult(engine, [](const EngineResult& r) { return r.t_s >= 11.0 && r.beam.on; }, 30);
    ASSERT_TRUE(w.ok) << w.why;
  }
  cam.setUnplugged(true);
  ASSERT_TRUE(test::waitFor([&] { auto r = engine.latest(); return r && r->frameless && r->beam.reason == GateReason::SourceLost; }, 10));
  ASSERT_TRUE(test::waitFor([&] { return engine.status().source.state == SourceState::Lost; }, 10));
  std::this_thread::sleep_for(std::chrono::seconds(5));  // the outage itself (sim time goes on)
  cam.setUnplugged(false);
  ASSERT_TRUE(test::waitFor([&] { auto r = engine.latest(); return r && !r->frameless && r->t_s > 15.0; }, 10));
  const double t_back = engine.latest()->t_s;
  {
    const auto w = test::waitForBeamOn(engine, 30);
    ASSERT_TRUE(w.ok) << w.why;
  }
  auto on = engine.latest();
  const RoiGating* g = on->gatingFor("abdomen");
  ASSERT_NE(g, nullptr);
  std::printf("  replugged at %.1f s (sim time): beam on again after %.1f s, abdomen amplitude %.2f mm\n", t_back,
              on->t_s - t_back, g->analysis.amplitude_mm);
  EXPECT_LE(on->t_s - t_back, 10.0);
  engine.stop();
}

// Issue 17 §6: moving an ROI changes its mean height (175 -> 186 mm here). The analysis of
// that ROI restarts on the new outline: no 11 mm "breath", no baseline-drift alarm from the
// edit, and it settles again with the true amplitude. An unchanged outline keeps its analysis.
TEST(GatingStage, AnRoiEditRestartsItsAnalysis) {
  GatingStage stage;
  stage.setSettings({{"abdomen", GateConfig::window(GateMode::Amplitude, 0, 1000)}});
  Roi a = Roi::rect("abdomen", 40, 90, 90, 50), moved = Roi::rect("abdomen", 40, 70, 90, 50);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.1);
  bool settled_before = false, restarted = false, alarm_after = false;
  double amp_end = NAN;
  for (int k = 0; k < 25 * 80; ++k) {
    const double t = k / 25.0;
    const bool after = t >= 40;
    EngineResult r;
    r.t_s = t;
    r.state = PipelineState::Tracking;
    r.rois = {after ? moved : a};
    RoiSample smp;
    smp.name = "abdomen";
    smp.m.valid = true;
    smp.m.observed = 1000;
    smp.m.height_mm = (after ? 186.0 : 175.0) + lujan(t, 10, 4) + noise(rng);
    r.samples = {smp};
    stage.process(r, false, false);
    const BreathingState& an = r.gating[0].analysis;
    if (t > 38 && t < 40) settled_before = settled_before || an.settled;
    if (after && t < 40.1 && !an.settled) restarted = true;
    if (after) alarm_after = alarm_after || an.baseline_alarm;
    amp_end = an.amplitude_mm;
  }
  EXPECT_TRUE(settled_before);
  EXPECT_TRUE(restarted);
  EXPECT_FALSE(alarm_after) << "the ROI edit raised the baseline-drift alarm";
  EXPECT_NEAR(amp_end, 10.0, 1.0);
}

// Issue 16 §2: the stall timeout is 2 measured frame intervals (at least 50 ms), so the hold
// comes within max(2.5 periods, 60 ms) of the last frame.
TEST(StallWatch, TimeoutFollowsTheMeasuredFrameInterval) {
  StallWatch w;
  EXPECT_DOUBLE_EQ(w.timeoutS(), StallWatch::kUnknownS);  // nothing known
  w.setNominalFps(25);
  EXPECT_NEAR(w.timeoutS(), 0.080, 1e-12);  // the nominal period until 5 intervals are measured
  double t = 100;
  for (int k = 0; k < 40; ++k) w.arrived(t += 0.1);  // the camera runs at 10 fps, not 25
  EXPECT_NEAR(w.intervalS(), 0.1, 1e-9);
  EXPECT_NEAR(w.timeoutS(), 0.2, 1e-9);
  EXPECT_NEAR(w.deadlineS(), t + 0.2, 1e-9);
  // A burst (frames at once) and one late frame do not move the median.
  for (int k = 0; k < 6; ++k) w.arrived(t += 0.0001);
  w.arrived(t += 0.35);
  EXPECT_NEAR(w.timeoutS(), 0.2, 1e-9);
  // A fast camera: the floor.
  StallWatch fast;
  for (int k = 0; k < 40; ++k) fast.arrived(k / 120.0);
  EXPECT_DOUBLE_EQ(fast.timeoutS(), StallWatch::kFloorS);
  // An explicit timeout wins (the bench's baseline: the former fixed 250 ms).
  fast.setOverride(0.25);
  EXPECT_DOUBLE_EQ(fast.timeoutS(), 0.25);
  fast.setOverride(0);
  EXPECT_DOUBLE_EQ(fast.timeoutS(), StallWatch::kFloorS);
}

TEST(Gate, ClockJumpClosesAndRestartsTheAnalysis) {
  GatingChannel ch(GateConfig::window(GateMode::Amplitude, 150, 250));
  GateDecision d;
  double t = 0;
  auto feed = [&](double until, double offset) {
    for (; t < until; t += 0.04) {
      GateInput in;
      in.t_s = t + offset;
      in.value_mm = 200 + lujan(t, 10, 4);
      in.roi_points = 500;
      d = ch.update(in);
    }
  };
  feed(30, 0);
  ASSERT_TRUE(d.open);
  ASSERT_TRUE(ch.analysis().settled);
  GateInput in;
  in.t_s = t - 5;  // the camera's clock stepped back 5 s
  in.value_mm = 200 + lujan(t, 10, 4);
  in.roi_points = 500;
  in.clock_jump = true;
  d = ch.update(in);
  EXPECT_FALSE(d.open);
  EXPECT_EQ(d.reason, GateReason::ClockJump);
  EXPECT_STREQ(toString(GateReason::ClockJump), "clock-jump");
  EXPECT_TRUE(isFailSafe(GateReason::ClockJump));
  EXPECT_FALSE(ch.analysis().settled) << "the analysis must start again on the new time base";
  t += 0.04;
  feed(t + 30, -5);  // settles again on the new time base, and the beam comes back
  EXPECT_TRUE(ch.analysis().settled);
  EXPECT_TRUE(d.open) << toString(d.reason);
  // The analyzer alone: a time earlier than the last sample restarts it as a gap does.
  BreathingAnalyzer an;
  for (double u = 0; u < 30; u += 0.04) an.update(u, 200 + lujan(u, 10, 4));
  ASSERT_TRUE(an.state().settled);
  an.update(10, 200);
  EXPECT_FALSE(an.state().settled);
}

// Issue 16 §1-2: every injected fault closes the gate with its reason: the stall, unplug and
// burst within the stall timeout of the last frame (80 ms at 25 fps; max(2.5 periods, 60 ms) =
// 100 ms is the target), the others in the frame that shows them.
TEST(EngineGating, InjectedFaultsHoldTheBeamWithTheirReason) {
  SimulatedPatientConfig sc;
  sc.realtime = true;
  sc.fps = 25;
  sc.breathing.irregular = false;
  sc.breathing.period_s = 2.5;
  SimulatedPatientCamera cam(sc);
  auto spec = [](const char* text) {
    FaultSpec f;
    std::string why;
    EXPECT_TRUE(parseFaultSpec(text, &f, &why)) << why;
    return f;
  };
  // In the sanitizer builds the simulator runs at a few fps on a loaded machine (ASan 8 fps beside
  // core_tests, TSan 2-6): the same faults, longer and further apart, so that each spans several
  // frames, and no bounds in ms. The CI run of stop 25 (ASan, 0.3 s of NaN = 2 frames there): both
  // NaN frames came with a load-caused drop, so the gate held for "frame-dropped" (its reason of
  // higher priority) and never showed the NaN's own. The hold times are the plain build's, and
  // make bench's (bench_faults, p99 per kind).
  const bool timed = test::timingChecks() && !test::quick();
  FaultInjectingSource src(cam, timed ? std::vector<FaultSpec>{spec("stall@8:0.4"), spec("nan@9.5:0.3"), spec("drop@11:3"),
                                                               spec("clock-jump@12.5:1.5"), spec("clock-jump@14:-3"),
                                                               spec("burst@15.5:6"), spec("unplug@17:0.6")}
                                      : std::vector<FaultSpec>{spec("stall@8:2"), spec("nan@12:1.5"), spec("drop@16:3"),
                                                               spec("clock-jump@20:1.5"), spec("clock-jump@24:-3"),
                                                               spec("burst@28:4"), spec("unplug@34:3")});
  Engine engine;
  engine.setGating({{"abdomen", GateConfig::window(GateMode::Amplitude, 0, 1000)}});
  auto probe = std::make_shared<FaultHoldProbe>();
  engine.addGateOutput(probe);
  ASSERT_TRUE(engine.start(&src));
  ASSERT_TRUE(test::waitFor([&] { return src.events().size() == 7 && engine.status().source.state == SourceState::Streaming; }, 90));
  std::this_thread::sleep_for(std::chrono::milliseconds(timed ? 1500 : 6000));
  const double timeout_ms = engine.status().stall_timeout_ms;
  engine.stop();
  // 2 measured intervals: 80 ms when the simulator keeps its 25 fps (alone: 79-81 ms; make bench
  // has the figures); on a loaded machine under ASan it renders slower and the timeout follows.
  EXPECT_GE(timeout_ms, StallWatch::kFloorS * 1e3 - 1e-9);
  const auto results = probe->results(src.events());
  ASSERT_EQ(results.size(), 7u);
  for (const auto& r : results) {
    const FaultKind k = r.event.spec.kind;
    SCOPED_TRACE(toString(k));
    EXPECT_TRUE(r.held);
    const bool waits = k == FaultKind::Stall || k == FaultKind::Unplug || k == FaultKind::Burst;
    // Within the stall timeout of the last frame, or within about one frame period (half the
    // timeout) of the frame showing it; 40 ms above each for the scheduling of a loaded test
    // machine (make bench: p99).
    const double interval_ms = timeout_ms / 2;
    if (timed) {
      EXPECT_LT(r.hold_ms, (waits ? timeout_ms : interval_ms) + 40);
    }
    std::printf("  %-10s -> %s after %.1f ms\n", toString(k), toString(r.reason), r.hold_ms);
  }
  EXPECT_EQ(results[0].reason, GateReason::SourceStalled);
  EXPECT_EQ(results[2].reason, GateReason::FrameDropped);
  EXPECT_EQ(results[3].reason, GateReason::ClockJump);
  EXPECT_EQ(results[4].reason, GateReason::ClockJump);
  EXPECT_EQ(results[6].reason, GateReason::SourceLost);
  // Bad specifications are refused with the reason.
  FaultSpec f;
  std::string why;
  EXPECT_FALSE(parseFaultSpec("stall", &f, &why));
  EXPECT_FALSE(parseFaultSpec("melt@3", &f, &why));
  EXPECT_FALSE(parseFaultSpec("drop@3:2.5", &f, &why));
  EXPECT_NE(why.find("whole number"), std::string::npos) << why;
  EXPECT_FALSE(parseFaultSpec("stall@-1", &f, &why));
  EXPECT_FALSE(parseFaultSpec("clock-jump@1:0", &f, &why));
  EXPECT_TRUE(parseFaultSpec("burst@2", &f, &why));
  EXPECT_EQ(f.amount, 6);
}

TEST(EngineGating, StallAndLossCloseTheBeamAndTheStreamSaysSo) {
  SimulatedPatientConfig sc;
  sc.realtime = true;
  sc.breathing.irregular = false;
  sc.breathing.period_s = 2.5;
  SimulatedPatientCamera cam(sc);
  Engine engine;
  GateConfig g = GateConfig::window(GateMode::Amplitude, 0, 1000);  // any height: open once settled
  engine.setGating({{"abdomen", g}});
  auto stream = std::make_shared<TcpGateStream>(0);
  engine.addGateOutput(stream);
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(stream->port()));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_TRUE(test::waitFor([&] { return stream->clients() == 1; }, 5));
  ASSERT_TRUE(engine.start(&cam));
  {
    const auto w = test::waitForBeamOn(engine, 60);
    ASSERT_TRUE(w.ok) << w.why;
  }
  auto on = engine.latest();
  EXPECT_EQ(on->beam.reason, GateReason::Open);
  EXPECT_TRUE(std::isfinite(on->gate_latency_ms));
  const double timeout_s = engine.status().stall_timeout_ms / 1e3;  // 80 ms at 25 fps
  cam.setUnplugged(true);
  const double t_unplug = steadyNowS();
  ASSERT_TRUE(test::waitFor([&] { auto r = engine.latest(); return r && !r->beam.on; }, 5));
  const double closed_after = steadyNowS() - t_unplug;
  auto off = engine.latest();
  // Either a frame still queued when the source went Lost (closed on that frame), or the
  // engine's frameless stall decision; then the frameless decisions keep coming.
  EXPECT_TRUE(off->beam.reason == GateReason::SourceStalled || off->beam.reason == GateReason::SourceLost)
      << toString(off->beam.reason);
  std::printf("  unplugged: beam off after %.0f ms (%s)\n", 1e3 * closed_after, toString(off->beam.reason));
  // The stall timeout follows the frame interval (80 ms at 25 fps; it was a fixed 250 ms).
  if (test::timingChecks()) {
    EXPECT_LT(closed_after, 1.5 * timeout_s + 0.080);  // timeout + the last frame's period + margin
  }
  ASSERT_TRUE(test::waitFor([&] { auto r = engine.latest(); return r->frameless && r->beam.reason == GateReason::SourceLost; }, 5));
  // The frameless decisions keep the stream going (10 per second) while the camera is lost.
  ASSERT_TRUE(test::waitFor([&] { return stream->linesSent() > 50; }, 20));
  engine.stop();
  // The stream: a header, then lines "t,roi,value,phase,gate,reason" with open and closed.
  std::string text;
  char buf[4096];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 200) <= 0) break;
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n <= 0) break;
    text.append(buf, n);
  }
  ::close(fd);
  EXPECT_EQ(text.rfind(gateLineHeader(), 0), 0u);
  EXPECT_NE(text.find(",abdomen,"), std::string::npos);
  EXPECT_NE(text.find(",1,open\n"), std::string::npos);
  EXPECT_NE(text.find(",0,source-lost\n"), std::string::npos);
  if (test::timingChecks()) {  // (at TSan's few fps the analysis may settle while frames count as dropped)
    EXPECT_NE(text.find(",0,not-settled\n"), std::string::npos);
  }
  EXPECT_GT(stream->linesSent(), 50u);
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

TEST(Horn, RecoversARigidTransformAndRejectsDegenerateSets) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(0.1, -0.05, 0.2);
  std::vector<Eigen::Vector3d> a = {{0, 0, 1}, {0.1, 0, 1}, {0, 0.1, 1.02}, {0.05, 0.07, 0.95}}, b;
  for (auto& p : a) b.push_back(R * p + t);
  double fre = 1;
  RigidTransform T = hornRigid(a, b, &fre);
  EXPECT_LT((T.R - R).norm(), 1e-9);
  EXPECT_LT((T.t - t).norm(), 1e-9);
  EXPECT_LT(fre, 1e-9);
  EXPECT_NEAR(T.R.determinant(), 1.0, 1e-12);  // a rotation, never a reflection
  // Planar points mirrored: the reflection fix still returns a proper rotation.
  std::vector<Eigen::Vector3d> m;
  for (auto& p : a) m.push_back(Eigen::Vector3d(-p.x(), p.y(), p.z()));
  EXPECT_NEAR(hornRigid(a, m).R.determinant(), 1.0, 1e-12);
  EXPECT_THROW(hornRigid({a[0], a[1]}, {b[0], b[1]}), RegistrationError);
  EXPECT_THROW(hornRigid({{0, 0, 1}, {0.1, 0, 1}, {0.2, 0, 1}}, {{0, 0, 1}, {0.1, 0, 1}, {0.2, 0, 1}}), RegistrationError);
  EXPECT_THROW(hornRigid(a, {b[0], b[1], b[2]}), RegistrationError);
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

TEST(GateLog, LogsEveryTransitionWithItsReasonOnce) {
  const std::string dir = test::freshDir("gatelog");
  std::FILE* mem = std::tmpfile();
  {
    GateTransitionLog log(mem, dir + "/gate_log.csv");
    GateSample s;
    s.roi = "abdomen";
    for (int k = 0; k < 10; ++k) {
      s.t_s = k * 0.04;
      s.beam_on = k >= 3 && k < 7;
      s.reason = k < 3 ? GateReason::NotSettled : k < 7 ? GateReason::Open : GateReason::SourceStalled;
      log.publish(s);
    }
    EXPECT_EQ(log.transitions(), 3u);
  }
  std::string text, err;
  ASSERT_TRUE(readWholeFile(dir + "/gate_log.csv", text, &err));
  EXPECT_EQ(text, "t_s,beam,reason,roi\n0.000000,0,not-settled,abdomen\n0.120000,1,open,abdomen\n"
                  "0.280000,0,source-stalled,abdomen\n");
  std::rewind(mem);
  char buf[512] = {};
  const size_t n = std::fread(buf, 1, sizeof buf - 1, mem);
  std::fclose(mem);
  EXPECT_NE(std::string(buf, n).find("beam HOLD (camera stalled (no frames))"), std::string::npos);
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// NICP on a synthetic organized pair (core only): a smooth bump registered onto a plane grid
// with known displacement; progress is reported and a cancel request is honoured.
Frame gridSurface(double bump_mm, double shift_mm) {
  Frame f(60, 50);
  for (int v = 0; v < f.height; ++v)
    for (int u = 0; u < f.width; ++u) {
      const double x = (u - 30) * 0.005, y = (v - 25) * 0.005;
      const double z = 1.0 - 1e-3 * bump_mm * std::exp(-(x * x + y * y) / (2 * 0.05 * 0.05));
      f.at(u, v) = Point3f{static_cast<float>(x + 1e-3 * shift_mm), static_cast<float>(y), static_cast<float>(z)};
    }
  return f;
}

TEST(Nicp, RegistersASyntheticBumpReportsProgressAndCancels) {
  const Frame src = gridSurface(0, 0), tgt = gridSurface(8, 0);  // same sampling: vertex distances are exact
  NicpParams p;
  int calls = 0;
  double last = 0;
  NicpResult r = registerNonRigid(src, tgt, {}, {}, p, nullptr, [&](const NicpProgress& pr) {
    ++calls;
    EXPECT_GE(pr.fraction, last);
    last = pr.fraction;
  });
  EXPECT_GT(calls, 0);
  EXPECT_NEAR(last, 1.0, 1e-9);
  EXPECT_FALSE(r.cancelled);
  EXPECT_EQ(r.registered.width, 60);
  // The registered surface lies on the target: the distance map shrinks to a fraction of the
  // unregistered one (a flat patch is also the case that needs the damping term).
  const NicpMetrics before = evaluateRegistration(src, tgt, {}, {}, src, nullptr);
  std::printf("  synthetic 8 mm bump: distance mean %.2f mm before, %.2f mm after\n", before.distance_mean_mm,
              r.metrics.distance_mean_mm);
  EXPECT_LT(r.metrics.distance_mean_mm, 1.0) << r.correspondences << " correspondences";
  EXPECT_LT(r.metrics.distance_mean_mm, before.distance_mean_mm / 2);
  // The per-pixel distance map behind those figures: its mean is the reported mean, NaN
  // exactly where the registered frame has no point.
  for (const NicpMetrics* m : {&before, static_cast<const NicpMetrics*>(&r.metrics)}) {
    ASSERT_EQ(m->distance_map_mm.size(), r.registered.size());
    double sum = 0;
    size_t n = 0;
    const Frame& reg = m == &before ? src : r.registered;
    for (size_t i = 0; i < reg.size(); ++i) {
      EXPECT_EQ(std::isfinite(m->distance_map_mm[i]), reg.points[i].valid()) << i;
      if (std::isfinite(m->distance_map_mm[i])) {
        sum += m->distance_map_mm[i];
        ++n;
      }
    }
    EXPECT_EQ(n, m->points);
    EXPECT_NEAR(sum / n, m->distance_mean_mm, 1e-4);
  }
  EXPECT_GT(before.distance_map_mm[25 * 60 + 30], 3.0f);  // the bump (8 mm) was under the centre
  std::atomic<bool> cancel{true};
  NicpResult c = registerNonRigid(src, tgt, {}, {}, p, nullptr, {}, &cancel);
  EXPECT_TRUE(c.cancelled);
  EXPECT_EQ(c.iterations, 0);
  // Degenerate inputs.
  EXPECT_THROW(registerNonRigid(Frame(10, 10), tgt, {}, {}, p), RegistrationError);
  NicpParams m = p;
  m.correspondence = Correspondence::DynamicMarkers;
  EXPECT_THROW(registerNonRigid(src, tgt, {}, {}, m), RegistrationError);
}

}  // namespace
}  // namespace tofgate
