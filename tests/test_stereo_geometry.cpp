// core/stereo without OpenCV: the camera model, two-view triangulation, stereo.json and the
// rigid-transform file (issue 15 §2).
#include <clocale>
#include <random>

#include "stereo_test_rig.h"
#include "test_util.h"
#include "tofgate/fs_util.h"
#include "tofgate/gating/gate_output.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/recording.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/stereo/camera_model.h"
#include "tofgate/stereo/rigid_json.h"
#include "tofgate/stereo/triangulation.h"

namespace tofgate::stereo {
namespace {

TEST(StereoCamera, UndistortInvertsDistortAcrossTheImage) {
  const StereoRig rig = test::stereoRig();
  double worst = 0;
  for (double x = -0.25; x <= 0.25; x += 0.01)
    for (double y = -0.18; y <= 0.18; y += 0.01) {
      const Eigen::Vector2d n(x, y);
      const Eigen::Vector2d back = rig.left.undistortPixel(rig.left.distortNormalized(n));
      worst = std::max(worst, (back - n).norm());
    }
  EXPECT_LT(worst, 1e-9);
  // Distortion matters here: without undistortion the corner of the image is off by pixels.
  const Eigen::Vector2d corner = rig.left.distortNormalized(Eigen::Vector2d(0.23, 0.17));
  const Eigen::Vector2d pinhole(2200 * 0.23 + 515, 2201 * 0.17 + 380);
  EXPECT_GT((corner - pinhole).norm(), 3.0);
}

TEST(StereoTriangulation, RecoversExactPointsAndRejectsMismatches) {
  const StereoRig rig = test::stereoRig();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  double worst = 0;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d X(150 * u(rng), 110 * u(rng), 1200 + 80 * u(rng));
    const auto p = triangulatePoint(rig, rig.left.project(X), rig.right.project(rig.R * X + rig.T));
    ASSERT_TRUE(p.accepted);
    worst = std::max(worst, (p.X - X).norm());
    EXPECT_LT(p.reprojection_rms_px, 1e-6);
    EXPECT_LT(p.ray_gap, 1e-6);
  }
  EXPECT_LT(worst, 1e-6);  // mm
  // A right pixel 15 px off the epipolar line: rays 7+ mm apart at 1.2 m -> rejected.
  const Eigen::Vector3d X(10, 20, 1200);
  const Eigen::Vector2d r = rig.right.project(rig.R * X + rig.T) + Eigen::Vector2d(0, 15);
  const auto bad = triangulatePoint(rig, rig.left.project(X), r);
  EXPECT_FALSE(bad.accepted);
  EXPECT_GT(bad.ray_gap, 5.0);
  EXPECT_GT(bad.reprojection_rms_px, 3.0);
}

TEST(StereoTriangulation, CovarianceMatchesMonteCarloAndRefinementBeatsTheLinearStart) {
  const StereoRig rig = test::stereoRig();
  const Eigen::Vector3d X(40, -30, 1200);
  const Eigen::Vector2d l = rig.left.project(X), r = rig.right.project(rig.R * X + rig.T);
  TriangulationOptions opt;
  opt.pixel_sigma = 0.2;
  const auto ref = triangulatePoint(rig, l, r, opt);
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, opt.pixel_sigma);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  const int N = test::quick() ? 1000 : 4000;
  for (int i = 0; i < N; ++i) {
    const auto p = triangulatePoint(rig, l + Eigen::Vector2d(n(rng), n(rng)), r + Eigen::Vector2d(n(rng), n(rng)), opt);
    C += (p.X - X) * (p.X - X).transpose();
  }
  C /= N;
  // Depth (z) dominates; the predicted sigma agrees with the sampled one within 10 %.
  EXPECT_NEAR(std::sqrt(C.trace()), ref.sigma, 0.1 * ref.sigma);
  EXPECT_NEAR(std::sqrt(C(2, 2)), std::sqrt(ref.covariance(2, 2)), 0.1 * std::sqrt(ref.covariance(2, 2)));
  EXPECT_GT(ref.covariance(2, 2), 10 * ref.covariance(0, 0));
}

