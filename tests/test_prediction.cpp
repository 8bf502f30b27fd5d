// Respiratory motion prediction (core/signal/prediction.h): causality, accuracy on the real
// ExtMarker sequences on the published protocol (first minute to train, the rest to test),
// irregular sampling, gaps and parameter checks; the gate on the predicted signal
// (GateConfig::predict: latency compensation, the confidence rule, settings, stream line).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "test_util.h"
#include "tofgate/devices/breathing_model.h"
#include "tofgate/gating/gate.h"
#include "tofgate/gating/gate_json.h"
#include "tofgate/gating/gate_output.h"
#include "tofgate/respiratory_trace.h"
#include "tofgate/signal/prediction.h"
#include "tofgate/stats.h"

namespace tofgate {
namespace {

/// Sequence k (0..8) of the protocol (respiratory_trace.h), or empty without the data.
std::vector<std::vector<double>> extmarkerSequence(int k) {
  static const auto seqs = [] {
    try {
      return extmarkerProtocolSequences(test::dataDir() + "/extmarker");
    } catch (const TraceError&) {
      return std::vector<std::vector<std::vector<double>>>{};
    }
  }();
  return seqs.empty() ? std::vector<std::vector<double>>{} : seqs[static_cast<size_t>(k)];
}

/// The protocol's figure (respiratory_trace.h): the RMS 3-D error per marker over the test part.
double protocolRms(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& pred, int h_steps,
                   size_t* missing = nullptr) {
  const ExtmarkerProtocolError e = extmarkerProtocolError(x, pred, h_steps);
  if (missing) *missing = e.missing;
  return e.rms_mm;
}

std::vector<std::vector<double>> run(const std::vector<std::vector<double>>& x, PredictionMethod m, double h_s,
                                     PredictionMethod* chosen = nullptr) {
  PredictionParams p;
  p.method = m;
  p.horizon_s = h_s;
  return predictSeries(extmarkerProtocolTimes(x.size()), x, static_cast<int>(x.front().size()), p, chosen);
}

TEST(Prediction, MethodNamesRoundTrip) {
  for (PredictionMethod m :
       {PredictionMethod::Hold, PredictionMethod::Lms, PredictionMethod::Rls, PredictionMethod::Knn,
        PredictionMethod::Ensemble, PredictionMethod::Offline, PredictionMethod::Auto}) {
    PredictionMethod back = PredictionMethod::Hold;
    ASSERT_TRUE(parsePredictionMethod(toString(m), &back)) << toString(m);
    EXPECT_EQ(back, m);
  }
  PredictionMethod untouched = PredictionMethod::Rls;
  EXPECT_FALSE(parsePredictionMethod("rnn", &untouched));
  EXPECT_EQ(untouched, PredictionMethod::Rls);
}

TEST(Prediction, BadParametersAreRefusedByName) {
  auto refused = [](PredictionParams p, const char* what) {
    try {
      MotionPredictor m(1, p);
      ADD_FAILURE() << what << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  PredictionParams p;
  p.horizon_s = 0;
  refused(p, "horizon_s");
  p = {};
  p.horizon_s = NAN;
  refused(p, "horizon_s");
  p = {};
  p.grid_s = 0;
  refused(p, "grid_s");
  p = {};
  p.rls_lambda = 1.5;
  refused(p, "rls_lambda");
  EXPECT_THROW(MotionPredictor(0, PredictionParams{}), std::invalid_argument);
}

// Causal: cutting the future off leaves every earlier prediction unchanged (bitwise), for
// every method, on a real sequence.
TEST(Prediction, CuttingTheFutureOffChangesNoEarlierPrediction) {
  auto x = extmarkerSequence(6);  // the shortest sequence (72 s)
  if (x.empty()) GTEST_SKIP() << "ExtMarker data not found";
  const size_t cut = 650;
  const std::vector<std::vector<double>> head(x.begin(), x.begin() + cut);
  for (PredictionMethod m : {PredictionMethod::Lms, PredictionMethod::Rls, PredictionMethod::Knn,
                             PredictionMethod::Ensemble, PredictionMethod::Offline, PredictionMethod::Auto}) {
    const auto full = run(x, m, 0.5);
    const auto part = run(head, m, 0.5);
    size_t made = 0;
    for (size_t i = 0; i < cut; ++i)
      for (size_t c = 0; c < 9; ++c) {
        if (std::isnan(full[i][c])) {
          EXPECT_TRUE(std::isnan(part[i][c])) << toString(m) << " row " << i;
          continue;
        }
        ++made;
        ASSERT_EQ(full[i][c], part[i][c]) << toString(m) << " row " << i << " column " << c;
      }
    EXPECT_GT(made, 9u * 40) << toString(m) << " made almost no predictions";
  }
}

// Accuracy on the published protocol for three sequences: the prediction beats the last value
// held by a wide margin at every horizon, and the online methods beat the offline linear
// regression fitted on the first minute at the short horizons (Pohl et al. 2022 found offline
// regression best there).
TEST(Prediction, BeatsHoldAndOfflineRegressionOnRealSequences) {
  if (extmarkerSequence(0).empty()) GTEST_SKIP() << "ExtMarker data not found";
  const std::vector<int> seqs = {0, 3, 8};  // also in quick mode: ~4 s under ASan
  for (int h : {1, 3, 10}) {
    double sum_best = 0, sum_hold = 0;
    for (int k : seqs) {
      const auto x = extmarkerSequence(k);
      const double hold = protocolRms(x, run(x, PredictionMethod::Hold, 0.1 * h), h);
      PredictionMethod chosen = PredictionMethod::Auto;
      size_t missing = 0;
      const double best = protocolRms(x, run(x, PredictionMethod::Auto, 0.1 * h, &chosen), h, &missing);
      EXPECT_EQ(missing, 0u) << "auto gave no prediction for part of the test period";
      EXPECT_NE(chosen, PredictionMethod::Auto);
      EXPECT_NE(chosen, PredictionMethod::Hold);
      std::printf("sequence %d horizon %.1f s: %s %.3f mm, hold %.3f mm\n", k + 1, 0.1 * h, toString(chosen), best,
                  hold);
      EXPECT_LT(best, 0.9 * hold) << "sequence " << k + 1 << " horizon " << 0.1 * h << " s";
      if (h <= 3) {
        const double offline = protocolRms(x, run(x, PredictionMethod::Offline, 0.1 * h), h);
        EXPECT_LT(best, offline) << "sequence " << k + 1 << " horizon " << 0.1 * h << " s";
      }
      sum_best += best;
      sum_hold += hold;
    }
    EXPECT_LT(sum_best, 0.8 * sum_hold) << "horizon " << 0.1 * h << " s, over the sequences";
  }
}

// Irregular sampling (jittered ToF frames at ~25 fps) of a breathing-like signal with a slow
// change of rate: the prediction 0.3 s ahead is far better than holding the last value.
TEST(Prediction, IrregularSamplingOfOneChannel) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> jitter(0.025, 0.055);
  std::normal_distribution<double> noise(0, 0.05);
  auto truth = [](double t) {
    const double phase = 2 * M_PI * (t / 4.0 + 0.002 * t * t / 4.0);
    return 5.0 * std::pow(0.5 - 0.5 * std::cos(phase), 1.5);
  };
  PredictionParams p;
  p.method = PredictionMethod::Rls;
  p.horizon_s = 0.3;
  MotionPredictor pred(1, p);
  PredictionParams ph = p;
  ph.method = PredictionMethod::Hold;
  MotionPredictor hold(1, ph);
  double sse = 0, sse_hold = 0;
  int n = 0;
  for (double t = 0; t < 120; t += jitter(rng)) {
    const double v = truth(t) + noise(rng);
    pred.add(t, &v);
    hold.add(t, &v);
    double out = NAN, out_hold = NAN;
    if (!pred.predict(&out) || !hold.predict(&out_hold) || t < 60) continue;
    sse += std::pow(out - truth(t + 0.3), 2);
    sse_hold += std::pow(out_hold - truth(t + 0.3), 2);
    ++n;
  }
  ASSERT_GT(n, 1000);
  EXPECT_LT(std::sqrt(sse / n), 0.3 * std::sqrt(sse_hold / n));
  EXPECT_LT(pred.recentRmsError(), 0.3 * std::sqrt(sse_hold / n));
}

// A gap longer than max_gap_s restarts the history: no prediction right after it, then
// predictions again once the regressor's history has refilled; NaN samples are skipped.
TEST(Prediction, GapsRestartTheHistoryAndNaNIsSkipped) {
  PredictionParams p;
  p.method = PredictionMethod::Rls;
  p.horizon_s = 0.2;
  MotionPredictor pred(1, p);
  auto wave = [](double t) { return 4 * std::sin(2 * M_PI * t / 4); };
  for (double t = 0; t < 30; t += 0.1) {
    const double v = wave(t);
    pred.add(t, &v);
  }
  double out = NAN;
  ASSERT_TRUE(pred.predict(&out));
  EXPECT_NEAR(out, wave(29.9 + 0.2), 0.2);
  const double nan = NAN;
  pred.add(30.0, &nan);  // skipped: still the prediction from 29.9
  double again = NAN;
  EXPECT_TRUE(pred.predict(&again));
  EXPECT_EQ(again, out);
  const double after = wave(33);
  pred.add(33.0, &after);  // 3.1 s after the last sample: a new segment
  EXPECT_FALSE(pred.predict(&out));
  EXPECT_TRUE(std::isnan(out));
  double t = 33.1;
  for (; t < 45 && !pred.ready(); t += 0.1) {
    const double v = wave(t);
    pred.add(t, &v);
  }
  EXPECT_TRUE(pred.ready());
  EXPECT_LT(t, 38.0) << "the history should refill within the regressor's span";
  ASSERT_TRUE(pred.predict(&out));
  EXPECT_NEAR(out, wave(t - 0.1 + 0.2), 0.3) << "the learnt weights are kept across the gap";
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

/// The simulated patient's abdomen (the workstation's BreathingModel, with its variation,
/// drift, coughs and breath holds) at 25 fps with 0.1 mm noise; gated by an exhale window
/// (amplitude, up to `top`) with the decision reaching the beam `latency_s` later. Returns the
/// beam-on time while the true signal is outside the window, after the first 60 s.
struct LatencyRun {
  double outside_s = 0, on_s = 0, scored_s = 0;
  unsigned long on_prediction = 0, unreliable = 0, decisions = 0;
};
LatencyRun gateWithLatency(std::uint64_t seed, bool predict, double latency_s, double max_error_mm = 1.0) {
  BreathingConfig bc;
  bc.seed = seed;
  bc.pattern = BreathingPattern::Abdominal;
  const BreathingModel model(bc);
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::normal_distribution<double> noise(0, 0.1);
  const double fps = 25, dt = 1 / fps, duration = test::quick() ? 150 : 240;
  // The window: the lower 30 % of the first minute's range.
  std::vector<double> head;
  for (double t = 0; t < 60; t += dt) head.push_back(model.at(t).abdomen_mm);
  const double lo = percentileOf(head, 0.05), hi = percentileOf(head, 0.95);
  GateConfig cfg = GateConfig::window(GateMode::Amplitude, lo - 100, lo + 0.3 * (hi - lo));
  cfg.predict = predict;
  cfg.predict_max_error_mm = max_error_mm;
  GatingChannel ch(cfg, BreathingAnalyzerParams{}, latency_s);
  LatencyRun r;
  for (double t = 0; t < duration; t += dt) {
    GateInput in;
    in.t_s = t;
    in.value_mm = model.at(t).abdomen_mm + noise(rng);
    const GateDecision d = ch.update(in);
    if (t < 60) continue;
    ++r.decisions;
    r.on_prediction += d.on_prediction;
    r.unreliable += d.reason == GateReason::PredictionUnreliable;
    const bool outside_then = model.at(t + latency_s).abdomen_mm > cfg.high;  // when the beam acts
    r.outside_s += (d.open && outside_then) * dt;
    r.on_s += d.open * dt;
    r.scored_s += dt;
  }
  return r;
}

// Latency compensation in the gate itself (hysteresis, dwell and the fail-safe checks as
// live): at 150 ms latency the beam-on time outside the window is at least halved, the duty
// cycle stays, over 10 seeds.
TEST(PredictedGating, HalvesTheBeamOnTimeOutsideTheWindowAt150ms) {
  double measured = 0, predicted = 0, on_m = 0, on_p = 0;
  const int seeds = test::quick() ? 3 : 10;
  for (int seed = 1; seed <= seeds; ++seed) {
    const LatencyRun m = gateWithLatency(static_cast<std::uint64_t>(seed), false, 0.15);
    const LatencyRun p = gateWithLatency(static_cast<std::uint64_t>(seed), true, 0.15);
    EXPECT_EQ(m.on_prediction, 0u);
    EXPECT_GT(p.on_prediction, p.decisions * 8 / 10) << "seed " << seed << ": the prediction was not trusted";
    EXPECT_LT(p.outside_s, 0.7 * m.outside_s) << "seed " << seed;
    measured += m.outside_s;
    predicted += p.outside_s;
    on_m += m.on_s;
    on_p += p.on_s;
  }
  std::printf("beam on outside the window: measured %.2f s, predicted %.2f s (%.0f %%); on %.1f / %.1f s\n", measured,
              predicted, 100 * predicted / measured, on_m, on_p);
  EXPECT_LT(predicted, 0.5 * measured);
  EXPECT_NEAR(on_p / on_m, 1.0, 0.15) << "the prediction must not buy accuracy by closing the beam";
}

// The confidence rule: with a limit no prediction meets, the window is tested on the measured
// signal and a closed gate says prediction-unreliable; with a generous one the prediction
// decides. Either way the decision carries the prediction.
TEST(PredictedGating, AnUnreliablePredictionFallsBackToTheMeasuredSignalAndSaysSo) {
  const LatencyRun strict = gateWithLatency(3, true, 0.15, 0.01);
  EXPECT_EQ(strict.on_prediction, 0u);
  EXPECT_GT(strict.unreliable, strict.decisions / 3) << "closed decisions name the unreliable prediction";
  const LatencyRun measured = gateWithLatency(3, false, 0.15);
  EXPECT_NEAR(strict.on_s, measured.on_s, 1e-9) << "the fallback gates exactly as the measured signal does";
  EXPECT_NEAR(strict.outside_s, measured.outside_s, 1e-9);
  const LatencyRun loose = gateWithLatency(3, true, 0.15, 100);
  EXPECT_EQ(loose.unreliable, 0u);
  EXPECT_GT(loose.on_prediction, loose.decisions * 9 / 10);
  EXPECT_FALSE(isFailSafe(GateReason::PredictionUnreliable));
  EXPECT_STREQ(toString(GateReason::PredictionUnreliable), "prediction-unreliable");
}

TEST(PredictedGating, SettingsRoundTripAndBadValuesAreRefused) {
  GateConfig c = GateConfig::window(GateMode::AmplitudePercent, 0, 30);
  c.predict = true;
  c.predict_max_error_mm = 0.75;
  const auto back = gateSettingsFromJson(Json::parse(gateSettingsToJson({{"abdomen", c}}).dump()));
  EXPECT_TRUE(back.at("abdomen").predict);
  EXPECT_EQ(back.at("abdomen").predict_max_error_mm, 0.75);
  EXPECT_FALSE(
      gateSettingsFromJson(Json::parse(R"({"a": {"mode": "amplitude", "low": 1, "high": 2}})")).at("a").predict)
      << "off by default";
  for (const char* bad : {R"({"a": {"mode": "amplitude", "predict": 1}})",
                          R"({"a": {"mode": "amplitude", "predict": true, "predict_max_error_mm": 0}})"}) {
    try {
      gateSettingsFromJson(Json::parse(bad));
      ADD_FAILURE() << bad << " accepted";
    } catch (const JsonError& e) {
      EXPECT_NE(std::string(e.what()).find("predict"), std::string::npos) << e.what();
    }
  }
}

TEST(PredictedGating, TheStreamLineGainsThePrediction) {
  GateSample s;
  s.t_s = 12.34;
  s.roi = "abdomen";
  s.value_mm = 183.251;
  s.phase_rad = 1.2345;
  s.beam_on = true;
  s.reason = GateReason::Open;
  EXPECT_EQ(formatGateLine(s), "12.340000,abdomen,183.2510,1.2345,1,open\n");
  s.predicting = true;
  s.predicted_mm = 183.9012;
  EXPECT_EQ(formatGateLine(s), "12.340000,abdomen,183.2510,1.2345,1,open,183.9012\n");
  s.predicted_mm = NAN;
  EXPECT_EQ(formatGateLine(s), "12.340000,abdomen,183.2510,1.2345,1,open,\n");
  EXPECT_STREQ(gateLineHeader(), "# t_s,roi,value_mm,phase_rad,gate,reason\n");
  EXPECT_STREQ(gateLineHeader(true), "# t_s,roi,value_mm,phase_rad,gate,reason,pred_mm\n");
}

}  // namespace
}  // namespace tofgate
