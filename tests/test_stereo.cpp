// Projected-chessboard reconstruction (issue 15): stereo calibration and triangulation on the
// real OpenCV pairs, canonical corner ids, the simulated rig end to end against its ground
// truth, and bad input.
#include <filesystem>
#include <map>

#include "test_util.h"
#include "tofgate/devices/simulated_stereo_rig.h"
#include "tofgate/fs_util.h"
#include "tofgate/stereo/stereo_calibration.h"
#include "tofgate/stereo/triangulation.h"
#include "tofgate/surface/ray_distance.h"

namespace tofgate::stereo {
namespace {

namespace fs = std::filesystem;

std::string realDir() { return test::dataDir() + "/stereo-chessboard"; }

TEST(StereoReal, CalibratesTheThirteenRealPairsWithinTargets) {
  const auto pairs = findStereoPairs(realDir());
  ASSERT_EQ(pairs.size(), 13u);
  const StereoRig rig = calibrateStereo(pairs, BoardSpec{}, "squares");
  EXPECT_EQ(rig.pairs, 13);
  EXPECT_GE(rig.pairs_used, 12) << "skipped: " << (rig.skipped.empty() ? "" : rig.skipped[0]);
  EXPECT_LE(rig.stereo_rms_px, 0.5);
  EXPECT_LE(rig.epipolar_mean_px, 0.2);
  EXPECT_LE(rig.mono_rms_px[0], 0.5);
  EXPECT_LE(rig.mono_rms_px[1], 0.5);
  // The rig: the right camera a few squares to the +x side of the left one.
  EXPECT_LT(rig.T.x(), -1.0);
  EXPECT_GT(rig.baseline(), 1.0);
  EXPECT_EQ(rig.left.width, 640);
  EXPECT_EQ(rig.left.height, 480);

  // Every pair triangulated: the printed board is flat and its squares are 1 unit.
  const std::string dir = test::freshDir("real");
  writeStereoRig(dir + "/stereo.json", rig);
  const StereoRig loaded = readStereoRig(dir + "/stereo.json");
  int boards = 0;
  for (auto& pf : pairs) {
    const auto det = detectBoardPair(loaded, pf.left, pf.right, BoardSpec{});
    if (det.ids.empty()) continue;
    TriangulationOptions opt;
    opt.max_ray_gap = 0.1;
    const auto pts = triangulate(loaded, det.ids, det.left, det.right, opt);
    const auto g = gridFigures(pts, 9, 6);
    SCOPED_TRACE(pf.left);
    EXPECT_EQ(g.neighbour_pairs, 93);
    EXPECT_NEAR(g.spacing_mean, 1.0, 0.03);
    EXPECT_LE(g.spacing_std, 0.02);
    EXPECT_LE(g.planarity_rms, 0.1);
    ++boards;
  }
  EXPECT_GE(boards, 12);
}

TEST(StereoReal, CornerIdsDoNotDependOnHowTheBoardLiesInTheImage) {
  const GreyImage img = readGreyImage(realDir() + "/left01.jpg");
  GreyImage rot(img.width, img.height);  // the same view turned by 180 degrees
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) rot.at(img.width - 1 - x, img.height - 1 - y) = img.at(x, y);
  const auto a = detectBoard(img, BoardSpec{}), b = detectBoard(rot, BoardSpec{});
  ASSERT_TRUE(a.found);
  ASSERT_TRUE(b.found);
  double worst = 0;
  for (size_t i = 0; i < a.corners.size(); ++i) {
    const Eigen::Vector2d back(img.width - 1 - b.corners[i].x(), img.height - 1 - b.corners[i].y());
    worst = std::max(worst, (back - a.corners[i]).norm());
  }
  EXPECT_LT(worst, 0.3) << "corner ids changed with the board's orientation";
  // Handedness: the column direction turned by +90 deg is the row direction.
  const Eigen::Vector2d dc = a.corners[1] - a.corners[0], dr = a.corners[9] - a.corners[0];
  EXPECT_GT(dc.x() * dr.y() - dc.y() * dr.x(), 0);
}

struct SimSet {
  std::string dir;
  StereoRig calibrated, truth;
  std::vector<StereoPairFiles> calib_pairs;
};

SimSet simulateAndCalibrate(std::uint64_t seed, const std::string& dir) {
  SimulatedStereoConfig cfg;
  cfg.seed = seed;
  SimulatedStereoRig rig(cfg);
  fs::create_directories(dir + "/calib");
  SimSet s;
  s.dir = dir;
  s.truth = rig.trueRig();
  for (int k = 0; k < cfg.calib_poses; ++k) {
    const std::string n = std::to_string(10 + k);
    writeGreyImagePng(dir + "/calib/left" + n + ".png", rig.renderCalibration(k, false));
    writeGreyImagePng(dir + "/calib/right" + n + ".png", rig.renderCalibration(k, true));
  }
  s.calib_pairs = findStereoPairs(dir + "/calib");
  BoardSpec board;
  board.square = cfg.calib_square_mm;
  s.calibrated = calibrateStereo(s.calib_pairs, board, "mm");
  return s;
}

// Corner error of the projected board against the simulator's truth (mm), and the share found.
void checkProjected(const SimSet& s, std::uint64_t seed, bool inhale, double* rms_mm, double* found) {
  SimulatedStereoConfig cfg;
  cfg.seed = seed;
  cfg.inhale = inhale;
  SimulatedStereoRig rig(cfg);
  const std::string l = s.dir + (inhale ? "/inhale_left.png" : "/exhale_left.png");
  const std::string r = s.dir + (inhale ? "/inhale_right.png" : "/exhale_right.png");
  writeGreyImagePng(l, rig.renderProjected(false));
  writeGreyImagePng(r, rig.renderProjected(true));
  const auto truth = rig.projectedCornersTruth();
  ASSERT_GE(truth.size(), 50u);
  const auto det = detectBoardPair(s.calibrated, l, r, BoardSpec{});
  const auto pts = triangulate(s.calibrated, det.ids, det.left, det.right);
  std::map<int, Eigen::Vector3d> got;
  for (auto& p : pts)
    if (p.accepted) got[p.id] = p.X;  // mm
  double s2 = 0;
  int n = 0;
  for (auto& t : truth) {
    auto it = got.find(t.id);
    if (it == got.end()) continue;
    s2 += (it->second - t.p * 1e3).squaredNorm();
    ++n;
  }
  *found = static_cast<double>(n) / truth.size();
  *rms_mm = n ? std::sqrt(s2 / n) : INFINITY;
}

TEST(StereoSimulated, CalibrationRecoversTheTrueRig) {
  const int seeds = test::quick() ? 1 : 3;
  for (int seed = 1; seed <= seeds; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const SimSet s = simulateAndCalibrate(seed, test::freshDir("seed" + std::to_string(seed)));
    EXPECT_EQ(s.calibrated.pairs_used, s.calibrated.pairs);
    EXPECT_LE(s.calibrated.stereo_rms_px, 0.25);
    const double rot_deg = Eigen::AngleAxisd(s.calibrated.R * s.truth.R.transpose()).angle() * 180.0 / M_PI;
    EXPECT_LT(rot_deg, 0.05);
    EXPECT_LT((s.calibrated.T - s.truth.T).norm(), 1.0);  // mm of a 350 mm baseline
    EXPECT_NEAR(s.calibrated.left.fx, s.truth.left.fx, 0.003 * s.truth.left.fx);
    EXPECT_NEAR(s.calibrated.right.cx, s.truth.right.cx, 3.0);

    for (bool inhale : {false, true}) {
      SCOPED_TRACE(inhale ? "inhale" : "exhale");
      double rms = 0, found = 0;
      checkProjected(s, seed, inhale, &rms, &found);
      RecordProperty(std::string("seed") + std::to_string(seed) + (inhale ? "_inhale" : "_exhale") + "_rms_um",
                     static_cast<int>(rms * 1000));
      EXPECT_GE(found, 0.9);
      EXPECT_LE(rms, 0.3) << "corner error (mm RMS) at 1.2 m";
    }
  }
}

TEST(StereoSimulated, InhaleCornersSitAnteriorOfExhaleOnes) {
  SimulatedStereoConfig cfg;
  SimulatedStereoRig ex(cfg);
  cfg.inhale = true;
  SimulatedStereoRig in(cfg);
  const auto a = ex.projectedCornersTruth(), b = in.projectedCornersTruth();
  ASSERT_EQ(a.size(), b.size());
  // The ToF camera's view: the inhale surface is nearer (smaller z), by millimetres.
  const Eigen::Isometry3d T = ex.tofCameraFromLeft();
  double mean_dz = 0;
  for (size_t i = 0; i < a.size(); ++i) mean_dz += (T * b[i].p).z() - (T * a[i].p).z();
  mean_dz /= a.size();
  EXPECT_LT(mean_dz, -0.002);
  EXPECT_GT(mean_dz, -0.03);
}

TEST(StereoSimulated, TrueCornersLieOnTheToFSurfaceOfTheSamePatient) {
  // The stereo rig and the ToF simulator share the body and the world frame: the exhale
  // corners, moved into the ToF camera frame, lie on a static (exhale) ToF surface.
  SimulatedPatientConfig pc;
  pc.breathing.breathing = false;
  pc.realtime = false;
  SimulatedPatientCamera tof(pc);
  const Frame f = tof.render(0, false);
  for (std::uint64_t seed : {1u, 2u}) {
    SimulatedStereoConfig cfg;
    cfg.seed = seed;
    SimulatedStereoRig rig(cfg);
    const Eigen::Isometry3d T = rig.tofCameraFromLeft();
    std::vector<Eigen::Vector3d> pts;
    for (auto& m : rig.projectedCornersTruth()) pts.push_back(T * m.p);
    const auto d = rayDistancesToSurfaceM(f, pts);
    int valid = 0;
    for (double v : d) {
      if (!std::isfinite(v)) continue;
      ++valid;
      EXPECT_LT(std::abs(v), 0.5e-3);
    }
    EXPECT_GE(valid, static_cast<int>(pts.size()) - 2);
    // Moved 5 mm away from the camera along their rays, they read +5 mm.
    for (auto& p : pts) p += 0.005 * p.normalized();
    const auto d5 = rayDistancesToSurfaceM(f, pts);
    for (double v : d5) {
      if (!std::isfinite(v)) continue;
      EXPECT_NEAR(v, 0.005, 0.5e-3);
    }
    // Without intrinsics (a PCD from another tool), the angle search agrees.
    Frame g = f;
    g.intrinsics = CameraIntrinsics{};
    const auto da = rayDistancesToSurfaceM(g, pts);
    for (size_t i = 0; i < da.size(); ++i) {
      if (!std::isfinite(d5[i])) continue;
      EXPECT_NEAR(da[i], d5[i], 1e-3);
    }
  }
}

TEST(StereoBadInput, ClearErrorsNamingTheFile) {
  const std::string dir = test::freshDir("bad");
  const GreyImage left = readGreyImage(realDir() + "/left01.jpg");
  auto expectError = [](auto fn, const std::string& needle) {
    try {
      fn();
      ADD_FAILURE() << "no error (expected one naming " << needle << ")";
    } catch (const StereoError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  // A missing right image.
  fs::create_directories(dir + "/missing");
  writeGreyImagePng(dir + "/missing/left01.png", left);
  writeGreyImagePng(dir + "/missing/left02.png", left);
  writeGreyImagePng(dir + "/missing/right01.png", left);
  expectError([&] { findStereoPairs(dir + "/missing"); }, "left02.png");
  // Images of different sizes within a pair.
  fs::create_directories(dir + "/sizes");
  writeGreyImagePng(dir + "/sizes/left01.png", left);
  writeGreyImagePng(dir + "/sizes/right01.png", GreyImage(320, 240, 128));
  expectError([&] { calibrateStereo(findStereoPairs(dir + "/sizes"), BoardSpec{}, "squares"); }, "right01.png");
  // A corrupt image.
  fs::create_directories(dir + "/corrupt");
  std::string bytes, err;
  ASSERT_TRUE(readWholeFile(realDir() + "/right01.jpg", bytes, &err));
  ASSERT_TRUE(writeWholeFile(dir + "/corrupt/right01.jpg", bytes.substr(0, 200), &err));
  writeGreyImagePng(dir + "/corrupt/left01.png", left);
  expectError([&] { readGreyImage(dir + "/corrupt/right01.jpg"); }, "right01.jpg");
  expectError([&] { calibrateStereo(findStereoPairs(dir + "/corrupt"), BoardSpec{}, "squares"); }, "right01.jpg");
  // A board size that does not match: found in no pair.
  BoardSpec wrong;
  wrong.cols = 10;
  wrong.rows = 7;
  expectError([&] { calibrateStereo(findStereoPairs(realDir()), wrong, "squares"); }, "10x7");
  // A calibration from another rig (1024x768) used on 640x480 images.
  SimulatedStereoRig sim;
  expectError(
      [&] { detectBoardPair(sim.trueRig(), realDir() + "/left01.jpg", realDir() + "/right01.jpg", BoardSpec{}); },
      "left01.jpg");
}

}  // namespace
}  // namespace tofgate::stereo
