// Recordings (issue 2 §2): the DESIGN.md layout, a writer killed with SIGKILL mid-recording,
// and a reader that rejects broken recordings with a message naming the file.
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <thread>

#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/engine/pipeline.h"
#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"
#include "tofgate/recording.h"
#include "tofgate/tracker/tracker_csv.h"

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
  // When it was recorded (issue 30 §1: the playback banner shows it): tofgate.json's
  // recorded_utc, the writer's start, within the seconds this test took.
  const auto now = static_cast<std::int64_t>(std::time(nullptr));
  EXPECT_LE(r.info().recorded_unix_s, now);
  EXPECT_GE(r.info().recorded_unix_s, now - 60);
  std::string meta;
  ASSERT_TRUE(readWholeFile(dir + "/tofgate.json", meta, nullptr));
  EXPECT_NE(meta.find("\"recorded_utc\": \"" + formatUtcIso(r.info().recorded_unix_s) + "\""), std::string::npos)
      << meta;
}

TEST(Recording, UtcDatesRoundTripAndRejectWhatIsNotOne) {
  EXPECT_EQ(formatUtcIso(0), "1970-01-01T00:00:00Z");
  EXPECT_EQ(formatUtcIso(1798165510), "2026-12-25T02:25:10Z");
  EXPECT_EQ(formatUtcIso(951782400), "2000-02-29T00:00:00Z");  // a leap day
  for (std::int64_t t :
       {std::int64_t(0), std::int64_t(951782399), std::int64_t(1798165510), std::int64_t(4102444800)}) {
    std::int64_t back = -1;
    ASSERT_TRUE(parseUtcIso(formatUtcIso(t), &back)) << t;
    EXPECT_EQ(back, t);
  }
  std::int64_t x = 0;
  for (const char* bad : {"", "2026-12-25 02:25:10Z", "2026-12-25T02:25:10", "2026-02-30T00:00:00Z",
                          "2026-13-01T00:00:00Z", "2026-12-25T24:00:00Z", "2026-1a-25T02:25:10Z"})
    EXPECT_FALSE(parseUtcIso(bad, &x)) << bad;
  // A PCD directory of another tool (no tofgate.json): its first frame file's time.
  const std::string d = test::freshDir("rec_undated");
  writePcd(d + "/a.pcd", smallFrame(0), PcdEncoding::Binary);
  const auto now = static_cast<std::int64_t>(std::time(nullptr));
  EXPECT_NEAR(static_cast<double>(RecordingReader(d).info().recorded_unix_s), static_cast<double>(now), 60.0);
}

// Issue 16 §7: a recording is patient data: its directories 0700 and files 0600, whatever the
// umask (0: everything would be world-readable; 0277: the owner could not even write).
TEST(Recording, DirectoriesArePrivateAndFilesOwnerOnlyWhateverTheUmask) {
  SimulatedPatientConfig sc;
  sc.realtime = false;
  SimulatedPatientCamera cam(sc);
  std::vector<Frame> sim;
  for (int k = 0; k < 3; ++k) sim.push_back(cam.render(k, true));
  for (mode_t mask : {mode_t{0}, mode_t{0277}, mode_t{022}}) {
    for (RecordingLayout layout : {RecordingLayout::Pcd, RecordingLayout::Depth16}) {
      const std::string top = test::freshDir("rec_modes") + "/new/" + toString(layout);
      const mode_t old = ::umask(mask);
      {
        RecordingWriterOptions o;
        o.layout = layout;
        o.intrinsics = sim[0].intrinsics;
        RecordingWriter w(top, o);
        for (const Frame& f : sim) w.append(f);
        TrackerCsvWriter t(top + "/tracker.csv");
      }
      ::umask(old);
      SCOPED_TRACE(std::string(toString(layout)) + " umask " + std::to_string(mask));
      struct stat st {};
      ASSERT_EQ(::stat(top.c_str(), &st), 0);
      EXPECT_EQ(st.st_mode & 07777, 0700u);
      ASSERT_EQ(::stat(fs::path(top).parent_path().c_str(), &st), 0);  // made by the writer too
      EXPECT_EQ(st.st_mode & 07777, 0700u);
      size_t files = 0;
      for (const auto& e : fs::recursive_directory_iterator(top)) {
        ASSERT_EQ(::stat(e.path().c_str(), &st), 0);
        EXPECT_EQ(st.st_mode & 07777, e.is_directory() ? 0700u : 0600u) << e.path();
        files += e.is_regular_file();
      }
      EXPECT_GE(files, 5u);  // 3 frames, timestamps.csv, tofgate.json (+ amplitude), tracker.csv
      EXPECT_EQ(RecordingReader(top).size(), 3u);
    }
  }
  // A directory the operator made (empty) becomes private when a recording goes into it.
  const std::string mine = test::freshDir("rec_modes_existing");
  ::chmod(mine.c_str(), 0755);
  { RecordingWriter w(mine, {}); }
  struct stat st {};
  ASSERT_EQ(::stat(mine.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0700u);
}

TEST(Recording, WriterRefusesToOverwriteAndChecksFrames) {
  const std::string dir = test::freshDir("rec");
  RecordingWriter w(dir, {});
  w.append(smallFrame(0));
  EXPECT_THROW(RecordingWriter(dir, {}), RecordingError);  // not empty
  Frame other(8, 8);
  other.timestamp_s = 1;
  EXPECT_THROW(w.append(other), RecordingError);          // size changed
  EXPECT_THROW(w.append(smallFrame(0)), RecordingError);  // time not increasing
}

TEST(Recording, PlainDirectoryWithoutTimestampsUsesFps) {
  const std::string dir = test::freshDir("plain");
  for (int k = 0; k < 5; ++k)
    writePcd(dir + "/cloud_" + std::to_string(k) + ".pcd", smallFrame(k), PcdEncoding::Binary);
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
      o.intrinsics = cam.intrinsics();
      o.layout = round % 2 ? RecordingLayout::Depth16 : RecordingLayout::Pcd;  // both layouts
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
    EXPECT_EQ(r.info().layout, round % 2 ? RecordingLayout::Depth16 : RecordingLayout::Pcd);
    EXPECT_GE(r.size(), seen) << "a frame completed before the kill is missing";
    for (size_t k = 0; k < r.size(); ++k) {
      Frame f = r.read(k);
      EXPECT_EQ(f.width, 176);
      EXPECT_GT(f.validCount(), f.size() / 2);
    }
  }
}

