// tofgate-cli end to end (issue 15): stereo calibration and triangulation on the real pairs
// and the simulated projected board.
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "cli_test_util.h"
#include "test_util.h"
#include "tofgate/devices/simulated_stereo_rig.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/pcd_io.h"
#include "tofgate/recording.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/vxp.h"

namespace tofgate {
namespace {

using namespace clitest;

// Issue 15 §4: the stereo commands end to end on the real pairs and the simulated rig.
TEST(CliStereo, CalibrateAndTriangulateTheRealPairs) {
  const std::string dir = test::freshDir("stereo_real");
  const std::string real = test::dataDir() + "/stereo-chessboard";
  Result c = cli("stereo-calibrate " + real + " --board 9x6 --out " + dir + "/stereo.json");
  ASSERT_EQ(c.code, 0) << c.err;
  Json jc = c.last();
  EXPECT_EQ(jc.at("pairs").number(), 13);
  EXPECT_EQ(jc.at("pairs_used").number(), 13);
  EXPECT_LE(jc.at("stereo_rms_px").number(), 0.5);
  EXPECT_LE(jc.at("epipolar_mean_px").number(), 0.2);
  ASSERT_EQ(jc.at("mono_rms_px").items().size(), 2u);
  EXPECT_EQ(jc.at("units").string(), "squares");
  EXPECT_GT(jc.at("baseline").number(), 1.0);  // squares
  Result t = cli("triangulate " + dir + "/stereo.json " + real + "/left03.jpg " + real +
                 "/right03.jpg --board 9x6 --out " + dir + "/corners.csv");
  ASSERT_EQ(t.code, 0) << t.err;
  Json jt = t.last();
  EXPECT_EQ(jt.at("corners").number(), 54);
  EXPECT_NEAR(jt.at("spacing_mean").number(), 1.0, 0.03);
  EXPECT_LE(jt.at("spacing_std").number(), 0.02);
  EXPECT_LE(jt.at("planarity_rms").number(), 0.1);
  EXPECT_LE(jt.at("reprojection_rms_px").number(), 0.3);
  EXPECT_NE(t.err.find("squares, not metres"), std::string::npos) << t.err;
  EXPECT_EQ(readMarkersCsv(dir + "/corners.csv").size(), 54u);

  // Bad input: a clear error naming the file (exit 1), usage errors exit 2.
  std::string err;
  ASSERT_TRUE(writeWholeFile(dir + "/not_an_image.png", "not a png", &err));
  std::filesystem::create_directories(dir + "/lonely");
  std::filesystem::copy_file(real + "/left01.jpg", dir + "/lonely/left01.jpg");
  expectErrors(std::vector<ErrorCase>{
      {"stereo-calibrate " + dir + "/nowhere --board 9x6 --out " + dir + "/x.json", 1, "nowhere"},
      {"stereo-calibrate " + dir + "/lonely --board 9x6 --out " + dir + "/x.json", 1, "left01.jpg"},
      {"stereo-calibrate " + real + " --board 9y6 --out " + dir + "/x.json", 2, "--board"},
      {"stereo-calibrate " + real + " --board 10x7 --out " + dir + "/x.json", 1, "10x7"},
      {"triangulate " + dir + "/stereo.json " + dir + "/not_an_image.png " + real + "/right01.jpg --out " + dir +
           "/c.csv",
       1, "not_an_image.png"},
      {"triangulate " + dir + "/stereo.json " + real + "/left01.jpg " + dir + "/missing.png --out " + dir + "/c.csv", 1,
       "missing.png"},
      {"triangulate " + dir + "/corners.csv " + real + "/left01.jpg " + real + "/right01.jpg --out " + dir + "/c.csv",
       1, "corners.csv"},
      {"simulate-stereo " + dir + "/s --phase exhaled", 2, "--phase"},
      {"align-points " + dir + "/corners.csv " + dir + "/missing.csv --out " + dir + "/t.json", 1, "missing.csv"},
  });
}

TEST(CliStereo, SimulatedProjectedBoardAgainstItsTruth) {
  const std::string dir = test::freshDir("stereo_sim");
  Result s = cli("simulate-stereo " + dir + "/sim --seed 2 --phase inhale --noise-px 0.1 --calib-poses 6");
  ASSERT_EQ(s.code, 0) << s.err;
  Json js = s.last();
  EXPECT_EQ(js.at("phase").string(), "inhale");
  EXPECT_EQ(js.at("corners_visible").number(), 54);
  EXPECT_NEAR(js.at("baseline_mm").number(), 400, 1e-6);
  for (const char* f : {"left.png", "right.png", "corners_truth.csv", "rig_truth.json", "camera_from_stereo.json",
                        "calib/left01.png", "calib/right06.png"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/sim/" + f)) << f;
  // Triangulated with the true rig: every visible corner, within the target at 0.1 px.
  Result t = cli("triangulate " + dir + "/sim/rig_truth.json " + dir + "/sim/left.png " + dir +
                 "/sim/right.png --out " + dir + "/corners.csv --truth " + dir + "/sim/corners_truth.csv");
  ASSERT_EQ(t.code, 0) << t.err;
  Json jt = t.last();
  EXPECT_EQ(jt.at("units").string(), "m");
  EXPECT_GE(jt.at("found_fraction").number(), 0.9);
  EXPECT_LE(jt.at("truth_rms_mm").number(), 0.3);
  // The six-pose set calibrates (figures of a full set are in stereo_tests and docs/stereo.md).
  Result c = cli("stereo-calibrate " + dir + "/sim/calib --board 9x6 --square-mm 40 --out " + dir + "/stereo.json");
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_EQ(c.last().at("pairs_used").number(), 6);
  EXPECT_EQ(c.last().at("units").string(), "mm");
  EXPECT_NEAR(c.last().at("baseline").number(), 400, 5);
  // Half the board hidden (a flank, an arm): no corner is guessed; all are reported missing.
  {
    SimulatedStereoConfig sc;
    sc.seed = 2;
    sc.inhale = true;
    stereo::GreyImage img = SimulatedStereoRig(sc).renderProjected(false);
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width / 2; ++x) img.at(x, y) = 10;
    std::string pgm = "P5\n" + std::to_string(img.width) + " " + std::to_string(img.height) + "\n255\n";
    pgm.append(reinterpret_cast<const char*>(img.pixels.data()), img.pixels.size());
    std::string e;
    ASSERT_TRUE(writeWholeFile(dir + "/hidden_left.pgm", pgm, &e));
    Result h = cli("triangulate " + dir + "/sim/rig_truth.json " + dir + "/hidden_left.pgm " + dir +
                   "/sim/right.png --out " + dir + "/hidden.csv --truth " + dir + "/sim/corners_truth.csv");
    ASSERT_EQ(h.code, 0) << h.err;
    Json jh = h.last();
    EXPECT_FALSE(jh.at("board_found").boolean());
    EXPECT_EQ(jh.at("corners").number(), 0);
    EXPECT_EQ(jh.at("corners_not_found").items().size(), 54u);
    EXPECT_EQ(jh.at("found_fraction").number(), 0);
    EXPECT_NE(h.err.find("hidden_left.pgm"), std::string::npos) << h.err;
  }
  // A calibration of this 1024x768 rig refused for the 640x480 real images.
  const std::string real = test::dataDir() + "/stereo-chessboard";
  Result wrong = cli("triangulate " + dir + "/stereo.json " + real + "/left01.jpg " + real + "/right01.jpg --out " +
                     dir + "/w.csv");
  EXPECT_EQ(wrong.code, 1);
  EXPECT_NE(wrong.err.find("another rig"), std::string::npos) << wrong.err;
  // align-points recovers camera_from_stereo from the corners and their ToF-frame positions.
  const auto corners = readMarkersCsv(dir + "/corners.csv");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.1, 0.02, -0.05);
  std::vector<Marker> moved;
  for (auto& m : corners) moved.push_back(Marker{m.id, T * m.p});
  std::string err;
  ASSERT_TRUE(writeWholeFile(dir + "/moved.csv", markersCsv(moved), &err));
  Result a = cli("align-points " + dir + "/corners.csv " + dir + "/moved.csv --out " + dir + "/t.json");
  ASSERT_EQ(a.code, 0) << a.err;
  EXPECT_EQ(a.last().at("pairs").number(), 54);
  EXPECT_LT(a.last().at("fre_mm").number(), 0.01);
}

}  // namespace
}  // namespace tofgate
