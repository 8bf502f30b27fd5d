// Surface analysis (issue 3 §1-2): normals, planes, the table with and without a patient,
// patient segmentation, robustness to holes, occlusion and empty frames.
#include <random>

#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/pcd_io.h"
#include "tofgate/signal/roi.h"
#include "tofgate/surface/plane_detection.h"
#include "tofgate/surface/table.h"

namespace tofgate {
namespace {

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

Plane trueTable(const SimulatedPatientCamera& cam) {
  double n[3], c;
  cam.tablePlane(n, &c);
  Plane p;
  p.normal = Eigen::Vector3d(n[0], n[1], n[2]);
  p.distance_m = c;
  return p;
}

TEST(Normals, CentralDifferencesOnAPlane) {
  Frame f(20, 20);
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.1, -1).normalized();
  for (int v = 0; v < 20; ++v)
    for (int u = 0; u < 20; ++u) {
      // Points on the plane n.p = -1 along rays.
      Eigen::Vector3d r((u - 10) * 0.02, (v - 10) * 0.02, 1.0);
      Eigen::Vector3d p = r * (-1.0 / n.dot(r));
      f.at(u, v) = Point3f{float(p.x()), float(p.y()), float(p.z())};
    }
  f.at(5, 5) = Point3f{};  // a hole
  NormalMap nm;
  computeNormals(f, 1, 50, nm);
  size_t ok = 0;
  for (int v = 1; v < 19; ++v)
    for (int u = 1; u < 19; ++u) {
      const auto& m = nm.normals[v * 20 + u];
      if (!m.allFinite()) continue;
      EXPECT_LT(angleDeg(m.cast<double>(), n), 0.01);
      ++ok;
    }
  EXPECT_EQ(ok, 18u * 18u - 1u);  // only the hole: its neighbours use the pixel beyond it
}

class TableDetection : public ::testing::TestWithParam<std::tuple<double, bool, double>> {};

TEST_P(TableDetection, FindsTheTrueTable) {
  const auto [tilt, empty, height] = GetParam();
  SimulatedPatientConfig cfg;
  cfg.tilt_deg = tilt;
  cfg.empty_table = empty;
  cfg.camera_height_m = height;
  SimulatedPatientCamera cam(cfg);
  PlaneDetector det;
  const Plane truth = trueTable(cam);
  for (int k : {0, 40}) {
    Frame f = cam.render(k);
    auto planes = det.detect(f);
    const int ti = chooseTable(planes, f.validCount());
    ASSERT_GE(ti, 0);
    EXPECT_LT(angleDeg(planes[ti].plane.normal, truth.normal), 0.5);
    EXPECT_NEAR(planes[ti].plane.distance_m, truth.distance_m, 0.003);
    EXPECT_GT(planes[ti].bbox_size_m[1], 0.4);  // the table runs the length of the view
  }
}

INSTANTIATE_TEST_SUITE_P(TiltsAndHeights, TableDetection,
                         ::testing::Values(std::make_tuple(0.0, false, 1.2), std::make_tuple(0.0, true, 1.2),
                                           std::make_tuple(12.0, false, 1.0), std::make_tuple(-10.0, true, 1.5),
                                           std::make_tuple(5.0, false, 1.4)));

TEST(TableEstimator, AWrongEarlyEstimateDoesNotLockOutTheTable) {
  Plane table, chest;
  table.normal = Eigen::Vector3d(0, 0, -1);
  table.distance_m = 1.2;
  chest.normal = Eigen::Vector3d(0.24, 0.05, -0.97).normalized();  // a flat chest patch won once
  chest.distance_m = 0.975;
  TableEstimator est;
  est.add(table);
  est.add(chest);
  est.add(table);
  for (int k = 0; k < 10; ++k) {
    Plane t = table;
    t.distance_m += 0.001 * (k % 3 - 1);
    est.add(t);
  }
  EXPECT_EQ(est.count(), 12u);
  EXPECT_EQ(est.total(), 13u);
  EXPECT_NEAR(est.mean()->distance_m, 1.2, 0.001);
  EXPECT_GT(est.mean()->normal.dot(table.normal), std::cos(0.1 * M_PI / 180));
}

TEST(PatientSegmentation, SegmentsTheTorsoOnly) {
  SimulatedPatientConfig cfg;
  cfg.flying_pixels = true;
  SimulatedPatientCamera cam(cfg);
  Frame f = cam.render(3);
  PatientMask pm = segmentPatient(f, trueTable(cam));
  ASSERT_FALSE(pm.empty());
  size_t wrong = 0, torso = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    if (!f.points[i].valid()) continue;
    double w[3];
    cam.cameraToWorld(f.points[i], w);
    const bool is_torso = w[2] > 0.04;  // clearly above the table
    torso += is_torso;
    if (pm.mask[i] && w[2] < 0.02) ++wrong;
  }
  EXPECT_EQ(wrong, 0u);
  EXPECT_GT(pm.count, torso * 95 / 100);
  // The torso extends past both image ends.
  EXPECT_EQ(pm.row_min, 0);
  EXPECT_EQ(pm.row_max, 143);
  auto rois = initialRois(pm, HeadDirection::Up);
  ASSERT_EQ(rois.size(), 2u);
  EXPECT_EQ(rois[0].name, "thorax");
  EXPECT_LT(rois[0].polygon[0].y(), rois[1].polygon[0].y());  // thorax towards row 0
}

