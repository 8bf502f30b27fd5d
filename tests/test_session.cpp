// The workstation's Qt-free registration session (issue 13 §1): picking history, capture,
// markers by origin, the breathing-phase check, readiness and the job's inputs - no QApplication.
#include <gtest/gtest.h>

#include "tofgate/gating/gate_json.h"
#include "tofgate/session/gating_session.h"
#include "tofgate/session/registration_session.h"
#include "tofgate/session/workstation_status.h"

namespace tofgate {
namespace {

/// A w x h frame at z = 1 m, every pixel valid, x = column mm, y = row mm.
std::shared_ptr<Frame> flatFrame(int w, int h) {
  auto f = std::make_shared<Frame>(w, h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) f->at(c, r) = Point3f{1e-3f * c, 1e-3f * r, 1.0f};
  return f;
}

/// A result at t_s with one ROI "abdomen" at height_mm, its analysis between 10 and 20 mm.
std::shared_ptr<EngineResult> breathingResult(double t_s, double height_mm, double amplitude_mm = 10) {
  auto r = std::make_shared<EngineResult>();
  r->t_s = t_s;
  r->frame = flatFrame(8, 6);
  r->patient_mask = std::make_shared<std::vector<std::uint8_t>>(48, 1);
  RoiSample s;
  s.name = "abdomen";
  s.m.valid = true;
  s.m.height_mm = height_mm;
  r->samples.push_back(s);
  RoiGating g;
  g.roi = "abdomen";
  g.analysis.amplitude_mm = amplitude_mm;
  g.analysis.end_exhale_mm = 10;
  g.analysis.end_inhale_mm = 10 + amplitude_mm;
  r->gating.push_back(g);
  return r;
}

TEST(Session, NearestValidPixelWithinTheRadius) {
  auto f = flatFrame(10, 10);
  f->at(4, 4) = Point3f{};  // the marker's own pixel invalid
  const Point3f* p = f->nearestValid(4.6, 4.2, 3);
  ASSERT_NE(p, nullptr);
  // The four 4-neighbours are at distance 1; the first in row-major order is (4, 3).
  EXPECT_FLOAT_EQ(p->x, 4e-3f);
  EXPECT_FLOAT_EQ(p->y, 3e-3f);
  // Nothing valid within the radius: none.
  for (int r = 0; r < 10; ++r)
    for (int c = 0; c < 10; ++c)
      if (std::abs(c - 4) <= 2 && std::abs(r - 4) <= 2) f->at(c, r) = Point3f{};
  EXPECT_EQ(f->nearestValid(4, 4, 2), nullptr);
  ASSERT_NE(f->nearestValid(4, 4, 3), nullptr);
  EXPECT_EQ(f->nearestValid(NAN, 4, 3), nullptr);
  EXPECT_EQ(f->nearestValid(-20, 4, 3), nullptr);  // outside the image
  ASSERT_NE(f->nearestValid(-2, 0, 3), nullptr);   // near the edge: the pixels inside count
  EXPECT_FLOAT_EQ(f->nearestValid(-2, 0, 3)->x, 0.0f);
}

TEST(Session, PixelNearestAPickedPoint) {
  auto f = flatFrame(10, 8);  // pixel (c, r) at (c mm, r mm, 1 m)
  const auto px = pixelNearestPoint(*f, Eigen::Vector3d(3.2e-3, 5.9e-3, 1.001), 0.02);
  ASSERT_TRUE(px);
  EXPECT_EQ(*px, Eigen::Vector2d(3.5, 6.5));
  EXPECT_FALSE(pixelNearestPoint(*f, Eigen::Vector3d(0, 0, 1.05), 0.02));  // 5 cm off the surface
  f->at(3, 6) = Point3f{};
  EXPECT_NE(*pixelNearestPoint(*f, Eigen::Vector3d(3.2e-3, 5.9e-3, 1.001), 0.02), Eigen::Vector2d(3.5, 6.5));
  EXPECT_FALSE(pixelNearestPoint(Frame{}, Eigen::Vector3d(0, 0, 1), 0.02));
}

TEST(Session, BreathPhaseFollowsTheGatedRoiElseTheLargestBreath) {
  auto r = breathingResult(3.0, 12.0);  // abdomen: 20 % of its breath
  RoiSample t;
  t.name = "thorax";
  t.m.valid = true;
  t.m.height_mm = 19.0;
  r->samples.push_back(t);
  RoiGating tg;
  tg.roi = "thorax";
  tg.analysis.amplitude_mm = 4;  // breathes less than the abdomen
  tg.analysis.end_exhale_mm = 15;
  tg.analysis.end_inhale_mm = 19;
  r->gating.push_back(tg);
  BreathPhase ph = breathPhaseOf(*r);
  EXPECT_EQ(ph.channel, "abdomen");
  EXPECT_NEAR(ph.fraction, 0.2, 1e-12);
  // The thorax drives the beam: its phase decides (100 %).
  r->beam.roi = "thorax";
  r->gating[1].gated = true;
  ph = breathPhaseOf(*r);
  EXPECT_EQ(ph.channel, "thorax");
  EXPECT_NEAR(ph.fraction, 1.0, 1e-12);
  // A breath of 0.5 mm or less has no phase.
  EXPECT_FALSE(breathPhaseOf(*breathingResult(3.0, 10.2, 0.4)).known());
  EXPECT_FALSE(breathPhaseOf(EngineResult{}).known());
}

TEST(Session, PhaseProblemAsksOnlyOutsideItsEndOfBreath) {
  const auto exhale = breathingResult(12.345, 11.0);  // 10 %
  EXPECT_EQ(RegistrationSession::phaseProblem(*exhale, false), "");
  const std::string q = RegistrationSession::phaseProblem(*exhale, true);
  EXPECT_EQ(q,
            "At t = 12.35 s abdomen is at 10 % of its breath (0 % end-exhale, 100 % end-inhale): not an "
            "end-inhale. Use this frame as the target anyway?");
  EXPECT_EQ(RegistrationSession::phaseProblem(*breathingResult(1, 17.0), true), "");   // 70 %
  EXPECT_NE(RegistrationSession::phaseProblem(*breathingResult(1, 13.5), false), "");  // 35 %
  const std::string unknown = RegistrationSession::phaseProblem(*breathingResult(2, 10.1, 0.3), false);
  EXPECT_NE(unknown.find("is not known"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("as the source anyway?"), std::string::npos) << unknown;
}

TEST(Session, CaptureKeepsPatientPointsAndMarkersByOrigin) {
  auto r = breathingResult(5.0, 11.0);
  auto mask = std::make_shared<std::vector<std::uint8_t>>(48, 0);
  for (int i = 0; i < 20; ++i) (*mask)[i] = 1;
  r->patient_mask = mask;
  // Tracker: tool 0 valid at (100, 0, 0) mm, tool 1 lost, tool 2 valid; calibration +1 m in z.
  r->has_tracker = true;
  r->markers.resize(3);
  r->markers[0].valid = true;
  r->markers[0].p_tracker_mm = Eigen::Vector3d(100, 0, 0);
  r->markers[2].valid = true;
  r->markers[2].p_tracker_mm = Eigen::Vector3d(0, 50, 0);
  TrackerCalibration cal;
  cal.camera_from_tracker = Eigen::Translation3d(0, 0, 1) * Eigen::Isometry3d::Identity();
  const std::vector<Eigen::Vector2d> operator_px{{2.2, 1.7}, {-40, -40}};  // the second is off the image
  const std::vector<Marker> ms = markersOfResult(*r, {Marker{7, Eigen::Vector3d(0.1, 0.2, 0.3)}}, cal, operator_px);
  ASSERT_EQ(ms.size(), 4u);
  EXPECT_EQ(ms[0].id, 7);
  EXPECT_EQ(ms[1].id, kTrackerMarkerId0);
  EXPECT_TRUE(ms[1].p.isApprox(Eigen::Vector3d(0.1, 0, 1)));
  EXPECT_EQ(ms[2].id, kTrackerMarkerId0 + 2);  // the same tool keeps its id
  EXPECT_TRUE(ms[2].p.isApprox(Eigen::Vector3d(0, 0.05, 1)));
  EXPECT_EQ(ms[3].id, kOperatorMarkerId0);
  EXPECT_TRUE(ms[3].p.isApprox(Eigen::Vector3d(2e-3, 1e-3, 1), 1e-6));
  // Without the calibration the tracker's markers have no camera position: left out.
  EXPECT_EQ(markersOfResult(*r, {}, std::nullopt, {}).size(), 0u);

  RegistrationSession s;
  EXPECT_EQ(RegistrationSession::cannotCapture(r), "");
  EXPECT_EQ(s.capture(*r, false, ms), "t = 5.00 s, 20 patient points, 4 markers");
  EXPECT_TRUE(s.have(false));
  EXPECT_FALSE(s.have(true));
  EXPECT_EQ(s.frame(false).validCount(), 20u);
  EXPECT_EQ(s.markers(false).size(), 4u);
  EXPECT_DOUBLE_EQ(s.capturedAtS(false), 5.0);
  EXPECT_EQ(r->frame->validCount(), 48u);  // the result itself is not touched
  s.clear();
  EXPECT_FALSE(s.have(false));
  EXPECT_EQ(s.frame(false).size(), 0u);

  auto stalled = std::make_shared<EngineResult>(*r);
  stalled->frameless = true;
  EXPECT_NE(RegistrationSession::cannotCapture(stalled).find("stalled"), std::string::npos);
  EXPECT_NE(RegistrationSession::cannotCapture(nullptr), "");
  auto no_patient = std::make_shared<EngineResult>(*r);
  no_patient->patient_mask.reset();
  EXPECT_NE(RegistrationSession::cannotCapture(no_patient), "");
}

TEST(Session, ReadinessAndJobInputsPairMarkersById) {
  RegistrationSession s;
  EXPECT_NE(s.blocker(Correspondence::Euclidean, false).find("Capture or pick"), std::string::npos);
  auto r = breathingResult(1.0, 11.0);
  auto mk = [](std::initializer_list<int> ids) {
    std::vector<Marker> v;
    for (int id : ids) v.push_back(Marker{id, Eigen::Vector3d(id, 0, 0)});
    return v;
  };
  s.capture(*r, false, mk({1, 2, 3, 9}));
  s.capture(*r, true, mk({3, 1, 4}));
  EXPECT_EQ(s.blocker(Correspondence::Euclidean, false), "");
  EXPECT_EQ(s.blocker(Correspondence::Euclidean, true), "A background job is running");
  const std::string few = s.blocker(Correspondence::DynamicMarkers, false);
  EXPECT_NE(few.find("(2 shared)"), std::string::npos) << few;
  EXPECT_NE(s.blocker(Correspondence::Auto, false), "");
  RegistrationSession::JobInputs e = s.jobInputs(Correspondence::Euclidean);
  EXPECT_EQ(e.params.beta, 0.0);
  EXPECT_TRUE(e.source_markers.empty());
  EXPECT_EQ(e.source.validCount(), 48u);
  s.capture(*r, true, mk({3, 1, 2}));
  EXPECT_EQ(s.blocker(Correspondence::DynamicMarkers, false), "");
  RegistrationSession::JobInputs d = s.jobInputs(Correspondence::DynamicMarkers);
  EXPECT_EQ(d.params.correspondence, Correspondence::DynamicMarkers);
  EXPECT_GT(d.params.beta, 0.0);
  ASSERT_EQ(d.source_markers.size(), 3u);
  ASSERT_EQ(d.target_markers.size(), 3u);
  for (size_t i = 0; i < 3; ++i) EXPECT_EQ(d.source_markers[i].id, d.target_markers[i].id);
  EXPECT_EQ(d.source_markers[0].id, 1);  // the source's order
}

TEST(Session, PickHistoryKeepsTheWindowAndStandsStillWhilePicking) {
  PickHistory h;
  const double window_s = 5;
  for (int i = 0; i <= 200; ++i) h.keep(breathingResult(0.05 * i, 11), window_s);  // 20 fps, 10 s
  EXPECT_DOUBLE_EQ(h.stepS(), 0.1);                                                // small frames
  EXPECT_NEAR(h.lastS(), 10.0, 1e-9);
  EXPECT_GE(h.firstS(), 10.0 - 2 * window_s - 1.0 - 1e-9);
  EXPECT_NEAR(h.firstS(), 0.0, 1e-9);  // 11 s kept: everything so far
  for (int i = 201; i <= 400; ++i) h.keep(breathingResult(0.05 * i, 11), window_s);
  EXPECT_NEAR(h.firstS(), 20.0 - 11.0, 0.051);  // older than two windows + 1 s dropped
  EXPECT_NEAR(h.size(), 111, 1);                // one every 0.1 s
  ASSERT_NE(h.nearest(15.03), nullptr);
  EXPECT_NEAR(h.nearest(15.03)->t_s, 15.0, 1e-9);
  EXPECT_EQ(h.nearest(3.0), nullptr);   // dropped long ago
  EXPECT_EQ(h.nearest(20.4), nullptr);  // beyond 0.25 s of the newest
  // Frozen: nothing is kept or dropped.
  h.setFrozen(true);
  const size_t n = h.size();
  const double first = h.firstS();
  for (int i = 401; i <= 600; ++i) h.keep(breathingResult(0.05 * i, 11), window_s);
  EXPECT_EQ(h.size(), n);
  EXPECT_DOUBLE_EQ(h.firstS(), first);
  h.setFrozen(false);
  // Frameless results (stalls) are not kept; an earlier time (a seek back) starts over.
  auto stalled = breathingResult(40, 11);
  stalled->frameless = true;
  h.keep(stalled, window_s);
  EXPECT_NEAR(h.lastS(), 20.0, 1e-9);
  h.keep(breathingResult(2.0, 11), window_s);
  EXPECT_EQ(h.size(), 1u);
  EXPECT_DOUBLE_EQ(h.firstS(), 2.0);
  // Large frames: kept sparser so that two windows stay near 256 MB.
  PickHistory big;
  auto r = std::make_shared<EngineResult>();
  r->frame = std::make_shared<Frame>(1000, 1000);  // 17 MB a frame
  big.keep(r, window_s);
  EXPECT_NEAR(big.stepS(), 10 * 17.0 / 256.0, 1e-9);
}

TEST(Session, GatingStartsFromTheDefaultAndListsStillGatedMarkers) {
  GatingSession first;
  EXPECT_EQ(first.settings().size(), defaultGateSettings().size());
  EXPECT_EQ(first.config("abdomen").mode, GateMode::AmplitudePercent);
  EXPECT_EQ(first.config("nowhere").mode, GateMode::Off);
  EXPECT_EQ(first.channels(), (std::vector<std::string>{"abdomen", "thorax"}));
  // A marker channel gated in the last session is listed; one switched off is not.
  GatingSession saved({{"m1_ap", GateConfig::window(GateMode::Amplitude, 1, 2)}, {"m2_ap", GateConfig{}}});
  EXPECT_EQ(saved.channels(), (std::vector<std::string>{"abdomen", "thorax", "m1_ap"}));
  EXPECT_TRUE(isMarkerChannel("m1_ap"));
  EXPECT_FALSE(isMarkerChannel("_ap"));
  EXPECT_FALSE(isMarkerChannel("abdomen"));
}

TEST(Session, GatingChannelsFollowRoisAndTheTracker) {
  GatingSession g;
  EXPECT_FALSE(g.setRoiNames({}));  // automatic: unchanged
  EXPECT_TRUE(g.setRoiNames({"sternum"}));
  EXPECT_EQ(g.channels(), (std::vector<std::string>{"sternum"}));
  EngineResult r;
  r.has_tracker = true;
  r.markers.resize(2);
  r.markers[0].tool = "m1";
  r.markers[0].has_channels = true;
  r.markers[1].tool = "m2";  // no calibration yet: no AP to gate on
  EXPECT_TRUE(g.noteChannels(r));
  EXPECT_FALSE(g.noteChannels(r));
  EXPECT_EQ(g.channels(), (std::vector<std::string>{"sternum", "m1_ap"}));
  EXPECT_FALSE(g.set("m1_ap", GateConfig::window(GateMode::Amplitude, -1, 1)));  // listed already
  EXPECT_TRUE(g.set("xiphoid", GateConfig{}));                                   // a new ROI joins
  r.markers[1].has_channels = true;
  EXPECT_TRUE(g.noteChannels(r));
  // The tracker goes: m2 leaves, m1 stays while gated.
  r.has_tracker = false;
  EXPECT_TRUE(g.noteChannels(r));
  EXPECT_EQ(g.channels(), (std::vector<std::string>{"sternum", "xiphoid", "m1_ap"}));
  g.set("m1_ap", GateConfig{});
  EXPECT_TRUE(g.noteChannels(r));
  EXPECT_EQ(g.channels(), (std::vector<std::string>{"sternum", "xiphoid"}));
}

TEST(Session, EachGateModeKeepsItsOwnLimits) {
  GatingSession g;
  const auto r = breathingResult(30, 12.0, 10);  // abdomen: end-exhale 10, end-inhale 20 mm
  // First windows in each mode's own units, from the breathing.
  EXPECT_EQ(g.limitsFor("abdomen", GateMode::Amplitude, r.get()), std::make_pair(9.5, 13.0));
  EXPECT_EQ(g.limitsFor("abdomen", GateMode::BreathHold, r.get()), std::make_pair(12.0, 2.0));
  EXPECT_EQ(g.limitsFor("abdomen", GateMode::AmplitudeBaseline, r.get()), std::make_pair(-0.5, 3.0));
  EXPECT_EQ(g.limitsFor("abdomen", GateMode::Phase, nullptr), std::make_pair(0.0, 1.26));
  EXPECT_EQ(g.limitsFor("thorax", GateMode::Amplitude, nullptr), std::make_pair(0.0, 0.0));
  // The applied window for the applied mode; what was typed for a mode, over both.
  EXPECT_EQ(g.limitsFor("abdomen", GateMode::AmplitudePercent, r.get()),
            std::make_pair(g.config("abdomen").low, g.config("abdomen").high));
  g.rememberTyped("abdomen", GateMode::Amplitude, 11, 14);
  EXPECT_EQ(g.limitsFor("abdomen", GateMode::Amplitude, r.get()), std::make_pair(11.0, 14.0));
  EXPECT_EQ(g.limitsFor("thorax", GateMode::Amplitude, r.get()), std::make_pair(0.0, 0.0));  // per channel
}

TEST(Session, GatingRefusesWindowsTheSignalCannotReach) {
  const auto r = breathingResult(30, 12.0, 10);
  EXPECT_EQ(GatingSession::refusal("abdomen", GateConfig::window(GateMode::Amplitude, 9.5, 13), r.get()), "");
  // In mm while the signal is at 10-20 mm: 0-30 "mm" is fine (reaches 10), 160-170 is not.
  EXPECT_EQ(GatingSession::refusal("abdomen", GateConfig::window(GateMode::Amplitude, 0, 30), r.get()), "");
  const std::string far = GatingSession::refusal("abdomen", GateConfig::window(GateMode::Amplitude, 160, 170), r.get());
  EXPECT_EQ(far, "the window 160.0 .. 170.0 mm is out of reach of abdomen's signal (10.0 .. 20.0 mm lately)");
  EXPECT_EQ(GatingSession::refusal("abdomen", GateConfig::window(GateMode::Amplitude, 160, 170), nullptr), "");
  EXPECT_EQ(GatingSession::refusal("abdomen", GateConfig::window(GateMode::AmplitudePercent, 30, 30), r.get()),
            "the window's high (30) must be above its low (30)");
  EXPECT_NE(GatingSession::refusal("abdomen", GateConfig::window(GateMode::BreathHold, 12, 0), r.get()), "");
  EXPECT_NE(GatingSession::refusal("abdomen", GateConfig::window(GateMode::BreathHold, 40, 2), r.get()), "");
  EXPECT_EQ(GatingSession::refusal("abdomen", GateConfig::window(GateMode::Phase, 0, 1.26), r.get()), "");
}

TEST(Session, GatingEditedAndWindowText) {
  GatingSession g;
  GateConfig shown = g.config("abdomen");
  EXPECT_FALSE(g.edited("abdomen", shown, 0.005));
  shown.high += 0.004;  // within the controls' rounding
  EXPECT_FALSE(g.edited("abdomen", shown, 0.005));
  shown.high += 0.01;
  EXPECT_TRUE(g.edited("abdomen", shown, 0.005));
  shown = g.config("abdomen");
  shown.max_hold_s += 5;  // only breath-hold has a timer
  EXPECT_FALSE(g.edited("abdomen", shown, 0.005));
  shown.mode = GateMode::Off;
  EXPECT_TRUE(g.edited("abdomen", shown, 0.005));
  EXPECT_FALSE(g.edited("thorax", GateConfig::window(GateMode::Off, 5, 6), 0.005));  // off: limits do not count
  EXPECT_EQ(gateWindowText(GateConfig::window(GateMode::Amplitude, 9.5, 13)), "9.5-13.0 mm");
  EXPECT_EQ(gateWindowText(GateConfig::window(GateMode::AmplitudePercent, 0, 30)), "0-30 %");
  EXPECT_EQ(gateWindowText(GateConfig::window(GateMode::AmplitudeBaseline, -0.5, 3)),
            "-0.5 .. +3.0 mm from end-exhale");
  EXPECT_EQ(gateWindowText(GateConfig::window(GateMode::Phase, 0, 1.26)), "0.00-1.26 rad");
  EXPECT_EQ(gateWindowText(GateConfig::window(GateMode::BreathHold, 170, 2)), "level 170.0 \u00b1 2.0 mm");
  EXPECT_EQ(gateWindowText(GateConfig{}), "");
}

TEST(Session, BannerSaysTheMostImportantStateFirst) {
  SourceStatus src;
  src.state = SourceState::Streaming;
  EngineResult tracking;
  tracking.state = PipelineState::Tracking;
  EXPECT_EQ(sourceBanner(false, true, false, src, 0, &tracking).text, "NO SOURCE");
  EXPECT_EQ(sourceBanner(true, false, false, src, 0, &tracking).text, "NO SOURCE");
  EXPECT_EQ(sourceBanner(true, true, true, src, 5, &tracking).text, "PLAYBACK PAUSED");  // paused: no frames, not lost
  EXPECT_EQ(sourceBanner(true, true, false, src, 0.5, &tracking).text, "TRACKING");
  EXPECT_EQ(sourceBanner(true, true, false, src, 0.5, &tracking).color, "#2e7d32");
  // Streaming without a new frame for over a second is lost, whatever the source says.
  const SourceBanner lost = sourceBanner(true, true, false, src, 1.26, &tracking);
  EXPECT_EQ(lost.text, "SOURCE LOST - no frames for 1.3 s");
  EXPECT_EQ(lost.color, "#c62828");
  src.state = SourceState::Lost;
  EXPECT_EQ(sourceBanner(true, true, false, src, 0.1, &tracking).text, "SOURCE LOST - no frames for 0.1 s");
  src.state = SourceState::Finished;
  EXPECT_EQ(sourceBanner(true, true, false, src, 9, &tracking).text, "END OF RECORDING");
  src.state = SourceState::Error;
  src.message = "USB transfer failed";
  EXPECT_EQ(sourceBanner(true, true, false, src, 0, &tracking).text, "SOURCE ERROR: USB transfer failed");
  src.state = SourceState::Streaming;
  EngineResult settling;
  settling.state = PipelineState::NoData;
  settling.state_message = "frame has 12 valid pixels";
  EXPECT_EQ(sourceBanner(true, true, false, src, 0, &settling).text, "SETTLING - frame has 12 valid pixels");
  EXPECT_EQ(sourceBanner(true, true, false, src, 0, nullptr).text, "TRACKING");
}

// Issue 30 §1: a recording's every state says PLAYBACK with its name and date, in the playback
// colour (errors stay red); the title and the beam detail say so too.
TEST(Session, PlaybackNeverPassesForALivePatient) {
  SourceStatus src;
  src.state = SourceState::Streaming;
  EngineResult tracking;
  tracking.state = PipelineState::Tracking;
  const PlaybackInfo p{"session_0412", "2026-12-24 14:03"};
  SourceBanner b = sourceBanner(true, true, false, src, 0.2, &tracking, &p);
  EXPECT_EQ(b.text, "PLAYBACK - TRACKING - session_0412, recorded 2026-12-24 14:03");
  EXPECT_EQ(b.color, kPlaybackColor);
  EXPECT_EQ(sourceBanner(true, true, true, src, 5, &tracking, &p).text,
            "PLAYBACK PAUSED - session_0412, recorded 2026-12-24 14:03");
  src.state = SourceState::Finished;
  EXPECT_EQ(sourceBanner(true, true, false, src, 9, &tracking, &p).text,
            "PLAYBACK - END OF RECORDING - session_0412, recorded 2026-12-24 14:03");
  src.state = SourceState::Error;
  src.message = "frame_000007.png is truncated";
  b = sourceBanner(true, true, false, src, 0, &tracking, &p);
  EXPECT_EQ(b.text, "PLAYBACK - SOURCE ERROR: frame_000007.png is truncated - session_0412, recorded 2026-12-24 14:03");
  EXPECT_EQ(b.color, "#c62828");
  EXPECT_EQ(sourceBanner(false, true, false, src, 0, &tracking, &p).text, "NO SOURCE");
  const PlaybackInfo undated{"x", ""};
  src.state = SourceState::Streaming;
  EXPECT_EQ(sourceBanner(true, true, false, src, 0.2, &tracking, &undated).text, "PLAYBACK - TRACKING - x");
  for (const std::string& live : {"TRACKING", "NO SOURCE"}) EXPECT_NE(live.find("PLAYBACK"), 0u);
  EXPECT_EQ(workstationTitle(nullptr), "tofgate - respiratory surface monitoring");
  EXPECT_EQ(workstationTitle(&p),
            "tofgate - PLAYBACK of session_0412 (recorded 2026-12-24 14:03) - not a live patient");
  EXPECT_EQ(playbackBeamDetail("abdomen - amplitude-percent 0-30 %"),
            "PLAYBACK: the recording's beam decision, no beam is controlled - abdomen - amplitude-percent 0-30 %");
}

// Issue 30 §3: quitting asks only when it would end live gating or a recording, and says which.
TEST(Session, QuitQuestionNamesWhatQuittingEnds) {
  EngineStatus st;
  EngineResult r;
  EXPECT_EQ(quitQuestion(st, &r, true), "");  // nothing gated, nothing recorded
  RoiGating g;
  g.roi = "abdomen";
  g.gated = true;
  r.gating.push_back(g);
  r.beam.on = true;
  EXPECT_EQ(quitQuestion(st, &r, true), "Quit tofgate? This stops gating on abdomen (beam ON now).");
  EXPECT_EQ(quitQuestion(st, &r, false), "");  // a recording's gating controls no beam
  EXPECT_EQ(quitQuestion(st, nullptr, true), "");
  st.recording = true;
  st.recorded_frames = 101;
  st.recording_dir = "/data/rec1";
  r.beam.on = false;
  EXPECT_EQ(quitQuestion(st, &r, true),
            "Quit tofgate? This stops gating on abdomen (beam HOLD now) and the recording (101 frames in /data/rec1, "
            "closed intact).");
  EXPECT_EQ(quitQuestion(st, &r, false),
            "Quit tofgate? This stops the recording (101 frames in /data/rec1, closed intact).");
}

// Issue 30 §8: the tracker calibration in the operator's terms - no clock offset, its date and
// age, and a warning once it is older than a day.
TEST(Session, TrackerCalibrationTextSaysWhatAndHowOld) {
  EXPECT_EQ(trackerCalibrationText(nullptr, "", 0), "not calibrated");
  TrackerCalibration truth;
  truth.lag_s = -1234.5;
  EXPECT_EQ(trackerCalibrationText(&truth, "", 0), "the simulated tracker's exact calibration (no capture needed)");
  TrackerCalibration c;
  c.fre_mm = 0.421;
  c.tre_mm = 0.613;
  c.markers_used = 12;
  c.lag_s = -1234.5;
  EXPECT_EQ(trackerCalibrationText(&c, "", 0), "FRE 0.42 mm, TRE 0.61 mm, 12 markers");
  EXPECT_EQ(trackerCalibrationText(&c, "2026-12-24 14:03", 3 * 3600 + 100),
            "FRE 0.42 mm, TRE 0.61 mm, 12 markers, calibrated 2026-12-24 14:03 (3 h ago)");
  EXPECT_EQ(trackerCalibrationText(&c, "2026-12-20 09:00", 4.2 * 86400),
            "FRE 0.42 mm, TRE 0.61 mm, 12 markers, calibrated 2026-12-20 09:00 (4 days ago) - OLDER THAN A DAY: "
            "capture again");
  EXPECT_EQ(trackerCalibrationText(&c, "x", 86400 + 1).find("OLDER THAN A DAY") != std::string::npos, true);
  EXPECT_EQ(trackerCalibrationText(&c, "x", 86399).find("OLDER"), std::string::npos);
  EXPECT_EQ(ageText(59.9), "59 s");
  EXPECT_EQ(ageText(61), "1 min");
  EXPECT_EQ(ageText(7200), "2 h");
  EXPECT_EQ(ageText(47 * 3600), "47 h");
  EXPECT_EQ(ageText(3 * 86400), "3 days");
  EXPECT_EQ(ageText(NAN), "0 s");
}

TEST(Session, BeamDetailNamesEveryChannelThatDecides) {
  EngineResult r;
  EXPECT_EQ(beamDetail(r, {}), "");  // no channel decided
  r.beam.roi = "abdomen";
  RoiGating a;
  a.roi = "abdomen";
  a.gated = true;
  a.gate.duty_cycle = 0.347;
  a.analysis.baseline_alarm = true;
  a.analysis.baseline_drift_mm = 3.26;
  RoiGating m;
  m.roi = "m1_ap";
  m.gated = true;
  m.gate.open = false;
  RoiGating t;
  t.roi = "thorax";  // analysed, not gated
  r.gating = {a, m, t};
  const std::map<std::string, GateConfig> settings{{"abdomen", GateConfig::window(GateMode::AmplitudePercent, 0, 30)}};
  EXPECT_EQ(beamDetail(r, settings),
            "abdomen - amplitude-percent 0-30 % - duty 35 % - BASELINE DRIFT 3.3 mm - also gated: m1_ap (holding)");
  r.beam.roi = "xiphoid";  // no settings known for it
  EXPECT_EQ(beamDetail(r, settings).rfind("xiphoid - ", 0), 0u);
}

TEST(Session, RecordingIndicatorWarnsBeforeAFrameIsLost) {
  EngineStatus st;
  EXPECT_EQ(recordingIndicator(st, 0).text, "not recording");
  EXPECT_FALSE(recordingIndicator(st, 0).recording);
  st.recording = true;
  st.recorded_frames = 1234;
  st.fps_measured = 30;
  EXPECT_EQ(recordingIndicator(st, 125.7).text, "\u25cf REC 02:05  1234 frames");
  EXPECT_TRUE(recordingIndicator(st, 0).recording);
  // A second of frames at the measured rate queued: the disk is behind (before any loss).
  st.recording_queued_frames = 29;
  EXPECT_EQ(recordingIndicator(st, 1).text, "\u25cf REC 00:01  1234 frames");
  st.recording_queued_frames = 30;
  EXPECT_EQ(recordingIndicator(st, 1).text, "\u25cf REC 00:01  1234 frames, disk behind: 30 frames queued");
  EXPECT_EQ(diskBehindFrames(12.4), 12u);
  EXPECT_EQ(diskBehindFrames(0), 5u);  // no rate measured yet
  EXPECT_EQ(diskBehindFrames(NAN), 5u);
  st.recording_dropped_frames = 7;
  EXPECT_EQ(recordingIndicator(st, 61).text, "\u25cf REC 01:01  1234 frames, 7 LOST (disk too slow)");
  st.recording_error = "No space left on device";
  EXPECT_EQ(recordingIndicator(st, 61).text, "\u25a0 REC STOPPED - No space left on device (press Record to close it)");
  EXPECT_TRUE(recordingIndicator(st, 61).recording);
}

}  // namespace
}  // namespace tofgate
