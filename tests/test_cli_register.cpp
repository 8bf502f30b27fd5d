// tofgate-cli end to end: register (simulated pairs, degenerate input) and devices.
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "cli_test_util.h"
#include "test_util.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/pcd_io.h"
#include "tofgate/recording.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/vxp.h"

namespace tofgate {
namespace {

using namespace clitest;

// Issue 5 §5: accuracy on simulated pairs at sigma = 3 mm against the simulator's truth.
TEST(Cli, RegisterSimulatedPairMeetsTheAccuracyTargets) {
  const std::string dir = test::freshDir("reg");
  Result s = cli("simulate-pair " + dir + "/p --seed 2 --noise-mm 3");
  ASSERT_EQ(s.code, 0) << s.err;
  EXPECT_GT(s.last().numberOr("source_points", 0), 8000);
  EXPECT_GT(s.last().numberOr("max_displacement_mm", 0), 10);
  const std::string p = dir + "/p/";
  const std::string common = p + "source.pcd " + p + "target.pcd --source-markers " + p +
                             "markers_source.csv --target-markers " + p + "markers_target.csv --truth " + p +
                             "source_truth.pcd";
  Result d =
      cli("register " + common + " --correspondence dynamic-markers --out " + p + "reg.pcd --report " + p + "rep.json");
  ASSERT_EQ(d.code, 0) << d.err;
  Json j = d.last();
  std::printf("  dynamic markers: truth mean %.2f mm p95 %.2f mm (before %.2f mm), %.2f s\n",
              j.numberOr("truth_mean_mm", -1), j.numberOr("truth_p95_mm", -1), j.numberOr("before_truth_mean_mm", -1),
              j.numberOr("seconds", -1));
  EXPECT_LE(j.numberOr("truth_mean_mm", 99), 2.0);
  EXPECT_LE(j.numberOr("truth_p95_mm", 99), 4.0);
  EXPECT_GT(j.numberOr("before_truth_mean_mm", 0), 2 * j.numberOr("truth_mean_mm", 99));
  EXPECT_LT(j.numberOr("marker_error_mm", 99), 2.0);
  Frame reg = readPcd(p + "reg.pcd"), src = readPcd(p + "source.pcd");
  ASSERT_EQ(reg.width, src.width);
  ASSERT_EQ(reg.height, src.height);
  for (size_t i = 0; i < src.size(); ++i) ASSERT_EQ(reg.points[i].valid(), src.points[i].valid()) << i;
  std::string rep, err;
  ASSERT_TRUE(readWholeFile(p + "rep.json", rep, &err));
  EXPECT_NE(rep.find("correspondence_histogram"), std::string::npos);
  EXPECT_EQ(j.at("marker_field").boolean(), true);
  EXPECT_EQ(j.at("markers_used").number(), 9);
  EXPECT_NE(rep.find("\"stages\""), std::string::npos);
  // The default (auto) with markers is dynamic markers and says so; without markers it is
  // Euclidean, and worse.
  Result au = cli("register " + common + " --out " + p + "reg_a.pcd");
  ASSERT_EQ(au.code, 0) << au.err;
  EXPECT_EQ(au.last().at("correspondence").string(), "dynamic-markers");
  EXPECT_EQ(au.last().at("correspondence_requested").string(), "auto");
  // "auto" by name is the same request (the usage text offers it; it was refused).
  Result au2 = cli("register " + common + " --correspondence auto --out " + p + "reg_a2.pcd");
  ASSERT_EQ(au2.code, 0) << au2.err;
  EXPECT_EQ(au2.last().at("correspondence").string(), "dynamic-markers");
  EXPECT_EQ(au2.last().at("correspondence_requested").string(), "auto");
  Result e = cli("register " + p + "source.pcd " + p + "target.pcd --truth " + p + "source_truth.pcd --out " + p +
                 "reg_e.pcd");
  ASSERT_EQ(e.code, 0) << e.err;
  EXPECT_EQ(e.last().at("correspondence").string(), "euclidean");
  EXPECT_GT(e.last().numberOr("truth_mean_mm", 0), j.numberOr("truth_mean_mm", 99));
}

TEST(Cli, RegisterRejectsDegenerateInput) {
  const std::string dir = test::freshDir("regbad");
  ASSERT_EQ(cli("simulate-pair " + dir + "/p --seed 3").code, 0);
  const std::string p = dir + "/p/";
  std::string err;
  ASSERT_TRUE(writeFileAtomic(dir + "/two.csv", "id,x,y,z\n1,0,0,1\n2,0.1,0,1\n", &err));
  ASSERT_TRUE(writeFileAtomic(dir + "/line_s.csv", "id,x,y,z\n1,0,0,1\n2,0.1,0,1\n3,0.2,0,1\n", &err));
  ASSERT_TRUE(writeFileAtomic(dir + "/line_t.csv", "id,x,y,z\n1,0,0,1\n2,0.1,0,1\n3,0.2,0,1\n", &err));
  ASSERT_TRUE(writeFileAtomic(dir + "/mm.csv", "id,x,y,z\n1,100,20,1000\n2,0,0,1000\n3,50,50,1000\n", &err));
  Frame empty(176, 144);
  writePcd(dir + "/empty.pcd", empty, PcdEncoding::Binary);
  const ErrorCase cases[] = {
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --correspondence dynamic-markers", 1,
       "at least 3 marker"},
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --source-markers " + dir +
           "/two.csv --target-markers " + dir + "/two.csv --correspondence static-markers",
       1, "at least 3 marker"},
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --source-markers " + dir +
           "/line_s.csv --target-markers " + dir + "/line_t.csv --correspondence static-markers",
       1, "collinear"},
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --source-markers " + dir +
           "/mm.csv --target-markers " + dir + "/mm.csv",
       1, "metres"},
      {"register " + dir + "/empty.pcd " + p + "target.pcd --out " + dir + "/o.pcd", 1, "fewer than 10"},
      {"register " + p + "source.pcd " + dir + "/missing.pcd --out " + dir + "/o.pcd", 1, "missing.pcd"},
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --correspondence nearest", 2,
       "--correspondence"},
      {"register " + p + "source.pcd " + p + "target.pcd", 2, "--out"},
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --radius-percent 5 --knn-percent 5", 2,
       "--radius-percent excludes --knn-percent"},
  };
  expectErrors(cases);
  EXPECT_FALSE(std::ifstream(dir + "/o.pcd").good());
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