TEST(StereoTriangulation, GridFiguresOfAFlatAndABentBoard) {
  const StereoRig rig = test::stereoRig();
  std::vector<TriangulatedPoint> flat, bent;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 9; ++c) {
      const Eigen::Vector3d X(c * 30.0 - 120, r * 30.0 - 75, 1200 + 0.2 * c * 30.0);
      TriangulatedPoint p = triangulatePoint(rig, rig.left.project(X), rig.right.project(rig.R * X + rig.T));
      p.id = r * 9 + c;
      flat.push_back(p);
      const Eigen::Vector3d Y = X + Eigen::Vector3d(0, 0, (c - 4) * (c - 4) * 1.0);
      TriangulatedPoint q = triangulatePoint(rig, rig.left.project(Y), rig.right.project(rig.R * Y + rig.T));
      q.id = p.id;
      bent.push_back(q);
    }
  const auto g = gridFigures(flat, 9, 6);
  EXPECT_EQ(g.neighbour_pairs, 8 * 6 + 9 * 5);
  // Columns step sqrt(30^2 + 6^2) = 30.594, rows 30: the mean lies between.
  EXPECT_GT(g.spacing_mean, 30.0);
  EXPECT_LT(g.spacing_mean, 30.6);
  EXPECT_LT(g.planarity_rms, 1e-6);
  EXPECT_GT(gridFigures(bent, 9, 6).planarity_rms, 2.0);
}

TEST(StereoFiles, StereoJsonRoundTripAndBadFilesNameThemselves) {
  StereoRig rig = test::stereoRig();
  rig.mono_rms_px[0] = 0.21;
  rig.mono_rms_px[1] = 0.23;
  rig.stereo_rms_px = 0.3;
  rig.epipolar_mean_px = 0.11;
  rig.pairs = 13;
  rig.pairs_used = 12;
  const std::string dir = test::freshDir("stereo");
  writeStereoRig(dir + "/stereo.json", rig);
  const StereoRig back = readStereoRig(dir + "/stereo.json");
  EXPECT_LT((back.R - rig.R).norm(), 1e-9);
  EXPECT_LT((back.T - rig.T).norm(), 1e-8);
  EXPECT_EQ(back.left.width, 1024);
  EXPECT_DOUBLE_EQ(back.right.fx, 2190);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(back.left.dist[i], rig.left.dist[i], 1e-12);
  EXPECT_NEAR(back.stereo_rms_px, 0.3, 1e-12);
  EXPECT_EQ(back.pairs_used, 12);
  // Same pixel, same ray after the round trip.
  const Eigen::Vector2d px(100.5, 700.25);
  EXPECT_LT((back.right.ray(px) - rig.right.ray(px)).norm(), 1e-12);

  std::string err;
  ASSERT_TRUE(
      writeWholeFile(dir + "/broken.json", "{\"left\": {\"K\": [1,2]}, \"right\": 3, \"right_from_left\": []}", &err));
  try {
    readStereoRig(dir + "/broken.json");
    FAIL() << "a broken calibration was accepted";
  } catch (const StereoError& e) {
    EXPECT_NE(std::string(e.what()).find("broken.json"), std::string::npos) << e.what();
  }
  EXPECT_THROW(readStereoRig(dir + "/missing.json"), StereoError);
}

TEST(StereoFiles, RigidTransformRoundTripAndNonRigidRefused) {
  const std::string dir = test::freshDir("rigid");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.1, -0.2, 1.3);
  writeRigidJson(dir + "/t.json", "camera_from_stereo", T, "test");
  const Eigen::Isometry3d B = readRigidJson(dir + "/t.json", "camera_from_stereo");
  EXPECT_LT((B.matrix() - T.matrix()).norm(), 1e-9);
  EXPECT_THROW(readRigidJson(dir + "/t.json", "other_key"), StereoError);
  std::string err;
  ASSERT_TRUE(
      writeWholeFile(dir + "/scaled.json", "{\"camera_from_stereo\": [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}", &err));
  EXPECT_THROW(readRigidJson(dir + "/scaled.json", "camera_from_stereo"), StereoError);
}

