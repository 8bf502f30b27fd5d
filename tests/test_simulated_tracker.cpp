// Issue 14 §2: the simulated MicronTracker - unique templates, identification from unlabelled
// XPoints, noise like the Hx40's, visibility and occlusion, the frame rate falling with the
// number of markers, its own clock; no wrong identity in 10 minutes with occlusions.
#include <cmath>
#include <cstdio>

#include "test_util.h"
#include "tofgate/devices/simulated_tracker.h"

namespace tofgate {
namespace {

TEST(MarkerTemplatesTest, AmbiguousTemplatesAreRejectedAtDefinition) {
  MarkerTemplates t;
  std::string why;
  EXPECT_TRUE(t.add("A", {30, 18, 90}, &why)) << why;
  EXPECT_FALSE(t.add("B", {30.5, 18.5, 92}, &why));
  EXPECT_NE(why.find("taken for A"), std::string::npos) << why;
  EXPECT_FALSE(t.add("C", {20, 18, 60}, &why)) << "long ~ short";
  EXPECT_FALSE(t.add("D", {30, 15, 175}, &why)) << "angle outside 8-172";
  // Sides 28, 18 at 40 deg: the third side is 18.3 and the angle at the long end 39 deg - read
  // from that corner the same facet (28, 18.3, 39): a tracker could not tell where its base is.
  EXPECT_FALSE(t.add("F", {28.06, 17.98, 39.9}, &why));
  EXPECT_NE(why.find("another corner"), std::string::npos) << why;
  EXPECT_TRUE(t.add("E", {30, 18, 100}, &why)) << why;  // angle differs by > 2 tolerances
  EXPECT_EQ(t.size(), 2u);
}

TEST(MarkerTemplatesTest, IdentifiesFromUnlabelledPointsAndRejectsDuplicates) {
  MarkerTemplates t;
  ASSERT_TRUE(t.add("A", {30, 18, 90}, nullptr));
  ASSERT_TRUE(t.add("B", {34, 14, 40}, nullptr));
  auto facet = [](const Eigen::Vector3d& o, const FacetTemplate& f, double spin) {
    const Eigen::Vector3d e1(std::cos(spin), std::sin(spin), 0), e2(-std::sin(spin), std::cos(spin), 0);
    const double a = f.angle_deg * M_PI / 180;
    return std::vector<Eigen::Vector3d>{o, o + f.long_mm * e1, o + f.short_mm * (std::cos(a) * e1 + std::sin(a) * e2)};
  };
  std::vector<Eigen::Vector3d> pts;
  for (auto& p : facet({0, 0, 1000}, t.facet(1), 0.3)) pts.push_back(p);
  for (auto& p : facet({100, 20, 1010}, t.facet(0), 2.0)) pts.push_back(p);
  std::swap(pts[0], pts[4]);  // order carries no meaning
  MarkerTemplates::Result r = t.identify(pts);
  ASSERT_EQ(r.found.size(), 2u);
  EXPECT_TRUE(r.ambiguous.empty());
  for (const auto& f : r.found) {
    const Eigen::Vector3d base = f.marker == 0 ? Eigen::Vector3d(100, 20, 1010) : Eigen::Vector3d(0, 0, 1000);
    EXPECT_LT((pts[f.base] - base).norm(), 1e-9) << t.name(f.marker);
  }
  // A second copy of A in view: A is ambiguous, not identified twice or wrongly.
  for (auto& p : facet({-120, 0, 990}, t.facet(0), 1.0)) pts.push_back(p);
  r = t.identify(pts);
  ASSERT_EQ(r.found.size(), 1u);
  EXPECT_EQ(r.found[0].marker, 1u);
  ASSERT_EQ(r.ambiguous.size(), 1u);
  EXPECT_EQ(r.ambiguous[0], 0u);
}

SimulatedTracker makeTracker(std::uint64_t seed, int markers = 12, bool reference = true) {
  SimulatedPatientConfig p;
  p.breathing.seed = seed;
  SimulatedTrackerConfig c;
  c.seed = seed;
  c.skin_markers = markers;
  c.reference_marker = reference;
  c.realtime = false;
  return SimulatedTracker(p, c);
}

TEST(SimulatedTrackerTest, NoiseRateClockAndVisibility) {
  SimulatedTracker tr = makeTracker(1);
  ASSERT_EQ(tr.templates().size(), 13u);
  TrackerSample s;
  TrackerTruth truth;
  double err2 = 0, axial2 = 0;
  size_t n = 0, frames = 0, ok_total = 0;
  double t_first = NAN, t_last = 0, sim_last = 0;
  for (int f = 0; f < 600; ++f) {
    tr.next(&s, &truth);
    ++frames;
    if (f == 0) t_first = s.t_s;
    t_last = s.t_s;
    sim_last = truth.t_sim_s;
    ASSERT_EQ(s.tools.size(), 13u);
    for (size_t m = 0; m < s.tools.size(); ++m) {
      if (!s.tools[m].ok()) continue;
      ++ok_total;
      EXPECT_TRUE(truth.visible[m]);
      const Eigen::Vector3d e = s.tools[m].p_mm - truth.p_mm[m];
      err2 += e.squaredNorm();
      const Eigen::Vector3d ray = truth.p_mm[m].normalized();
      axial2 += std::pow(e.dot(ray), 2);
      ++n;
    }
  }
  const double rms = std::sqrt(err2 / n), axial = std::sqrt(axial2 / n), lateral = std::sqrt((err2 - axial2) / n / 2);
  const double rate = (frames - 1) / (t_last - t_first);
  std::printf(
      "[ tracker ] %zu frames, %.2f markers OK per frame, rate %.2f Hz, position RMS %.3f mm (axial %.3f, "
      "lateral %.3f per axis), clock offset %.3f s\n",
      frames, double(ok_total) / frames, rate, rms, axial, lateral, t_last - sim_last);
  EXPECT_NEAR(rms, 0.2, 0.03);
  EXPECT_GT(axial, 1.7 * lateral) << "larger along the viewing ray";
  EXPECT_GT(double(ok_total) / frames, 10.0) << "most of the 13 markers in view";
  EXPECT_GT(rate, 5.0);
  EXPECT_LT(rate, 7.5);
  EXPECT_NEAR(t_last - sim_last, tr.clockOffsetS(), 0.005);
  EXPECT_EQ(tr.wrongIdentities(), 0u);
  // One marker: about 20 Hz.
  SimulatedTracker one = makeTracker(2, 1, false);
  for (int f = 0; f < 100; ++f) one.next(&s, &truth);
  const double t0 = s.t_s;
  for (int f = 0; f < 100; ++f) one.next(&s, &truth);
  EXPECT_NEAR(100 / (s.t_s - t0), 20.0, 2.0);
}

// The markers move with the ToF simulator's breathing: the AP motion of an abdominal marker is
// the simulator's abdominal displacement (table normal, in the tracker frame).
TEST(SimulatedTrackerTest, MarkersBreatheWithThePatient) {
  SimulatedTracker tr = makeTracker(3);
  double lo = INFINITY, hi = -INFINITY;
  for (double t = 0; t < 20; t += 0.05) {
    const double z = tr.truePositionMm(10, t).norm();  // a lower-row (abdominal) marker
    lo = std::min(lo, z);
    hi = std::max(hi, z);
  }
  EXPECT_GT(hi - lo, 4.0);
  EXPECT_LT(hi - lo, 30.0);
  // The reference marker on the table does not move.
  EXPECT_LT((tr.truePositionMm(12, 0) - tr.truePositionMm(12, 7.3)).norm(), 1e-9);
}

TEST(SimulatedTrackerTest, NoWrongIdentityInTenMinutesWithOcclusions) {
  for (std::uint64_t seed : {1ull, 2ull, 3ull, 4ull, 5ull}) {
    SimulatedTracker tr = makeTracker(seed);
    TrackerSample s;
    TrackerTruth truth;
    size_t occluded = 0, frames = 0;
    while (true) {
      tr.next(&s, &truth);
      ++frames;
      for (bool v : truth.visible) occluded += !v;
      if (truth.t_sim_s > (test::quick() ? 60.0 : 600.0)) break;
    }
    std::printf(
        "[ tracker ] seed %llu: %zu frames, %zu marker-frames out of view, %llu ambiguous rejections, "
        "%llu wrong identities\n",
        (unsigned long long)seed, frames, occluded, (unsigned long long)tr.ambiguousRejections(),
        (unsigned long long)tr.wrongIdentities());
    EXPECT_GT(occluded, 0u) << "occlusions happened";
    EXPECT_EQ(tr.wrongIdentities(), 0u);
  }
}

}  // namespace
}  // namespace tofgate
