// tofgate-cli end to end (issue 2 §4, issue 3 §4, issue 16 §1): real processes, JSON last
// line, exit codes - version, simulate / info / signals, export, monitor, planes, errors.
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
#include "tofgate/gating/gate.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/pcd_io.h"
#include "tofgate/recording.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/version.h"
#include "tofgate/vxp.h"

namespace tofgate {
namespace {

using namespace clitest;

// Issue 16 §8: the version and the git commit the program was built from (the same text as
// the library's, which the About box shows).
TEST(Cli, VersionNamesTheReleaseAndTheGitCommit) {
  const Result r = cli("--version");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, "tofgate-cli " + versionString() + "\n");
  EXPECT_EQ(versionNumber(), std::string(TOFGATE_VERSION));
  const std::string commit = gitCommit();
  ASSERT_FALSE(commit.empty());
  if (commit != "unknown") {  // built from a git checkout: 12 hex digits, "-modified" if it differed
    ASSERT_GE(commit.size(), 12u);
    for (char c : commit.substr(0, 12)) EXPECT_TRUE(std::isxdigit(static_cast<unsigned char>(c))) << commit;
    EXPECT_TRUE(commit.size() == 12 || commit.substr(12) == "-modified") << commit;
  }
  EXPECT_EQ(cli("version").out, r.out);
}

TEST(Cli, SimulateInfoSignalsEndToEnd) {
  const std::string dir = test::freshDir("e2e");
  Result s = cli("simulate " + dir + "/rec --seconds 12 --seed 3 --pattern abdominal --markers --tilt-deg 5");
  ASSERT_EQ(s.code, 0) << s.err;
  Json js = s.last();
  EXPECT_EQ(js.at("frames").number(), 300);
  // The compact layout by default, as every recording tofgate writes (issue 30, DESIGN.md).
  EXPECT_EQ(js.at("layout").string(), "depth16");
  EXPECT_TRUE(std::filesystem::exists(dir + "/rec/depth/frame_000299.png"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/rec/frame_000000.pcd"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/rec/truth.csv"));
  // markers.csv in the markers CSV of register (frame 0's markers), the same as frame 0 of markers_truth.csv
  const std::vector<Marker> m0 = readMarkersCsv(dir + "/rec/markers.csv");
  const auto mt = readCsv(dir + "/rec/markers_truth.csv");
  ASSERT_GE(m0.size(), 3u);
  ASSERT_GT(mt.size(), m0.size());
  for (size_t k = 0; k < m0.size(); ++k) {
    EXPECT_EQ(mt[k + 1][0], "0");
    EXPECT_EQ(std::stoi(mt[k + 1][2]), m0[k].id);
    EXPECT_NEAR(std::stod(mt[k + 1][5]), m0[k].p.z(), 1e-6);
  }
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
  // Valid once the ROIs settled: 1 s after the first frame (the table is calibrated).
  EXPECT_GE(jg.at("valid_frames").number(), 300 - 26);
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
                 R"({"name":"left_chest","type":"polygon","points":[[40,5],[85,5],[85,60],[40,60]]}]})",
                 &err);
  Result c = cli("signals " + dir + "/rec --rois " + dir + "/rois.json --out " + dir + "/sig2.csv");
  ASSERT_EQ(c.code, 0) << c.err;
  auto sig2 = readCsv(dir + "/sig2.csv");
  EXPECT_EQ(sig2[0], (std::vector<std::string>{"t", "thorax_mm", "abdomen_mm", "left_chest_mm"}));
  EXPECT_TRUE(sig2[100][1].empty());  // no thorax ROI
  EXPECT_FALSE(sig2[100][2].empty());
  EXPECT_FALSE(sig2[100][3].empty());
}

