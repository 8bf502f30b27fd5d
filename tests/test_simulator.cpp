// The simulated patient camera (issue 2 §3): noise statistics, truth vs rendered surface,
// determinism, markers, range wrap, patterns, unplug/replug.
#include <chrono>
#include <thread>

#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/surface/mask_ops.h"

namespace tofgate {
namespace {

double range(const Point3f& p) { return std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z); }

TEST(Simulator, GeometryIsSr4000Like) {
  SimulatedPatientCamera cam;
  Frame f = cam.render(0);
  EXPECT_EQ(f.width, 176);
  EXPECT_EQ(f.height, 144);
  EXPECT_EQ(f.amplitude_kind, AmplitudeKind::Tof);
  // Field of view 43.6 x 34.6 degrees.
  const auto in = cam.intrinsics();
  EXPECT_NEAR(2 * std::atan(88.0 / in.fx) * 180 / M_PI, 43.6, 1e-6);
  EXPECT_NEAR(2 * std::atan(72.0 / in.fy) * 180 / M_PI, 34.6, 1e-6);
  // The table is 1.2 m from the camera; the floor beyond it.
  double n[3], c;
  cam.tablePlane(n, &c);
  EXPECT_NEAR(c, 1.2, 1e-12);
  const Point3f& corner = f.at(2, 2);
  ASSERT_TRUE(corner.valid());
  EXPECT_GT(corner.z, 1.9);  // floor at 2.0 m
}

// Issue 12 §4: the varied scenes differ per seed, are deterministic, and carry what the plain
// scene does not - a range error (only in measured frames, not in the exact geometry), random
// dropouts, flying pixels at small depth steps - while the truth stays the exact surface.
TEST(Simulator, VariedScenesDifferPerSeedAndCarryTheirErrors) {
  const SimulatedPatientConfig a = variedScene(1), b = variedScene(2), a2 = variedScene(1);
  EXPECT_TRUE(a.scene == a2.scene);
  EXPECT_FALSE(a.scene == b.scene);
  EXPECT_NE(a.camera_height_m, b.camera_height_m);
  for (std::uint64_t seed : {1, 2, 3}) {
    SimulatedPatientConfig cfg = variedScene(seed);
    cfg.breathing.breathing = false;
    const SimulatedScene& sc = cfg.scene;
    EXPECT_GE(sc.flank_exponent, 0.2);
    EXPECT_LE(sc.flank_exponent, 0.6);
    EXPECT_GE(std::fabs(sc.range_error_mm), 1.5);
    SimulatedPatientCamera cam(cfg);
    const Frame noisy = cam.render(0, true), clean = cam.render(0, false);
    // The mean range difference over the table follows the range error (noise averages out).
    double n[3], c;
    cam.tablePlane(n, &c);
    double sum = 0, expect = 0;
    size_t cnt = 0, dropped = 0, valid_clean = 0;
    for (size_t i = 0; i < clean.size(); ++i) {
      if (!clean.points[i].valid()) continue;
      ++valid_clean;
      if (!noisy.points[i].valid()) {
        ++dropped;
        continue;
      }
      const double r = range(clean.points[i]);
      sum += range(noisy.points[i]) - r;
      expect += 1e-3 * sc.range_error_mm * std::sin(2 * M_PI * r / sc.range_error_period_m + sc.range_error_phase);
      ++cnt;
    }
    EXPECT_NEAR(sum / cnt, expect / cnt, 0.3e-3) << "seed " << seed;  // mean range error, 0.3 mm
    EXPECT_GT(dropped, valid_clean / 1000);  // 0.3 % dropouts (plus the invalid-amplitude ones)
    EXPECT_LT(dropped, valid_clean / 50);
    // The truth is the exact surface: a clean centre pixel sits on torsoHeightM.
    const size_t centre = static_cast<size_t>(72) * 176 + 88;
    double w[3];
    cam.cameraToWorld(clean.points[centre], w);
    EXPECT_NEAR(w[2], cam.torsoHeightM(w[0], w[1], 0.0), 1e-4) << "seed " << seed;
  }
}

TEST(MaskOps, ErosionAndBorderRing) {
  // A 10 x 8 frame, valid except one hole at (6, 4).
  Frame f(10, 8);
  for (auto& p : f.points) p = Point3f{0, 0, 1};
  f.at(6, 4) = Point3f{};
  const std::vector<std::uint8_t> v = validMask(f);
  std::vector<std::uint8_t> e, tmp;
  erodeMask(v, 10, 8, 1, e, tmp);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 10; ++x) {
      const bool inside = x >= 1 && x <= 8 && y >= 1 && y <= 6;
      const bool near_hole = std::abs(x - 6) <= 1 && std::abs(y - 4) <= 1;
      EXPECT_EQ(e[y * 10 + x], inside && !near_hole ? 1 : 0) << x << "," << y;
    }
  const std::vector<std::uint8_t> ring = borderMask(f, 2);
  EXPECT_EQ(ring[0], 1);           // image corner
  EXPECT_EQ(ring[4 * 10 + 4], 1);  // 2 px from the hole
  EXPECT_EQ(ring[4 * 10 + 6], 0);  // the hole itself is not valid
  EXPECT_EQ(ring[3 * 10 + 2], 0);  // 2 px from the edge, 4 from the hole: erosion by 2 keeps it
}