TEST(PlaneDetection, EmptyAndNanFloodFramesAreHandled) {
  PlaneDetector det;
  Frame empty(176, 144);
  EXPECT_TRUE(det.detect(empty).empty());
  Frame zero;
  EXPECT_TRUE(det.detect(zero).empty());
  // Random scatter: no plane with many points; no crash.
  Frame noise(176, 144);
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.5f, 2.5f);
  for (auto& p : noise.points)
    if (rng() % 3) p = Point3f{u(rng) - 1.5f, u(rng) - 1.5f, u(rng)};
  for (auto& d : det.detect(noise)) EXPECT_LT(d.inliers, 2000u);
  Plane t;
  EXPECT_TRUE(segmentPatient(empty, t).empty());
}

TEST(PlaneDetection, RobustToHolesAndAnArmAcrossTheChest) {
  SimulatedPatientCamera cam;
  Frame f = cam.render(5);
  std::mt19937 rng(4);
  for (auto& p : f.points)
    if (rng() % 5 == 0) p = Point3f{};  // 20 % dropouts
  // An arm: a 6 cm band of points 15 cm above the chest across the image.
  for (int v = 30; v < 42; ++v)
    for (int u = 20; u < 156; ++u) {
      Point3f& p = f.at(u, v);
      if (!p.valid()) continue;
      const float s = (p.z - 0.15f) / p.z;
      p = Point3f{p.x * s, p.y * s, p.z * s};
    }
  PlaneDetector det;
  auto planes = det.detect(f);
  const int ti = chooseTable(planes, f.validCount());
  ASSERT_GE(ti, 0);
  EXPECT_LT(angleDeg(planes[ti].plane.normal, trueTable(cam).normal), 1.0);
  EXPECT_NEAR(planes[ti].plane.distance_m, 1.2, 0.005);
}

TEST(PlaneDetection, RealCloudsHaveTheirTable) {
  for (const char* name : {"table_scene_mug_stereo_textured.pcd", "frame_20121214T142255.814212.pcd"}) {
    Frame f = readPcd(test::dataDir() + "/pcl/" + name);
    PlaneDetector det;
    auto planes = det.detect(f);
    const int ti = chooseTable(planes, f.validCount());
    ASSERT_GE(ti, 0) << name;
    EXPECT_GT(planes[ti].inliers, f.validCount() / 4) << name;
    EXPECT_LT(planes[ti].rms_mm, 5.0) << name;
  }
}

// The SIMD passes against straightforward references on a noisy curved surface with holes,
// depth edges and non-finite values (any lane mix: 4-pixel groups see holes at every offset).
Frame roughSurface(int w, int h, unsigned seed) {
  Frame f(w, h);
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.f, 0.002f);
  std::uniform_real_distribution<float> u01(0.f, 1.f);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const float x = (u - w / 2) * 0.004f, y = (v - h / 2) * 0.004f;
      float z = 1.0f - 0.15f * std::exp(-(x * x + y * y) / 0.01f) + noise(rng);
      if (u > w * 2 / 3) z -= 0.2f;  // a depth edge (a box on the table)
      const float r = u01(rng);
      if (r < 0.05f) continue;  // hole (NaN)
      Point3f p{x * z, y * z, z};
      if (r < 0.06f) p.x = INFINITY;  // a corrupt value: not valid
      f.at(u, v) = p;
      f.amplitude[static_cast<size_t>(v) * w + u] = 500.f + 300.f * u01(rng);
    }
  f.amplitude_kind = AmplitudeKind::Tof;
  return f;
}

TEST(SimdPaths, ValidCountMatchesThePerPointTest) {
  for (int w : {1, 3, 4, 7, 64, 97}) {
    Frame f = roughSurface(w, 9, 2 + w);
    size_t n = 0;
    for (auto& p : f.points) n += std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
    EXPECT_EQ(f.validCount(), n) << w;
  }
}

