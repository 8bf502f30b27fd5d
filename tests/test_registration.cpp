// Registration (issue 5; seed paper 001 §2.3): Horn's rigid alignment and NICP on a synthetic
// organized pair (core only) with progress and cancel, and the pairing of markers by id.
#include <cmath>

#include "test_util.h"
#include "tofgate/registration/horn.h"
#include "tofgate/registration/nicp.h"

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
  EXPECT_THROW(hornRigid({{0, 0, 1}, {0.1, 0, 1}, {0.2, 0, 1}}, {{0, 0, 1}, {0.1, 0, 1}, {0.2, 0, 1}}),
               RegistrationError);
  EXPECT_THROW(hornRigid(a, {b[0], b[1], b[2]}), RegistrationError);
}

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

// One pairing by id for the registration, `register --tracker` and the workstation: markers
// both frames have, in the source's order, each with its own partner.
TEST(Registration, MarkersPairByIdInTheSourceOrder) {
  const std::vector<Marker> s = {{3, {0.3, 0, 1}}, {1, {0.1, 0, 1}}, {2, {0.2, 0, 1}}};
  const std::vector<Marker> t = {{2, {0.2, 0, 1.01}}, {9, {0.9, 0, 1}}, {3, {0.3, 0, 1.01}}};
  const MarkerPairs p = pairMarkersById(s, t);
  ASSERT_EQ(p.size(), 2u);
  ASSERT_EQ(p.target.size(), 2u);
  EXPECT_EQ(p.source[0].id, 3);
  EXPECT_EQ(p.source[1].id, 2);
  for (size_t k = 0; k < p.size(); ++k) {
    EXPECT_EQ(p.source[k].id, p.target[k].id);
    EXPECT_NEAR(p.target[k].p.z() - p.source[k].p.z(), 0.01, 1e-12);
  }
  EXPECT_EQ(pairMarkersById(s, {}).size(), 0u);
}

}  // namespace
}  // namespace tofgate