// Issue 17 §7 through the CLI: simulate --layout depth16 (with the tracker stream beside it),
// info says so, signals read it, export-pcd writes the PCD layout (organized x y z intensity
// floats that PCL's reader takes, the files beside the frames copied) and the signals of the
// export equal those of the compact recording within 0.1 mm.
TEST(Cli, CompactRecordingExportsToThePcdLayout) {
  const std::string dir = test::freshDir("compact");
  Result s = cli("simulate " + dir + "/rec --seconds 6 --seed 2 --layout depth16 --tracker");
  ASSERT_EQ(s.code, 0) << s.err;
  EXPECT_EQ(s.last().at("layout").string(), "depth16");
  EXPECT_LE(s.last().at("frame_bytes_mean").number(), 100e3);
  Result i = cli("info " + dir + "/rec");
  ASSERT_EQ(i.code, 0) << i.err;
  EXPECT_EQ(i.last().at("layout").string(), "depth16");
  EXPECT_EQ(i.last().at("frames").number(), 150);
  Result x = cli("export-pcd " + dir + "/rec " + dir + "/pcd --encoding binary");
  ASSERT_EQ(x.code, 0) << x.err;
  EXPECT_EQ(x.last().at("frames").number(), 150);
  EXPECT_TRUE(std::filesystem::exists(dir + "/pcd/frame_000149.pcd"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/pcd/tracker.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/pcd/truth.csv"));
  PcdInfo pi = readPcdInfo(dir + "/pcd/frame_000000.pcd");
  EXPECT_EQ(pi.width, 176);
  EXPECT_EQ(pi.height, 144);
  EXPECT_EQ(pi.fields, "x y z intensity");
  Result a = cli("signals " + dir + "/rec --out " + dir + "/a.csv");
  Result b = cli("signals " + dir + "/pcd --out " + dir + "/b.csv");
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  auto sa = readCsv(dir + "/a.csv"), sb = readCsv(dir + "/b.csv");
  ASSERT_EQ(sa.size(), sb.size());
  double worst = 0;
  int compared = 0;
  for (size_t k = 1; k < sa.size(); ++k)
    for (size_t c = 1; c < 3; ++c) {
      ASSERT_EQ(sa[k][c].empty(), sb[k][c].empty()) << k;
      if (sa[k][c].empty()) continue;
      worst = std::max(worst, std::fabs(std::stod(sa[k][c]) - std::stod(sb[k][c])));
      ++compared;
    }
  EXPECT_GT(compared, 200);
  EXPECT_LE(worst, 0.1);
  Result bad = cli("simulate " + dir + "/bad --seconds 1 --layout png");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--layout"), std::string::npos) << bad.err;
}

// Issue 16 §1 (in part) and issue 17 §7: the engine and gating without a window; the
// decisions on stdout as gate-stream lines, the summary last, the recording in the compact
// layout by default.
TEST(Cli, MonitorGatesTheSimulatedPatientAndRecordsCompactly) {
  const std::string dir = test::freshDir("monitor");
  {
    std::ofstream g(dir + "/gate.json");
    g << R"({"abdomen": {"mode": "amplitude-percent", "low": 0, "high": 30, "min_dwell_s": 0.2}})";
  }
  Result m = cli("monitor sim --seconds 25 --gate " + dir + "/gate.json --record " + dir + "/rec --gate-port 0");
  ASSERT_EQ(m.code, 0) << m.err;
  EXPECT_NE(m.err.find("127.0.0.1:"), std::string::npos) << m.err;  // says where it listens
  std::istringstream is(m.out);
  std::string line;
  std::getline(is, line);
  EXPECT_EQ(line, "# t_s,roi,value_mm,phase_rad,gate,reason");
  size_t lines = 0, on = 0;
  double prev_t = -1;
  while (std::getline(is, line)) {
    if (line.empty() || line[0] == '{') continue;
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
    ASSERT_EQ(f.size(), 6u) << line;
    EXPECT_EQ(f[1], "abdomen");
    const double t = std::stod(f[0]);
    EXPECT_GE(t, prev_t) << line;
    prev_t = t;
    ASSERT_TRUE(f[4] == "0" || f[4] == "1") << line;
    on += f[4] == "1";
    if (f[4] == "1") EXPECT_EQ(f[5], "open") << line;
    ++lines;
  }
  const Json j = m.last();
  EXPECT_EQ(j.at("command").string(), "monitor");
  const double frames = j.at("frames").number();
  EXPECT_GT(frames, 25 * 25 * 0.8);
  EXPECT_EQ(j.at("dropped").number(), 0);
  EXPECT_EQ(j.at("decisions").number(), static_cast<double>(lines));
  EXPECT_GE(static_cast<double>(lines), frames);
  EXPECT_GT(on, 0u);  // settled and gated at end-exhale within 25 s
  EXPECT_GT(j.at("transitions").number(), 1);
  EXPECT_GT(j.at("duty_cycle").number(), 0.05);
  EXPECT_LT(j.at("duty_cycle").number(), 0.6);
  EXPECT_GT(j.at("reasons").at("open").number(), 0);
  EXPECT_LT(j.at("gate_latency_ms_p99").number(), 50);
  EXPECT_GT(j.at("gate_port").number(), 0);
  // The recording: every frame processed is on disk, in the compact layout.
  EXPECT_EQ(j.at("recording").at("error").string(), "");
  Result i = cli("info " + dir + "/rec");
  ASSERT_EQ(i.code, 0) << i.err;
  EXPECT_EQ(i.last().at("layout").string(), "depth16");
  EXPECT_EQ(i.last().at("frames").number(), j.at("recording").at("frames").number());
  EXPECT_GE(i.last().at("frames").number(), frames - 5);  // the recorder starts just after the engine
  std::uintmax_t bytes = 0;
  for (auto& e : std::filesystem::recursive_directory_iterator(dir + "/rec"))
    if (e.is_regular_file()) bytes += e.file_size();
  EXPECT_LE(bytes / i.last().at("frames").number(), 100e3);
  // Replayed through the monitor: it runs to the recording's end and gates the same way.
  Result r = cli("monitor " + dir + "/rec --gate " + dir + "/gate.json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.last().at("source_state").string(), "finished");
  EXPECT_GE(r.last().at("frames").number(), i.last().at("frames").number() - 2);
  EXPECT_GT(r.last().at("reasons").at("open").number(), 0);
}

// Issue 16 §1: --inject; each fault's hold with its reason in the summary, the decisions on
// stdout; a fault that cannot be seen before the end fails the run.
TEST(Cli, MonitorInjectsFaultsAndReportsEachHold) {
  Result m =
      cli("monitor sim --seconds 12 --inject stall@6:0.3 --inject drop@8:2,unplug@9:0.5 --inject clock-jump@10.5:-2");
  ASSERT_EQ(m.code, 0) << m.err;
  EXPECT_NE(m.out.find(",0,source-stalled\n"), std::string::npos);
  EXPECT_NE(m.out.find(",0,clock-jump\n"), std::string::npos);
  EXPECT_NE(m.out.find(",0,source-lost\n"), std::string::npos);
  Json j = m.last();
  // 2 x the measured interval: 80 ms at the simulator's 25 fps (more when a loaded machine
  // slows it), never the former fixed 250 ms.
  const double timeout_ms = j.at("stall_timeout_ms").number();
  EXPECT_GE(timeout_ms, 50);
  EXPECT_LT(timeout_ms, 250);
  const auto& faults = j.at("faults").items();
  ASSERT_EQ(faults.size(), 4u);
  const char* want[] = {"source-stalled", "frame-dropped", "source-lost", "clock-jump"};
  for (size_t k = 0; k < 4; ++k) {
    SCOPED_TRACE(faults[k].at("fault").string());
    EXPECT_TRUE(faults[k].at("held").boolean());
    EXPECT_EQ(faults[k].at("reason").string(), want[k]);
    // stall and unplug: within the timeout of the last frame; drop, clock jump: about a frame.
    EXPECT_LT(faults[k].at("hold_ms").number(), timeout_ms + 60);
  }
  EXPECT_EQ(faults[0].at("amount").number(), 0.3);
  EXPECT_EQ(faults[1].at("amount").number(), 2);
  Result late = cli("monitor sim --seconds 2 --inject stall@30");
  EXPECT_EQ(late.code, 1);
  EXPECT_NE(late.err.find("did not close the gate"), std::string::npos) << late.err;
}

TEST(Cli, MonitorRejectsBadInput) {
  const std::string dir = test::freshDir("monitor_bad");
  {
    std::ofstream g(dir + "/bad_mode.json");
    g << R"({"abdomen": {"mode": "amplitude-per-cent", "low": 0, "high": 30}})";
    std::ofstream h(dir + "/bad_hold.json");
    h << R"({"abdomen": {"mode": "breath-hold", "low": 180, "high": 0}})";
  }
  Result a = cli("monitor sim --seconds 1 --gate " + dir + "/bad_mode.json");
  EXPECT_EQ(a.code, 1);
  EXPECT_NE(a.err.find("\"mode\""), std::string::npos) << a.err;
  Result b = cli("monitor sim --seconds 1 --gate " + dir + "/bad_hold.json");
  EXPECT_EQ(b.code, 1);
  EXPECT_NE(b.err.find("tolerance"), std::string::npos) << b.err;
  EXPECT_EQ(cli("monitor sim --seconds 0").code, 2);
  EXPECT_EQ(cli("monitor sim --seconds 1 --gate-port 70000").code, 2);
  Result inj = cli("monitor sim --seconds 1 --inject melt@2");
  EXPECT_EQ(inj.code, 2);
  EXPECT_NE(inj.err.find("unknown fault"), std::string::npos) << inj.err;
  EXPECT_EQ(cli("monitor sim --seconds 1 --inject drop@2:0.5").code, 2);
  Result c = cli("monitor " + dir + "/no_such_recording --seconds 1");
  EXPECT_EQ(c.code, 1);
  EXPECT_NE(c.err.find("no_such_recording"), std::string::npos) << c.err;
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

// Issue 13 §5: the help is CLI11's, generated from each command's declarations - every option a
// command reads is declared (reading an undeclared one is a logic error), so none can be left
// out of the help as --hysteresis-percent, --max-jump-mm and --beta were.
TEST(Cli, HelpIsGeneratedFromTheDeclarations) {
  const Result top = cli("--help");
  ASSERT_EQ(top.code, 0) << top.err;
  const std::vector<std::string> commands = {
      "simulate",    "info",          "export-pcd",   "devices",         "planes",
      "signals",     "gate",          "bin",          "export-vxp",      "compare",
      "monitor",     "simulate-pair", "register",     "simulate-stereo", "stereo-calibrate",
      "triangulate", "align-points",  "tracker-info", "igtl-serve",      "igtl-record",
      "calibrate"};
  for (const std::string& c : commands) {
    EXPECT_NE(top.out.find("  " + c + " "), std::string::npos) << c << " is not listed:\n" << top.out;
    const Result h = cli(c + " --help");
    EXPECT_EQ(h.code, 0) << c << "\n" << h.err;
    EXPECT_NE(h.out.find("tofgate-cli " + c), std::string::npos) << h.out;
  }
  // The gate's tuning options with the engine's defaults (GateConfig), as the usage text lacked.
  const Result gate = cli("gate --help");
  const GateConfig d;
  for (auto [opt, v] : {std::pair<const char*, double>{"--hysteresis-mm", d.hysteresis_mm},
                        {"--hysteresis-percent", d.hysteresis_percent},
                        {"--hysteresis-rad", d.hysteresis_rad},
                        {"--min-dwell-s", d.min_dwell_s},
                        {"--max-hold-s", d.max_hold_s},
                        {"--max-jump-mm", d.max_jump_mm}}) {
    const size_t at = gate.out.find(opt);
    ASSERT_NE(at, std::string::npos) << opt << " missing:\n" << gate.out;
    const std::string line = gate.out.substr(at, gate.out.find('\n', at) - at);
    EXPECT_NE(line.find("=" + formatGeneral(v, 6) + " "), std::string::npos) << line;
  }
  EXPECT_NE(cli("register --help").out.find("--beta"), std::string::npos);
  const Result all = cli("--help-all");
  EXPECT_EQ(all.code, 0) << all.err;
  EXPECT_NE(all.out.find("--max-jump-mm"), std::string::npos);
  EXPECT_NE(all.out.find("--calib-square-mm"), std::string::npos);
}

// CLI11's parse: usage errors exit 2 with one line naming the problem; a negative number is a
// value, --key=value works, a repeated option collects each value.
TEST(Cli, UsageErrorsOfTheParser) {
  const std::string dir = test::freshDir("usage");
  const std::vector<ErrorCase> cases = {
      {"register a.pcd b.pcd", 2, "--out"},                                 // a required option
      {"info", 2, "PATH"},                                                  // a required positional
      {"info a b", 2, "not expected"},                                      // one too many
      {"simulate-pair " + dir + "/p --far --scale 2", 2, "excludes"},       // exclusive options
      {"simulate " + dir + "/x --seconds=abc", 2, "--seconds"},             // --key=value, not a number
      {"simulate " + dir + "/x --seed 1.5", 2, "--seed"},                   // not an integer
      {"gate s.csv --column a --out o.csv --amplitude", 2, "--amplitude"},  // a value missing
  };
  for (const ErrorCase& c : cases) {
    const Result r = cli(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "not one line:\n" << r.err;
  }
  const Result neg = cli("simulate " + dir + "/neg --seconds=0.2 --fps 10 --tilt-deg -5 --noise-mm 0");
  ASSERT_EQ(neg.code, 0) << neg.err;
  EXPECT_DOUBLE_EQ(neg.last().at("tilt_deg").number(), -5);
  EXPECT_DOUBLE_EQ(neg.last().at("seconds").number(), 0.2);
}

TEST(Cli, ErrorsAreOneLineWithExitCodes) {
  const std::string dir = test::freshDir("errors");
  std::string err;
  writeWholeFile(dir + "/bad.pcd",
                 "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nDATA binary\n12", &err);
  std::filesystem::create_directories(dir + "/norec");
  const std::vector<ErrorCase> cases = {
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
  expectErrors(cases);
}

}  // namespace
}  // namespace tofgate