TEST(SimdPaths, NormalsMatchEquation3WhereAllFourNeighboursAreContinuous) {
  for (int step : {1, 2, 3}) {
    Frame f = roughSurface(61, 47, 7u + step);
    NormalMap nm;
    computeNormals(f, step, 50, nm);
    const float jump = 0.05f * step;
    size_t checked = 0;
    for (int v = step; v < f.height - step; ++v)
      for (int u = step; u < f.width - step; ++u) {
        const Point3f& c = f.at(u, v);
        if (!c.valid()) {
          EXPECT_FALSE(nm.normals[v * f.width + u].allFinite());
          continue;
        }
        const Point3f* nb[4] = {&f.at(u - step, v), &f.at(u + step, v), &f.at(u, v - step), &f.at(u, v + step)};
        bool all = true;
        for (auto* q : nb) {
          const Eigen::Vector3d d(q->x - c.x, q->y - c.y, q->z - c.z);
          all = all && q->valid() && d.norm() <= jump;
        }
        if (!all) continue;
        const Eigen::Vector3d h(nb[1]->x - nb[0]->x, nb[1]->y - nb[0]->y, nb[1]->z - nb[0]->z);
        const Eigen::Vector3d vv(nb[3]->x - nb[2]->x, nb[3]->y - nb[2]->y, nb[3]->z - nb[2]->z);
        Eigen::Vector3d n = h.cross(vv).normalized();
        if (n.dot(Eigen::Vector3d(c.x, c.y, c.z)) > 0) n = -n;
        const Eigen::Vector3f& m = nm.normals[v * f.width + u];
        ASSERT_TRUE(m.allFinite()) << u << "," << v;
        EXPECT_LT((m.cast<double>() - n).norm(), 1e-4) << u << "," << v << " step " << step;
        ++checked;
      }
    EXPECT_GT(checked, 500u);
  }
}

TEST(SimdPaths, PatientSegmentationMatchesABreadthFirstReference) {
  Frame f = roughSurface(83, 61, 11);
  Plane table;
  table.normal = Eigen::Vector3d(0, 0, -1);
  table.distance_m = 1.02;  // height = 1.02 - z: the bump and the box are above
  PatientSegmentationParams p;
  p.min_height_mm = 40;
  p.min_points = 20;
  PatientMask pm = segmentPatient(f, table, p);
  // Reference: label every candidate component breadth first, keep the largest.
  const int W = f.width, H = f.height;
  auto cand = [&](int i) {
    const Point3f& q = f.points[i];
    const double h = table.heightOf(Eigen::Vector3d(q.x, q.y, q.z));
    return q.valid() && h > p.min_height_mm * 1e-3 && h < p.max_height_mm * 1e-3;
  };
  auto near = [&](int a, int b) {
    const Point3f &x = f.points[a], &y = f.points[b];
    const double d2 = std::pow(x.x - y.x, 2) + std::pow(x.y - y.y, 2) + std::pow(x.z - y.z, 2);
    return d2 <= std::pow(p.max_depth_jump_mm * 1e-3, 2);
  };
  std::vector<int> comp(f.size(), -1), sizes;
  for (int s = 0; s < W * H; ++s) {
    if (comp[s] >= 0 || !cand(s)) continue;
    const int id = static_cast<int>(sizes.size());
    std::vector<int> q{s};
    comp[s] = id;
    for (size_t k = 0; k < q.size(); ++k) {
      const int i = q[k], u = i % W, v = i / W;
      const int nbs[4][2] = {{u - 1, v}, {u + 1, v}, {u, v - 1}, {u, v + 1}};
      for (auto& nb : nbs) {
        if (nb[0] < 0 || nb[1] < 0 || nb[0] >= W || nb[1] >= H) continue;
        const int j = nb[1] * W + nb[0];
        if (comp[j] < 0 && cand(j) && near(i, j)) {
          comp[j] = id;
          q.push_back(j);
        }
      }
    }
    sizes.push_back(static_cast<int>(q.size()));
  }
  ASSERT_GE(sizes.size(), 2u);  // the bump and the box at least
  const int best = static_cast<int>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
  size_t diff = 0;
  for (size_t i = 0; i < f.size(); ++i) diff += (pm.mask[i] != 0) != (comp[i] == best);
  EXPECT_EQ(diff, 0u);
  EXPECT_EQ(pm.count, static_cast<size_t>(sizes[best]));
}

}  // namespace
}  // namespace tofgate