// Issue 17 §7: the compact layout. The simulator's frames (noise on) written as depth16 and
// as the float PCD layout: every point back within 0.06 mm (0.05 mm quantisation of z, its
// share in x and y), the same invalid pixels, the amplitude within 1e-4 of the frame's
// maximum, the times exact; at most 100 KB per frame; Auto picks depth16 for a pinhole camera
// and the PCD layout for a frame that is not one; a recording without a last timestamp line
// (killed) takes its time from the PNG's tEXt; a truncated PNG is named.
TEST(Recording, CompactDepth16LayoutRoundTrip) {
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  SimulatedPatientCamera cam(cfg);
  const std::string d16 = test::freshDir("depth16") + "/rec", dpcd = test::freshDir("depth16_pcd") + "/rec";
  std::vector<Frame> frames;
  for (int k = 0; k < 20; ++k) frames.push_back(cam.render(k, true));
  size_t bytes16 = 0, bytespcd = 0;
  {
    RecordingWriterOptions o;
    o.fps = cfg.fps;
    o.layout = RecordingLayout::Auto;
    RecordingWriter w(d16, o);
    RecordingWriterOptions op = o;
    op.layout = RecordingLayout::Pcd;
    RecordingWriter wp(dpcd, op);
    for (auto& f : frames) {
      w.append(f);
      wp.append(f);
    }
    EXPECT_EQ(w.layout(), RecordingLayout::Depth16);
    EXPECT_EQ(w.clippedPixels(), 0u);
    bytes16 = w.bytesWritten();
    bytespcd = wp.bytesWritten();
  }
  std::printf("  depth16 %.1f KB per frame, PCD binary_compressed %.1f KB\n", bytes16 / 20e3, bytespcd / 20e3);
  EXPECT_LE(bytes16 / 20, 100000u);
  EXPECT_TRUE(fs::exists(d16 + "/depth/frame_000000.png"));
  EXPECT_TRUE(fs::exists(d16 + "/amplitude/frame_000000.png"));
  RecordingReader r(d16);
  ASSERT_EQ(r.size(), frames.size());
  EXPECT_EQ(r.info().layout, RecordingLayout::Depth16);
  double worst_mm = 0, worst_amp = 0;
  for (size_t k = 0; k < r.size(); ++k) {
    const Frame g = r.read(k);
    const Frame& f = frames[k];
    EXPECT_DOUBLE_EQ(g.timestamp_s, std::round(f.timestamp_s * 1e6) / 1e6);
    EXPECT_TRUE(g.amplitude_kind == AmplitudeKind::Tof);
    float amax = 0;
    for (float a : f.amplitude) amax = std::max(amax, a);
    for (size_t i = 0; i < f.size(); ++i) {
      ASSERT_EQ(g.points[i].valid(), f.points[i].valid()) << "frame " << k << " pixel " << i;
      if (f.points[i].valid()) {
        const double dx = g.points[i].x - f.points[i].x, dy = g.points[i].y - f.points[i].y,
                     dz = g.points[i].z - f.points[i].z;
        worst_mm = std::max(worst_mm, 1e3 * std::sqrt(dx * dx + dy * dy + dz * dz));
      }
      worst_amp = std::max(worst_amp, std::fabs(double(g.amplitude[i]) - f.amplitude[i]) / amax);
    }
  }
  std::printf("  depth16 round trip: worst 3-D error %.4f mm, worst amplitude error %.2e of the maximum\n", worst_mm,
              worst_amp);
  EXPECT_LE(worst_mm, 0.06);
  EXPECT_LE(worst_amp, 1e-4);

  // Killed between the depth image and its timestamp line: the time from the tEXt chunk.
  {
    std::string text, err;
    ASSERT_TRUE(readWholeFile(d16 + "/timestamps.csv", text, &err));
    text = text.substr(0, text.rfind('\n', text.size() - 2) + 1);
    ASSERT_TRUE(writeWholeFile(d16 + "/timestamps.csv", text, &err));
    RecordingReader r2(d16);
    ASSERT_EQ(r2.size(), frames.size());
    EXPECT_NEAR(r2.info().timestamps_s.back(), frames.back().timestamp_s, 1e-6);
  }
  // A truncated depth image is refused, naming it.
  {
    std::string bytes, err;
    ASSERT_TRUE(readWholeFile(d16 + "/depth/frame_000007.png", bytes, &err));
    ASSERT_TRUE(writeWholeFile(d16 + "/depth/frame_000007.png", bytes.substr(0, bytes.size() - 100), &err));
    try {
      RecordingReader r3(d16);
      ADD_FAILURE() << "truncated PNG accepted";
    } catch (const RecordingError& e) {
      EXPECT_NE(std::string(e.what()).find("frame_000007.png"), std::string::npos) << e.what();
    }
  }
  // Not a pinhole image of its intrinsics (x moved by 0.5 mm): Auto keeps the PCD layout, and
  // an explicit depth16 refuses the frame with the reason.
  {
    Frame bent = frames[0];
    for (auto& p : bent.points)
      if (p.valid()) p.x += 0.0005f;
    RecordingWriterOptions o;
    o.layout = RecordingLayout::Auto;
    RecordingWriter w(test::freshDir("depth16_auto") + "/rec", o);
    w.append(bent);
    EXPECT_EQ(w.layout(), RecordingLayout::Pcd);
    o.layout = RecordingLayout::Depth16;
    o.intrinsics = frames[0].intrinsics;
    RecordingWriter w2(test::freshDir("depth16_bent") + "/rec", o);
    try {
      w2.append(bent);
      ADD_FAILURE() << "a non-pinhole frame was written as depth16";
    } catch (const RecordingError& e) {
      EXPECT_NE(std::string(e.what()).find("pinhole"), std::string::npos) << e.what();
    }
  }
}