// The workstation reads corners.csv and camera_from_stereo.json under the user's locale
// (QApplication sets LC_NUMERIC from it): a German locale must not turn 0.5 into 0.
TEST(StereoFiles, NumbersInJsonAndMarkersIgnoreTheLocale) {
  const char* names[] = {"de_DE.UTF-8", "de_DE.utf8"};
  bool have = false;
  if (test::ensureGermanLocale())
    for (const char* n : names) have = have || std::setlocale(LC_NUMERIC, n) != nullptr;
  if (!have) GTEST_SKIP() << "no de_DE.UTF-8 locale here and localedef could not make one: locale check not run";
  char probe[16];
  std::snprintf(probe, sizeof probe, "%.1f", 0.5);
  ASSERT_STREQ(probe, "0,5") << "the locale is in force";
  const std::string dir = test::freshDir("locale");
  StereoRig rig = test::stereoRig();
  writeStereoRig(dir + "/stereo.json", rig);
  const StereoRig back = readStereoRig(dir + "/stereo.json");
  Json j = Json::parse("{\"a\": 0.5, \"b\": -1.25e-3}");
  const std::string dumped = j.dump();
  std::vector<Marker> m{{3, Eigen::Vector3d(0.125, -0.5, 1.25)}};
  const std::string csv = markersCsv(m);
  std::string err;
  ASSERT_TRUE(writeWholeFile(dir + "/m.csv", csv, &err));
  const auto mb = readMarkersCsv(dir + "/m.csv");
  // The gate stream a beam-control client parses, and a recording's timestamps.csv.
  GateSample g;
  g.t_s = 7.56;
  g.roi = "abdomen";
  g.value_mm = 173.3808;
  g.phase_rad = 1.33;
  g.reason = GateReason::OutsideWindow;
  const std::string gate_line = formatGateLine(g);
  {
    RecordingWriterOptions wo;
    wo.fps = 25;
    RecordingWriter w(dir + "/rec", wo);
    Frame f(4, 3);
    f.timestamp_s = 0.5;
    w.append(f);
    f.timestamp_s = 1.25;
    w.append(f);
    w.close();
  }
  std::string ts;
  ASSERT_TRUE(readWholeFile(dir + "/rec/timestamps.csv", ts, &err));
  const RecordingReader rec(dir + "/rec");
  double parsed = 0;
  const bool parsed_ok = parseNumber(" +2.5e-3 ", &parsed);
  std::setlocale(LC_NUMERIC, "C");
  EXPECT_EQ(gate_line, "7.560000,abdomen,173.3808,1.3300,0," + std::string(toString(GateReason::OutsideWindow)) + "\n");
  EXPECT_NE(ts.find("1,1.250000\n"), std::string::npos) << ts;
  ASSERT_EQ(rec.size(), 2u);
  EXPECT_DOUBLE_EQ(rec.info().timestamps_s[1], 1.25);
  EXPECT_TRUE(parsed_ok);
  EXPECT_DOUBLE_EQ(parsed, 2.5e-3);
  EXPECT_LT((back.T - rig.T).norm(), 1e-8);
  EXPECT_DOUBLE_EQ(back.left.fx, rig.left.fx);
  EXPECT_DOUBLE_EQ(j.at("a").number(), 0.5);
  EXPECT_DOUBLE_EQ(j.at("b").number(), -1.25e-3);
  EXPECT_EQ(dumped, "{\"a\":0.5,\"b\":-0.00125}");
  EXPECT_EQ(csv, "id,x,y,z\n3,0.125000,-0.500000,1.250000\n");
  ASSERT_EQ(mb.size(), 1u);
  EXPECT_DOUBLE_EQ(mb[0].p.x(), 0.125);
  EXPECT_DOUBLE_EQ(mb[0].p.z(), 1.25);
}

}  // namespace
}  // namespace tofgate::stereo
