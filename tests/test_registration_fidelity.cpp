// Issue 12 §3-4: non-rigid registration with markers on pairs the method was not tuned on -
// simulatePair(seed): torso shape and pose, flying pixels, range error and dropouts drawn per
// seed; an abdominal bulge of 14-20 mm, 4-10 mm superior-inferior sliding that fades across the
// thorax/abdomen boundary, 2-4 % lateral expansion, flanks the inhale view loses; nine markers.
// True error = |registered - truth| over every source point. Figures per seed, asserted for the
// worst.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "test_util.h"
#include "tofgate/devices/simulated_pair.h"
#include "tofgate/registration/marker_field.h"
#include "tofgate/registration/nicp.h"

namespace tofgate {
namespace {

std::vector<std::uint64_t> seeds() {
  if (test::quick()) return {2};
  return {1, 2, 3, 4, 5, 6};
}

NicpResult registerPair(const SimulatedPair& sp, NicpParams p = {}) {
  return registerNonRigid(sp.source, sp.target, sp.markers_source, sp.markers_target, p, &sp.source_truth);
}

// Scale 1 (like the independent pair of the issue: 18 mm bulge, 6 mm SI, 3 % lateral) and 1.6x.
TEST(RegistrationFidelity, MarkersCarryTheSlidingToTheSurface) {
  struct Figures {
    double worst_mean = 0, worst_p95 = 0;
  } fig[2];
  const double scales[2] = {1.0, 1.6};
  for (int si = 0; si < (test::quick() ? 1 : 2); ++si) {
    for (std::uint64_t seed : seeds()) {
      PairConfig pc;
      pc.seed = seed;
      pc.scale = scales[si];
      const SimulatedPair sp = simulatePair(pc);
      const NicpResult r = registerPair(sp);
      const NicpMetrics& m = r.metrics;
      std::printf(
          "[ nicp ] scale %.1f seed %llu (bulge %.1f mm, SI %.1f mm, lateral %.1f %%): true error mean %.2f "
          "p95 %.2f mm (before %.2f), border %.2f (before %.2f), interior %.2f, markers %.2f mm, %.2f s\n",
          pc.scale, (unsigned long long)seed, sp.deformation.bulge_mm, sp.deformation.si_mm,
          sp.deformation.lateral_percent, m.truth_mean_mm, m.truth_p95_mm, m.before_truth_mean_mm,
          m.truth_border_mean_mm, m.before_truth_border_mean_mm, m.truth_interior_mean_mm, m.marker_error_mm,
          r.seconds);
      EXPECT_EQ(r.correspondence, Correspondence::DynamicMarkers) << "auto with 9 markers";
      EXPECT_TRUE(r.marker_field);
      EXPECT_EQ(r.markers_used, 9u);
      EXPECT_TRUE(r.warnings.empty());
      EXPECT_LE(m.truth_mean_mm, si == 0 ? 1.5 : 2.5) << "seed " << seed;
      EXPECT_LE(m.truth_p95_mm, si == 0 ? 3.0 : 5.0) << "seed " << seed;
      EXPECT_LE(m.marker_error_mm, 1.0) << "seed " << seed;
      // The border never gets worse than at the start, at any stage.
      ASSERT_GE(r.stages.size(), 3u);
      EXPECT_EQ(r.stages.front().name, "start");
      for (const NicpStage& st : r.stages)
        EXPECT_LE(st.truth_border_mean_mm, r.stages.front().truth_border_mean_mm) << st.name << " seed " << seed;
      fig[si].worst_mean = std::max(fig[si].worst_mean, m.truth_mean_mm);
      fig[si].worst_p95 = std::max(fig[si].worst_p95, m.truth_p95_mm);
    }
  }
  std::printf("[ nicp ] worst seed: scale 1 mean %.2f p95 %.2f mm; scale 1.6 mean %.2f p95 %.2f mm\n",
              fig[0].worst_mean, fig[0].worst_p95, fig[1].worst_mean, fig[1].worst_p95);
}

// The markers' field is what carries the sliding: without it (the earlier method) the same
// pairs are clearly worse; Euclidean without markers worse still.
TEST(RegistrationFidelity, WithoutTheMarkerFieldTheSlidingIsLost) {
  for (std::uint64_t seed : seeds()) {
    PairConfig pc;
    pc.seed = seed;
    const SimulatedPair sp = simulatePair(pc);
    const double with = registerPair(sp).metrics.truth_mean_mm;
    NicpParams nf;
    nf.marker_field = false;
    const double without = registerPair(sp, nf).metrics.truth_mean_mm;
    std::printf("[ nicp ] seed %llu: marker field %.2f mm, without %.2f mm\n", (unsigned long long)seed, with, without);
    EXPECT_LT(with, 0.85 * without) << "seed " << seed;
    if (test::quick()) continue;
    const NicpResult e = registerNonRigid(sp.source, sp.target, {}, {}, NicpParams{}, &sp.source_truth);
    EXPECT_EQ(e.correspondence, Correspondence::Euclidean) << "auto without markers";
    EXPECT_GT(e.metrics.truth_mean_mm, with) << "seed " << seed;
  }
}

// The field itself (MarkerField): a sheet sliding 10 mm along y under a 3 x 3 grid (70 mm
// spacing) with a 12 mm bulge at its centre. The sliding carries across the body (x) and down
// the flanks (z) much farther than along y; the bulge stays local in every direction; the
// markers are reproduced.
TEST(MarkerFieldTest, SlidingCarriesAcrossTheBodyTheBulgeStaysLocal) {
  std::vector<Eigen::Vector3d> from, to;
  for (double y : {-70.0, 0.0, 70.0})
    for (double x : {-70.0, 0.0, 70.0}) {
      from.emplace_back(x, y, 1000.0);
      const double bulge = -12.0 * std::exp(-(x * x + y * y) / (2 * 90.0 * 90.0));
      to.emplace_back(x, y - 10.0, 1000.0 + bulge);
    }
  MarkerField f;
  f.fit(from, to);
  EXPECT_NEAR(f.slidingDirection().y(), -1.0, 1e-6);
  for (size_t i = 0; i < from.size(); ++i) EXPECT_LT((from[i] + f.at(from[i]) - to[i]).norm(), 0.1);
  const double lateral = f.at({200.0, 0.0, 1000.0}).y();  // 130 mm beyond the outer column
  const double flank = f.at({200.0, 0.0, 920.0}).y();     // and 80 mm down the flank
  const double along = f.at({0.0, 200.0, 1000.0}).y();    // 130 mm beyond the last row
  std::printf("[ field ] sliding -10 mm: lateral %.2f, flank %.2f, along %.2f mm\n", lateral, flank, along);
  EXPECT_LT(lateral, -7.0);
  EXPECT_NEAR(flank, lateral, 1e-9) << "no decay along the normal for the sliding";
  EXPECT_GT(along, -5.0);
  EXPECT_GT(f.at({200.0, 0.0, 1000.0}).z(), -3.0) << "the bulge does not spread laterally";
  // No sliding: one isotropic field, no direction.
  std::vector<Eigen::Vector3d> bulge_only = from;
  for (auto& p : bulge_only) p.z() -= 5.0;
  MarkerField g;
  g.fit(from, bulge_only);
  EXPECT_EQ(g.slidingDirection().norm(), 0.0);
  EXPECT_NEAR(g.at(from[4]).z(), -5.0, 0.05);
}

// Bad marker input: clear errors, or a warning and the pair dropped - never a silently worse
// registration.
TEST(RegistrationFidelity, BadMarkersGetAnErrorOrAWarning) {
  PairConfig pc;
  pc.seed = 2;
  const SimulatedPair sp = simulatePair(pc);
  // All markers 0.5 m off the surface (another frame, or metres read as something else).
  std::vector<Marker> off = sp.markers_source, off_t = sp.markers_target;
  for (auto& m : off) m.p.z() += 0.5;
  for (auto& m : off_t) m.p.z() += 0.5;
  try {
    registerNonRigid(sp.source, sp.target, off, off_t, NicpParams{});
    ADD_FAILURE() << "markers off the surface were accepted";
  } catch (const RegistrationError& e) {
    EXPECT_NE(std::string(e.what()).find("farther than 15 mm"), std::string::npos) << e.what();
  }
  // The target markers in reverse order of ids (a 3 x 3 grid read backwards: a 180 deg turn).
  std::vector<Marker> flipped = sp.markers_target;
  for (size_t k = 0; k < flipped.size(); ++k) flipped[k].id = sp.markers_target[flipped.size() - 1 - k].id;
  try {
    registerNonRigid(sp.source, sp.target, sp.markers_source, flipped, NicpParams{});
    ADD_FAILURE() << "a flipped marker order was accepted";
  } catch (const RegistrationError& e) {
    EXPECT_NE(std::string(e.what()).find("mismatched"), std::string::npos) << e.what();
  }
  // Two ids swapped (markers 1 and 9, 230 mm apart): both dropped with a warning, the rest used.
  std::vector<Marker> swapped = sp.markers_target;
  std::swap(swapped.front().id, swapped.back().id);
  const NicpResult r =
      registerNonRigid(sp.source, sp.target, sp.markers_source, swapped, NicpParams{}, &sp.source_truth);
  EXPECT_EQ(r.markers_used, 7u);
  ASSERT_EQ(r.warnings.size(), 2u);
  EXPECT_NE(r.warnings[0].find("swapped ids"), std::string::npos) << r.warnings[0];
  EXPECT_LE(r.metrics.truth_mean_mm, 2.0);
}

// Issue 12's wall time: within a stiffness stage the later iterations reuse the stage's
// factorisation (conjugate gradients preconditioned by it), and CHOLMOD is the default when
// built in. Neither may change the registration: every configuration gives the previous
// default's points (SimplicialLDLT refactorised every iteration) to a micrometre.
TEST(RegistrationSolvers, ReusedFactorisationAndCholmodGiveTheSameRegistration) {
  PairConfig pc;
  pc.seed = 2;
  const SimulatedPair sp = simulatePair(pc);
  NicpParams prev;
  prev.solver = NicpSolver::SimplicialLDLT;
  prev.reuse_factorisation = false;
  const NicpResult ref = registerPair(sp, prev);
  EXPECT_EQ(ref.factorisations, ref.iterations);
  EXPECT_EQ(ref.cg_iterations, 0);
  EXPECT_EQ(NicpParams{}.solver, cholmodAvailable() ? NicpSolver::Cholmod : NicpSolver::SimplicialLDLT);
  EXPECT_TRUE(NicpParams{}.reuse_factorisation);
  struct Case {
    const char* name;
    NicpSolver solver;
    bool reuse;
    int max_cg;
  };
  std::vector<Case> cases{
      {"ldlt + reuse", NicpSolver::SimplicialLDLT, true, 40},
      {"ldlt + reuse, CG limit 0 (falls back to refactorising)", NicpSolver::SimplicialLDLT, true, 0}};
  if (cholmodAvailable()) {
    cases.push_back({"cholmod + reuse (default)", NicpSolver::Cholmod, true, 40});
    if (!test::quick()) cases.push_back({"cholmod", NicpSolver::Cholmod, false, 40});
  }
  const int stages = static_cast<int>(prev.stiffness.size());
  for (const Case& c : cases) {
    NicpParams p = prev;
    p.solver = c.solver;
    p.reuse_factorisation = c.reuse;
    p.reuse_max_cg = c.max_cg;
    const NicpResult r = registerPair(sp, p);
    std::printf(
        "[ nicp ] %s: %d iterations, %d factorisations, %d CG steps, %.2f s (previous default %.2f s), "
        "true error %.4f mm (%.4f)\n",
        c.name, r.iterations, r.factorisations, r.cg_iterations, r.seconds, ref.seconds, r.metrics.truth_mean_mm,
        ref.metrics.truth_mean_mm);
    EXPECT_EQ(r.iterations, ref.iterations) << c.name;
    if (c.reuse && c.max_cg > 0) {
      // One factorisation per stage; the second iteration of each took a few CG steps.
      EXPECT_EQ(r.factorisations, stages) << c.name;
      EXPECT_GT(r.cg_iterations, 0) << c.name;
      EXPECT_LE(r.cg_iterations, (ref.iterations - stages) * c.max_cg) << c.name;
    } else {
      EXPECT_EQ(r.factorisations, r.iterations) << c.name;
    }
    double worst_um = 0;
    ASSERT_EQ(r.registered.size(), ref.registered.size());
    for (size_t i = 0; i < r.registered.size(); ++i) {
      const Point3f &a = r.registered.points[i], &b = ref.registered.points[i];
      ASSERT_EQ(a.valid(), b.valid()) << i;
      if (!a.valid()) continue;
      worst_um = std::max({worst_um, 1e6 * std::abs(a.x - b.x), 1e6 * std::abs(a.y - b.y), 1e6 * std::abs(a.z - b.z)});
    }
    EXPECT_LT(worst_um, 1.0) << c.name << ": registered points differ from the previous default";
    EXPECT_NEAR(r.metrics.truth_mean_mm, ref.metrics.truth_mean_mm, 1e-4) << c.name;
  }
}

}  // namespace
}  // namespace tofgate