// The signals through the compact layout equal those through the float layout within 0.1 mm
// (the same 15 s of the simulated patient, every ROI, every frame where both are valid).
TEST(Recording, SignalsThroughDepth16EqualTheFloatLayout) {
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  SimulatedPatientCamera cam(cfg);
  const std::string d16 = test::freshDir("sig16") + "/rec", dpcd = test::freshDir("sigpcd") + "/rec";
  {
    RecordingWriterOptions o;
    o.fps = cfg.fps;
    o.intrinsics = cam.intrinsics();
    o.layout = RecordingLayout::Depth16;
    RecordingWriter w(d16, o);
    o.layout = RecordingLayout::Pcd;
    RecordingWriter wp(dpcd, o);
    const int n = static_cast<int>((test::quick() ? 10 : 15) * cfg.fps);
    for (int k = 0; k < n; ++k) {
      const Frame f = cam.render(k, true);
      w.append(f);
      wp.append(f);
    }
  }
  RecordingReader a(d16), b(dpcd);
  ASSERT_EQ(a.size(), b.size());
  SignalPipeline pa, pb;
  double worst = 0;
  size_t compared = 0;
  for (size_t k = 0; k < a.size(); ++k) {
    auto ra = pa.process(std::make_shared<Frame>(a.read(k)));
    auto rb = pb.process(std::make_shared<Frame>(b.read(k)));
    ASSERT_EQ(ra->samples.size(), rb->samples.size());
    for (size_t i = 0; i < ra->samples.size(); ++i) {
      const auto &ma = ra->samples[i].m, &mb = rb->samples[i].m;
      EXPECT_EQ(ma.valid, mb.valid) << "frame " << k << " " << ra->samples[i].name;
      if (ma.valid && mb.valid) {
        worst = std::max(worst, std::fabs(ma.height_mm - mb.height_mm));
        ++compared;
      }
    }
  }
  std::printf("  signals depth16 vs float PCD: %zu samples, worst difference %.4f mm\n", compared, worst);
  EXPECT_GT(compared, a.size());  // both ROIs valid over most frames
  EXPECT_LE(worst, 0.1);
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
