// make bench: respiratory motion prediction (core/signal/prediction.h).
// 1. The ExtMarker protocol of Pohl et al. 2022 (CMPB 106908): nine sequences (the 27 files
//    sorted by name, three markers each, 9 columns), 10 Hz by index, the first minute to train
//    and tune, the rest to test; per horizon the 3-D error per marker, RMS over the test part,
//    averaged over markers and sequences; the maximum error per sequence averaged over the
//    sequences; the time per step (one sample of all 9 columns) on one core. Every method of
//    prediction.h beside the last value held, in one process.
// 2. Gating with 150 ms latency on the simulated patient's abdomen (the workstation's
//    simulator, 10 seeds, 25 fps, 0.1 mm noise): the beam at t follows the decision made at
//    t - 150 ms, on the measured value then or on its prediction for t; the beam-on time while
//    the true signal is outside the window (the lower 30 % of its range), each way.
// Usage: tofgate_bench_prediction [EXTMARKER_DIR]   (default ../shared/data/real/extmarker)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "tofgate/devices/breathing_model.h"
#include "tofgate/respiratory_trace.h"
#include "tofgate/signal/prediction.h"
#include "tofgate/stats.h"

namespace {
using namespace tofgate;
using Rows = std::vector<std::vector<double>>;

struct Score {
  double rms = 0, max = 0, us_per_step = 0;
};

Score protocol(const Rows& x, PredictionMethod m, int h_steps) {
  PredictionParams p;
  p.method = m;
  p.horizon_s = 0.1 * h_steps;
  const auto t0 = std::chrono::steady_clock::now();
  const Rows pred = predictSeries(extmarkerProtocolTimes(x.size()), x, 9, p);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const ExtmarkerProtocolError e = extmarkerProtocolError(x, pred, h_steps);
  if (e.missing > 0)
    std::printf("(%s at %.1f s: %zu test targets without a prediction, left out)\n", toString(m), 0.1 * h_steps,
                e.missing);
  return {e.rms_mm, e.max_mm, 1e6 * s / static_cast<double>(x.size())};
}

void protocolTable(const std::string& dir) {
  std::vector<Rows> seqs;
  try {
    seqs = extmarkerProtocolSequences(dir);
  } catch (const std::exception& e) {
    std::printf("ExtMarker protocol skipped: %s\n", e.what());
    return;
  }
  const std::vector<PredictionMethod> methods = {
      PredictionMethod::Hold, PredictionMethod::Offline,  PredictionMethod::Lms, PredictionMethod::Rls,
      PredictionMethod::Knn,  PredictionMethod::Ensemble, PredictionMethod::Auto};
  const std::vector<int> shown = {1, 2, 3, 5, 10, 15, 20};
  std::printf("\n## ExtMarker protocol (9 sequences, 3 markers, test = after the first minute)\n");
  std::printf("RMS error mm / mean over sequences of the max error mm, per horizon; us per step (9 columns)\n\n");
  std::printf("| method |");
  for (int h : shown) std::printf(" %.1f s |", 0.1 * h);
  std::printf(" mean 0.1-2.0 s | us/step |\n|---|");
  for (size_t i = 0; i <= shown.size(); ++i) std::printf("---|");
  std::printf("---|\n");
  for (PredictionMethod m : methods) {
    std::vector<Score> per(21);
    double us = 0;
    int runs = 0;
    for (int h = 1; h <= 20; ++h) {
      for (const Rows& x : seqs) {
        const Score s = protocol(x, m, h);
        per[h].rms += s.rms / static_cast<double>(seqs.size());
        per[h].max += s.max / static_cast<double>(seqs.size());
        us += s.us_per_step;
        ++runs;
      }
    }
    double mean_rms = 0, mean_max = 0;
    for (int h = 1; h <= 20; ++h) {
      mean_rms += per[h].rms / 20;
      mean_max += per[h].max / 20;
    }
    std::printf("| %s |", toString(m));
    for (int h : shown) std::printf(" %.3f / %.2f |", per[h].rms, per[h].max);
    std::printf(" **%.3f / %.2f** | %.1f |\n", mean_rms, mean_max, us / runs);
    std::fflush(stdout);
  }
  std::printf("| Pohl et al. 2022, RNN-UORO (paper) | | | | | | | | 1.3 / 8.8 | 2800 |\n");
}

void gatingWithLatency() {
  const double latency_s = 0.15, fps = 25, duration_s = 300, train_s = 60;
  std::printf(
      "\n## Gating with %.0f ms latency, simulated abdomen (10 seeds, %.0f fps, %.0f s each, first %.0f s "
      "not scored)\n\n",
      1e3 * latency_s, fps, duration_s, train_s);
  std::printf(
      "| seed | window top mm | beam-on outside, measured s | beam-on outside, predicted s | duty measured | "
      "duty predicted |\n|---|---|---|---|---|---|\n");
  double sum_meas = 0, sum_pred = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    BreathingConfig bc;
    bc.seed = seed;
    bc.pattern = BreathingPattern::Abdominal;
    const BreathingModel model(bc);
    std::mt19937 rng(static_cast<unsigned>(seed));
    std::normal_distribution<double> noise(0, 0.1);
    const double dt = 1 / fps;
    const size_t n = static_cast<size_t>(duration_s * fps);
    std::vector<double> t(n), truth(n), meas(n);
    for (size_t i = 0; i < n; ++i) {
      t[i] = static_cast<double>(i) * dt;
      truth[i] = model.at(t[i]).abdomen_mm;
      meas[i] = truth[i] + noise(rng);
    }
    // The window: the lower 30 % of the range seen in the training part (an exhale window).
    std::vector<double> head(meas.begin(), meas.begin() + static_cast<long>(train_s * fps));
    const double lo = percentileOf(head, 0.05), hi = percentileOf(head, 0.95);
    const double top = lo + 0.3 * (hi - lo);
    PredictionParams p;
    p.horizon_s = latency_s;
    p.grid_s = 0.04;
    MotionPredictor pred(1, p);
    const size_t lag = static_cast<size_t>(std::lround(latency_s * fps));
    std::vector<double> predicted(n, NAN);  // made at i, for t[i] + latency
    double out_meas = 0, out_pred = 0, on_meas = 0, on_pred = 0, scored = 0;
    for (size_t i = 0; i < n; ++i) {
      pred.add(t[i], &meas[i]);
      pred.predict(&predicted[i]);
      if (i < lag || t[i] < train_s) continue;
      const size_t d = i - lag;  // the decision in force at t[i] was made at t[d]
      const bool beam_meas = meas[d] <= top;
      const double pv = std::isfinite(predicted[d]) ? predicted[d] : meas[d];
      const bool beam_pred = pv <= top;
      const bool outside = truth[i] > top;
      out_meas += (beam_meas && outside) * dt;
      out_pred += (beam_pred && outside) * dt;
      on_meas += beam_meas * dt;
      on_pred += beam_pred * dt;
      scored += dt;
    }
    std::printf("| %llu | %.2f | %.2f | %.2f | %.1f %% | %.1f %% |\n", static_cast<unsigned long long>(seed), top,
                out_meas, out_pred, 100 * on_meas / scored, 100 * on_pred / scored);
    sum_meas += out_meas;
    sum_pred += out_pred;
  }
  std::printf("| all | | %.2f | %.2f (%.0f %% of measured) | | |\n", sum_meas, sum_pred, 100 * sum_pred / sum_meas);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : "../shared/data/real/extmarker";
  protocolTable(dir);
  gatingWithLatency();
  return 0;
}
