// Breathing analysis (issue 6; seed paper 001): the online analyzer on known and on real
// breathing (RPM export, extmarker traces), its re-learning after an unplug, 4D-CT phase
// binning and lag recovery between two traces.
#include <cstdio>
#include <random>

#include "breathing_waveforms.h"
#include "test_util.h"
#include "tofgate/respiratory_trace.h"
#include "tofgate/signal/binning.h"
#include "tofgate/signal/breathing_analyzer.h"
#include "tofgate/signal/trace_compare.h"
#include "tofgate/stats.h"
#include "tofgate/vxp.h"

namespace tofgate {
namespace {

using test::kPi;
using test::lujan;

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
    if (s.event == BreathEvent::EndInhale) ei_err.push_back(s.event_t_s - (T * std::floor(s.event_t_s / T) + T / 2));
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
    if (getenv("TOFGATE_DEBUG_GATE") && f.samples[i].mark != "")
      std::printf("mark %s at %.2f\n", f.samples[i].mark.c_str(), t[i]);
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
  auto absOf = [](std::vector<double> v) {
    for (auto& x : v) x = std::fabs(x);
    return v;
  };
  std::printf(
      "  RPM export: %zu P marks. Detected end-inhale - P: mean %+.0f ms, |e| p95 %.0f ms (%zu unmatched)."
      " Our phase = pi - P: mean %+.0f ms, |e| mean %.0f ms, p95 %.0f ms (%zu unmatched)."
      " Phase vs the file's phase column: |e| mean %.3f rad, p95 %.3f rad over %zu of %zu samples\n",
      p_marks.size(), 1e3 * meanOf(ei_err), 1e3 * percentileOf(absOf(ei_err), 0.95), missed_ei, 1e3 * meanOf(pi_err),
      1e3 * meanOf(absOf(pi_err)), 1e3 * percentileOf(absOf(pi_err), 0.95), missed_pi, meanOf(ph_err),
      percentileOf(ph_err, 0.95), ph_err.size(), t.size());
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

}  // namespace
}  // namespace tofgate
