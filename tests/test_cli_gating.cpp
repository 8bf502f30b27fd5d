// tofgate-cli end to end: gate, export-vxp, compare, and no patient identifiers in the output.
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
  EXPECT_EQ(f.samples[1002].validflag, -1);             // the NaN rows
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
