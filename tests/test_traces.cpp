// Real respiratory traces: the extmarker CSVs and the RPM .vxp (reading, glitch rows, the
// lossless VXP round trip) and the simulator driven by them.
#include <filesystem>

#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/fs_util.h"
#include "tofgate/respiratory_trace.h"
#include "tofgate/signal/breathing_ratio.h"
#include "tofgate/vxp.h"

namespace tofgate {
namespace {

const std::string kVxp = "/rpm_PT01_PT09-2_13112021.vxp";

TEST(Traces, EveryExtmarkerFileLoads) {
  size_t files = 0, rejected = 0;
  for (auto& e : std::filesystem::directory_iterator(test::dataDir() + "/extmarker")) {
    if (e.path().extension() != ".csv") continue;
    RespiratoryTrace t = loadExtmarkerTrace(e.path().string());
    ++files;
    rejected += t.rejected_rows;
    EXPECT_GT(t.durationS(), 60) << e.path();
    const double range = robustRangeMm(t.value_mm);
    EXPECT_GT(range, 1.0) << e.path();  // breathing motion, mm
    EXPECT_LT(range, 60.0) << e.path();
    for (size_t i = 1; i < t.t_s.size(); ++i) ASSERT_GT(t.t_s[i], t.t_s[i - 1]);
  }
  EXPECT_EQ(files, 27u);
  EXPECT_GT(rejected, 0u);  // the README warns of glitch rows
}

TEST(Traces, VxpReadsAndRewritesLosslessly) {
  const std::string path = test::dataDir() + kVxp;
  VxpFile f = readVxp(path);
  EXPECT_EQ(f.headerValue("Version"), "1.6");
  EXPECT_EQ(f.headerValue("Data_layout"), "amplitude,phase,timestamp,validflag,ttlin,mark,ttlout");
  EXPECT_GT(f.samples.size(), 3800u);
  size_t p_marks = 0, z_marks = 0;
  for (auto& s : f.samples) {
    p_marks += s.mark == "P";
    z_marks += s.mark == "Z";
    EXPECT_GE(s.phase_rad, 0);
    EXPECT_LT(s.phase_rad, 2 * M_PI + 1e-3);
  }
  EXPECT_GT(p_marks, 20u);
  EXPECT_GT(z_marks, 20u);
  std::string original, err;
  ASSERT_TRUE(readWholeFile(path, original, &err));
  std::string rewritten = serializeVxp(f);
  EXPECT_TRUE(f.crlf);
  EXPECT_EQ(rewritten, original);  // byte for byte
  VxpFile g = parseVxp(rewritten, "rewritten");
  ASSERT_EQ(g.samples.size(), f.samples.size());
  for (size_t i = 0; i < f.samples.size(); ++i) {
    EXPECT_EQ(g.samples[i].amplitude_cm, f.samples[i].amplitude_cm);
    EXPECT_EQ(g.samples[i].phase_rad, f.samples[i].phase_rad);
    EXPECT_EQ(g.samples[i].timestamp_ms, f.samples[i].timestamp_ms);
    EXPECT_EQ(g.samples[i].mark, f.samples[i].mark);
    EXPECT_EQ(g.samples[i].ttlout, f.samples[i].ttlout);
  }
  EXPECT_THROW(parseVxp("[Header]\nVersion=1.6\n", "x.vxp"), VxpError);
  EXPECT_THROW(parseVxp("[Header]\n[Data]\n1,2,3\n", "x.vxp"), VxpError);
}

TEST(Traces, SimulatorFollowsARealTrace) {
  auto trace = std::make_shared<RespiratoryTrace>(loadTrace(test::dataDir() + kVxp));
  SimulatedPatientConfig cfg;
  cfg.breathing.trace = trace;
  cfg.breathing.pattern = BreathingPattern::Abdominal;
  SimulatedPatientCamera cam(cfg);
  std::vector<double> a, b;
  for (int k = 0; k < 500; ++k) {
    a.push_back(cam.truth(k).abdomen_mm);
    b.push_back(trace->valueAt(k / cfg.fps));
  }
  EXPECT_GT(test::linearFit(b, a).r, 0.9999);
  EXPECT_GT(robustRangeMm(a), 5.0);
}

}  // namespace
}  // namespace tofgate
