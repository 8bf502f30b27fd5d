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

}  // namespace
}  // namespace tofgate
