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
#include "tofgate/vxp.h"
#include "tofgate/pcd_io.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/devices/simulated_stereo_rig.h"
#include "tofgate/version.h"
#include <algorithm>
#include <cmath>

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

struct ErrorCase {
  std::string args;
  int code;
  std::string needle;  ///< must appear in the one-line error
};

/// Each command fails with its exit code and an error naming the problem.
template <typename Cases>
void expectErrors(const Cases& cases) {
  for (auto& c : cases) {
    Result r = cli(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << "\n" << r.err;
  }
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
                 R"({"name":"left_chest","type":"polygon","points":[[40,5],[85,5],[85,60],[40,60]]}]})", &err);
  Result c = cli("signals " + dir + "/rec --rois " + dir + "/rois.json --out " + dir + "/sig2.csv");
  ASSERT_EQ(c.code, 0) << c.err;
  auto sig2 = readCsv(dir + "/sig2.csv");
  EXPECT_EQ(sig2[0], (std::vector<std::string>{"t", "thorax_mm", "abdomen_mm", "left_chest_mm"}));
  EXPECT_TRUE(sig2[100][1].empty());   // no thorax ROI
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
  Result m = cli("monitor sim --seconds 12 --inject stall@6:0.3 --inject drop@8:2,unplug@9:0.5 --inject clock-jump@10.5:-2");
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

TEST(Cli, ErrorsAreOneLineWithExitCodes) {
  const std::string dir = test::freshDir("errors");
  std::string err;
  writeWholeFile(dir + "/bad.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nDATA binary\n12", &err);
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

namespace tofgate {
namespace {

// A synthetic signals CSV (25 Hz, regular Lujan breathing on the abdomen, a NaN gap).
std::string writeSignals(const std::string& dir, double lag_s, std::vector<double>* t_out = nullptr) {
  std::ostringstream s;
  s << "t,thorax_mm,abdomen_mm\n";
  for (int k = 0; k < 25 * 60; ++k) {
    const double t = k / 25.0;
    const double ab = 180 + 10 * std::pow(std::fabs(std::sin(M_PI * (t - lag_s) / 4)), 3.0);
    char buf[96];
    if (k >= 1000 && k < 1005) std::snprintf(buf, sizeof buf, "%.3f,%.4f,\n", t, 200.0);
    else std::snprintf(buf, sizeof buf, "%.3f,%.4f,%.4f\n", t, 200 + 0.3 * (ab - 180), ab);
    s << buf;
    if (t_out) t_out->push_back(t);
  }
  const std::string path = dir + "/signals_" + std::to_string(lag_s) + ".csv";
  std::string err;
  EXPECT_TRUE(writeFileAtomic(path, s.str(), &err));
  return path;
}

TEST(Cli, GateAddsColumnsAndGatesOffNaNRows) {
  const std::string dir = test::freshDir("gate");
  const std::string sig = writeSignals(dir, 0);
  Result r = cli("gate " + sig + " --column abdomen --amplitude-percent 0:30 --out " + dir + "/g.csv");
  ASSERT_EQ(r.code, 0) << r.err;
  Json j = r.last();
  EXPECT_EQ(j.stringOr("mode", ""), "amplitude-percent");
  const double duty = j.numberOr("duty_cycle", -1);
  // Ideal duty for 0..30 % of sin^3: the fraction of the cycle with |sin|^3 <= 0.3.
  const double ideal = 1 - 2 * (M_PI / 2 - std::asin(std::cbrt(0.3))) / M_PI;
  const double settle_s = j.numberOr("first_open_s", 99);
  EXPECT_LT(settle_s, 12);  // two breaths of 4 s and the first gated exhale
  EXPECT_NEAR(duty, ideal * (1 - settle_s / 60), 0.03);
  auto rows = readCsv(dir + "/g.csv");
  ASSERT_EQ(rows.size(), 25u * 60 + 1);
  EXPECT_EQ(rows[0].back(), "reason");
  EXPECT_EQ(rows[0][rows[0].size() - 2], "gate");
  EXPECT_EQ(rows[0][rows[0].size() - 3], "phase_rad");
  for (int k = 1000; k < 1005; ++k) {
    EXPECT_EQ(rows[k + 1][rows[0].size() - 2], "0") << k;
    EXPECT_EQ(rows[k + 1].back(), "invalid-sample") << k;
  }
  // Gating a gated file replaces its gate column instead of duplicating it.
  Result again = cli("gate " + dir + "/g.csv --column abdomen_mm --phase 5:1 --out " + dir + "/g2.csv");
  ASSERT_EQ(again.code, 0) << again.err;
  auto rows2 = readCsv(dir + "/g2.csv");
  EXPECT_EQ(std::count(rows2[0].begin(), rows2[0].end(), "gate"), 1);
  EXPECT_EQ(rows2[0].size(), rows[0].size());  // phase_rad, gate, reason replaced
  // Relative to the end-exhale baseline: the bottom 30 % of this 10 mm breath is 0 .. 3 mm
  // above it - the same gate as 0..30 % (the percent window is open below 0 %).
  Result rel = cli("gate " + sig + " --column abdomen --amplitude-baseline -5:3 --out " + dir + "/g3.csv");
  ASSERT_EQ(rel.code, 0) << rel.err;
  EXPECT_EQ(rel.last().stringOr("mode", ""), "amplitude-baseline");
  EXPECT_NEAR(rel.last().numberOr("duty_cycle", -1), duty, 0.03);
}

// Issue 16 §7: a patient identifier read from a file (the real RPM export's Patient_ID=PT01, the
// file renamed so its name does not carry it) or given for an export never reaches stdout or
// stderr (logs, summaries, progress).
TEST(Cli, PatientIdentifiersStayOutOfTheOutput) {
  const std::string dir = test::freshDir("pid");
  std::string bytes, err;
  ASSERT_TRUE(readWholeFile(test::dataDir() + "/rpm_PT01_PT09-2_13112021.vxp", bytes, &err)) << err;
  ASSERT_NE(bytes.find("Patient_ID=PT01"), std::string::npos);
  ASSERT_TRUE(writeFileAtomic(dir + "/ref.vxp", bytes, &err)) << err;
  const std::string sig = writeSignals(dir, 0);
  const Result runs[] = {
      cli("compare " + sig + " " + dir + "/ref.vxp --column abdomen"),
      cli("simulate " + dir + "/rec --seconds 2 --trace " + dir + "/ref.vxp"),
      cli("export-vxp " + sig + " --column abdomen --out " + dir + "/out.vxp --patient-id QX7734"),
  };
  for (const Result& r : runs) {
    EXPECT_EQ(r.code, 0) << r.err;
    for (const char* id : {"PT01", "QX7734"}) {
      EXPECT_EQ(r.out.find(id), std::string::npos) << id << " on stdout: " << r.out;
      EXPECT_EQ(r.err.find(id), std::string::npos) << id << " on stderr: " << r.err;
    }
  }
  EXPECT_EQ(readVxp(dir + "/out.vxp").headerValue("Patient_ID"), "QX7734");  // in the file, where it belongs
}

TEST(Cli, ExportVxpReadsBackAndCompareRecoversLag) {
  const std::string dir = test::freshDir("vxp");
  const std::string sig = writeSignals(dir, 0);
  Result e = cli("export-vxp " + sig + " --column abdomen --out " + dir + "/x.vxp --patient-id P1 --date 12-13-2026");
  ASSERT_EQ(e.code, 0) << e.err;
  EXPECT_GT(e.last().numberOr("end_inhale_marks", 0), 12);
  VxpFile f = readVxp(dir + "/x.vxp");
  EXPECT_EQ(f.headerValue("Version"), "1.6");
  EXPECT_EQ(f.headerValue("Patient_ID"), "P1");
  EXPECT_EQ(f.headerValue("Samples_per_second"), "25");
  EXPECT_EQ(f.headerValue("CRC"), std::to_string(vxpDataCrc(f)));
  ASSERT_EQ(f.samples.size(), 25u * 60);
  EXPECT_NEAR(f.samples[50].amplitude_cm, 19.0, 1e-4);  // t = 2 s: end-inhale, 190 mm
  EXPECT_EQ(f.samples[1002].validflag, -1);              // the NaN rows
  EXPECT_EQ(f.samples[50].timestamp_ms, 2000);
  // Marks: P at the end-inhales (t = 2 + 4k), Z at the end-exhales (4k).
  for (size_t i = 0; i < f.samples.size(); ++i) {
    const double t = f.samples[i].timestamp_ms / 1e3;
    if (f.samples[i].mark == "P") EXPECT_LT(std::fabs(std::fmod(t, 4.0) - 2.0), 0.1) << t;
    if (f.samples[i].mark == "Z") EXPECT_LT(std::min(std::fmod(t, 4.0), 4 - std::fmod(t, 4.0)), 0.15) << t;
  }
  // The VXP as a reference against the signals: lag 0, r = 1.
  Result c0 = cli("compare " + sig + " " + dir + "/x.vxp --column abdomen");
  ASSERT_EQ(c0.code, 0) << c0.err;
  EXPECT_NEAR(c0.last().at("rois").at("abdomen_mm").numberOr("lag_s", 99), 0.0, 0.02);
  // A belt CSV (t,value) delayed by 0.35 s: recovered within 20 ms.
  std::ostringstream belt;
  belt << "t,value\n";
  for (int k = 0; k < 10 * 60; ++k) {
    const double t = k / 10.0 + 0.05;
    belt << t << ',' << 5 * std::pow(std::fabs(std::sin(M_PI * (t - 0.35) / 4)), 3.0) + 0.01 * std::sin(t / 7) << '\n';
  }
  std::string err;
  ASSERT_TRUE(writeFileAtomic(dir + "/belt.csv", belt.str(), &err));
  Result c = cli("compare " + sig + " " + dir + "/belt.csv");
  ASSERT_EQ(c.code, 0) << c.err;
  const Json cj = c.last();
  const Json* ab = cj.at("rois").find("abdomen_mm");
  ASSERT_NE(ab, nullptr);
  EXPECT_NEAR(ab->numberOr("lag_s", 99), 0.35, 0.02);
  EXPECT_GT(ab->numberOr("pearson_r", 0), 0.99);
  ASSERT_NE(ab->find("bland_altman"), nullptr);
  EXPECT_NE(cj.at("rois").find("thorax_mm"), nullptr);
  // Binning.
  Result b = cli("bin " + sig + " --column abdomen --bins 10 --out " + dir + "/b.csv");
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_GE(b.last().numberOr("end_exhales", 0), 14);
  auto rows = readCsv(dir + "/b.csv");
  EXPECT_EQ(rows[0].back(), "inhale");
  EXPECT_EQ(rows[0][rows[0].size() - 3], "phase_bin");
}

TEST(Cli, GatingCommandsRejectBadInput) {
  const std::string dir = test::freshDir("gatebad");
  const std::string sig = writeSignals(dir, 0);
  std::string err;
  ASSERT_TRUE(writeFileAtomic(dir + "/trunc.csv", "t,thorax_mm,abdomen_mm\n0.0,1,2\n0.04,1\n", &err));
  ASSERT_TRUE(writeFileAtomic(dir + "/nott.csv", "x,y\n1,2\n", &err));
  ASSERT_TRUE(writeFileAtomic(dir + "/bad.vxp", "[Header]\nVersion=1.6\n[Data]\n1,2,3\n", &err));
  const ErrorCase cases[] = {
      {"gate " + sig + " --column abdomen --out " + dir + "/o.csv", 2, "exactly one of"},
      {"gate " + sig + " --column abdomen --amplitude 1:2 --phase 1:2 --out " + dir + "/o.csv", 2, "exactly one of"},
      {"gate " + sig + " --column abdomen --amplitude 1 --out " + dir + "/o.csv", 2, "LOW:HIGH"},
      {"gate " + sig + " --column belly --amplitude 1:2 --out " + dir + "/o.csv", 2, "abdomen_mm"},
      {"gate " + sig + " --column abdomen --breath-hold 190:0 --out " + dir + "/o.csv", 2, "tolerance"},
      {"gate " + dir + "/trunc.csv --column abdomen --amplitude 1:2 --out " + dir + "/o.csv", 1, "trunc.csv:3"},
      {"gate " + dir + "/nott.csv --column y --amplitude 1:2 --out " + dir + "/o.csv", 1, "first column"},
      {"compare " + sig + " " + dir + "/bad.vxp", 1, "bad.vxp"},
      {"compare " + sig + " " + dir + "/missing.csv", 1, "missing.csv"},
      {"export-vxp " + sig + " --column abdomen", 2, "--out"},
      {"bin " + sig + " --column abdomen --bins 0 --out " + dir + "/o.csv", 2, "--bins"},
  };
  expectErrors(cases);
  EXPECT_FALSE(std::ifstream(dir + "/o.csv").good());  // nothing half-written
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// Issue 5 §5: accuracy on simulated pairs at sigma = 3 mm against the simulator's truth.
TEST(Cli, RegisterSimulatedPairMeetsTheAccuracyTargets) {
  const std::string dir = test::freshDir("reg");
  Result s = cli("simulate-pair " + dir + "/p --seed 2 --noise-mm 3");
  ASSERT_EQ(s.code, 0) << s.err;
  EXPECT_GT(s.last().numberOr("source_points", 0), 8000);
  EXPECT_GT(s.last().numberOr("max_displacement_mm", 0), 10);
  const std::string p = dir + "/p/";
  const std::string common = p + "source.pcd " + p + "target.pcd --source-markers " + p + "markers_source.csv --target-markers " +
                             p + "markers_target.csv --truth " + p + "source_truth.pcd";
  Result d = cli("register " + common + " --correspondence dynamic-markers --out " + p + "reg.pcd --report " + p + "rep.json");
  ASSERT_EQ(d.code, 0) << d.err;
  Json j = d.last();
  std::printf("  dynamic markers: truth mean %.2f mm p95 %.2f mm (before %.2f mm), %.2f s\n", j.numberOr("truth_mean_mm", -1),
              j.numberOr("truth_p95_mm", -1), j.numberOr("before_truth_mean_mm", -1), j.numberOr("seconds", -1));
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
           "/two.csv --target-markers " + dir + "/two.csv --correspondence static-markers", 1, "at least 3 marker"},
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --source-markers " + dir +
           "/line_s.csv --target-markers " + dir + "/line_t.csv --correspondence static-markers", 1, "collinear"},
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --source-markers " + dir +
           "/mm.csv --target-markers " + dir + "/mm.csv", 1, "metres"},
      {"register " + dir + "/empty.pcd " + p + "target.pcd --out " + dir + "/o.pcd", 1, "fewer than 10"},
      {"register " + p + "source.pcd " + dir + "/missing.pcd --out " + dir + "/o.pcd", 1, "missing.pcd"},
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --correspondence nearest", 2, "--correspondence"},
      {"register " + p + "source.pcd " + p + "target.pcd", 2, "--out"},
      {"register " + p + "source.pcd " + p + "target.pcd --out " + dir + "/o.pcd --radius-percent 5 --knn-percent 5", 2, "not both"},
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

namespace tofgate {
namespace {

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
  Result t = cli("triangulate " + dir + "/stereo.json " + real + "/left03.jpg " + real + "/right03.jpg --board 9x6 --out " +
                 dir + "/corners.csv");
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
      {"triangulate " + dir + "/stereo.json " + dir + "/not_an_image.png " + real + "/right01.jpg --out " + dir + "/c.csv", 1,
       "not_an_image.png"},
      {"triangulate " + dir + "/stereo.json " + real + "/left01.jpg " + dir + "/missing.png --out " + dir + "/c.csv", 1,
       "missing.png"},
      {"triangulate " + dir + "/corners.csv " + real + "/left01.jpg " + real + "/right01.jpg --out " + dir + "/c.csv", 1,
       "corners.csv"},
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
  Result t = cli("triangulate " + dir + "/sim/rig_truth.json " + dir + "/sim/left.png " + dir + "/sim/right.png --out " +
                 dir + "/corners.csv --truth " + dir + "/sim/corners_truth.csv");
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
    Result h = cli("triangulate " + dir + "/sim/rig_truth.json " + dir + "/hidden_left.pgm " + dir + "/sim/right.png --out " +
                   dir + "/hidden.csv --truth " + dir + "/sim/corners_truth.csv");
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
  Result wrong = cli("triangulate " + dir + "/stereo.json " + real + "/left01.jpg " + real + "/right01.jpg --out " + dir +
                     "/w.csv");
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

namespace tofgate {
namespace {

// Issue 14 §7: tracker-info on the real PLUS recording and on a tracker.csv; bad files fail
// with a one-line error.
TEST(CliTracker, TrackerInfoOnTheRealPlusRecording) {
  const std::string plus = test::dataDir() + "/plus/WaterTankBottomTranslationTrackerBuffer-trimmed.igs.mha";
  Result r = cli("tracker-info " + plus);
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = r.last();
  EXPECT_EQ(j.at("frames").number(), 801);
  ASSERT_EQ(j.at("tools").items().size(), 3u);
  EXPECT_EQ(j.at("tools").items()[0].string(), "Probe");
  EXPECT_NEAR(j.at("duration_s").number(), 20.705643, 1e-6);
  EXPECT_NEAR(j.at("rate_hz").number(), 38.64, 0.01);
  const Json& stylus = j.at("per_tool").at("Stylus");
  EXPECT_EQ(stylus.at("ok_frames").number(), 801);
  EXPECT_NEAR(stylus.at("mean_mm").items()[0].number(), 505.46, 0.01);
  for (const Json& s : stylus.at("std_mm").items()) EXPECT_LT(s.number(), 0.1);  // a tool standing still
  EXPECT_GT(j.at("per_tool").at("Probe").at("std_mm").items()[2].number(), 5.0);  // moved along z

  const std::string dir = test::freshDir("trk");
  std::string text, e;
  ASSERT_TRUE(readWholeFile(plus, text, &e));
  ASSERT_TRUE(writeWholeFile(dir + "/cut.igs.mha", text.substr(0, text.size() / 3), &e));
  ASSERT_TRUE(writeWholeFile(dir + "/tracker.csv",
                             "t,tool,status,x_mm,y_mm,z_mm,qw,qx,qy,qz\n0.000000,M1,OK,1,2,3,1,0,0,0\n"
                             "0.100000,M1,OK,3,2,3,1,0,0,0\n0.200000,M1,OUT_OF_VIEW,,,,,,,\n",
                             &e));
  r = cli("tracker-info " + dir + "/tracker.csv");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.last().at("frames").number(), 3);
  EXPECT_EQ(r.last().at("per_tool").at("M1").at("ok_frames").number(), 2);
  EXPECT_NEAR(r.last().at("per_tool").at("M1").at("mean_mm").items()[0].number(), 2.0, 1e-12);
  expectErrors(std::vector<ErrorCase>{{"tracker-info " + dir + "/cut.igs.mha", 1, "truncated"},
                                      {"tracker-info " + dir + "/nothing.csv", 1, "nothing.csv"},
                                      {"tracker-info " + dir + "/x.txt", 1, "not a tracker recording"},
                                      {"tracker-info", 2, "exactly one FILE"}});
}

}  // namespace
}  // namespace tofgate

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "tofgate/tracker/tracker_sample.h"

namespace tofgate {
namespace {

int freePort() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  close(s);
  return ntohs(a.sin_port);
}

struct ServeRecord {
  Json serve, record;
  std::string csv;
};

// igtl-serve (a real process, loopback) -> igtl-record -> tracker.csv.
ServeRecord serveAndRecord(const std::string& file, const std::string& serve_args, const std::string& record_args,
                           const std::string& leaf) {
  const std::string dir = test::freshDir(leaf);
  const int port = freePort();
  const std::string serve_out = dir + "/serve.json";
  const std::string cmd = std::string(TOFGATE_CLI) + " igtl-serve " + file + " --port " + std::to_string(port) +
                          " --wait-s 10 " + serve_args + " >" + serve_out + " 2>" + dir + "/serve.err &";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  ServeRecord out;
  out.csv = dir + "/tracker.csv";
  Result r;
  for (int attempt = 0; attempt < 20; ++attempt) {  // the server needs a moment to listen
    r = cli("igtl-record 127.0.0.1:" + std::to_string(port) + " --out " + out.csv + " --seconds 20 --until-closed " +
            record_args);
    if (r.code == 0 && r.last().at("samples").number() > 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(r.code, 0) << r.err;
  out.record = r.last();
  std::string text, e;
  for (int i = 0; i < 100 && (text.empty() || text.back() != '\n'); ++i) {
    readWholeFile(serve_out, text, &e);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  Result s;
  s.out = text;
  out.serve = s.last();
  return out;
}

// Issue 14 §3: the real PLUS recording through igtl-serve and igtl-record over loopback, as
// TRANSFORMs and as TDATA: every sample arrives, poses equal the file to float precision.
TEST(CliTracker, OpenIgtLinkCarriesTheRealRecording) {
  const std::string plus = test::dataDir() + "/plus/WaterTankBottomTranslationTrackerBuffer-trimmed.igs.mha";
  const TrackerRecording truth = readTrackerFile(plus);
  for (const std::string& mode : {std::string(), std::string("--tdata")}) {
    const ServeRecord sr = serveAndRecord(plus, "--speed 10", mode, mode.empty() ? "transform" : "tdata");
    EXPECT_EQ(sr.serve.at("samples_sent").number(), 801) << mode;
    EXPECT_EQ(sr.record.at("samples").number(), 801) << mode;
    const Json& ig = sr.record.at("igtl");
    if (mode.empty()) {
      EXPECT_EQ(ig.at("transforms").number(), 2403);
    } else {  // the first sample may go out as TRANSFORMs before the server reads STT_TDATA
      EXPECT_GE(ig.at("tdata").number(), 799);
      EXPECT_EQ(ig.at("tdata").number() * 3 + ig.at("transforms").number(), 2403);
    }
    EXPECT_GT(ig.at("status").number(), 0) << "keep-alives";
    for (const char* k : {"crc_errors", "malformed", "unknown_types"}) EXPECT_EQ(ig.at(k).number(), 0) << k;
    const TrackerRecording rec = readTrackerFile(sr.csv);
    ASSERT_EQ(rec.samples.size(), truth.samples.size());
    double worst_mm = 0, worst_t = 0;
    for (size_t f = 0; f < rec.samples.size(); ++f) {
      worst_t = std::max(worst_t, std::fabs(rec.samples[f].t_s - truth.samples[f].t_s));
      for (const ToolPose& p : truth.samples[f].tools) {
        const ToolPose* q = rec.samples[f].find(p.tool);
        ASSERT_NE(q, nullptr);
        ASSERT_TRUE(q->ok());
        worst_mm = std::max(worst_mm, (q->p_mm - p.p_mm).norm());
      }
    }
    EXPECT_LT(worst_mm, 1e-3) << mode;  // float32 on the wire
    EXPECT_LT(worst_t, 1e-6) << mode;   // tracker clock in the message header
  }
}

// Issue 14 bad input: each fault from a real server process is a counted, visible event; the
// stream goes on (reconnecting where the framing is lost); nothing crashes or hangs.
TEST(CliTracker, OpenIgtLinkFaultsAreCountedAndSurvived) {
  const std::string plus = test::dataDir() + "/plus/WaterTankBottomTranslationTrackerBuffer-trimmed.igs.mha";
  struct Case {
    std::string fault, counter;
    double min_count;
    double min_samples;
    int connections;
    std::string problem;
  };
  const std::vector<Case> cases = {
      {"crc", "crc_errors", 80, 801, 1, ""},
      {"unknown", "unknown_types", 801, 801, 1, ""},
      {"empty", "malformed", 80, 801, 1, ""},
      {"identity", "identity_poses", 80, 801, 1, ""},
      {"nan", "malformed", 80, 801, 1, ""},
      // Reconnecting: the sample consumed by the fault and what was in flight while the client
      // closed the broken stream (a few at most) are lost; the rest arrives.
      {"oversize", "", 0, 790, 2, "1099511627776 bytes"},
      {"stall", "", 0, 790, 2, "timeout in the middle of a message"},
      {"garbage", "", 0, 790, 2, "bad OpenIGTLink header"},
  };
  for (const Case& c : cases) {
    const ServeRecord sr = serveAndRecord(plus, "--speed 10 --fault " + c.fault, "", c.fault);
    const Json& ig = sr.record.at("igtl");
    if (c.connections == 1) EXPECT_EQ(sr.record.at("samples").number(), c.min_samples) << c.fault;
    else EXPECT_GE(sr.record.at("samples").number(), c.min_samples) << c.fault;
    EXPECT_LE(sr.record.at("samples").number(), 801) << c.fault;
    if (!c.counter.empty()) EXPECT_GE(ig.at(c.counter).number(), c.min_count) << c.fault;
    EXPECT_EQ(ig.at("connections").number(), c.connections) << c.fault;
    if (!c.problem.empty()) {
      bool found = false;
      for (const Json& p : sr.record.at("problems").items()) found = found || p.string().find(c.problem) != std::string::npos;
      EXPECT_TRUE(found) << c.fault << ": " << sr.record.dump();
    }
    // Whatever arrived is valid: the recording reads, every OK pose is a real one.
    const TrackerRecording rec = readTrackerFile(sr.csv);
    EXPECT_EQ(rec.report.invalid_poses, 0u) << c.fault;
  }
  // Time going back: dropped and counted; a renamed tool: the old name OUT_OF_VIEW (watchdog).
  ServeRecord sr = serveAndRecord(plus, "--speed 10 --fault time-back", "", "time-back");
  EXPECT_EQ(sr.record.at("time_reversals").number(), 16);
  sr = serveAndRecord(plus, "--speed 10 --fault rename", "", "rename");
  ASSERT_EQ(sr.record.at("tools").items().size(), 4u);
  EXPECT_EQ(sr.record.at("tools").items()[3].string(), "Pointer");
  const TrackerRecording rec = readTrackerFile(sr.csv);
  EXPECT_TRUE(rec.samples.back().find("Stylus")->status == ToolStatus::OutOfView);
  EXPECT_TRUE(rec.samples.back().find("Pointer")->ok());
}

}  // namespace
}  // namespace tofgate

#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate {
namespace {

// Issue 14 §7: simulate --tracker writes tracker.csv, its truth and the calibration's truth;
// the ToF frames and the tracker agree (a marker's true position, taken into the camera frame
// by camera_from_tracker, lies on the ToF surface at that pixel).
TEST(CliTracker, SimulateWritesTheTrackerStreamAndItsTruth) {
  const std::string dir = test::freshDir("sim");
  Result r = cli("simulate " + dir + " --seconds 8 --noise-mm 0 --tracker --seed 4");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.last().at("tracker").boolean());
  const TrackerRecording meas = readTrackerFile(dir + "/tracker.csv");
  const TrackerRecording truth = readTrackerFile(dir + "/tracker_truth.csv");
  ASSERT_EQ(meas.samples.size(), truth.samples.size());
  EXPECT_EQ(r.last().at("tracker_samples").number(), double(meas.samples.size()));
  EXPECT_NEAR((meas.samples.size() - 1) / meas.durationS(), 5.4, 0.6) << "13 markers in view";
  ASSERT_EQ(meas.tools.size(), 13u);
  double e2 = 0;
  size_t n = 0;
  for (size_t f = 0; f < meas.samples.size(); ++f)
    for (const ToolPose& p : meas.samples[f].tools)
      if (p.ok()) {
        e2 += (p.p_mm - truth.samples[f].find(p.tool)->p_mm).squaredNorm();
        ++n;
      }
  EXPECT_GT(n, meas.samples.size() * 10);
  EXPECT_NEAR(std::sqrt(e2 / n), 0.2, 0.04) << "0.2 mm RMS";
  const TrackerCalibration cal = readTrackerCalibration(dir + "/calibration_truth.json");
  EXPECT_NEAR(cal.lag_s, -1234.5, 1e-9);
  // The first tracker sample is at simulation time ~0 (+- 1 ms of jitter): frame 0.
  const Frame f0 = readPcd(dir + "/frame_000000.pcd");
  const CameraIntrinsics& K = f0.intrinsics;
  size_t checked = 0;
  for (const ToolPose& p : truth.samples.front().tools) {
    const Eigen::Vector3d c = cal.camera_from_tracker * (1e-3 * p.p_mm);
    const int u = static_cast<int>(std::lround(K.fx * c.x() / c.z() + K.cx));
    const int v = static_cast<int>(std::lround(K.fy * c.y() / c.z() + K.cy));
    if (u < 0 || v < 0 || u >= f0.width || v >= f0.height) continue;
    const Point3f& q = f0.points[static_cast<size_t>(v) * f0.width + u];
    ASSERT_TRUE(q.valid()) << p.tool;
    EXPECT_NEAR(q.z, c.z(), 0.006) << p.tool << " (a pixel is 6 mm wide here; the sheet 0.5 mm above the skin)";
    ++checked;
  }
  EXPECT_GE(checked, 12u);
}

}  // namespace
}  // namespace tofgate

#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/signals_csv.h"
#include "tofgate/tracker/marker_channels.h"

namespace tofgate {
namespace {

// Issue 14 §5: signals REC --calibration adds the marker channels; against tracker_truth.csv in
// the same table frame they are within 0.25 mm RMS per channel (the table estimate's own error
// against the simulator's table is checked beside); a marker out of view leaves a gap, never a
// stale or invented value.
TEST(CliTracker, MarkerChannelsAgainstTheTruth) {
  const std::string dir = test::freshDir("channels");
  Result r = cli("simulate " + dir + " --seconds 20 --tracker --seed 2");
  ASSERT_EQ(r.code, 0) << r.err;
  r = cli("signals " + dir + " --out " + dir + "/signals.csv --fps 25 --calibration " + dir + "/calibration_truth.json");
  ASSERT_EQ(r.code, 0) << r.err;
  const SignalsTable sig = readSignalsCsv(dir + "/signals.csv");
  const TrackerRecording truth = readTrackerFile(dir + "/tracker_truth.csv");
  const TrackerRecording meas = readTrackerFile(dir + "/tracker.csv");
  const TrackerCalibration cal = readTrackerCalibration(dir + "/calibration_truth.json");
  // The table frame the signals used (the pipeline's table, in the summary) against the
  // simulator's true table: the ToF's part of the error, reported separately.
  SimulatedPatientConfig pc;
  pc.breathing.seed = 2;
  const SimulatedPatientCamera cam(pc);
  double n[3], c;
  cam.tablePlane(n, &c);
  const Json summary = r.last();
  const Json& jt = summary.at("table");
  Plane table;
  for (int k = 0; k < 3; ++k) table.normal[k] = jt.at("normal").items()[k].number();
  table.distance_m = jt.at("distance_m").number();
  const double tilt_deg = 180 / M_PI * std::acos(std::min(1.0, table.normal.dot(Eigen::Vector3d(n[0], n[1], n[2]))));
  std::printf("[ channels ] table: normal %.3f deg off, offset %.2f mm off the truth\n", tilt_deg,
              1e3 * (table.distance_m - c));
  EXPECT_LT(tilt_deg, 0.2);
  EXPECT_LT(std::fabs(table.distance_m - c), 0.002);
  const TableFrame tf = TableFrame::from(table, HeadDirection::Up);
  const TrackerSync ts(truth, cal.lag_s), ms(meas, cal.lag_s);
  double worst = 0;
  std::string worst_col;
  size_t gaps_ok = 0;
  for (const std::string& tool : truth.tools) {
    const auto cols = markerChannelColumns(tool);
    double e2[3] = {0, 0, 0};
    size_t cnt = 0;
    for (size_t row = 0; row < sig.rows(); ++row) {
      const double t = sig.t()[row];
      const double ap = sig.values[sig.column(cols[0])][row];
      Eigen::Vector3d p;
      if (!std::isfinite(ap)) {
        // A gap: the measured stream had no OK sample around this time for this tool (or the
        // table was not locked yet).
        gaps_ok += !ms.at(tool, t, &p) || t < 2.0;
        continue;
      }
      ASSERT_TRUE(ts.at(tool, t, &p)) << tool << " at " << t;
      const Eigen::Vector3d v = tf.apSiRlMm(cal.camera_from_tracker * (1e-3 * p));
      for (int k = 0; k < 3; ++k) e2[k] += std::pow(sig.values[sig.column(cols[k])][row] - v[k], 2);
      ++cnt;
    }
    ASSERT_GT(cnt, sig.rows() / 2) << tool;
    for (int k = 0; k < 3; ++k) {
      const double rms = std::sqrt(e2[k] / cnt);
      if (rms > worst) worst = rms, worst_col = cols[k];
      EXPECT_LE(rms, 0.25) << cols[k];
    }
  }
  std::printf("[ channels ] worst channel %s: %.3f mm RMS against the truth\n", worst_col.c_str(), worst);
  EXPECT_GT(gaps_ok, 0u);
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// Issue 14 §6: calibrate on simulated recordings against calibration_truth.json - rotation
// <= 0.2 deg, translation <= 1 mm, lag within 5 ms; per seed, the worst asserted; and with
// shallow breathing (2 mm peak-to-peak), where PLUS's temporal calibration refuses.
TEST(CliTracker, CalibrateRecoversTheTruth) {
  struct Case {
    std::uint64_t seed;
    std::string extra;
    double lag_limit_ms;
  };
  std::vector<Case> cases = {{1, "--seconds 20", 5.0}, {2, "--seconds 20", 5.0}, {3, "--seconds 20", 5.0},
                             {2, "--seconds 60 --breathing-scale 0.2", 8.0}};
  if (test::quick()) cases.resize(1);
  for (const Case& c : cases) {
    const std::string dir = test::freshDir("cal" + std::to_string(c.seed) + (c.extra.size() > 13 ? "s" : ""));
    Result r = cli("simulate " + dir + " --tracker --seed " + std::to_string(c.seed) + " " + c.extra);
    ASSERT_EQ(r.code, 0) << r.err;
    r = cli("calibrate " + dir + " --fps 25 --out " + dir + "/calibration.json");
    ASSERT_EQ(r.code, 0) << r.err;
    const Json j = r.last();
    const TrackerCalibration est = readTrackerCalibration(dir + "/calibration.json");
    const TrackerCalibration truth = readTrackerCalibration(dir + "/calibration_truth.json");
    const Eigen::Isometry3d d = truth.camera_from_tracker.inverse() * est.camera_from_tracker;
    const double rot_deg = 180 / M_PI * Eigen::AngleAxisd(d.linear()).angle();
    const double trans_mm = 1e3 * (est.camera_from_tracker.translation() - truth.camera_from_tracker.translation()).norm();
    const double lag_ms = 1e3 * (est.lag_s - truth.lag_s);
    std::printf("[ calibrate ] seed %llu %s: rotation %.3f deg, translation %.2f mm, lag %+.2f ms, FRE %.2f mm, "
                "TRE %.2f mm, %d markers, %g pairs\n",
                (unsigned long long)c.seed, c.extra.c_str(), rot_deg, trans_mm, lag_ms, est.fre_mm, est.tre_mm,
                est.markers_used, j.at("pairs").number());
    EXPECT_LE(rot_deg, 0.2) << c.seed;
    EXPECT_LE(trans_mm, 1.0) << c.seed;
    EXPECT_LE(std::fabs(lag_ms), c.lag_limit_ms) << c.seed << " " << c.extra;
    // The lag's stated precision is honest: the error within 3 sigma; and it says when the lag
    // is uncertain (2 mm breathing: about 4 ms for 60 s, the tracker's noise; 5x the breathing
    // over 20 s: under 2.5 ms).
    const double sigma_ms = j.at("lag_sigma_ms").number();
    std::printf("[ calibrate ]   lag sigma %.2f ms\n", sigma_ms);
    EXPECT_LE(std::fabs(lag_ms), 3 * sigma_ms) << c.seed << " " << c.extra;
    if (c.extra.find("breathing-scale") != std::string::npos) EXPECT_GT(sigma_ms, 2.5);
    else EXPECT_LT(sigma_ms, 2.5);
    EXPECT_GE(est.markers_used, 6);
    EXPECT_GT(est.tre_mm, est.fre_mm * 0.9);
    EXPECT_LT(est.tre_mm, 1.0);
    EXPECT_NEAR(j.at("fre_mm").number(), est.fre_mm, 1e-6);
  }
  // Nothing to calibrate: a clear error.
  const std::string plain = test::freshDir("plain");
  ASSERT_EQ(cli("simulate " + plain + " --seconds 2").code, 0);
  expectErrors(std::vector<ErrorCase>{{"calibrate " + plain + " --out " + plain + "/c.json", 1, "no tracker.csv"}});
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// Issue 14 §6: the tracker's markers, taken into the camera frame by the calibration at each
// cloud's time, are the registration's landmarks.
TEST(CliTracker, RegisterWithTrackerLandmarks) {
  const std::string dir = test::freshDir("reglm");
  Result r = cli("simulate " + dir + " --seconds 12 --tracker --seed 2");
  ASSERT_EQ(r.code, 0) << r.err;
  // Exhale and inhale frames from the truth (abdomen minimum and maximum after 3 s).
  const auto truth = readCsv(dir + "/truth.csv");
  int lo = -1, hi = -1;
  double vlo = INFINITY, vhi = -INFINITY;
  for (size_t i = 1; i < truth.size(); ++i) {
    const double t = std::stod(truth[i][1]), v = std::stod(truth[i][3]);
    if (t < 3) continue;
    if (v < vlo) vlo = v, lo = std::stoi(truth[i][0]);
    if (v > vhi) vhi = v, hi = std::stoi(truth[i][0]);
  }
  ASSERT_GT(vhi - vlo, 5.0);
  char a[64], b[64];
  std::snprintf(a, sizeof a, "/frame_%06d.pcd", lo);
  std::snprintf(b, sizeof b, "/frame_%06d.pcd", hi);
  r = cli("register " + dir + a + " " + dir + b + " --out " + dir + "/reg.pcd --tracker " + dir +
          "/tracker.csv --calibration " + dir + "/calibration_truth.json");
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = r.last();
  EXPECT_EQ(j.at("correspondence").string(), "dynamic-markers");
  EXPECT_GE(j.at("markers_used").number(), 10);
  EXPECT_LT(j.at("marker_error_mm").number(), 1.0);
  expectErrors(std::vector<ErrorCase>{
      {"register " + dir + a + " " + dir + b + " --out x.pcd --tracker " + dir + "/tracker.csv", 2, "--calibration"}});
}

}  // namespace
}  // namespace tofgate
