// The engine's gating (issue 6, issue 16 §1-2), live on the simulated patient: end-to-end gate
// timing, settling after a replug, every injected fault held with its reason, and the stall
// and loss of the camera closing the beam and the loopback TCP gate stream saying so.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <thread>

#include "breathing_waveforms.h"
#include "engine_diag.h"
#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/tcp_gate_stream.h"
#include "tofgate/engine/engine.h"
#include "tofgate/engine/fault_injection.h"
#include "tofgate/engine/stall_watch.h"
#include "tofgate/gating/gate.h"
#include "tofgate/gating/gate_output.h"
#include "tofgate/stats.h"

namespace tofgate {
namespace {

using test::GateRun;
using test::transitionErrors;
using test::transitions;

TEST(EngineGating, EndToEndGateTimingOnTheSimulator) {
  // Regular breathing (no variation) with known phase: the engine's pipeline and gating
  // stage run frame by frame; gate transitions are compared with the ideal ones computed
  // from the simulator's true abdominal displacement.
  SimulatedPatientConfig sc;
  sc.realtime = false;
  sc.breathing.irregular = false;
  sc.breathing.pattern = BreathingPattern::Abdominal;
  SimulatedPatientCamera cam(sc);
  SignalPipeline pipe;
  GatingStage gating;
  gating.setSettings({{"abdomen", GateConfig::window(GateMode::AmplitudePercent, 0, 40)}});
  std::vector<double> truth_v;
  const int frames = test::quick() ? 25 * 24 : 25 * 40;
  for (int k = 0; k < frames; ++k) truth_v.push_back(cam.truth(k).abdomen_mm);
  const double lo = *std::min_element(truth_v.begin(), truth_v.end());
  const double hi = *std::max_element(truth_v.begin(), truth_v.end());
  GateRun r;
  for (int k = 0; k < frames; ++k) {
    auto f = std::make_shared<const Frame>(cam.render(k));
    auto res = pipe.process(f);
    gating.process(*res, false, false);
    if (res->t_s < 14) continue;
    r.t.push_back(res->t_s);
    r.gate.push_back(res->beam.on);
    r.ideal.push_back(truth_v[k] <= lo + 0.4 * (hi - lo));
    ASSERT_EQ(res->beam.roi, "abdomen");
  }
  auto ideal = transitions(r.t, r.ideal), actual = transitions(r.t, r.gate);
  auto err = transitionErrors(ideal, actual);
  std::vector<double> open_err, close_err;
  for (size_t i = 0; i < ideal.size(); ++i) (ideal[i].opening ? open_err : close_err).push_back(err[i]);
  std::printf(
      "  end to end (simulated SR4000, 25 fps, 0-40 %% window): duty %.3f (ideal %.3f); opening delay "
      "mean %+.0f ms sd %.0f ms; closing delay mean %+.0f ms sd %.0f ms (%zu transitions)\n",
      r.duty(), r.dutyIdeal(), 1e3 * meanOf(open_err), 1e3 * stddevOf(open_err), 1e3 * meanOf(close_err),
      1e3 * stddevOf(close_err), ideal.size());
  ASSERT_GE(ideal.size(), test::quick() ? 4u : 8u);
  EXPECT_LE(actual.size(), ideal.size() + 1);
  for (double e : err) EXPECT_LT(std::fabs(e), 0.1);  // AAPM TG-142: gate timing within 100 ms
  EXPECT_NEAR(r.duty(), r.dutyIdeal(), 0.05);
}

// The threaded engine closes the gate when frames stop (stall, unplug) and streams every
// decision on loopback TCP.
// Issue 17 §4 end to end on the simulated patient: gating on, the camera unplugged for 5 s
// while the patient switches to breathing 4x shallower (8 -> 2 mm at the abdomen), then
// replugged: the beam is back (settled, gating) within 10 s of the first new frame.
TEST(EngineGating, ReplugAfterShallowerBreathingSettlesWithinTenSeconds) {
  SimulatedPatientConfig sc;
  sc.realtime = true;
  sc.breathing.irregular = false;
  sc.breathing.period_s = 3.0;
  sc.breathing.amplitude_change_s = 13.0;  // while unplugged
  sc.breathing.amplitude_scale_after = 0.25;
  SimulatedPatientCamera cam(sc);
  Engine engine;
  engine.setGating({{"abdomen", GateConfig::window(GateMode::Amplitude, 0, 1000)}});  // open once settled
  ASSERT_TRUE(engine.start(&cam));
  {
    const auto w = test::waitForBeamOn(engine, 60);
    ASSERT_TRUE(w.ok) << w.why;
  }
  // Gating before the unplug (a condition, not an instant: under ASan a dropped frame holds the
  // beam for a frame now and then).
  {
    const auto w = test::waitForResult(
        engine, [](const EngineResult& r) { return r.t_s >= 11.0 && r.beam.on; }, 30);
    ASSERT_TRUE(w.ok) << w.why;
  }
  cam.setUnplugged(true);
  ASSERT_TRUE(test::waitFor(
      [&] {
        auto r = engine.latest();
        return r && r->frameless && r->beam.reason == GateReason::SourceLost;
      },
      10));
  ASSERT_TRUE(test::waitFor([&] { return engine.status().source.state == SourceState::Lost; }, 10));
  std::this_thread::sleep_for(std::chrono::seconds(5));  // the outage itself (sim time goes on)
  cam.setUnplugged(false);
  ASSERT_TRUE(test::waitFor(
      [&] {
        auto r = engine.latest();
        return r && !r->frameless && r->t_s > 15.0;
      },
      10));
  const double t_back = engine.latest()->t_s;
  {
    const auto w = test::waitForBeamOn(engine, 30);
    ASSERT_TRUE(w.ok) << w.why;
  }
  auto on = engine.latest();
  const RoiGating* g = on->gatingFor("abdomen");
  ASSERT_NE(g, nullptr);
  std::printf("  replugged at %.1f s (sim time): beam on again after %.1f s, abdomen amplitude %.2f mm\n", t_back,
              on->t_s - t_back, g->analysis.amplitude_mm);
  EXPECT_LE(on->t_s - t_back, 10.0);
  engine.stop();
}

// Issue 16 §1-2: every injected fault closes the gate with its reason: the stall, unplug and
// burst within the stall timeout of the last frame (80 ms at 25 fps; max(2.5 periods, 60 ms) =
// 100 ms is the target), the others in the frame that shows them.
TEST(EngineGating, InjectedFaultsHoldTheBeamWithTheirReason) {
  SimulatedPatientConfig sc;
  sc.realtime = true;
  sc.fps = 25;
  sc.breathing.irregular = false;
  sc.breathing.period_s = 2.5;
  SimulatedPatientCamera cam(sc);
  auto spec = [](const char* text) {
    FaultSpec f;
    std::string why;
    EXPECT_TRUE(parseFaultSpec(text, &f, &why)) << why;
    return f;
  };
  // In the sanitizer builds the simulator runs at a few fps on a loaded machine (ASan 8 fps beside
  // core_tests, TSan 2-6): the same faults, longer and further apart, so that each spans several
  // frames, and no bounds in ms. The CI run of stop 25 (ASan, 0.3 s of NaN = 2 frames there): both
  // NaN frames came with a load-caused drop, so the gate held for "frame-dropped" (its reason of
  // higher priority) and never showed the NaN's own. The hold times are the plain build's, and
  // make bench's (bench_faults, p99 per kind).
  const bool timed = test::timingChecks() && !test::quick();
  FaultInjectingSource src(
      cam, timed ? std::vector<FaultSpec>{spec("stall@8:0.4"), spec("nan@9.5:0.3"), spec("drop@11:3"),
                                          spec("clock-jump@12.5:1.5"), spec("clock-jump@14:-3"), spec("burst@15.5:6"),
                                          spec("unplug@17:0.6")}
                 : std::vector<FaultSpec>{spec("stall@8:2"), spec("nan@12:1.5"), spec("drop@16:3"),
                                          spec("clock-jump@20:1.5"), spec("clock-jump@24:-3"), spec("burst@28:4"),
                                          spec("unplug@34:3")});
  Engine engine;
  engine.setGating({{"abdomen", GateConfig::window(GateMode::Amplitude, 0, 1000)}});
  auto probe = std::make_shared<FaultHoldProbe>();
  engine.addGateOutput(probe);
  ASSERT_TRUE(engine.start(&src));
  ASSERT_TRUE(test::waitFor(
      [&] { return src.events().size() == 7 && engine.status().source.state == SourceState::Streaming; }, 90));
  std::this_thread::sleep_for(std::chrono::milliseconds(timed ? 1500 : 6000));
  const double timeout_ms = engine.status().stall_timeout_ms;
  engine.stop();
  // 2 measured intervals: 80 ms when the simulator keeps its 25 fps (alone: 79-81 ms; make bench
  // has the figures); on a loaded machine under ASan it renders slower and the timeout follows.
  EXPECT_GE(timeout_ms, StallWatch::kFloorS * 1e3 - 1e-9);
  const auto results = probe->results(src.events());
  ASSERT_EQ(results.size(), 7u);
  for (const auto& r : results) {
    const FaultKind k = r.event.spec.kind;
    SCOPED_TRACE(toString(k));
    EXPECT_TRUE(r.held);
    const bool waits = k == FaultKind::Stall || k == FaultKind::Unplug || k == FaultKind::Burst;
    // Within the stall timeout of the last frame, or within about one frame period (half the
    // timeout) of the frame showing it; 40 ms above each for the scheduling of a loaded test
    // machine (make bench: p99).
    const double interval_ms = timeout_ms / 2;
    if (timed) {
      EXPECT_LT(r.hold_ms, (waits ? timeout_ms : interval_ms) + 40);
    }
    std::printf("  %-10s -> %s after %.1f ms\n", toString(k), toString(r.reason), r.hold_ms);
  }
  EXPECT_EQ(results[0].reason, GateReason::SourceStalled);
  EXPECT_EQ(results[2].reason, GateReason::FrameDropped);
  EXPECT_EQ(results[3].reason, GateReason::ClockJump);
  EXPECT_EQ(results[4].reason, GateReason::ClockJump);
  EXPECT_EQ(results[6].reason, GateReason::SourceLost);
  // Bad specifications are refused with the reason.
  FaultSpec f;
  std::string why;
  EXPECT_FALSE(parseFaultSpec("stall", &f, &why));
  EXPECT_FALSE(parseFaultSpec("melt@3", &f, &why));
  EXPECT_FALSE(parseFaultSpec("drop@3:2.5", &f, &why));
  EXPECT_NE(why.find("whole number"), std::string::npos) << why;
  EXPECT_FALSE(parseFaultSpec("stall@-1", &f, &why));
  EXPECT_FALSE(parseFaultSpec("clock-jump@1:0", &f, &why));
  EXPECT_TRUE(parseFaultSpec("burst@2", &f, &why));
  EXPECT_EQ(f.amount, 6);
}

TEST(EngineGating, StallAndLossCloseTheBeamAndTheStreamSaysSo) {
  SimulatedPatientConfig sc;
  sc.realtime = true;
  sc.breathing.irregular = false;
  sc.breathing.period_s = 2.5;
  SimulatedPatientCamera cam(sc);
  Engine engine;
  GateConfig g = GateConfig::window(GateMode::Amplitude, 0, 1000);  // any height: open once settled
  engine.setGating({{"abdomen", g}});
  auto stream = std::make_shared<TcpGateStream>(0);
  engine.addGateOutput(stream);
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(stream->port()));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_TRUE(test::waitFor([&] { return stream->clients() == 1; }, 5));
  ASSERT_TRUE(engine.start(&cam));
  ResultPtr on;
  {
    const auto w = test::waitForResult(
        engine,
        [&](const EngineResult& r) {
          if (!r.beam.on) return false;
          on = engine.latest();  // (this result or a newer one: checked below)
          return on && on->beam.on;
        },
        60);
    ASSERT_TRUE(w.ok) << w.why;
  }
  EXPECT_EQ(on->beam.reason, GateReason::Open);
  EXPECT_TRUE(std::isfinite(on->gate_latency_ms));
  const double timeout_s = engine.status().stall_timeout_ms / 1e3;  // 80 ms at 25 fps
  cam.setUnplugged(true);
  const double t_unplug = steadyNowS();
  ASSERT_TRUE(test::waitFor(
      [&] {
        auto r = engine.latest();
        return r && !r->beam.on;
      },
      5));
  const double closed_after = steadyNowS() - t_unplug;
  const GateReason first_off = engine.latest()->beam.reason;
  // The beam closes on the engine's frameless stall decision, or on a frame still queued when the
  // source went Lost. On a loaded machine (a sanitizer build on CI: a few fps) a frame the load
  // dropped just before the unplug can close it first, for frame-dropped; the stall or the loss
  // must follow with the beam still off, and the frameless decisions keep coming.
  {
    const auto w = test::waitForResult(
        engine,
        [](const EngineResult& r) {
          return !r.beam.on && (r.beam.reason == GateReason::SourceStalled || r.beam.reason == GateReason::SourceLost);
        },
        5);
    ASSERT_TRUE(w.ok) << "first closed for " << toString(first_off) << "; " << w.why;
  }
  std::printf("  unplugged: beam off after %.0f ms (%s)\n", 1e3 * closed_after, toString(first_off));
  // The stall timeout follows the frame interval (80 ms at 25 fps; it was a fixed 250 ms).
  if (test::timingChecks()) {
    EXPECT_LT(closed_after, 1.5 * timeout_s + 0.080);  // timeout + the last frame's period + margin
  }
  ASSERT_TRUE(test::waitFor(
      [&] {
        auto r = engine.latest();
        return r->frameless && r->beam.reason == GateReason::SourceLost;
      },
      5));
  // The frameless decisions keep the stream going (10 per second) while the camera is lost.
  ASSERT_TRUE(test::waitFor([&] { return stream->linesSent() > 50; }, 20));
  engine.stop();
  // The stream: a header, then lines "t,roi,value,phase,gate,reason" with open and closed.
  std::string text;
  char buf[4096];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 200) <= 0) break;
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n <= 0) break;
    text.append(buf, n);
  }
  ::close(fd);
  EXPECT_EQ(text.rfind(gateLineHeader(), 0), 0u);
  EXPECT_NE(text.find(",abdomen,"), std::string::npos);
  EXPECT_NE(text.find(",1,open\n"), std::string::npos);
  EXPECT_NE(text.find(",0,source-lost\n"), std::string::npos);
  if (test::timingChecks()) {  // (at TSan's few fps the analysis may settle while frames count as dropped)
    EXPECT_NE(text.find(",0,not-settled\n"), std::string::npos);
  }
  EXPECT_GT(stream->linesSent(), 50u);
}

}  // namespace
}  // namespace tofgate
