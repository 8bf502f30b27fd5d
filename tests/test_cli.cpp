// tofgate-cli end to end (issue 2 §4, issue 3 §4): real processes, JSON last line, exit codes.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "test_util.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/recording.h"

namespace tofgate {
namespace {

struct Result {
  int code = -1;
  std::string out, err;
  Json last() const {
    std::istringstream is(out);
    std::string line, last_line;
    while (std::getline(is, line))
      if (!line.empty()) last_line = line;
    return Json::parse(last_line);
  }
};

Result cli(const std::string& args) {
  const std::string dir = test::freshDir("io");
  const std::string cmd = std::string(TOFGATE_CLI) + " " + args + " >" + dir + "/out 2>" + dir + "/err";
  Result r;
  const int st = std::system(cmd.c_str());
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  std::string e;
  readWholeFile(dir + "/out", r.out, &e);
  readWholeFile(dir + "/err", r.err, &e);
  return r;
}

std::vector<std::vector<std::string>> readCsv(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string c;
    std::istringstream ls(line);
    while (std::getline(ls, c, ',')) cells.push_back(c);
    if (!line.empty() && line.back() == ',') cells.push_back("");
    rows.push_back(cells);
  }
  return rows;
}

TEST(Cli, SimulateInfoSignalsEndToEnd) {
  const std::string dir = test::freshDir("e2e");
  Result s = cli("simulate " + dir + "/rec --seconds 12 --seed 3 --pattern abdominal --markers --tilt-deg 5");
  ASSERT_EQ(s.code, 0) << s.err;
  Json js = s.last();
  EXPECT_EQ(js.at("frames").number(), 300);
  EXPECT_TRUE(std::filesystem::exists(dir + "/rec/truth.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/rec/markers.csv"));
  auto truth = readCsv(dir + "/rec/truth.csv");
  ASSERT_EQ(truth.size(), 301u);
  EXPECT_EQ(truth[0], (std::vector<std::string>{"frame", "t", "thorax_mm", "abdomen_mm"}));

  Result i = cli("info " + dir + "/rec");
  ASSERT_EQ(i.code, 0) << i.err;
  Json ji = i.last();
  EXPECT_EQ(ji.at("frames").number(), 300);
  EXPECT_EQ(ji.at("width").number(), 176);
  EXPECT_NEAR(ji.at("fps").number(), 25, 1e-6);
  EXPECT_GT(ji.at("valid_fraction").number(), 0.9);
  EXPECT_GT(ji.at("depth_range_m").items()[0].number(), 0.8);

  Result e = cli("simulate " + dir + "/empty --seconds 1 --empty-table");
  ASSERT_EQ(e.code, 0) << e.err;
  Result g = cli("signals " + dir + "/rec --table " + dir + "/empty --out " + dir + "/sig.csv");
  ASSERT_EQ(g.code, 0) << g.err;
  Json jg = g.last();
  EXPECT_EQ(jg.at("frames").number(), 300);
  EXPECT_GT(jg.at("valid_frames").number(), 290);
  EXPECT_GT(jg.at("median_ms").number(), 0);
  EXPECT_GE(jg.at("p99_ms").number(), jg.at("median_ms").number());
  // 12 s of abdominal breathing: the ratio is defined (>= 5 s of window) and abdominal.
  EXPECT_GT(jg.at("abdominal_ratio").number(), 0.7);
  auto sig = readCsv(dir + "/sig.csv");
  ASSERT_EQ(sig.size(), 301u);
  EXPECT_EQ(sig[0], (std::vector<std::string>{"t", "thorax_mm", "abdomen_mm"}));
  std::vector<double> x, y;
  for (size_t k = 1; k < sig.size(); ++k) {
    if (sig[k][2].empty()) continue;
    x.push_back(std::stod(truth[k][3]));
    y.push_back(std::stod(sig[k][2]));
  }
  EXPECT_GT(test::linearFit(x, y).r, 0.99);

  // Custom ROIs from JSON: the contract's first two columns stay, the ROI adds its own.
  std::string err;
  writeWholeFile(dir + "/rois.json",
                 R"({"rois":[{"name":"abdomen","type":"rect","x":40,"y":90,"w":90,"h":50},)"
                 R"({"name":"left_chest","type":"polygon","points":[[40,5],[85,5],[85,60],[40,60]]}]})", &err);
  Result c = cli("signals " + dir + "/rec --rois " + dir + "/rois.json --out " + dir + "/sig2.csv");
  ASSERT_EQ(c.code, 0) << c.err;
  auto sig2 = readCsv(dir + "/sig2.csv");
  EXPECT_EQ(sig2[0], (std::vector<std::string>{"t", "thorax_mm", "abdomen_mm", "left_chest_mm"}));
  EXPECT_TRUE(sig2[100][1].empty());   // no thorax ROI
  EXPECT_FALSE(sig2[100][2].empty());
  EXPECT_FALSE(sig2[100][3].empty());
}

TEST(Cli, PlanesOnARealCloud) {
  Result p = cli("planes " + test::dataDir() + "/pcl/table_scene_mug_stereo_textured.pcd");
  ASSERT_EQ(p.code, 0) << p.err;
  Json j = p.last();
  const int ti = static_cast<int>(j.at("table_index").number());
  ASSERT_GE(ti, 0);
  const Json& t = j.at("planes").items()[ti];
  EXPECT_TRUE(t.at("table").boolean());
  EXPECT_GT(t.at("inliers").number(), 50000);
  EXPECT_EQ(t.at("normal").items().size(), 3u);
  EXPECT_EQ(t.at("bbox_corners_m").items().size(), 4u);
}

TEST(Cli, ErrorsAreOneLineWithExitCodes) {
  const std::string dir = test::freshDir("errors");
  struct Case {
    std::string args;
    int code;
    std::string needle;
  };
  std::string err;
  writeWholeFile(dir + "/bad.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nDATA binary\n12", &err);
  std::filesystem::create_directories(dir + "/norec");
  const std::vector<Case> cases = {
      {"", 2, "usage"},
      {"frobnicate", 2, "unknown command"},
      {"simulate", 2, "OUT"},
      {"simulate " + dir + "/x --seconds abc", 2, "--seconds"},
      {"simulate " + dir + "/x --pattern sideways", 2, "--pattern"},
      {"simulate " + dir + "/x --bogus", 2, "--bogus"},
      {"info " + dir + "/missing.pcd", 1, "missing.pcd"},
      {"info " + dir + "/bad.pcd", 1, "bad.pcd"},
      {"planes " + dir + "/bad.pcd", 1, "bad.pcd"},
      {"signals " + dir + "/norec --out " + dir + "/s.csv", 1, "no .pcd"},
      {"signals " + dir + "/norec", 2, "--out"},
      {"simulate " + dir + "/y --trace " + dir + "/bad.pcd", 1, "bad.pcd"},
  };
  for (auto& c : cases) {
    Result r = cli(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << "\n" << r.err;
  }
}

}  // namespace
}  // namespace tofgate
