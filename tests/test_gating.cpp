// Gating (issue 6, issue 16 §2): every gating mode against its ideal gate, the duty cycle,
// the settings JSON, every fail-safe cause, hysteresis against chatter, a clock jump, the
// gating stage on an ROI edit, the stall timeout and the transition log.
#include <cstdio>
#include <functional>
#include <random>

#include "breathing_waveforms.h"
#include "test_util.h"
#include "tofgate/engine/pipeline.h"
#include "tofgate/engine/stall_watch.h"
#include "tofgate/fs_util.h"
#include "tofgate/gating/gate.h"
#include "tofgate/gating/gate_json.h"
#include "tofgate/gating/gate_log.h"
#include "tofgate/gating/gate_output.h"
#include "tofgate/gating/gating_stage.h"
#include "tofgate/signal/roi.h"
#include "tofgate/stats.h"

namespace tofgate {
namespace {

using test::GateRun;
using test::kPi;
using test::lujan;
using test::Lujan;
using test::transitionErrors;
using test::transitions;

// Runs a channel on a noisy waveform from t_from (after settling) and compares with the ideal.
GateRun runGate(const GateConfig& cfg, const std::function<double(double)>& truth,
                const std::function<bool(double)>& ideal, double seconds, double noise_mm = 0.1, double fps = 25) {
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

TEST(Gate, AmplitudeWindowMatchesIdeal) {
  Lujan w;
  auto truth = [&](double t) { return w.base + lujan(t, w.A, w.T); };
  // Exhale gating: 0..3 mm above the end-exhale level.
  GateRun r = runGate(
      GateConfig::window(GateMode::Amplitude, 179.0, 183.0), truth,
      [&](double t) {
        const double v = truth(t);
        return v >= 179 && v <= 183;
      },
      80);
  expectGateMatches(r, 0.12, "amplitude 179..183 mm");
}

TEST(Gate, AmplitudePercentWindowMatchesIdeal) {
  Lujan w;
  auto truth = [&](double t) { return w.base + lujan(t, w.A, w.T); };
  GateRun r = runGate(
      GateConfig::window(GateMode::AmplitudePercent, 0, 30), truth,
      [&](double t) { return lujan(t, w.A, w.T) <= 0.3 * w.A; }, 80);
  expectGateMatches(r, 0.12, "amplitude 0..30 %");
  // The percent window follows the patient: the same gate on a signal 20 mm higher.
  GateRun s = runGate(
      GateConfig::window(GateMode::AmplitudePercent, 0, 30), [&](double t) { return truth(t) + 20; },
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
  const double duty_before = double(open_before) / samples_before,
               duty_drifted = double(open_drifted) / samples_drifted;
  std::printf("  amplitude-baseline -1..+3 mm: duty %.2f before, %.2f after a 5 mm drift (%d mismatches)\n",
              duty_before, duty_drifted, mismatches);
  EXPECT_GT(duty_before, 0.3);
  EXPECT_EQ(mismatches, 0);
  EXPECT_LT(duty_drifted, 0.02);  // the drifted exhale (185 mm) is out of the window: beam held
}

TEST(Gate, PhaseWindowMatchesIdeal) {
  Lujan w;
  auto truth = [&](double t) { return w.base + lujan(t, w.A, w.T); };
  // Late exhale through end-exhale, wrapping through 0: 5.0 rad .. 0.8 rad.
  GateRun r = runGate(
      GateConfig::window(GateMode::Phase, 5.0, 0.8), truth,
      [&](double t) {
        const double p = w.phase(t);
        return p >= 5.0 || p <= 0.8;
      },
      80);
  expectGateMatches(r, 0.15, "phase 5.0..0.8 rad");
  GateRun m = runGate(
      GateConfig::window(GateMode::Phase, 2.0, 4.0), truth,
      [&](double t) {
        const double p = w.phase(t);
        return p >= 2.0 && p <= 4.0;
      },
      80);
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
  EXPECT_NEAR(first_open, 30.0, 0.25);  // opens once inside the window (dwell 0.2 s)
  EXPECT_NEAR(last_open, 40.0, 0.1);    // the 10 s hold timer closes it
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
  for (const char* bad :
       {R"([1, 2])", R"({"abdomen": {"low": 0}})", R"({"abdomen": {"mode": "amplitude", "low": "x"}})",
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
  std::printf("  transitions in 60 s at the window edge: %d without, %d with hysteresis 0.5 mm + dwell 0.5 s\n", plain,
              damped);
  EXPECT_GT(plain, 200);
  EXPECT_LT(damped, plain / 5);
  EXPECT_GE(min_closed, 0.5 - 1e-9);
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
  EXPECT_EQ(text,
            "t_s,beam,reason,roi\n0.000000,0,not-settled,abdomen\n0.120000,1,open,abdomen\n"
            "0.280000,0,source-stalled,abdomen\n");
  std::rewind(mem);
  char buf[512] = {};
  const size_t n = std::fread(buf, 1, sizeof buf - 1, mem);
  std::fclose(mem);
  EXPECT_NE(std::string(buf, n).find("beam HOLD (camera stalled (no frames))"), std::string::npos);
}

}  // namespace
}  // namespace tofgate