TEST(Cli, DevicesListsKnownCamerasOrSaysWhyNot) {
  Result r = cli("devices --known");
  ASSERT_EQ(r.code, 0) << r.err;
  Json j = r.last();
  ASSERT_TRUE(j.at("cameras").isArray());
  if (!j.at("usb_accessible").boolean()) {
    EXPECT_TRUE(j.at("usb_error").isString());  // e.g. a container without /dev/bus/usb
    EXPECT_NE(r.err.find("devices: "), std::string::npos);
  }
  ASSERT_TRUE(j.at("known").isArray());
  EXPECT_GE(j.at("known").items().size(), 5u);
  bool primesense = false;
  for (auto& k : j.at("known").items())
    if (k.at("usb_id").string() == "1d27:0600") {
      primesense = true;
      EXPECT_EQ(k.at("backend").string(), "openni2");
      // Whether this binary can open it, and the list of built backends, agree.
      bool listed = false;
      for (auto& b : j.at("backends_built").items()) listed |= b.string() == "openni2";
      EXPECT_EQ(k.at("backend_built").boolean(), listed);
#ifdef TOFGATE_HAVE_OPENNI2
      EXPECT_TRUE(listed);
#endif
    }
  EXPECT_TRUE(primesense);
  EXPECT_EQ(cli("devices extra").code, 2);
}

}  // namespace
}  // namespace tofgate
