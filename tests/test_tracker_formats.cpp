// Tracker recordings (issue 14 §4): tracker.csv and PLUS sequence metafiles, read exactly on the
// real PLUS recording, written and read back, bad input reported, the streaming writer
// crash-safe under SIGKILL.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>

#include "test_util.h"
#include "tofgate/fs_util.h"
#include "tofgate/tracker/plus_sequence.h"
#include "tofgate/tracker/tracker_csv.h"

namespace tofgate {
namespace {

const std::string kPlus = "/plus/WaterTankBottomTranslationTrackerBuffer-trimmed.igs.mha";

std::string realPlus() { return test::dataDir() + kPlus; }

TEST(PlusSequence, TheRealRecordingReadsExactly) {
  const TrackerRecording rec = readTrackerFile(realPlus());
  ASSERT_EQ(rec.samples.size(), 801u);
  ASSERT_EQ(rec.tools, (std::vector<std::string>{"Probe", "Reference", "Stylus"}));
  EXPECT_EQ(rec.report.invalid_poses, 0u);
  EXPECT_EQ(rec.report.time_reversals, 0u);
  for (const TrackerSample& s : rec.samples) {
    ASSERT_EQ(s.tools.size(), 3u);
    for (const ToolPose& p : s.tools) EXPECT_TRUE(p.ok()) << p.tool << " at " << s.t_s;
  }
  // Frame 0 and 800 as written in the file.
  EXPECT_DOUBLE_EQ(rec.samples.front().t_s, 7415.679586);
  EXPECT_DOUBLE_EQ(rec.samples.back().t_s, 7436.385229);
  const ToolPose* probe = rec.samples.front().find("Probe");
  ASSERT_NE(probe, nullptr);
  EXPECT_DOUBLE_EQ(probe->p_mm.x(), 194.556);
  EXPECT_DOUBLE_EQ(probe->p_mm.y(), -32.4817);
  EXPECT_DOUBLE_EQ(probe->p_mm.z(), 5.69268);
  // The rotation: the nearest one to the file's matrix, which is orthonormal to 1.4e-4 only.
  const Eigen::Matrix4d m = probe->matrix();
  const double file_r[9] = {0.0087153, -0.161504, 0.986973, 0.127109, 0.979214,
                            0.159142,  -0.991883, 0.124029, 0.0291359};
  for (int k = 0; k < 9; ++k) EXPECT_NEAR(m(k / 3, k % 3), file_r[k], 2e-4) << k;
  EXPECT_LT((m.topLeftCorner<3, 3>().transpose() * m.topLeftCorner<3, 3>() - Eigen::Matrix3d::Identity()).norm(),
            1e-12);
  const ToolPose* stylus = rec.samples.back().find("Stylus");
  EXPECT_DOUBLE_EQ(stylus->p_mm.x(), 505.532);
  EXPECT_DOUBLE_EQ(stylus->p_mm.z(), 77.7999);
  // About 40 Hz; the stylus stands still (tracker jitter < 0.1 mm), the probe moves along z.
  EXPECT_NEAR((rec.samples.size() - 1) / rec.durationS(), 38.7, 0.1);
  double zmin = INFINITY, zmax = -INFINITY;
  for (const TrackerSample& s : rec.samples) {
    zmin = std::min(zmin, s.find("Probe")->p_mm.z());
    zmax = std::max(zmax, s.find("Probe")->p_mm.z());
    EXPECT_LT((s.find("Stylus")->p_mm - rec.samples.front().find("Stylus")->p_mm).norm(), 0.5);
  }
  EXPECT_GT(zmax - zmin, 15.0);
}

TEST(PlusSequence, WrittenAndReadBackAndAsTrackerCsv) {
  TrackerRecording rec = readPlusSequence(realPlus());
  rec.samples.resize(50);
  rec.samples[10].tools[1].status = ToolStatus::OutOfView;  // written with an identity matrix
  rec.samples[11].tools[2].status = ToolStatus::Missing;
  const std::string dir = test::freshDir("plus");
  for (const std::string& path : {dir + "/copy.igs.mha", dir + "/tracker.csv"}) {
    if (path.find(".mha") != std::string::npos) writePlusSequence(path, rec);
    else writeTrackerCsv(path, rec);
    const TrackerRecording back = readTrackerFile(path);
    ASSERT_EQ(back.samples.size(), rec.samples.size()) << path;
    EXPECT_EQ(back.tools, rec.tools);
    for (size_t f = 0; f < rec.samples.size(); ++f) {
      EXPECT_NEAR(back.samples[f].t_s, rec.samples[f].t_s, 1e-6);
      for (size_t k = 0; k < 3; ++k) {
        const ToolPose &a = rec.samples[f].tools[k], &b = back.samples[f].tools[k];
        ASSERT_EQ(a.tool, b.tool);
        ASSERT_TRUE(a.status == b.status) << path << " frame " << f << " " << a.tool;
        if (!a.ok()) continue;
        EXPECT_LT((a.p_mm - b.p_mm).norm(), 1e-4) << path;
        EXPECT_LT(a.q.angularDistance(b.q), 1e-7) << path;
      }
    }
  }
}

TEST(PlusSequence, BadInputIsAClearError) {
  std::string text, err;
  ASSERT_TRUE(readWholeFile(realPlus(), text, &err));
  auto expectError = [](const std::string& t, const std::string& needle) {
    try {
      parsePlusSequence(t, "x.igs.mha");
      ADD_FAILURE() << "accepted; expected: " << needle;
    } catch (const TrackerFormatError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expectError(text.substr(0, text.size() / 2), "truncated");  // cut mid-file
  const size_t pos = text.find("Seq_Frame0003_Timestamp");
  std::string cut = text;
  cut.replace(pos, 4, "Xeq_");  // a header key, not a frame key: frame 3 has no Timestamp
  expectError(cut, "no Timestamp");
  // Found by fuzz_plus_sequence (issue 16 §3): a frame number too large for an index was
  // converted to long (undefined behaviour; UBSan aborts the ASan build on the old code).
  std::string huge = text;
  huge.replace(pos, std::string("Seq_Frame0003").size(), "Seq_Frame1e97");
  expectError(huge, "bad frame key");
  std::string short_tf = text;
  const size_t tf = short_tf.find("Seq_Frame0005_ProbeToTrackerTransform = ");
  short_tf.replace(short_tf.find(" 1\n", tf), 2, "");  // 15 numbers
  expectError(short_tf, "15 numbers");
  std::string st = text;
  st.replace(st.find("Seq_Frame0002_StylusToTrackerTransformStatus = OK") + 47, 2, "WOBBLY");
  expectError(st, "unknown status");
  expectError("hello\n", "not 'Key = Value'");
  // An OK with a NaN or a non-rigid matrix: read as MISSING and counted, not used.
  std::string nan = text;
  const size_t p7 = nan.find("Seq_Frame0007_ProbeToTrackerTransform = ") + 40;
  nan.replace(p7, nan.find(' ', p7) - p7, "nan");
  std::string scaled = text;
  const size_t p8 = scaled.find("Seq_Frame0008_ProbeToTrackerTransform = ") + 40;
  scaled.replace(p8, scaled.find(' ', p8) - p8, "2.5");
  for (const std::string* t : {&nan, &scaled}) {
    const TrackerRecording r = parsePlusSequence(*t, "x");
    EXPECT_EQ(r.report.invalid_poses, 1u);
    EXPECT_EQ(r.samples.size(), 801u);
    const size_t f = t == &nan ? 7 : 8;
    EXPECT_TRUE(r.samples[f].find("Probe")->status == ToolStatus::Missing);
    EXPECT_FALSE(std::isfinite(r.samples[f].find("Probe")->p_mm.x()));
  }
}

TEST(TrackerCsv, BadLinesAreReportedNotUsed) {
  const std::string h = std::string(kTrackerCsvHeader) + "\n";
  const std::string ok1 = "0.000000,M1,OK,1.0,2.0,3.0,1,0,0,0\n0.000000,M2,OUT_OF_VIEW,,,,,,,\n";
  // A truncated last line (killed mid-write) is dropped and counted.
  TrackerRecording r = parseTrackerCsv(h + ok1 + "0.050000,M1,OK,1.1,2.", "t.csv");
  EXPECT_EQ(r.samples.size(), 1u);
  EXPECT_EQ(r.report.truncated_lines, 1u);
  ASSERT_EQ(r.samples[0].tools.size(), 2u);
  EXPECT_TRUE(r.samples[0].tools[1].status == ToolStatus::OutOfView);
  // The same damage in the middle is an error with its line number.
  try {
    parseTrackerCsv(h + "0.050000,M1,OK,1.1,2.\n" + ok1, "t.csv");
    ADD_FAILURE() << "accepted a malformed line";
  } catch (const TrackerFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
  }
  for (const std::string& bad :
       {std::string("t,tool\n"), h + "0.1,M1,WOBBLY,,,,,,,\n", h + "0.1,M 1,OK,1,2,3,1,0,0,0\n",
        h + "0.1,M1,OK,1,2,3,1,0,0,0\n0.1,M1,OK,1,2,3,1,0,0,0\n"}) {
    EXPECT_THROW(parseTrackerCsv(bad, "t.csv"), TrackerFormatError) << bad;
  }
  // Time going back: dropped and counted; NaN / non-unit quaternion with OK: MISSING, counted;
  // a tool renamed mid-stream: both names listed, the old one absent from the later samples.
  r = parseTrackerCsv(h + ok1 + "0.100000,M1,OK,nan,2,3,1,0,0,0\n0.050000,M1,OK,1,2,3,1,0,0,0\n" +
                          "0.150000,M1,OK,1,2,3,2,0,0,0\n0.200000,Marker1,OK,1,2,3,1,0,0,0\n",
                      "t.csv");
  EXPECT_EQ(r.report.time_reversals, 1u);
  EXPECT_EQ(r.report.invalid_poses, 2u);
  ASSERT_EQ(r.samples.size(), 4u);
  EXPECT_TRUE(r.samples[1].find("M1")->status == ToolStatus::Missing);
  EXPECT_TRUE(r.samples[2].find("M1")->status == ToolStatus::Missing);
  EXPECT_EQ(r.tools, (std::vector<std::string>{"M1", "M2", "Marker1"}));
  EXPECT_EQ(r.samples[3].find("M1"), nullptr);
  EXPECT_FALSE(r.report.warnings.empty());
}

// The streaming writer under SIGKILL: every sample the child reported written is in the file,
// and the file reads (at most one incomplete line, dropped).
TEST(TrackerCsv, StreamingWriterSurvivesSigkill) {
  const std::string path = test::freshDir("kill") + "/tracker.csv";
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    close(fds[0]);
    TrackerCsvWriter w(path);
    for (int i = 0;; ++i) {
      TrackerSample s;
      s.t_s = 0.05 * i;
      for (int m = 1; m <= 12; ++m) {
        ToolPose p;
        p.tool = "Marker" + std::to_string(m);
        p.status = ToolStatus::Ok;
        p.p_mm = Eigen::Vector3d(m, i, 1000.0 + 0.001 * i);
        s.tools.push_back(p);
      }
      w.append(s);
      const char c = 1;
      if (write(fds[1], &c, 1) != 1) _exit(3);
    }
  }
  close(fds[1]);
  int acks = 0;
  char c;
  while (acks < 40 && read(fds[0], &c, 1) == 1) ++acks;
  kill(pid, SIGKILL);
  int st;
  waitpid(pid, &st, 0);
  close(fds[0]);
  ASSERT_TRUE(WIFSIGNALED(st));
  const TrackerRecording rec = readTrackerCsv(path);
  EXPECT_GE(rec.samples.size(), 40u);
  EXPECT_LE(rec.report.truncated_lines, 1u);
  for (size_t i = 0; i < 40; ++i) {
    ASSERT_EQ(rec.samples[i].tools.size(), 12u) << i;
    EXPECT_NEAR(rec.samples[i].find("Marker7")->p_mm.y(), double(i), 1e-9);
  }
}

}  // namespace
}  // namespace tofgate
