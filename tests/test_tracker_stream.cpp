// Issue 14 §1, §3: the MarkerSource base (sanitation, watchdog, states) and the OpenIGTLink
// decoder fed the way a socket delivers bytes (any split), with damaged messages.
#include <cmath>
#include <thread>

#include "test_util.h"
#include "tofgate/devices/openigtlink.h"
#include "tofgate/devices/tracker_player.h"
#include "tofgate/tracker/tracker_stage.h"

namespace tofgate {
namespace {

Eigen::Matrix4d poseMatrix(double x, double angle_deg) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(angle_deg * M_PI / 180, Eigen::Vector3d(0.3, 0.8, 0.5).normalized()).toRotationMatrix();
  m.topRightCorner<3, 1>() = Eigen::Vector3d(x, -20.5, 1200.25);
  return m;
}

TEST(IgtlDecoder, AnySplitOfTheStreamDecodesTheSame) {
  std::vector<std::uint8_t> stream;
  for (int i = 0; i < 20; ++i) {
    auto a =
        igtlTransformMessage("Marker" + std::to_string(i % 4) + "ToTracker", poseMatrix(i, 10 * i), 100.0 + 0.05 * i);
    auto s = igtlStatusMessage(0);
    stream.insert(stream.end(), a.begin(), a.end());
    if (i % 3 == 0) stream.insert(stream.end(), s.begin(), s.end());
  }
  for (std::size_t chunk : {std::size_t(1), std::size_t(7), std::size_t(58), std::size_t(4096)}) {
    IgtlDecoder d;
    std::vector<IgtlDecoder::Pose> out;
    for (std::size_t off = 0; off < stream.size(); off += chunk)
      ASSERT_TRUE(d.feed(stream.data() + off, std::min(chunk, stream.size() - off), &out));
    ASSERT_EQ(out.size(), 20u) << chunk;
    EXPECT_EQ(d.counters().status, 7u);
    EXPECT_FALSE(d.midMessage());
    for (int i = 0; i < 20; ++i) {
      EXPECT_EQ(out[i].pose.tool, "Marker" + std::to_string(i % 4));
      EXPECT_NEAR(out[i].t_s, 100.0 + 0.05 * i, 1e-9);
      EXPECT_LT((out[i].pose.matrix() - poseMatrix(i, 10 * i)).cwiseAbs().maxCoeff(), 1e-4);
    }
  }
}

TEST(IgtlDecoder, DamagedMessagesAreSkippedOrBreakTheStreamWithAReason) {
  auto good = igtlTransformMessage("ProbeToTracker", poseMatrix(1, 5), 1.0);
  std::vector<IgtlDecoder::Pose> out;
  {  // CRC: skipped, counted, the next message still decodes
    auto bad = good;
    bad[70] ^= 1;
    IgtlDecoder d;
    ASSERT_TRUE(d.feed(bad.data(), bad.size(), &out));
    ASSERT_TRUE(d.feed(good.data(), good.size(), &out));
    EXPECT_EQ(d.counters().crc_errors, 1u);
    EXPECT_EQ(out.size(), 1u);
  }
  {  // identity = invalid tool; another frame ignored; NaN not a pose
    IgtlDecoder d;
    out.clear();
    auto id = igtlTransformMessage("StylusToTracker", Eigen::Matrix4d::Identity(), 2.0);
    auto other = igtlTransformMessage("ProbeToReference", poseMatrix(2, 3), 2.0);
    Eigen::Matrix4d n = poseMatrix(3, 4);
    n(1, 1) = NAN;
    auto nan = igtlTransformMessage("ProbeToTracker", n, 2.0);
    for (auto* m : {&id, &other, &nan}) ASSERT_TRUE(d.feed(m->data(), m->size(), &out));
    ASSERT_EQ(out.size(), 2u);
    EXPECT_TRUE(out[0].pose.status == ToolStatus::Missing);
    EXPECT_TRUE(out[1].pose.status == ToolStatus::Missing);
    EXPECT_EQ(d.counters().identity_poses, 1u);
    EXPECT_EQ(d.counters().other_frames, 1u);
    EXPECT_EQ(d.counters().malformed, 1u);
  }
  {  // an oversized body, a bad version: broken with the reason, nothing more decoded
    for (int which = 0; which < 2; ++which) {
      auto bad = good;
      if (which == 0) bad[43] = 0x10;  // body size 2^52
      else bad[0] = 0x7f;
      IgtlDecoder d;
      out.clear();
      EXPECT_FALSE(d.feed(bad.data(), bad.size(), &out));
      EXPECT_TRUE(d.broken());
      EXPECT_NE(d.problem().find(which == 0 ? "bytes (limit" : "version"), std::string::npos) << d.problem();
      EXPECT_FALSE(d.feed(good.data(), good.size(), &out));
      d.reset();
      EXPECT_TRUE(d.feed(good.data(), good.size(), &out));
      EXPECT_EQ(out.size(), 1u);
    }
  }
}

// TDATA and POSITION decode to the same poses as TRANSFORM.
TEST(IgtlDecoder, TdataAndPositionMessages) {
  TrackerSample s;
  s.t_s = 12.5;
  for (int k = 0; k < 3; ++k) {
    ToolPose p;
    p.tool = "Marker" + std::to_string(k);
    p.status = ToolStatus::Ok;
    ASSERT_TRUE(poseFromMatrix(poseMatrix(k * 10, 20 * k + 5), &p.p_mm, &p.q));
    s.tools.push_back(p);
  }
  auto td = igtlTdataMessage(s);
  auto pos = igtlPositionMessage("Marker1ToTracker", s.tools[1], 13.0);
  IgtlDecoder d;
  std::vector<IgtlDecoder::Pose> out;
  ASSERT_TRUE(d.feed(td.data(), td.size(), &out));
  ASSERT_TRUE(d.feed(pos.data(), pos.size(), &out));
  ASSERT_EQ(out.size(), 4u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(out[k].pose.tool, s.tools[k].tool);
    EXPECT_NEAR(out[k].t_s, 12.5, 1e-9);
    EXPECT_LT((out[k].pose.p_mm - s.tools[k].p_mm).norm(), 1e-3);
    EXPECT_LT(out[k].pose.q.angularDistance(s.tools[k].q), 1e-5);
  }
  EXPECT_LT((out[3].pose.p_mm - s.tools[1].p_mm).norm(), 1e-3);
  EXPECT_LT(out[3].pose.q.angularDistance(s.tools[1].q), 1e-5);
}

// MarkerSource: NaN poses MISSING, time reversals dropped, the watchdog's OUT_OF_VIEW after
// 0.5 s without an update, the state after the recording's end.
TEST(MarkerSourceTest, SanitationWatchdogAndStates) {
  TrackerRecording rec;
  rec.tools = {"A", "B"};
  for (int i = 0; i < 40; ++i) {
    TrackerSample s;
    s.t_s = 0.1 * i;
    for (const char* t : {"A", "B"}) {
      if (std::string(t) == "B" && i >= 10) continue;  // B stops being sent at 0.9 s
      ToolPose p;
      p.tool = t;
      p.status = ToolStatus::Ok;
      p.p_mm = Eigen::Vector3d(i, 0, 0);
      if (i == 5 && p.tool == "A") p.p_mm.x() = NAN;
      s.tools.push_back(p);
    }
    if (i == 20) s.t_s = 0.5;  // time goes back
    rec.samples.push_back(s);
  }
  TrackerPlayer player(rec, 0.0);
  std::vector<TrackerSamplePtr> got;
  while (auto s = player.grabNow()) got.push_back(s);
  EXPECT_TRUE(player.status().state == SourceState::Finished);
  ASSERT_EQ(got.size(), 39u);
  EXPECT_EQ(player.counters().time_reversals, 1u);
  EXPECT_EQ(player.counters().invalid_poses, 1u);
  EXPECT_TRUE(got[5]->find("A")->status == ToolStatus::Missing);
  for (const auto& s : got) {
    const ToolPose* b = s->find("B");
    const double last_b = rec.samples[9].t_s;
    if (s->t_s <= last_b) {
      ASSERT_NE(b, nullptr);
      EXPECT_TRUE(b->ok());
    } else if (s->t_s - last_b <= 0.5) {
      EXPECT_EQ(b, nullptr) << "within the watchdog's 0.5 s: no news, not yet out of view (t " << s->t_s << ")";
    } else {
      ASSERT_NE(b, nullptr) << s->t_s;
      EXPECT_TRUE(b->status == ToolStatus::OutOfView) << s->t_s;
    }
  }
}

// A live stream through the threaded MarkerSource: a tracker that stops sending is Lost with
// the reason, and the state comes back to Streaming (reconnect counted) when it resumes.
TEST(MarkerSourceTest, StaleTrackerIsLostThenReconnects) {
  class Gappy : public MarkerSource {
   public:
    std::string name() const override { return "gappy"; }
    std::atomic<bool> silent{false};
    double t = 0;

   protected:
    bool doOpen(std::string*) override { return true; }
    GrabResult doGrab(TrackerSample& out, std::string*) override {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (silent) return GrabResult::Again;
      out.t_s = (t += 0.02);
      ToolPose p;
      p.tool = "M";
      p.status = ToolStatus::Ok;
      p.p_mm.setZero();
      out.tools = {p};
      return GrabResult::Sample;
    }
    void doClose() override {}
  } src;
  src.stale_s = 0.3;
  std::atomic<int> n{0};
  ASSERT_TRUE(src.start([&](TrackerSamplePtr) { ++n; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_TRUE(src.status().state == SourceState::Streaming);
  src.silent = true;
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  EXPECT_TRUE(src.status().state == SourceState::Lost);
  EXPECT_NE(src.status().message.find("no tracker data"), std::string::npos) << src.status().message;
  src.silent = false;
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_TRUE(src.status().state == SourceState::Streaming);
  EXPECT_EQ(src.status().reconnects, 1u);
  src.stop();
  EXPECT_GT(n.load(), 10);
}

}  // namespace
}  // namespace tofgate

#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/simulated_tracker.h"
#include "tofgate/engine/engine.h"
#include "tofgate/tracker/marker_channels.h"

namespace tofgate {
namespace {

// Issue 14 §1: the engine with both streams live - the simulated ToF camera and the simulated
// MicronTracker (its truth calibration): each tracker sample becomes a result at once (latency
// well under 2 ms), every frame result carries the tools' table-frame channels at the frame's
// time, close to the truth; a tracker that is stopped is a visible state and the frames go on.
// The display draws every tracker sample at its own time: TrackerStage keeps its last 256
// results numbered, so a display pass that comes late still gets each one, once, in order.
TEST(TrackerStageTest, ResultsSinceHandsEverySampleOnceInOrder) {
  TrackerStage st;
  TrackerCalibration c;
  c.lag_s = 10.0;
  st.setCalibration(c);
  std::uint64_t newest = 99;
  EXPECT_TRUE(st.resultsSince(0, &newest).empty());
  EXPECT_EQ(newest, 0u);
  auto sample = [](int k) {
    auto s = std::make_shared<TrackerSample>();
    s->t_s = 0.2 * k;
    ToolPose p;
    p.tool = "Marker1";
    p.status = ToolStatus::Ok;
    p.p_mm = Eigen::Vector3d(k, 0, 1000);
    s->tools.push_back(p);
    return TrackerSamplePtr(s);
  };
  for (int k = 0; k < 5; ++k) st.onSample(sample(k), steadyNowS());
  auto r = st.resultsSince(0, &newest);
  ASSERT_EQ(r.size(), 5u);
  EXPECT_EQ(newest, 5u);
  for (int k = 0; k < 5; ++k) {
    EXPECT_DOUBLE_EQ(r[k]->t_tracker_s, 0.2 * k);
    EXPECT_DOUBLE_EQ(r[k]->t_camera_s, 0.2 * k + 10.0);  // camera time = tracker time + lag
    EXPECT_DOUBLE_EQ(r[k]->markers.at(0).p_tracker_mm.x(), k);
  }
  EXPECT_TRUE(st.resultsSince(5, &newest).empty());
  for (int k = 5; k < 8; ++k) st.onSample(sample(k), steadyNowS());
  r = st.resultsSince(5, &newest);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_DOUBLE_EQ(r.front()->t_tracker_s, 1.0);
  EXPECT_EQ(newest, 8u);
  // A reader far behind gets the newest 256 (the older are gone), still in order.
  for (int k = 8; k < 400; ++k) st.onSample(sample(k), steadyNowS());
  r = st.resultsSince(8, &newest);
  ASSERT_EQ(r.size(), 256u);
  EXPECT_EQ(newest, 400u);
  EXPECT_DOUBLE_EQ(r.back()->t_tracker_s, 0.2 * 399);
  EXPECT_DOUBLE_EQ(r.front()->t_tracker_s, 0.2 * (400 - 256));
}

TEST(EngineTracker, BothStreamsLive) {
  SimulatedPatientConfig pc;
  pc.breathing.seed = 3;
  pc.realtime = true;
  SimulatedTrackerConfig tc;
  tc.seed = 3;
  tc.realtime = true;
  tc.clock_jitter_s = 0;
  SimulatedTracker tracker(pc, tc);
  pc.marker_discs = tracker.markerDiscs();
  SimulatedPatientCamera cam(pc);
  Engine engine;
  const TrackerCalibration cal = tracker.trueCalibration();
  engine.setTrackerCalibration(cal);
  ASSERT_TRUE(engine.start(&cam));
  ASSERT_TRUE(engine.attachTracker(&tracker));
  std::vector<double> lat;
  double worst_ap = 0;
  size_t checked = 0;
  TrackerResultPtr last_tr;
  ResultPtr last_r;
  // Until enough has been seen (a condition, not a fixed time: under ASan on a loaded machine
  // 3 s gave only 6 frames past the 2 s start), at most 90 s.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(90);
  while (std::chrono::steady_clock::now() < until && !(checked > 260 && lat.size() > 20)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    TrackerResultPtr tr = engine.latestTracker();
    if (tr && tr != last_tr) {
      lat.push_back(tr->latency_ms);
      last_tr = tr;
    }
    ResultPtr r = engine.latest();
    if (!r || r == last_r || !r->table || r->t_s < 2.0) continue;
    last_r = r;
    ASSERT_TRUE(r->has_tracker);
    ASSERT_EQ(r->markers.size(), 13u);
    const SimTruth truth = cam.truth(r->frame_index);
    for (size_t m = 0; m < r->markers.size(); ++m) {
      const MarkerValue& v = r->markers[m];
      if (!v.valid) continue;
      ASSERT_TRUE(v.has_channels);
      // The truth at the frame's time, in the same table frame.
      const Eigen::Vector3d c = cal.camera_from_tracker * (1e-3 * tracker.truePositionMm(m, truth.t_s));
      const Eigen::Vector3d a = TableFrame::from(*r->table, HeadDirection::Up).apSiRlMm(c);
      worst_ap = std::max(worst_ap, std::fabs(v.ap_mm - a[0]));
      ++checked;
    }
  }
  ASSERT_GT(lat.size(), 10u);
  std::sort(lat.begin(), lat.end());
  const double p99 = lat[static_cast<size_t>(0.99 * (lat.size() - 1))];
  std::printf(
      "[ engine+tracker ] %zu tracker results, latency p99 %.3f ms; %zu marker values, worst AP error %.2f mm\n",
      lat.size(), p99, checked, worst_ap);
  if (test::timingChecks()) {
    EXPECT_LT(p99, 2.0);  // (TSan: 3.5 ms, instrumented)
  }
  EXPECT_GT(checked, test::timingChecks() ? 100u : 20u);
  // Live: between samples (5 Hz) the newest sample stands in, so the error is up to one
  // sample's motion (a few mm/s x 0.2 s); interpolated values (recordings) are in the CLI test.
  EXPECT_LT(worst_ap, 3.0);
  tracker.stop();
  // The next frames say so: every tool stale (a condition: under TSan frames come slower).
  size_t stale = 0;
  ResultPtr r;
  EXPECT_TRUE(test::waitFor(
      [&] {
        r = engine.latest();
        stale = 0;
        if (r)
          for (const MarkerValue& v : r->markers) stale += !v.valid && v.reason.find("stale") != std::string::npos;
        return r && r->tracker.state == SourceState::Closed && stale == r->markers.size();
      },
      20));
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->tracker.state == SourceState::Closed);
  EXPECT_EQ(stale, r->markers.size()) << "every tool: tracker stale";
  EXPECT_TRUE(r->state == PipelineState::Tracking) << "the ToF signals keep running";
  engine.stop();
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// Issue 14 §5: a marker's AP channel gated like an ROI, with its own fail-safe reasons: open
// while the marker is seen and inside the window; the tracker stopped: closed, tracker-lost;
// the ToF ROIs keep their signals.
TEST(EngineTracker, MarkerChannelGatesWithItsOwnReasons) {
  SimulatedPatientConfig pc;
  pc.breathing.seed = 4;
  SimulatedTrackerConfig tc;
  tc.seed = 4;
  tc.occlusions_per_min = 0;
  SimulatedTracker tracker(pc, tc);
  SimulatedPatientCamera cam(pc);
  Engine engine;
  const TrackerCalibration cal = tracker.trueCalibration();
  engine.setTrackerCalibration(cal);
  GateConfig g = GateConfig::window(GateMode::Amplitude, 0, 1000);  // mm above the table: always inside
  g.require_settled = false;                                        // no need to wait for the breathing analysis here
  engine.setGating({{"Marker10_ap", g}});
  ASSERT_TRUE(engine.start(&cam));
  ASSERT_TRUE(engine.attachTracker(&tracker));
  auto gateOf = [](const ResultPtr& r) -> const RoiGating* { return r ? r->gatingFor("Marker10_ap") : nullptr; };
  bool opened = false;
  for (int i = 0; i < 3000 && !opened; ++i) {  // (up to 30 s: a loaded sanitizer run)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    ResultPtr r = engine.latest();
    const RoiGating* gr = gateOf(r);
    opened = gr && gr->gate.open && r->beam.on;
  }
  {
    ResultPtr r = engine.latest();
    const RoiGating* gr = gateOf(r);
    EXPECT_TRUE(opened) << "the marker channel opens the beam; now: "
                        << (gr ? toString(gr->gate.reason) : "no gating entry") << ", beam "
                        << (r ? toString(r->beam.reason) : "-");
  }
  for (int i = 0; i < 3000; ++i) {  // the ToF ROIs settle (1-3 s)
    ResultPtr r = engine.latest();
    const RoiSample* ab = r ? r->sample("abdomen") : nullptr;
    if (ab && ab->m.valid) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  tracker.stop();
  bool lost = false;
  for (int i = 0; i < 2000 && !lost; ++i) {  // (the CI's TSan run: not within 2 s)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    ResultPtr r = engine.latest();
    const RoiGating* gr = gateOf(r);
    // (the beam's own reason: tracker-lost too, unless a frame the load dropped outranks it in
    // that one result; the next frames show it)
    lost = gr && !gr->gate.open && gr->gate.reason == GateReason::TrackerLost && !r->beam.on &&
           r->beam.reason == GateReason::TrackerLost;
    if (lost) {
      const RoiSample* ab = r->sample("abdomen");
      EXPECT_TRUE(ab && ab->m.valid) << "the ToF signals keep running";
    }
  }
  EXPECT_TRUE(lost) << "tracker stopped: the marker's gate closes with tracker-lost";
  engine.stop();
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// The marker channel's reasons, one by one (GatingStage on hand-made results).
TEST(EngineTracker, MarkerChannelReasons) {
  GatingStage stage;
  GateConfig g = GateConfig::window(GateMode::Amplitude, 0, 1000);
  g.require_settled = false;
  stage.setSettings({{"M1_ap", g}});
  struct Case {
    bool valid;
    std::string reason;
    SourceState state;
    GateReason expect;
  };
  const std::vector<Case> cases = {
      {true, "", SourceState::Streaming, GateReason::Open},
      {false, "M1 out of view", SourceState::Streaming, GateReason::MarkerOutOfView},
      {false, "M1 missing", SourceState::Streaming, GateReason::MarkerOutOfView},
      {false, "tracker stale: no sample within 500 ms", SourceState::Streaming, GateReason::TrackerStale},
      {true, "", SourceState::Lost, GateReason::TrackerLost}};
  double t = 0;
  for (const Case& c : cases) {
    for (int k = 0; k < 3; ++k) {  // a few frames each (re-opening waits for the dwell)
      EngineResult r;
      r.t_s = (t += 0.4);
      r.state = PipelineState::Tracking;
      r.has_tracker = true;
      r.tracker.state = c.state;
      MarkerValue v;
      v.tool = "M1";
      v.valid = c.valid;
      v.reason = c.reason;
      v.has_channels = c.valid;
      v.ap_mm = 180.0;
      r.markers = {v};
      stage.process(r, false, false);
      if (k < 2) continue;
      const RoiGating* gr = r.gatingFor("M1_ap");
      ASSERT_NE(gr, nullptr);
      EXPECT_TRUE(gr->gate.reason == c.expect) << c.reason << ": got " << toString(gr->gate.reason);
      EXPECT_EQ(r.beam.on, c.expect == GateReason::Open);
    }
  }
  // Still gated, but the tracker is gone (disconnected, or not connected since the settings
  // were restored): tracker-lost, not "ROI missing"; a tool the tracker does not report:
  // marker-out-of-view.
  for (bool has_tracker : {false, true}) {
    EngineResult r;
    r.t_s = (t += 0.4);
    r.state = PipelineState::Tracking;
    r.has_tracker = has_tracker;
    r.tracker.state = SourceState::Streaming;
    stage.process(r, false, false);
    const RoiGating* gr = r.gatingFor("M1_ap");
    ASSERT_NE(gr, nullptr);
    const GateReason want = has_tracker ? GateReason::MarkerOutOfView : GateReason::TrackerLost;
    EXPECT_TRUE(gr->gate.reason == want) << has_tracker << ": got " << toString(gr->gate.reason);
    EXPECT_FALSE(r.beam.on);
  }
}

}  // namespace
}  // namespace tofgate

#include "tofgate/recording.h"
#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate {
namespace {

// Issue 14 §4: the recorder writes tracker.csv beside the frames (and the calibration in the
// recording's time base), so that the recording replays with its marker channels.
TEST(EngineTracker, RecordsTheTrackerBesideTheFrames) {
  SimulatedPatientConfig pc;
  pc.breathing.seed = 5;
  SimulatedTrackerConfig tc;
  tc.seed = 5;
  SimulatedTracker tracker(pc, tc);
  SimulatedPatientCamera cam(pc);
  Engine engine;
  const TrackerCalibration cal = tracker.trueCalibration();
  engine.setTrackerCalibration(cal);
  ASSERT_TRUE(engine.start(&cam));
  ASSERT_TRUE(engine.attachTracker(&tracker));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const std::string dir = test::freshDir("rec") + "/session";
  std::string err;
  ASSERT_TRUE(engine.startRecording(dir, &err)) << err;
  // Enough of both streams recorded (a condition: under ASan on a loaded host 3.5 s gave 20 frames).
  ASSERT_TRUE(test::waitFor(
      [&] {
        const EngineStatus s = engine.status();
        return s.recorded_frames > 30 && s.recorded_tracker_samples >= 10;
      },
      60));
  engine.stopRecording();
  const EngineStatus st = engine.status();
  engine.stop();
  EXPECT_GE(st.recorded_tracker_samples, 10u);
  const TrackerRecording rec = readTrackerFile(dir + "/tracker.csv");
  EXPECT_EQ(rec.samples.size(), st.recorded_tracker_samples);
  EXPECT_EQ(rec.tools.size(), 13u);
  const TrackerCalibration rc = readTrackerCalibration(dir + "/calibration.json");
  RecordingReader frames(dir, 25.0);
  ASSERT_GT(frames.size(), 20u);
  const double duration = frames.info().durationS();
  // Every tracker sample falls inside the recording's own time base (frames from t = 0).
  for (const TrackerSample& s : rec.samples) {
    const double t = s.t_s + rc.lag_s;
    EXPECT_GT(t, -0.5);
    EXPECT_LT(t, duration + 0.5);
  }
  EXPECT_TRUE(rc.camera_from_tracker.isApprox(cal.camera_from_tracker, 1e-9));
}

}  // namespace
}  // namespace tofgate
