// Issue 12 §1-2: the signal is DC-faithful and free of start-up creep on scenes the estimator
// was not written for - variedScene(seed): torso shape and pose, flanks from steep to grazing,
// flying pixels at every depth edge, a range-dependent distance error, dropouts, a sharp or
// smooth thorax/abdomen boundary, noise 3-4 mm - with slow motion (a step, linear drifts, real
// extmarker traces with their own drift). Every figure is per seed; the assertions hold for the
// worst seed. Truth: the simulator's anterior displacement per region.
#include <algorithm>
#include <cstdio>
#include <memory>

#include "sim_limits.h"
#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/engine/pipeline.h"
#include "tofgate/respiratory_trace.h"

namespace tofgate {
namespace {

struct SceneRun {
  std::vector<double> t, th, ab, th_true, ab_true, th_limit;
  double settled_s = NAN;  // time of the first valid (settled) sample of both ROIs
};

SceneRun runScene(const SimulatedPatientConfig& c, double seconds, bool limits = false) {
  SimulatedPatientConfig cfg = c;
  cfg.realtime = false;
  SimulatedPatientCamera cam(cfg);
  SignalPipeline pipe;
  SceneRun r;
  const int n = static_cast<int>(seconds * cfg.fps);
  for (int k = 0; k < n; ++k) {
    auto f = std::make_shared<const Frame>(cam.render(k));
    auto res = pipe.process(f);
    const SimTruth t = cam.truth(k);
    const RoiSample* th = res->sample("thorax");
    const RoiSample* ab = res->sample("abdomen");
    const bool ok = th && ab && th->m.valid && ab->m.valid;
    if (ok && !std::isfinite(r.settled_s)) r.settled_s = t.t_s;
    r.t.push_back(t.t_s);
    r.th.push_back(th && th->m.valid ? th->m.height_mm : NAN);
    r.ab.push_back(ab && ab->m.valid ? ab->m.height_mm : NAN);
    r.th_true.push_back(t.thorax_mm);
    r.ab_true.push_back(t.abdomen_mm);
    if (limits && res->table && res->patient_mask && !res->rois.empty())
      r.th_limit.push_back(test::statisticalLimitMm(cam, *f, *res->table, res->rois[0].rasterize(f->width, f->height),
                                                    *res->patient_mask));
  }
  return r;
}

// Error against the truth after removing one constant (the ROI's absolute level): the
// median of (signal - truth) over the valid frames.
std::vector<double> levelError(const std::vector<double>& y, const std::vector<double>& x) {
  std::vector<double> d;
  for (size_t i = 0; i < y.size(); ++i)
    if (std::isfinite(y[i])) d.push_back(y[i] - x[i]);
  std::vector<double> s = d;
  if (s.empty()) return {};
  std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
  const double med = s[s.size() / 2];
  for (double& v : d) v -= med;
  return d;
}

// The 1 s moving average (centred; shorter at the ends): the systematic part of an error whose
// frame-to-frame noise (0.05-0.12 mm RMS on these scenes) is beyond the estimator's control.
std::vector<double> movingAverage(const std::vector<double>& v, size_t n) {
  std::vector<double> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    const size_t a = i >= n / 2 ? i - n / 2 : 0, b = std::min(v.size(), i + n / 2 + 1);
    double s = 0;
    for (size_t j = a; j < b; ++j) s += v[j];
    out[i] = s / (b - a);
  }
  return out;
}

double maxAbs(const std::vector<double>& v) {
  double m = 0;
  for (double a : v) m = std::max(m, std::fabs(a));
  return m;
}

// Least-squares slope of v against its index (mm per frame).
double slopePerFrame(const std::vector<double>& v) {
  std::vector<double> x(v.size());
  for (size_t i = 0; i < v.size(); ++i) x[i] = static_cast<double>(i);
  return test::linearFit(x, v).slope;
}

std::vector<std::uint64_t> seeds() {
  if (test::quick()) return {1, 2};
  return {1, 2, 3, 4, 5, 6};
}

SimulatedPatientConfig staticScene(std::uint64_t seed) {
  SimulatedPatientConfig base;
  base.fps = 20.0;
  base.breathing.breathing = false;
  return variedScene(seed, base);
}

// A static patient: from the first settled frame the signal sits at its level with the noise
// of the statistical limit and no trend; settling <= 3 s.
TEST(SignalFidelity, StaticSceneHasNoStartUpCreep) {
  double worst_ratio = 0, worst_slope = 0, worst_settle = 0;
  for (std::uint64_t seed : seeds()) {
    const SceneRun r = runScene(staticScene(seed), test::quick() ? 8.0 : 14.0, true);
    ASSERT_TRUE(std::isfinite(r.settled_s)) << "seed " << seed << " never settled";
    for (int roi = 0; roi < 2; ++roi) {
      const auto e = levelError(roi == 0 ? r.th : r.ab, roi == 0 ? r.th_true : r.ab_true);
      const double rms = test::stdDev(e), slope = slopePerFrame(e);
      std::printf("[ static ] seed %llu %s: settled at %.2f s, RMS %.4f mm, slope %+.6f mm/frame, first %+.3f mm",
                  (unsigned long long)seed, roi == 0 ? "thorax" : "abdomen", r.settled_s, rms, slope,
                  e.empty() ? NAN : e.front());
      if (roi == 0) {
        double lim = 0;
        for (double l : r.th_limit) lim += l;
        lim /= r.th_limit.size();
        std::printf(", limit %.4f mm, ratio %.2f", lim, rms / lim);
        worst_ratio = std::max(worst_ratio, rms / lim);
        EXPECT_LE(rms, 1.5 * lim) << "seed " << seed;
      }
      std::printf("\n");
      worst_slope = std::max(worst_slope, std::fabs(slope));
      EXPECT_LT(std::fabs(slope), 0.0005) << "seed " << seed << (roi ? " abdomen" : " thorax");
      EXPECT_LT(maxAbs(e), 0.5) << "seed " << seed << (roi ? " abdomen" : " thorax");
    }
    worst_settle = std::max(worst_settle, r.settled_s);
    EXPECT_LE(r.settled_s, 3.0) << "seed " << seed;
  }
  std::printf("[ static ] worst: RMS/limit %.2f, |slope| %.6f mm/frame, settling %.2f s\n", worst_ratio, worst_slope,
              worst_settle);
}

// A 3 mm step of the whole surface and a 5 mm drift over 60 s read true at every settled frame.
TEST(SignalFidelity, StepAndDriftReadTrue) {
  double worst_step = 0, worst_drift = 0;
  for (std::uint64_t seed : seeds()) {
    SimulatedPatientConfig step = staticScene(seed);
    step.breathing.step_mm = 3.0;
    step.breathing.step_time_s = 5.0;
    const SceneRun rs = runScene(step, test::quick() ? 9.0 : 12.0);
    SimulatedPatientConfig drift = staticScene(seed);
    drift.breathing.drift_thorax_mm_per_s = drift.breathing.drift_abdomen_mm_per_s = 5.0 / 60.0;
    const SceneRun rd = runScene(drift, test::quick() ? 12.0 : 30.0);
    for (int roi = 0; roi < 2; ++roi) {
      const char* name = roi == 0 ? "thorax" : "abdomen";
      // Step: every frame from 0.1 s after the step (one frame: the step is instantaneous).
      const auto es = levelError(roi == 0 ? rs.th : rs.ab, roi == 0 ? rs.th_true : rs.ab_true);
      double before = 0, after = 0;
      size_t nb = 0, na = 0, k = 0;
      for (size_t i = 0; i < rs.t.size(); ++i) {
        const double y = roi == 0 ? rs.th[i] : rs.ab[i];
        if (!std::isfinite(y)) continue;
        const double e = es[k++];
        if (rs.t[i] < 5.0) {
          before += e;
          ++nb;
        } else if (rs.t[i] > 5.1) {
          after += e;
          ++na;
        }
      }
      ASSERT_GT(nb, 10u);
      ASSERT_GT(na, 10u);
      const double jump = after / na - before / nb;  // the step read as 3 mm + jump
      const auto ed = levelError(roi == 0 ? rd.th : rd.ab, roi == 0 ? rd.th_true : rd.ab_true);
      // Every settled frame: the 1 s average within 0.2 mm (drift) / 0.1 mm (step, outside the
      // frame of the step itself), and no single frame beyond 5 x the run's RMS.
      std::vector<double> es_out;  // the step run without the two frames around the step
      for (size_t i = 0, k2 = 0; i < rs.t.size(); ++i) {
        const double y = roi == 0 ? rs.th[i] : rs.ab[i];
        if (!std::isfinite(y)) continue;
        if (rs.t[i] < 4.95 || rs.t[i] > 5.1) es_out.push_back(es[k2]);
        ++k2;
      }
      const double ma_step = maxAbs(movingAverage(es_out, 20)), ma_drift = maxAbs(movingAverage(ed, 20));
      std::printf(
          "[ dc ] seed %llu %s: step 3 mm read %+.4f mm off, 1 s average max |err| %.3f mm (frames %.3f, RMS "
          "%.3f); drift 5 mm/60 s: 1 s average max |err| %.3f mm (frames %.3f, RMS %.3f), slope %+.6f mm/frame\n",
          (unsigned long long)seed, name, jump, ma_step, maxAbs(es), test::stdDev(es), ma_drift, maxAbs(ed),
          test::stdDev(ed), slopePerFrame(ed));
      worst_step = std::max(worst_step, std::fabs(jump));
      worst_drift = std::max(worst_drift, ma_drift);
      EXPECT_LT(std::fabs(jump), 0.05) << "seed " << seed << " " << name;
      EXPECT_LT(ma_step, 0.1) << "seed " << seed << " " << name;
      EXPECT_LT(maxAbs(es_out), 5 * test::stdDev(es_out)) << "seed " << seed << " " << name;
      EXPECT_LT(ma_drift, 0.2) << "seed " << seed << " " << name;
      EXPECT_LT(maxAbs(ed), 5 * test::stdDev(ed)) << "seed " << seed << " " << name;
      EXPECT_LT(std::fabs(slopePerFrame(ed)), 0.0005) << "seed " << seed << " " << name;
    }
  }
  std::printf("[ dc ] worst: step read %.4f mm off, drift 1 s average %.3f mm\n", worst_step, worst_drift);
}

// Crosstalk at low frequency: a drift of the thorax only does not show in the abdomen.
TEST(SignalFidelity, SlowDriftOfOneRegionStaysInIt) {
  double worst = 0;
  for (std::uint64_t seed : seeds()) {
    SimulatedPatientConfig c = staticScene(seed);
    c.breathing.drift_thorax_mm_per_s = 5.0 / 20.0;  // 5 mm in 20 s
    const SceneRun r = runScene(c, test::quick() ? 12.0 : 20.0);
    const test::Fit th = test::linearFit(r.th_true, r.th);
    const test::Fit ab = test::linearFit(r.th_true, r.ab);  // abdomen against the thorax's drift
    std::printf("[ crosstalk ] seed %llu: thorax gain %.4f, abdomen %.4f mm per mm of thoracic drift\n",
                (unsigned long long)seed, th.slope, ab.slope);
    worst = std::max(worst, std::fabs(ab.slope));
    EXPECT_GT(th.slope, 0.97) << "seed " << seed;
    EXPECT_LT(th.slope, 1.03) << "seed " << seed;
    EXPECT_LT(std::fabs(ab.slope), 0.03) << "seed " << seed;
  }
  std::printf("[ crosstalk ] worst %.4f mm/mm\n", worst);
}

// Breathing from two real extmarker traces of one session (chest and abdomen markers, each
// with its own slow drift), 40 s: r >= 0.995 and gain 0.97-1.03 per ROI, slow components
// included.
TEST(SignalFidelity, RealTracesWithDriftPerRoi) {
  struct Session {
    const char *thorax, *abdomen;
  };
  const Session sessions[] = {
      {"201205101522-UAC-1-N-138-6.csv", "201205101522-LAC-1-N-138-6.csv"},
      {"201205101534-UAC-1-NO-130-6.csv", "201205101534-LAC-1-NO-130-6.csv"},
      {"201205101541-UCC-1-N-130-6.csv", "201205101541-LAC-1-N-130-6.csv"},
      {"201205111055-UAR-1-N-117-6.csv", "201205111055-LAC-1-N-117-6.csv"},
      {"201205181211-UAC-1-N-320-6.csv", "201205181211-LAC-1-N-320-6.csv"},
      {"201205181220-UCC-1-N-306-6.csv", "201205181220-LAC-1-N-306-6.csv"},
  };
  const auto sd = seeds();
  double worst_r = 1, worst_gain_dev = 0;
  for (size_t s = 0; s < sd.size(); ++s) {
    const std::string dir = test::dataDir() + "/extmarker/";
    SimulatedPatientConfig base;
    base.fps = 20.0;
    base.breathing.trace = std::make_shared<RespiratoryTrace>(loadTrace(dir + sessions[s].thorax));
    base.breathing.trace_abdomen = std::make_shared<RespiratoryTrace>(loadTrace(dir + sessions[s].abdomen));
    const SceneRun r = runScene(variedScene(sd[s], base), test::quick() ? 15.0 : 40.0);
    for (int roi = 0; roi < 2; ++roi) {
      const test::Fit fit = test::linearFit(roi == 0 ? r.th_true : r.ab_true, roi == 0 ? r.th : r.ab);
      std::printf("[ traces ] seed %llu %s (%s): r %.5f gain %.4f n %zu\n", (unsigned long long)sd[s],
                  roi == 0 ? "thorax" : "abdomen", roi == 0 ? sessions[s].thorax : sessions[s].abdomen, fit.r,
                  fit.slope, fit.n);
      worst_r = std::min(worst_r, fit.r);
      worst_gain_dev = std::max(worst_gain_dev, std::fabs(fit.slope - 1));
      EXPECT_GE(fit.r, 0.995) << "seed " << sd[s];
      EXPECT_GE(fit.slope, 0.97) << "seed " << sd[s];
      EXPECT_LE(fit.slope, 1.03) << "seed " << sd[s];
    }
  }
  std::printf("[ traces ] worst r %.5f, worst |gain - 1| %.4f\n", worst_r, worst_gain_dev);
}

}  // namespace
}  // namespace tofgate
