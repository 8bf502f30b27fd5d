// Recordings (issue 2 §2): the DESIGN.md layout, a writer killed with SIGKILL mid-recording,
// and a reader that rejects broken recordings with a message naming the file.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/fs_util.h"
#include "tofgate/recording.h"

namespace tofgate {
namespace {

namespace fs = std::filesystem;

Frame smallFrame(int k) {
  Frame f(16, 12);
  f.index = k;
  f.timestamp_s = 0.05 * k;
  f.amplitude_kind = AmplitudeKind::Tof;
  for (size_t i = 0; i < f.size(); ++i) {
    f.points[i] = Point3f{0.01f * (i % 16), 0.01f * (i / 16), 1.0f + 0.001f * k};
    f.amplitude[i] = 100.f + k;
  }
  return f;
}

TEST(Recording, WriteThenReadEveryFrame) {
  const std::string dir = test::freshDir("rec");
  {
    RecordingWriterOptions o;
    o.fps = 20;
    o.intrinsics = CameraIntrinsics{10, 10, 8, 6};
    RecordingWriter w(dir, o);
    for (int k = 0; k < 12; ++k) w.append(smallFrame(k));
  }
  RecordingReader r(dir);
  ASSERT_EQ(r.size(), 12u);
  EXPECT_TRUE(r.info().has_timestamps);
  EXPECT_NEAR(r.info().fps, 20.0, 1e-9);
  EXPECT_NEAR(r.info().intrinsics.fx, 10.0, 1e-9);
  for (size_t k = 0; k < r.size(); ++k) {
    Frame f = r.read(k);
    EXPECT_NEAR(f.timestamp_s, 0.05 * k, 1e-6);
    EXPECT_FLOAT_EQ(f.points[5].z, 1.0f + 0.001f * k);
    EXPECT_FLOAT_EQ(f.amplitude[3], 100.f + k);
  }
  // Layout of the contract: frame_*.pcd that sort in time order, timestamps.csv "frame,t".
  std::ifstream ts(dir + "/timestamps.csv");
  std::string header;
  std::getline(ts, header);
  EXPECT_EQ(header, "frame,t");
  EXPECT_TRUE(fs::exists(dir + "/frame_000000.pcd"));
}

TEST(Recording, WriterRefusesToOverwriteAndChecksFrames) {
  const std::string dir = test::freshDir("rec");
  RecordingWriter w(dir, {});
  w.append(smallFrame(0));
  EXPECT_THROW(RecordingWriter(dir, {}), RecordingError);  // not empty
  Frame other(8, 8);
  other.timestamp_s = 1;
  EXPECT_THROW(w.append(other), RecordingError);            // size changed
  EXPECT_THROW(w.append(smallFrame(0)), RecordingError);    // time not increasing
}

TEST(Recording, PlainDirectoryWithoutTimestampsUsesFps) {
  const std::string dir = test::freshDir("plain");
  for (int k = 0; k < 5; ++k) writePcd(dir + "/cloud_" + std::to_string(k) + ".pcd", smallFrame(k), PcdEncoding::Binary);
  RecordingReader r(dir, 10.0);
  ASSERT_EQ(r.size(), 5u);
  EXPECT_FALSE(r.info().has_timestamps);
  EXPECT_NEAR(r.read(3).timestamp_s, 0.3, 1e-12);
}

TEST(Recording, KilledWriterLeavesEveryCompletedFrame) {
  const int rounds = test::quick() ? 2 : 4;
  for (int round = 0; round < rounds; ++round) {
    const std::string dir = test::freshDir("killed_" + std::to_string(round));
    const std::string rec = dir + "/rec";
    pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      // Child: a real simulated stream, written as fast as the disk allows, until killed.
      SimulatedPatientConfig cfg;
      cfg.realtime = false;
      SimulatedPatientCamera cam(cfg);
      RecordingWriterOptions o;
      o.fps = cfg.fps;
      RecordingWriter w(rec, o);
      for (int k = 0;; ++k) w.append(cam.render(k));
    }
    // Wait (condition with timeout) until the child has completed a few frames, then kill it
    // at a moment that varies per round.
    const size_t want = 3 + 2 * round;
    auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    size_t seen = 0;
    while (std::chrono::steady_clock::now() < deadline) {
      std::ifstream ts(rec + "/timestamps.csv");
      std::string line;
      seen = 0;
      while (std::getline(ts, line)) seen += line.find(',') != std::string::npos && line != "frame,t";
      if (seen >= want) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(1 + round * 3));
    }
    ASSERT_EQ(kill(pid, SIGKILL), 0);
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status));
    ASSERT_GE(seen, want) << "child did not write in time";
    RecordingReader r(rec);  // must open
    EXPECT_GE(r.size(), seen) << "a frame completed before the kill is missing";
    for (size_t k = 0; k < r.size(); ++k) {
      Frame f = r.read(k);
      EXPECT_EQ(f.width, 176);
      EXPECT_GT(f.validCount(), f.size() / 2);
    }
  }
}

TEST(Recording, ReaderRejectsBrokenRecordingsNamingTheFile) {
  auto make = [](const std::string& dir, int n) {
    RecordingWriter w(dir, {});
    for (int k = 0; k < n; ++k) w.append(smallFrame(k));
  };
  auto expectError = [](const std::string& dir, const std::string& needle) {
    try {
      RecordingReader r(dir);
      ADD_FAILURE() << dir << " was accepted";
    } catch (const RecordingError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  {  // mixed sizes
    const std::string d = test::freshDir("mixed");
    make(d, 3);
    writePcd(d + "/frame_000001.pcd", Frame(4, 4), PcdEncoding::Binary);
    expectError(d, "frame_000001.pcd");
  }
  {  // non-monotonic timestamps
    const std::string d = test::freshDir("nonmono");
    make(d, 3);
    std::string err;
    writeWholeFile(d + "/timestamps.csv", "frame,t\n0,0.0\n1,0.1\n2,0.05\n", &err);
    expectError(d, "timestamps.csv");
  }
  {  // truncated frame
    const std::string d = test::freshDir("trunc");
    make(d, 3);
    std::string bytes, err;
    readWholeFile(d + "/frame_000002.pcd", bytes, &err);
    writeWholeFile(d + "/frame_000002.pcd", bytes.substr(0, bytes.size() / 2), &err);
    expectError(d, "frame_000002.pcd");
  }
  {  // missing frame: two fewer frames than timestamps
    const std::string d = test::freshDir("missing");
    make(d, 4);
    fs::remove(d + "/frame_000001.pcd");
    fs::remove(d + "/frame_000003.pcd");
    expectError(d, "timestamps.csv");
  }
  {  // empty directory, not a directory
    const std::string d = test::freshDir("empty");
    expectError(d, d);
    expectError(d + "/nope", "nope");
  }
}

}  // namespace
}  // namespace tofgate