TEST(Simulator, DepthNoiseMatchesConfiguredSigma) {
  for (double sigma_mm : {3.0, 1.0}) {
    SimulatedPatientConfig cfg;
    cfg.noise_mm = sigma_mm;
    cfg.breathing.breathing = false;
    SimulatedPatientCamera cam(cfg);
    double s2 = 0;
    size_t n = 0;
    for (int k = 0; k < 4; ++k) {
      Frame noisy = cam.render(k, true), clean = cam.render(k, false);
      auto sig = cam.noiseSigmaM(clean);
      for (size_t i = 0; i < noisy.size(); ++i) {
        if (!noisy.points[i].valid() || !clean.points[i].valid() || !std::isfinite(sig[i])) continue;
        const double z = (range(noisy.points[i]) - range(clean.points[i])) / sig[i];
        s2 += z * z;
        ++n;
      }
    }
    const double ratio = std::sqrt(s2 / n);
    EXPECT_NEAR(ratio, 1.0, 0.10) << "sigma " << sigma_mm;
    // "About 3 mm at 1 m on skin": the model's sigma for skin at normal incidence at r metres
    // is sigma_mm * r^2 (amplitude ~ 1/r^2): check the centre pixel of the chest.
    Frame clean = cam.render(0, false);
    auto sig = cam.noiseSigmaM(clean);
    const size_t centre = static_cast<size_t>(72) * 176 + 88;
    const double r = range(clean.points[centre]);
    EXPECT_NEAR(sig[centre] * 1e3, sigma_mm * r * r, 0.05 * sigma_mm * r * r);
  }
}

TEST(Simulator, TruthMatchesRenderedSurface) {
  SimulatedPatientConfig cfg;
  cfg.flying_pixels = false;
  cfg.tilt_deg = 7;
  cfg.breathing.pattern = BreathingPattern::Mixed;
  SimulatedPatientCamera cam(cfg);
  for (int k : {0, 37, 90}) {
    Frame f = cam.render(k, false);
    const double t = k / cfg.fps;
    size_t torso = 0;
    double worst = 0;
    for (const auto& p : f.points) {
      if (!p.valid()) continue;
      double w[3];
      cam.cameraToWorld(p, w);
      const double h = cam.torsoHeightM(w[0], w[1], t);
      if (!std::isfinite(h) || w[2] < 0.01) continue;  // not the torso
      worst = std::max(worst, std::fabs(w[2] - h));
      ++torso;
    }
    EXPECT_GT(torso, f.size() / 4);
    EXPECT_LT(worst * 1e3, 0.01) << "frame " << k;  // < 10 um
  }
  // The surface moves by the truth: the chest-top height difference between two frames equals
  // the thoracic truth difference (the top is well inside the thoracic region).
  SimTruth a = cam.truth(0), b = cam.truth(50);
  const double Y = 0.2;
  const double dh = cam.torsoHeightM(0, Y, 50 / cfg.fps) - cam.torsoHeightM(0, Y, 0);
  EXPECT_NEAR(dh * 1e3, b.thorax_mm - a.thorax_mm, 1e-6);
  const double dha = cam.torsoHeightM(0, -0.2, 50 / cfg.fps) - cam.torsoHeightM(0, -0.2, 0);
  EXPECT_NEAR(dha * 1e3, b.abdomen_mm - a.abdomen_mm, 1e-6);
}

TEST(Simulator, SeededAndReproducible) {
  SimulatedPatientConfig cfg;
  cfg.breathing.seed = 5;
  SimulatedPatientCamera a(cfg), b(cfg);
  cfg.breathing.seed = 6;
  SimulatedPatientCamera c(cfg);
  Frame fa = a.render(17), fb = b.render(17), fc = c.render(17);
  size_t same = 0, diff = 0;
  for (size_t i = 0; i < fa.size(); ++i) {
    if (!fa.points[i].valid()) continue;
    same += fa.points[i].z == fb.points[i].z;
    diff += fa.points[i].z != fc.points[i].z;
  }
  EXPECT_EQ(same, fa.validCount());
  EXPECT_GT(diff, fa.validCount() / 2);
  EXPECT_NE(a.truth(60).abdomen_mm, c.truth(60).abdomen_mm);
}

