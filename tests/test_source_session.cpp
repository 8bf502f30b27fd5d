// The workstation's Qt-free source lifecycle (issue 13 §1): which source a session starts with,
// starting and stopping the engine on a source, the fault injector between them, the tracker
// beside it - no QApplication, the device factory replaced by in-memory sources.
#include <gtest/gtest.h>

#include <filesystem>

#include "test_util.h"
#include "tofgate/devices/frame_list_source.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/simulated_tracker.h"
#include "tofgate/session/source_session.h"

namespace tofgate {
namespace {

TEST(SourceSession, StartPlanFallsBackToTheSimulatorAndSaysWhy) {
  const std::filesystem::path dir = test::freshDir("source_session_plan");
  const std::vector<CameraEntry> cams{{"Astra", "openni2", true, "2bc5/0401@2/7"},
                                      {"Xtion", "openni2", false, "1d27/0601@1/4"}};
  StartPlan p = planStart("recording", dir.string(), "", cams);
  EXPECT_EQ(p.kind, StartPlan::Kind::Recording);
  EXPECT_EQ(p.recording_dir, dir.string());
  EXPECT_EQ(p.note, "");
  p = planStart("recording", (dir / "gone").string(), "", cams);
  EXPECT_EQ(p.kind, StartPlan::Kind::Simulated);
  EXPECT_EQ(p.note, "The last recording (" + (dir / "gone").string() + ") is gone: simulated patient instead");
  EXPECT_FALSE(p.camera_missing);
  p = planStart("camera", "", "2bc5/0401@2/7", cams);
  EXPECT_EQ(p.kind, StartPlan::Kind::Camera);
  EXPECT_EQ(p.camera.label, "Astra");
  // Plugged in but not openable (no backend), or not plugged in: the simulator, and the camera
  // row says why.
  for (const char* id : {"1d27/0601@1/4", "0000/0000@9/9"}) {
    p = planStart("camera", "", id, cams);
    EXPECT_EQ(p.kind, StartPlan::Kind::Simulated) << id;
    EXPECT_TRUE(p.camera_missing) << id;
    EXPECT_EQ(p.note, std::string("the last camera (") + id + ") is not connected");
  }
  p = planStart("sim", "", "", cams);
  EXPECT_EQ(p.kind, StartPlan::Kind::Simulated);
  EXPECT_EQ(p.note, "");
}

TEST(SourceSession, SimulatorSettingsDifferBeyondThePanelsRounding) {
  SimSettings a;
  SimSettings b = a;
  b.noise_mm += 0.04;
  b.fps += 0.4;
  EXPECT_FALSE(simSettingsDiffer(a, b));
  b.noise_mm += 0.02;
  EXPECT_TRUE(simSettingsDiffer(a, b));
  b = a;
  b.pattern = "thoracic";
  EXPECT_TRUE(simSettingsDiffer(a, b));
}

/// A factory whose simulated patient is a short list of simulated frames, counting the marker
/// sheets it is given; `fail` gives it no frames (the engine cannot start it).
struct FakeDevices {
  std::vector<Eigen::Vector3d> sheets_given;
  int sheet_calls = 0;
  bool fail = false;
  FramePtr frame;
  SourceFactory factory() {
    SourceFactory f;
    f.simulated = [this](const SimSettings& s, std::string*) {
      SourceHandle h;
      std::vector<FramePtr> frames;
      if (!fail) frames.push_back(frame);
      h.source = std::make_unique<FrameListSource>(frames, 1000000, s.fps, true);
      h.kind = "sim";
      h.set_marker_sheets = [this](const std::vector<Eigen::Vector3d>& v) {
        sheets_given = v;
        ++sheet_calls;
      };
      return h;
    };
    return f;
  }
};

FramePtr simulatedFrame() {
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  SimulatedPatientCamera sim(cfg);
  return std::make_shared<Frame>(sim.render(0));
}

/// The fake devices, their factory, an engine and the session over them.
struct SessionRig {
  FakeDevices dev;
  SourceFactory factory;
  Engine engine;
  SessionRig() {
    dev.frame = simulatedFrame();
    factory = dev.factory();
  }
};

TEST(SourceSession, StartsStopsAndForgetsASourceThatCannotStart) {
  SessionRig rig;
  FakeDevices& dev = rig.dev;
  Engine& engine = rig.engine;
  SourceSession s(engine, rig.factory);
  std::string err;
  EXPECT_FALSE(s.openRecording("/nowhere", &err).source);
  EXPECT_EQ(err, "recordings cannot be played in this build");
  err.clear();
  EXPECT_FALSE(s.openCamera(CameraEntry{"Xtion", "openni2", false, "x"}, &err).source);
  EXPECT_EQ(err, "needs the openni2 backend, not built");

  SimSettings sim;
  sim.fps = 50;
  err.clear();
  SourceHandle h = s.openSimulated(sim, &err);
  ASSERT_TRUE(h.source);
  ASSERT_TRUE(s.start(std::move(h), &err, sim)) << err;
  EXPECT_TRUE(engine.running());
  EXPECT_TRUE(s.hasSource());
  EXPECT_EQ(s.source().kind, "sim");
  ASSERT_TRUE(s.simulatorRunning());
  EXPECT_EQ(s.simulatorRunning()->fps, 50.0);
  ASSERT_TRUE(test::waitFor([&] { return engine.status().frames_processed >= 3; }, 30));
  s.stop();
  EXPECT_FALSE(engine.running());
  EXPECT_FALSE(s.hasSource());
  EXPECT_FALSE(s.simulatorRunning());

  dev.fail = true;
  h = s.openSimulated(sim, &err);
  EXPECT_FALSE(s.start(std::move(h), &err, sim));
  EXPECT_NE(err.find("no frames"), std::string::npos) << err;
  EXPECT_FALSE(engine.running());
  EXPECT_FALSE(s.hasSource());  // forgotten: the engine never reaches it again
  EXPECT_FALSE(s.simulatorRunning());
}

TEST(SourceSession, FaultInjectorWrapsEverySourceStartedAfterItIsEnabled) {
  SessionRig rig;
  const SourceFactory& factory = rig.factory;
  Engine& engine = rig.engine;
  SourceSession s(engine, factory);
  std::string err;
  EXPECT_FALSE(s.enableFaultInjection());  // no source yet: nothing to restart
  EXPECT_TRUE(s.faultInjection());
  EXPECT_FALSE(s.inject(FaultKind::Drop, 3));  // no source: no injector
  ASSERT_TRUE(s.start(s.openSimulated(SimSettings{}, &err), &err)) << err;
  ASSERT_NE(s.injector(), nullptr);
  EXPECT_TRUE(s.inject(FaultKind::Drop, 3));
  ASSERT_TRUE(test::waitFor([&] { return engine.status().frames_processed >= 3; }, 30));
  s.stop();
  EXPECT_EQ(s.injector(), nullptr);

  // Enabled while a source runs: the caller must restart it to wrap it.
  Engine engine2;
  SourceSession t(engine2, factory);
  ASSERT_TRUE(t.start(t.openSimulated(SimSettings{}, &err), &err)) << err;
  EXPECT_EQ(t.injector(), nullptr);
  EXPECT_TRUE(t.enableFaultInjection());
  EXPECT_FALSE(t.enableFaultInjection());  // once
}

TEST(SourceSession, TrackerJoinsBesideTheSourceWithItsSheetsAndCalibration) {
  FakeDevices dev;
  dev.frame = simulatedFrame();
  SourceFactory factory = dev.factory();
  SimulatedPatientConfig pc;
  pc.realtime = true;
  SimulatedTrackerConfig tc;
  tc.realtime = true;
  const std::vector<Eigen::Vector3d> sheets{{0.01, 0.02, 0.02}, {0.05, -0.03, 0.02}};
  bool offer = false;
  factory.tracker = [&](const TrackerChoice& c, const SimSettings&, std::string* error) {
    TrackerHandle h;
    if (!offer) {
      *error = "no such tracker";
      return h;
    }
    auto t = std::make_unique<SimulatedTracker>(pc, tc);
    h.calibration = t->trueCalibration();
    h.source = std::move(t);
    h.what = "Simulated MicronTracker from " + std::to_string(c.start_camera_s);
    h.sheets = sheets;
    return h;
  };
  Engine engine;
  SourceSession s(engine, factory);
  std::string err, what;
  TrackerChoice sim_tracker;
  sim_tracker.kind = "sim";
  ASSERT_TRUE(s.start(s.openSimulated(SimSettings{}, &err), &err)) << err;
  EXPECT_FALSE(s.connectTracker(sim_tracker, SimSettings{}, &err, &what));
  EXPECT_EQ(err, "no such tracker");
  EXPECT_EQ(what, "");
  EXPECT_EQ(s.tracker(), nullptr);
  offer = true;
  err.clear();
  ASSERT_TRUE(s.connectTracker(sim_tracker, SimSettings{}, &err, &what)) << err;
  EXPECT_NE(s.tracker(), nullptr);
  EXPECT_EQ(what.rfind("Simulated MicronTracker from ", 0), 0u);
  EXPECT_TRUE(engine.trackerCalibration().has_value());
  EXPECT_EQ(dev.sheets_given.size(), 2u);  // stuck on the simulated patient
  // A new source gets the sheets too, and the tracker goes on beside it.
  ASSERT_TRUE(s.start(s.openSimulated(SimSettings{}, &err), &err)) << err;
  EXPECT_EQ(dev.sheets_given.size(), 2u);
  EXPECT_NE(s.tracker(), nullptr);
  ASSERT_TRUE(test::waitFor([&] { return engine.latest() && engine.latest()->has_tracker; }, 30));
  s.disconnectTracker();
  EXPECT_EQ(s.tracker(), nullptr);
  EXPECT_TRUE(dev.sheets_given.empty());  // taken off again
  ASSERT_TRUE(test::waitFor([&] { return engine.latest() && !engine.latest()->has_tracker; }, 30));
}

}  // namespace
}  // namespace tofgate
