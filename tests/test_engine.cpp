// The threaded engine (issue 3 §3): results per frame, ring-buffer drops counted, ROI changes
// from the next frame, a lost source, recording through the engine.

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "engine_diag.h"
#include "file_size_limit.h"
#include "test_util.h"
#include "tofgate/devices/frame_list_source.h"
#include "tofgate/devices/recording_player.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/usb_discovery.h"
#include "tofgate/engine/engine.h"
#include "tofgate/engine/ring_buffer.h"
#include "tofgate/recording.h"

namespace tofgate {
namespace {

TEST(RingBuffer, DropsOldestAndCounts) {
  DropOldestRing<int> r(3);
  for (int i = 0; i < 5; ++i) r.push(i);
  EXPECT_EQ(r.dropped(), 2u);
  EXPECT_EQ(*r.pop(std::chrono::milliseconds(1)), 2);
  EXPECT_EQ(*r.pop(std::chrono::milliseconds(1)), 3);
  EXPECT_EQ(*r.pop(std::chrono::milliseconds(1)), 4);
  EXPECT_FALSE(r.pop(std::chrono::milliseconds(1)).has_value());
}

TEST(Engine, LiveSimulatedPatientProducesSignals) {
  SimulatedPatientConfig cfg;
  cfg.realtime = true;
  SimulatedPatientCamera cam(cfg);
  Engine engine;
  std::atomic<int> results{0};
  engine.setResultListener([&](const ResultPtr&) { ++results; });
  ASSERT_TRUE(engine.start(&cam));
  ASSERT_TRUE(test::waitFor(
      [&] {
        auto r = engine.latest();
        // Valid once the ROIs have settled (1-3 s after the table locked).
        // (A frame's own result: a stall under load publishes frameless ones, without a latency.)
        return r && !r->frameless && r->state == PipelineState::Tracking && results > 30 && !r->samples.empty() &&
               r->samples[0].m.valid;
      },
      60));
  auto r = engine.latest();
  ASSERT_EQ(r->samples.size(), 2u);
  EXPECT_TRUE(r->samples[0].m.valid);
  EXPECT_GT(r->samples[0].m.height_mm, 150);  // the chest is ~20 cm above the table
  EXPECT_LT(r->samples[0].m.height_mm, 260);
  EXPECT_TRUE(std::isfinite(r->latency_ms));
  EXPECT_GT(r->latency_ms, 0);
  EXPECT_GT(r->timings.total_ms, 0);
  // ROI change applies from the next frame.
  const auto v0 = r->roi_version;
  engine.setRois({Roi::rect("left", 10, 10, 60, 120), Roi::rect("right", 100, 10, 60, 120)});
  ASSERT_TRUE(test::waitFor(
      [&] {
        auto l = engine.latest();
        return l && l->roi_version > v0;
      },
      10));
  auto l = engine.latest();
  ASSERT_EQ(l->rois.size(), 2u);
  EXPECT_EQ(l->rois[0].name, "left");
  EXPECT_EQ(l->samples[1].name, "right");
  // Unplug: the source is lost, results stop, then recover.
  cam.setUnplugged(true);
  ASSERT_TRUE(test::waitFor([&] { return engine.status().source.state == SourceState::Lost; }, 5));
  const auto frames_at_loss = engine.status().frames_processed;
  cam.setUnplugged(false);
  ASSERT_TRUE(test::waitFor([&] { return engine.status().frames_processed > frames_at_loss + 5; }, 10));
  EXPECT_EQ(engine.status().source.state, SourceState::Streaming);
  engine.stop();
}

TEST(Engine, SlowConsumerDropsOldestCounted) {
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  SimulatedPatientCamera sim(cfg);
  // Pre-rendered frames, unpaced: always faster than the sleeping consumer below (the
  // simulator itself may render slower than that under a sanitizer on a loaded host).
  std::vector<FramePtr> frames;
  for (int k = 0; k < 5; ++k) frames.push_back(std::make_shared<Frame>(sim.render(k)));
  FrameListSource cam(std::move(frames), 100, 25.0, /*paced=*/false);
  Engine engine({}, 2);
  engine.setResultListener([&](const ResultPtr&) { std::this_thread::sleep_for(std::chrono::milliseconds(40)); });
  ASSERT_TRUE(engine.start(&cam));
  ASSERT_TRUE(test::waitFor([&] { return cam.status().state == SourceState::Finished; }, 60));
  // Every frame is either processed or counted as dropped: none vanishes.
  ASSERT_TRUE(test::waitFor(
      [&] {
        const auto s = engine.status();
        return s.frames_processed + s.frames_dropped == 100u;
      },
      30));
  EXPECT_GT(engine.status().frames_dropped, 0u);
  engine.stop();
}

TEST(Engine, ASourceThatFailsToStartIsForgotten) {
  // The caller owns the source and may destroy it when start() fails (the workstation does):
  // the engine must not reach it afterwards (the ASan build reports a use after free).
  Engine engine;
  {
    FrameListSource none({}, 10);
    EXPECT_FALSE(engine.start(&none));
    EXPECT_NE(engine.status().source.message.find("no frames"), std::string::npos);
  }
  EXPECT_FALSE(engine.running());
  EXPECT_NE(engine.status().source.message.find("no frames"), std::string::npos);  // kept, not re-read
  engine.stop();
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  SimulatedPatientCamera sim(cfg);
  FrameListSource one({std::make_shared<Frame>(sim.render(0))}, 3, 25.0, false);
  ASSERT_TRUE(engine.start(&one));
  ASSERT_TRUE(test::waitFor([&] { return engine.status().frames_processed == 3u; }, 30));
  engine.stop();
}

TEST(Engine, RecordsWhatItProcesses) {
  SimulatedPatientConfig cfg;
  cfg.realtime = true;
  cfg.fps = 25;
  SimulatedPatientCamera cam(cfg);
  Engine engine;
  ASSERT_TRUE(engine.start(&cam));
  ASSERT_TRUE(test::waitFor([&] { return engine.status().frames_processed > 3; }, 30));
  const std::string dir = test::freshDir("rec") + "/session";
  std::string err;
  ASSERT_TRUE(engine.startRecording(dir, &err)) << err;
  EXPECT_FALSE(engine.startRecording(dir, &err));  // already recording
  ASSERT_TRUE(test::waitFor([&] { return engine.status().recorded_frames >= 20; }, 30));
  engine.stopRecording();
  const auto written = engine.status().recorded_frames;
  // The recorder's load is in view: its slowest write, and an empty queue once drained.
  EXPECT_GT(engine.status().recording_write_ms_max, 0.0);
  EXPECT_EQ(engine.status().recording_queued_frames, 0u);
  engine.stop();
  RecordingReader r(dir);
  EXPECT_EQ(r.size(), written);
  // The workstation's recorder writes the compact layout for a pinhole camera (issue 17 §7).
  EXPECT_EQ(r.info().layout, RecordingLayout::Depth16);
  EXPECT_NEAR(r.info().timestamps_s[0], 0.0, 1e-9);  // seconds from the recording's start
  // Replaying it gives the same kind of signals.
  RecordingPlayerOptions po;
  po.realtime = false;
  RecordingPlayer player(dir, po);
  SignalPipeline pipe;
  int tracking = 0;
  // Every frame after the table lock (10 frames) measures: tracking, or learning the ROIs.
  while (auto f = player.grabNow()) {
    auto res = pipe.process(f);
    tracking += res->state == PipelineState::Tracking ||
                (res->state == PipelineState::Settling && !res->samples.empty() && res->samples[0].m.settling);
  }
  EXPECT_GT(tracking, static_cast<int>(written) - 12);
  EXPECT_EQ(player.status().state, SourceState::Finished);
}

// Issue 16 §5: a disk slower than the camera for a while. The recorder's queue takes the frames
// (none lost, "disk behind" visible in recording_queued_frames) and, once it has drained, the
// memory the backlog held goes back to the system: the 60-minute soak of stop 26 kept 190 MB
// resident after such a backlog drained (glibc keeps freed heap), which is what this guards.
TEST(Engine, ASlowDiskQueuesFramesAndReturnsTheirMemoryWhenItCatchesUp) {
  auto rssMb = [] {
    std::ifstream in("/proc/self/status");
    std::string line;
    while (std::getline(in, line))
      if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
    return double(NAN);
  };
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  SimulatedPatientCamera sim(cfg);
  std::vector<FramePtr> frames;
  for (int k = 0; k < 8; ++k) frames.push_back(std::make_shared<Frame>(sim.render(k)));
  const double frame_mb = frames[0]->size() * (sizeof(Point3f) + sizeof(float)) / 1e6;
  FrameListSource src(frames, 1000000, 20.0, true);  // paced at 20 fps: a slow disk's drain keeps up
  Engine engine;
  ASSERT_TRUE(engine.start(&src));
  const std::string dir = test::freshDir("slow_disk") + "/session";
  std::string err;
  ASSERT_TRUE(engine.startRecording(dir, &err)) << err;
  ASSERT_TRUE(test::waitFor([&] { return engine.status().recorded_frames >= 20; }, 60));
  const double rss0 = rssMb();
  // The disk slows down: 100 ms more per frame (500 under a sanitizer, whose engine is slower),
  // until the queue holds more than the 32 frames from which the heap is handed back.
  const size_t backlog = test::quick() ? 40 : 100;
  engine.setRecorderWriteDelay(test::quick() ? 500 : 100);
  ASSERT_TRUE(test::waitFor([&] { return engine.status().recording_queued_frames >= backlog; }, 90))
      << "queued " << engine.status().recording_queued_frames;
  const double rss_backlog = rssMb();
  engine.setRecorderWriteDelay(0);
  ASSERT_TRUE(test::waitFor(
      [&] {
        const EngineStatus st = engine.status();
        return st.recording_queued_frames == 0 && st.recording_heap_returns >= 1;
      },
      90))
      << "queued " << engine.status().recording_queued_frames;
  const double rss_after = rssMb();
  const EngineStatus st = engine.status();
  engine.stopRecording();  // drains what came since: every frame is written
  const std::uint64_t written = engine.status().recorded_frames;
  engine.stop();
  std::printf(
      "[ slow disk ] %zu+ frames queued (%.1f MB each): RSS %.1f -> %.1f MB with the backlog -> %.1f MB after "
      "it drained; %llu heap returns, %llu dropped\n",
      backlog, frame_mb, rss0, rss_backlog, rss_after, (unsigned long long)st.recording_heap_returns,
      (unsigned long long)st.recording_dropped_frames);
  EXPECT_EQ(st.recording_dropped_frames, 0u);  // 512 frames of queue: nothing lost
  EXPECT_TRUE(st.recording_error.empty()) << st.recording_error;
  // Every frame the engine processed while recording is in the directory and reads back.
  RecordingReader rr(dir);
  EXPECT_EQ(rr.size(), written);
  EXPECT_GE(written, st.recorded_frames);
  if (!test::quick()) {
    // (Sanitizer allocators keep their own heap: malloc_trim does not apply there.)
    EXPECT_GT(rss_backlog - rss0, 0.5 * backlog * frame_mb) << "the backlog did not hold the frames' memory";
    // At most a fifth of the backlog's memory may stay resident once it drained (without the
    // heap's return all of it stays; 5.25 MB of 39 MB were seen in the full suite, whose earlier
    // tests leave the heap fragmented).
    EXPECT_LT(rss_after - rss0, 0.2 * (rss_backlog - rss0)) << "the drained backlog stayed resident";
  }
}

// Issue 16 §6: the disk fills while recording (RLIMIT_FSIZE: no file may grow past 4 KB from
// then on; SIGXFSZ ignored, so write() fails with EFBIG as on a full disk with ENOSPC). The
// recording stops with its reason, every frame written before stays readable, and the live
// signals and the beam go on.
TEST(Engine, AWriteErrorStopsTheRecordingNotTheSignalsOrTheBeam) {
  SimulatedPatientConfig cfg;
  cfg.realtime = true;
  cfg.fps = 25;
  SimulatedPatientCamera cam(cfg);
  Engine engine;
  engine.setGating({{"abdomen", GateConfig::window(GateMode::Amplitude, 0, 1000)}});
  ASSERT_TRUE(engine.start(&cam));
  ASSERT_TRUE(test::waitFor(
      [&] {
        auto r = engine.latest();
        return r && r->state == PipelineState::Tracking;
      },
      30));
  const std::string dir = test::freshDir("disk_full") + "/session";
  std::string err;
  ASSERT_TRUE(engine.startRecording(dir, &err)) << err;
  ASSERT_TRUE(test::waitFor([&] { return engine.status().recorded_frames >= 20; }, 30));
  test::FileSizeLimit full(4096);
  ASSERT_TRUE(full.active());
  const bool stopped = test::waitFor([&] { return !engine.status().recording_error.empty(); }, 10);
  full.release();
  ASSERT_TRUE(stopped);
  const EngineStatus at = engine.status();
  EXPECT_NE(at.recording_error.find("recording stopped after"), std::string::npos) << at.recording_error;
  EXPECT_NE(at.recording_error.find("File too large"), std::string::npos) << at.recording_error;
  EXPECT_TRUE(at.recording);  // until the operator stops it (the reason stays in view)
  // The live side goes on: frames, signals, gate decisions; nothing more is written.
  const unsigned more = test::timingChecks() ? 25 : 8;  // (a few fps under TSan)
  ASSERT_TRUE(test::waitFor([&] { return engine.status().frames_processed >= at.frames_processed + more; }, 60));
  const EngineStatus later = engine.status();
  EXPECT_GE(later.gate_decisions, at.gate_decisions + more);
  EXPECT_EQ(later.recorded_frames, at.recorded_frames);
  auto r = engine.latest();
  ASSERT_TRUE(r && !r->frameless);
  ASSERT_TRUE(r->sample("abdomen"));
  EXPECT_TRUE(r->sample("abdomen")->m.valid);
  // A recorder that blocked the engine would hold the beam for stalls or dropped frames from
  // then on; frames keep being gated without either (a condition, not an instant: on a loaded
  // sanitizer run the odd frame is dropped for reasons of its own).
  const auto fine = test::waitForResult(
      engine,
      [](const EngineResult& x) {
        return !x.frameless && x.beam.reason != GateReason::SourceStalled &&
               x.beam.reason != GateReason::FrameDropped && x.beam.reason != GateReason::SourceLost;
      },
      30);
  EXPECT_TRUE(fine.ok) << fine.why;
  if (!test::quick()) {  // the plain build at its frame rate: not one frame lost
    EXPECT_EQ(later.frames_dropped, at.frames_dropped);
  }
  engine.stopRecording();
  engine.stop();
  // Every completed frame is readable; no partial file is left.
  RecordingReader rec(dir);
  EXPECT_GE(rec.size(), at.recorded_frames);
  EXPECT_LE(rec.size(), at.recorded_frames + 1);  // the last frame's files, if its time line failed
  for (size_t k = 0; k < rec.size(); ++k) EXPECT_NO_THROW(rec.read(k)) << k;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    EXPECT_NE(e.path().extension(), ".part") << e.path();
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// Issue 30 §5: a seek while paused shows the frame there at once (once: the player waits
// again), and the loop back to the start is a new segment (a gap in stream time, as a seek),
// not a step inside the curves.
TEST(RecordingPlayer, ASeekWhilePausedShowsThatFrameOnceAndTheLoopIsANewSegment) {
  const std::string dir = test::freshDir("player_seek") + "/rec";
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  SimulatedPatientCamera sim(cfg);
  {
    RecordingWriterOptions wo;
    wo.fps = cfg.fps;
    wo.intrinsics = sim.intrinsics();
    RecordingWriter w(dir, wo);
    for (int k = 0; k < 40; ++k) w.append(sim.render(k));
  }
  RecordingPlayerOptions o;
  o.loop = true;
  o.realtime = false;
  RecordingPlayer p(dir, o);
  double last = NAN;
  for (int i = 0; i < 45; ++i) {
    FramePtr f = p.grabNow();
    ASSERT_TRUE(f);
    if (i == 40) EXPECT_GE(f->timestamp_s - last, RecordingPlayer::kSeekGapS) << "the loop is not a new segment";
    else if (i > 0) EXPECT_NEAR(f->timestamp_s - last, 1.0 / cfg.fps, 1e-3) << i;
    last = f->timestamp_s;
  }
  const Frame want = RecordingReader(dir).read(20);
  size_t px = 0;
  while (px < want.size() && !want.points[px].valid()) ++px;
  ASSERT_LT(px, want.size());
  p.setPaused(true);
  p.seek(20);
  FramePtr f = p.grabNow();  // paused, yet the sought frame comes at once
  ASSERT_TRUE(f);
  EXPECT_FLOAT_EQ(f->points[px].z, want.points[px].z);
  EXPECT_GE(f->timestamp_s - last, RecordingPlayer::kSeekGapS);
  // On the device thread: nothing while paused; one frame per seek; all again on play.
  std::atomic<int> n{0};
  ASSERT_TRUE(p.start([&](FramePtr) { ++n; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  EXPECT_EQ(n.load(), 0) << "a paused player delivered frames";
  p.seek(5);
  ASSERT_TRUE(test::waitFor([&] { return n.load() >= 1; }, 5));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(n.load(), 1);
  p.setPaused(false);
  ASSERT_TRUE(test::waitFor([&] { return n.load() > 10; }, 10));
  p.stop();
}

TEST(UsbDiscovery, MatchesKnownCamerasOnlyAndNeverCrashesWithoutUsb) {
  ASSERT_NE(matchCamera(0x1d27, 0x0601), nullptr);
  EXPECT_STREQ(matchCamera(0x1d27, 0x0601)->backend, "openni2");
  EXPECT_EQ(matchCamera(0x1d6b, 0x0002), nullptr);  // a Linux root hub is not a camera
  for (auto& c : knownCameras()) EXPECT_EQ(matchCamera(c.vid, c.pid), &c);
  std::vector<UsbCameraInfo> cams;
  std::string err;
  const bool ok = listUsbCameras(&cams, &err);
  EXPECT_TRUE(ok || !err.empty());
  for (auto& c : cams) EXPECT_NE(matchCamera(c.vid, c.pid), nullptr);
  UsbHotplugWatcher w;
  std::string herr;
  if (w.start([](const UsbCameraInfo&, bool) {}, &herr)) w.stop();
  else EXPECT_FALSE(herr.empty());
}

}  // namespace
}  // namespace tofgate
