// Accuracy of the respiratory signals against the simulator's ground truth (issue 3 §5).
#include <algorithm>
#include <cmath>
#include <memory>

#include "sim_limits.h"
#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/engine/pipeline.h"
#include "tofgate/surface/table.h"

namespace tofgate {
namespace {

struct SimRun {
  std::vector<double> t, th, ab, th_true, ab_true, ratio, ratio_true;
  std::vector<double> th_limit_mm;  // statistical limit per frame
};

SimRun runSim(SimulatedPatientConfig cfg, double seconds, bool calibrate_table, bool limits = false) {
  cfg.realtime = false;
  SimulatedPatientCamera cam(cfg);
  PipelineConfig pc;
  if (calibrate_table) {
    SimulatedPatientConfig empty = cfg;
    empty.empty_table = true;
    SimulatedPatientCamera ecam(empty);
    std::vector<FramePtr> frames;
    for (int k = 0; k < 10; ++k) frames.push_back(std::make_shared<Frame>(ecam.render(k)));
    pc.table_calibration = calibrateTable(frames, pc);
  }
  SignalPipeline pipe(pc);
  BreathingRatio truth_ratio(pc.ratio_window_s);
  SimRun r;
  const int n = static_cast<int>(seconds * cfg.fps);
  for (int k = 0; k < n; ++k) {
    auto f = std::make_shared<const Frame>(cam.render(k));
    auto res = pipe.process(f);
    SimTruth t = cam.truth(k);
    const RoiSample* th = res->sample("thorax");
    const RoiSample* ab = res->sample("abdomen");
    r.t.push_back(t.t_s);
    r.th.push_back(th && th->m.valid ? th->m.height_mm : NAN);
    r.ab.push_back(ab && ab->m.valid ? ab->m.height_mm : NAN);
    r.th_true.push_back(t.thorax_mm);
    r.ab_true.push_back(t.abdomen_mm);
    truth_ratio.add(t.t_s, t.thorax_mm, t.abdomen_mm);
    r.ratio.push_back(res->abdominal_ratio);
    r.ratio_true.push_back(truth_ratio.ratio());
    if (limits && res->table && res->patient_mask && !res->rois.empty()) {
      auto mask = res->rois[0].rasterize(f->width, f->height);
      r.th_limit_mm.push_back(test::statisticalLimitMm(cam, *f, *res->table, mask, *res->patient_mask));
    }
  }
  return r;
}

// Issue 30 §2: a new ROI set keeps the signal of every ROI whose name and outline it keeps -
// the abdomen's samples stay valid and continuous through an ROI drawn and one moved elsewhere -
// while the ROI that changed (the thorax, moved) starts afresh (it settles again).
TEST(Signals, AnRoiEditRestartsOnlyTheRoisItChanged) {
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  cfg.breathing.seed = 7;
  SimulatedPatientCamera cam(cfg);
  SignalPipeline pipe;
  int k = 0;
  std::shared_ptr<EngineResult> res;
  auto step = [&] { return res = pipe.process(std::make_shared<const Frame>(cam.render(k++))); };
  auto valid = [&](const char* n) {
    const RoiSample* s = res->sample(n);
    return s && s->m.valid;
  };
  while (k < 200 && !(step(), valid("abdomen") && valid("thorax"))) {
  }
  ASSERT_TRUE(valid("abdomen") && valid("thorax")) << "no valid signals after " << k << " frames";
  for (int i = 0; i < 25; ++i) step();
  std::vector<Roi> rois = res->rois;
  ASSERT_EQ(rois.size(), 2u);
  const std::uint64_t v0 = res->roi_version;
  // Draw a third ROI: thorax and abdomen go on.
  rois.push_back(Roi::rect("roi1", 30, 30, 40, 30));
  double last_ab = res->sample("abdomen")->m.height_mm;
  pipe.setRois(rois);
  for (int i = 0; i < 5; ++i) {
    step();
    ASSERT_TRUE(valid("abdomen") && valid("thorax")) << "frame " << i << " after drawing roi1";
    EXPECT_LT(std::fabs(res->sample("abdomen")->m.height_mm - last_ab), 3.0);  // continuous (25 fps)
    last_ab = res->sample("abdomen")->m.height_mm;
  }
  EXPECT_GT(res->roi_version, v0);
  EXPECT_FALSE(valid("roi1"));  // the new one learns its surface first
  // Move the thorax by 3 px: it restarts, the abdomen does not.
  const auto th = std::find_if(rois.begin(), rois.end(), [](const Roi& r) { return r.name == "thorax"; });
  ASSERT_NE(th, rois.end());
  for (auto& p : th->polygon) p.y() += 3;
  pipe.setRois(rois);
  step();
  EXPECT_FALSE(valid("thorax")) << "the moved ROI kept its old signal";
  EXPECT_TRUE(valid("abdomen"));
  EXPECT_LT(std::fabs(res->sample("abdomen")->m.height_mm - last_ab), 3.0);
  // Within a few seconds every ROI measures again.
  for (int i = 0; i < 150 && !(valid("thorax") && valid("roi1")); ++i) step();
  EXPECT_TRUE(valid("thorax") && valid("roi1") && valid("abdomen"));
}

struct Case {
  BreathingPattern pattern;
  std::uint64_t seed;
  double tilt_deg;
  bool table;
};

class SignalAccuracy : public ::testing::TestWithParam<Case> {};

TEST_P(SignalAccuracy, CorrelationAndGainAgainstTruth) {
  const Case c = GetParam();
  SimulatedPatientConfig cfg;
  cfg.breathing.pattern = c.pattern;
  cfg.breathing.seed = c.seed;
  cfg.tilt_deg = c.tilt_deg;
  SimRun r = runSim(cfg, test::quick() ? 12.0 : 30.0, c.table);
  for (int roi = 0; roi < 2; ++roi) {
    const auto& y = roi == 0 ? r.th : r.ab;
    const auto& x = roi == 0 ? r.th_true : r.ab_true;
    test::Fit fit = test::linearFit(x, y);
    SCOPED_TRACE(roi == 0 ? "thorax" : "abdomen");
    // Every sample valid after settling (table lock 0.4 s + the ROIs' 1-3 s).
    EXPECT_GT(fit.n, (x.size() - 3 * 25) * 0.98) << "too few valid samples";
    EXPECT_GE(fit.r, 0.99);
    EXPECT_GE(fit.slope, 0.95);
    EXPECT_LE(fit.slope, 1.05);
    std::printf("[ accuracy ] %s seed %llu tilt %.0f table %d %s: r=%.5f gain=%.4f n=%zu\n", toString(c.pattern),
                (unsigned long long)c.seed, c.tilt_deg, c.table, roi == 0 ? "thorax" : "abdomen", fit.r, fit.slope,
                fit.n);
  }
}

INSTANTIATE_TEST_SUITE_P(PatternsSeedsTilts, SignalAccuracy,
                         ::testing::Values(Case{BreathingPattern::Mixed, 1, 0.0, false},
                                           Case{BreathingPattern::Abdominal, 2, 0.0, true},
                                           Case{BreathingPattern::Thoracic, 3, 10.0, false},
                                           Case{BreathingPattern::Mixed, 4, -8.0, true},
                                           Case{BreathingPattern::Switch, 5, 5.0, false}));

TEST(SignalNoise, StaticPhantomReachesStatisticalLimit) {
  SimulatedPatientConfig cfg;
  cfg.breathing.breathing = false;
  cfg.breathing.seed = 11;
  SimRun r = runSim(cfg, test::quick() ? 6.0 : 12.0, false, true);
  // Skip the settling frames.
  std::vector<double> th(r.th.begin() + 20, r.th.end()), lim(r.th_limit_mm.begin() + 10, r.th_limit_mm.end());
  const double measured = test::stdDev(th);
  double limit = 0;
  for (double l : lim) limit += l;
  limit /= lim.size();
  std::printf("[ noise ] static thorax RMS %.4f mm, statistical limit %.4f mm, ratio %.2f\n", measured, limit,
              measured / limit);
  EXPECT_LT(limit, 0.08);  // an SR4000-like camera at 1.2 m: a few hundredths of a mm
  EXPECT_LE(measured, 1.5 * limit);
  EXPECT_GT(measured, 0.5 * limit);  // not smoothed away (the estimator has no temporal filter)
}

TEST(SignalRatio, BreathingTypeRatioWithinFivePoints) {
  for (auto pattern : {BreathingPattern::Abdominal, BreathingPattern::Thoracic, BreathingPattern::Switch}) {
    SimulatedPatientConfig cfg;
    cfg.breathing.pattern = pattern;
    cfg.breathing.seed = 21;
    const double seconds = pattern == BreathingPattern::Switch ? 60.0 : 25.0;
    cfg.breathing.switch_time_s = 30.0;
    if (test::quick() && pattern == BreathingPattern::Switch) continue;
    SimRun r = runSim(cfg, seconds, false);
    double worst = 0;
    size_t n = 0;
    for (size_t i = 0; i < r.ratio.size(); ++i) {
      if (!std::isfinite(r.ratio[i]) || !std::isfinite(r.ratio_true[i]) || r.t[i] < 20.0) continue;
      worst = std::max(worst, std::fabs(r.ratio[i] - r.ratio_true[i]));
      ++n;
    }
    std::printf("[ ratio ] %s: worst |ratio - truth| = %.2f pp over %zu frames\n", toString(pattern), 100 * worst, n);
    EXPECT_GT(n, 50u);
    EXPECT_LE(worst, 0.05) << toString(pattern);
  }
}

// One simulated frame with its true table, patient mask and a non-uniform kappa map.
struct RoiScene {
  Frame f;
  Plane table;
  PatientMask pm;
  std::vector<float> kappa;
  RoiScene() {
    SimulatedPatientCamera cam{SimulatedPatientConfig{}};
    f = cam.render(0);
    double n[3], c;
    cam.tablePlane(n, &c);
    table.normal = Eigen::Vector3d(n[0], n[1], n[2]);
    table.distance_m = c;
    pm = segmentPatient(f, table);
    kappa.resize(f.size());
    for (size_t i = 0; i < f.size(); ++i) kappa[i] = 0.8f + 0.4f * static_cast<float>((i * 7919) % 101) / 100.0f;
  }
};

// The model weight of a pixel: w = a^2 / (c^2 kappa^2), c = |ray . table normal| >= 0.05.
double modelWeight(const Frame& f, size_t i, const Plane& table, float kappa) {
  const Point3f& p = f.points[i];
  const Eigen::Vector3d q(p.x, p.y, p.z);
  const double c2 = std::max(0.0025, std::pow(q.normalized().dot(table.normal), 2));
  return double(f.amplitude[i]) * f.amplitude[i] / (c2 * kappa * kappa);
}

// The ROI pass against its definition. First frame: every usable ROI pixel joins at zero
// displacement, so the (provisional, settling) signal is the weighted mean height. Next frame:
// outliers (lifted 100 mm) and unobserved pixels leave the estimate and the signal stays.
TEST(RoiSignalPass, FirstFrameIsTheWeightedMeanHeight) {
  const RoiScene sc;
  const auto& [f, table, pm, kappa] = sc;
  ASSERT_GT(pm.count, 1000u);
  // A rectangle (long spans) and a polygon with a ragged edge (short spans).
  Roi rect = Roi::rect("r", 13, 21, 101, 57);
  Roi poly;
  poly.name = "p";
  poly.polygon = {{30, 70}, {150, 75}, {120, 140}, {41, 131}};
  for (const Roi& roi : {rect, poly}) {
    const auto mask = roi.rasterize(f.width, f.height);
    RoiSignal sig;
    const RoiMeasurement m = sig.update(f, table, mask, pm.mask, 0.0, &kappa);
    EXPECT_FALSE(m.valid) << roi.name;  // settling: not for gating yet
    ASSERT_TRUE(m.settling) << roi.name;
    double sw = 0, sh = 0;
    size_t obs = 0;
    for (size_t i = 0; i < f.size(); ++i) {
      if (!mask[i] || !pm.mask[i] || !f.points[i].valid()) continue;
      const double w = modelWeight(f, i, table, kappa[i]);
      sw += w;
      sh += w * table.heightOf(Eigen::Vector3d(f.points[i].x, f.points[i].y, f.points[i].z));
      ++obs;
    }
    EXPECT_EQ(m.observed, obs) << roi.name;
    EXPECT_NEAR(m.height_mm, 1e3 * sh / sw, 1e-3) << roi.name;  // 1 um
    Frame g = f;
    size_t lifted = 0, gone = 0, kept = 0;
    for (size_t i = 0; i < g.size(); ++i) {
      if (!mask[i] || !pm.mask[i] || !g.points[i].valid()) continue;
      Point3f& p = g.points[i];
      if (i % 7 == 0) {
        p.x += static_cast<float>(0.1 * table.normal.x());  // towards the camera, off the surface
        p.y += static_cast<float>(0.1 * table.normal.y());
        p.z += static_cast<float>(0.1 * table.normal.z());
        ++lifted;
      } else if (i % 5 == 0) {
        p = Point3f{};
        ++gone;
      } else {
        ++kept;
      }
    }
    const RoiMeasurement m2 = sig.update(g, table, mask, pm.mask, 0.04, &kappa);
    EXPECT_EQ(m2.reference, obs) << roi.name;
    EXPECT_EQ(m2.outliers, lifted) << roi.name;
    EXPECT_EQ(m2.observed, kept) << roi.name;
    EXPECT_GT(gone, 0u);
    EXPECT_NEAR(m2.height_mm, m.height_mm, 1e-3) << roi.name;
  }
}

// DC fidelity by construction: the surface steps 5 mm anteriorly (every 5th pixel unobserved)
// and then stays there for 30 s. The signal reads the kappa-weighted displacement at once and
// keeps it: the references adapt to the shape (they move: the pixels' kappa differ) but their
// weighted sum is kept, so nothing decays. The earlier estimator lost 1 - exp(-30 / 10) of it.
// (Noise-free frames: the residuals here are the kappa spread alone, so the variance cap of the
// weights is switched off - with it, weights that change move the level, by 0.4 % here; the
// scenes of test_signal_fidelity.cpp check the whole estimator.)
TEST(RoiSignalPass, ReferencesAdaptWithoutLosingTheLevel) {
  const RoiScene sc;
  const auto& [f, table, pm, kappa] = sc;
  const auto mask = Roi::rect("r", 13, 21, 101, 57).rasterize(f.width, f.height);
  RoiSignalParams params;
  params.free_variance_ratio = 1e12;
  RoiSignal sig(params);
  double t = 0;
  RoiMeasurement m0;
  for (int k = 0; k < 50; ++k, t += 0.04) m0 = sig.update(f, table, mask, pm.mask, t, &kappa);  // 2 s
  ASSERT_TRUE(sig.settled());
  ASSERT_TRUE(m0.valid);
  Frame g = f;
  const auto& idx = sig.referencePixels();
  double sw = 0, sd = 0;
  for (size_t k = 0; k < idx.size(); ++k) {
    const size_t i = idx[k];
    Point3f& p = g.points[i];
    if (!pm.mask[i] || !p.valid()) continue;
    if (i % 5 == 0) {
      p = Point3f{};
      continue;
    }
    const double w = modelWeight(f, i, table, kappa[i]);
    p.x += static_cast<float>(0.005 * table.normal.x());
    p.y += static_cast<float>(0.005 * table.normal.y());
    p.z += static_cast<float>(0.005 * table.normal.z());
    sw += w;
    sd += w * kappa[i] * 5.0;  // each pixel's anterior displacement estimate: kappa * 5 mm
  }
  const std::vector<float> ref_before = sig.referenceHeights();
  RoiMeasurement m = sig.update(g, table, mask, pm.mask, t, &kappa);
  ASSERT_TRUE(m.valid);
  const double first = m.height_mm - m0.height_mm;
  EXPECT_NEAR(first, sd / sw, 1e-3);
  for (int k = 0; k < 750; ++k) m = sig.update(g, table, mask, pm.mask, t += 0.04, &kappa);  // 30 s
  ASSERT_TRUE(m.valid);
  EXPECT_NEAR(m.height_mm - m0.height_mm, first, 1e-3);  // 1 um after 30 s: no decay
  size_t moved = 0;
  for (size_t k = 0; k < idx.size(); ++k)
    if (std::fabs(sig.referenceHeights()[k] - ref_before[k]) > 1e-4f) ++moved;  // > 0.1 mm
  EXPECT_GT(moved, idx.size() / 4);  // the references did follow the (non-uniform) shape change
}

}  // namespace
}  // namespace tofgate