TEST(Simulator, MarkersAreBrightAndTracked) {
  SimulatedPatientConfig cfg;
  cfg.markers = true;
  SimulatedPatientCamera cam(cfg);
  Frame f = cam.render(10, false);
  SimTruth t = cam.truth(10);
  ASSERT_EQ(t.markers.size(), 6u);
  const auto in = cam.intrinsics();
  for (auto& m : t.markers) {
    const int u = static_cast<int>(std::lround(in.fx * m.x / m.z + in.cx));
    const int v = static_cast<int>(std::lround(in.fy * m.y / m.z + in.cy));
    ASSERT_TRUE(u > 5 && v > 5 && u < 170 && v < 138);
    const float on = f.amplitude[static_cast<size_t>(v) * 176 + u];
    const float off = f.amplitude[static_cast<size_t>(v) * 176 + u + 5];  // 5 px = 2.5 cm away
    EXPECT_GT(on, 3.0f * off) << "marker " << m.id;
    // The marker's truth position is the measured surface point.
    const Point3f& p = f.points[static_cast<size_t>(v) * 176 + u];
    EXPECT_LT(std::hypot(p.x - m.x, p.y - m.y, p.z - m.z), 0.006);
  }
}

TEST(Simulator, RangeWrapsPastUnambiguousRange) {
  SimulatedPatientConfig cfg;
  cfg.modulation_mhz = 100.0;  // c / 2f = 1.499 m: the floor (2.0 m) wraps to ~0.5 m
  cfg.noise_mm = 0;
  SimulatedPatientCamera cam(cfg);
  Frame f = cam.render(0, false);
  const Point3f& corner = f.at(2, 2);
  ASSERT_TRUE(corner.valid());
  EXPECT_LT(range(corner), 1.0);
  EXPECT_GT(range(corner), 0.3);
}

TEST(Simulator, LowAmplitudePixelsAreInvalid) {
  SimulatedPatientConfig cfg;
  cfg.camera_height_m = 1.5;  // the floor is 2.3 m away and dark: part of it drops out
  SimulatedPatientCamera cam(cfg);
  Frame f = cam.render(0);
  size_t invalid = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    if (!f.points[i].valid()) {
      ++invalid;
      EXPECT_LT(f.amplitude[i], 0.06 * 0.5 * 10000 + 1e-3);
    } else {
      EXPECT_GE(f.amplitude[i], 0.06 * 0.5 * 10000 - 1e-3);
    }
  }
  EXPECT_GT(invalid, 0u);
}

TEST(Simulator, PatternsAndSwitch) {
  auto amplitudes = [](BreathingPattern p, double t0, double t1, double* th, double* ab) {
    BreathingConfig c;
    c.pattern = p;
    c.irregular = false;
    c.switch_time_s = 40;
    BreathingModel m(c);
    double th_lo = 1e9, th_hi = -1e9, ab_lo = 1e9, ab_hi = -1e9;
    for (double t = t0; t < t1; t += 0.04) {
      auto s = m.at(t);
      th_lo = std::min(th_lo, s.thorax_mm);
      th_hi = std::max(th_hi, s.thorax_mm);
      ab_lo = std::min(ab_lo, s.abdomen_mm);
      ab_hi = std::max(ab_hi, s.abdomen_mm);
    }
    *th = th_hi - th_lo;
    *ab = ab_hi - ab_lo;
  };
  double th, ab;
  amplitudes(BreathingPattern::Abdominal, 0, 20, &th, &ab);
  EXPECT_GT(ab, 3 * th);
  amplitudes(BreathingPattern::Thoracic, 0, 20, &th, &ab);
  EXPECT_GT(th, 3 * ab);
  amplitudes(BreathingPattern::Switch, 0, 30, &th, &ab);
  EXPECT_GT(ab, 3 * th);
  amplitudes(BreathingPattern::Switch, 50, 80, &th, &ab);
  EXPECT_GT(th, 3 * ab);
  // Irregular breathing: periods vary breath to breath.
  BreathingConfig c;
  c.seed = 3;
  BreathingModel m(c);
  std::vector<double> starts;
  double prev = m.at(0).phase;
  for (double t = 0.04; t < 120; t += 0.04) {
    double ph = m.at(t).phase;
    if (ph < prev - 0.5) starts.push_back(t);
    prev = ph;
  }
  ASSERT_GT(starts.size(), 10u);
  std::vector<double> periods;
  for (size_t i = 1; i < starts.size(); ++i) periods.push_back(starts[i] - starts[i - 1]);
  EXPECT_GT(test::stdDev(periods), 0.05);
}

TEST(Simulator, UnplugShowsLostAndReplugRecovers) {
  SimulatedPatientConfig cfg;
  cfg.realtime = true;
  cfg.fps = 30;
  SimulatedPatientCamera cam(cfg);
  std::atomic<int> frames{0};
  ASSERT_TRUE(cam.start([&](FramePtr) { ++frames; }));
  ASSERT_TRUE(test::waitFor([&] { return frames >= 5; }, 10));
  cam.setUnplugged(true);
  ASSERT_TRUE(test::waitFor([&] { return cam.status().state == SourceState::Lost; }, 5));
  EXPECT_FALSE(cam.status().message.empty());
  const int at_loss = frames;
  cam.setUnplugged(false);
  ASSERT_TRUE(test::waitFor([&] { return cam.status().state == SourceState::Streaming && frames > at_loss + 3; }, 10));
  EXPECT_GE(cam.status().reconnects, 1u);
  cam.stop();
  EXPECT_EQ(cam.status().state, SourceState::Closed);
}

}  // namespace
}  // namespace tofgate
