// tofgate-cli's patient setup end to end (issue 33): simulate a displaced patient from the real
// structure set and plan, room-calibrate from the simulated chessboard, set up against the
// structure set, and the errors of bad input.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <map>
#include <sstream>

#include "cli_test_util.h"
#include "tofgate/setup/room_frame.h"
#include "tofgate/setup/setup_files.h"
#include "tofgate/signals_csv.h"

using namespace tofgate;
using namespace tofgate::clitest;
namespace fs = std::filesystem;

namespace {

const std::string kDicom = std::string(TOFGATE_TEST_DATA) + "/dicom";
const std::string kRtss = kDicom + "/rtss.dcm";
const std::string kPlan = kDicom + "/rtplan.dcm";

}  // namespace

TEST(CliSetup, SimulateRoomCalibrateAndSetUpAgainstTheRealStructureSet) {
  const std::string dir = test::freshDir("setup_e2e");
  const std::string rec = dir + "/patient", board = dir + "/board";
  // The patient displaced by lat,long,vert 12,-8,5 mm and pitch,roll,yaw 1,-2,1.5 degrees.
  Result s = cli("simulate " + rec + " --structure " + kRtss + " --plan " + kPlan +
                 " --shift-mm 12,-8,5 --rotate-deg 1,-2,1.5 --seconds 8 --fps 20 --seed 7");
  ASSERT_EQ(s.code, 0) << s.err;
  EXPECT_TRUE(fs::exists(rec + "/room.json"));
  EXPECT_TRUE(fs::exists(rec + "/setup_truth.json"));
  EXPECT_NEAR(s.last().at("translation_mm").at("lat").number(), 12, 1e-9);
  // The board seen by the same camera (same seed), and the room calibration from it.
  Result b = cli("simulate " + board + " --board --seconds 1 --fps 20 --seed 7");
  ASSERT_EQ(b.code, 0) << b.err;
  Result rc = cli("room-calibrate " + board + " --board 8x5 --square-mm 50 --origin-mm -175,-100,0 --out " + dir +
                  "/room.json");
  ASSERT_EQ(rc.code, 0) << rc.err;
  const setup::RoomCalibration truth_room = setup::readRoomJson(rec + "/room.json");
  const setup::RoomCalibration room = setup::readRoomJson(dir + "/room.json");
  const Eigen::Isometry3d dr = truth_room.camera_from_room_m.inverse() * room.camera_from_room_m;
  std::printf("room calibration from the board: isocentre %.3f mm, %.3f deg off, corner residual %.2f mm\n",
              1e3 * dr.translation().norm(), setup::rotationAngleDeg(dr), room.residual_mm);
  EXPECT_LT(1e3 * room.camera_from_room_m.inverse().translation().z(), 1600);
  EXPECT_LT(1e3 * (room.camera_from_room_m.inverse() * Eigen::Vector3d::Zero() -
                   truth_room.camera_from_room_m.inverse() * Eigen::Vector3d::Zero())
                      .norm(),
            0.8);
  EXPECT_LT(setup::rotationAngleDeg(dr), 0.15);

  // Setup against the structure set with the calibrated room.
  Result r = cli("setup " + rec + " --reference " + kRtss + " --plan " + kPlan + " --room " + dir +
                 "/room.json --frames 10 --out " + dir + "/setup.json");
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = r.last();
  for (const char* key :
       {"patient_from_reference_mm", "translation_mm", "rotation_deg", "couch_correction", "rms_mm", "overlap"})
    EXPECT_NE(j.find(key), nullptr) << key;
  const Eigen::Isometry3d T = setup::readSetupJson(dir + "/setup.json");
  const Eigen::Isometry3d truth = setup::readSetupJson(rec + "/setup_truth.json");
  const Eigen::Isometry3d E = T.inverse() * truth;
  std::printf("setup through the CLI: %.3f mm, %.3f deg from the truth; couch: %s\n", E.translation().norm(),
              setup::rotationAngleDeg(E), r.err.c_str());
  EXPECT_LE(E.translation().norm(), 1.0);  // includes the room calibration's own error
  EXPECT_LE(setup::rotationAngleDeg(E), 0.25);
  // The couch correction undoes the displacement: the patient lies 12 mm towards +X, so the
  // couch goes about 12 mm towards -X, and the therapist's text says so.
  EXPECT_NEAR(j.at("couch_correction").at("lat_mm").number(), setup::toPose6(truth.inverse()).lat_mm, 1.0);
  EXPECT_LT(j.at("couch_correction").at("lat_mm").number(), -10);
  EXPECT_NE(r.err.find("couch towards -X (observer's left facing the gantry)"), std::string::npos) << r.err;

  // With the true room: the registration alone, within the target.
  // Its live surface captured as the reference of the next fraction.
  Result r2 = cli("setup " + rec + " --reference " + kRtss + ":BODY --plan " + kPlan + " --room " + rec +
                  "/room.json --out " + dir + "/setup2.json --capture-reference " + dir + "/captured.stl");
  ASSERT_EQ(r2.code, 0) << r2.err;
  const Eigen::Isometry3d E2 = setup::readSetupJson(dir + "/setup2.json").inverse() * truth;
  EXPECT_LE(E2.translation().norm(), 0.5);
  EXPECT_LE(setup::rotationAngleDeg(E2), 0.2);
  EXPECT_GT(r2.last().at("captured_vertices").number(), 2000);

  // The next fraction: the patient elsewhere (same room and camera); against the captured
  // surface the result is the displacement since the capture, B A^-1.
  const std::string rec2 = dir + "/fraction2";
  ASSERT_EQ(cli("simulate " + rec2 + " --structure " + kRtss + " --plan " + kPlan +
                " --shift-mm 2,3,-1 --rotate-deg 0,0.5,-0.5 --seconds 8 --fps 20 --seed 7")
                .code,
            0);
  Result r3 = cli("setup " + rec2 + " --reference " + dir + "/captured.stl --room " + rec + "/room.json --out " + dir +
                  "/setup3.json");
  ASSERT_EQ(r3.code, 0) << r3.err;
  EXPECT_NE(r3.last().at("reference").string().find("captured surface"), std::string::npos);
  const Eigen::Isometry3d B = setup::readSetupJson(rec2 + "/setup_truth.json");
  const Eigen::Isometry3d E3 = setup::readSetupJson(dir + "/setup3.json").inverse() * (B * truth.inverse());
  std::printf("fraction 2 against the captured reference: %.3f mm, %.3f deg from B A^-1\n", E3.translation().norm(),
              setup::rotationAngleDeg(E3));
  EXPECT_LE(E3.translation().norm(), 0.5);
  EXPECT_LE(setup::rotationAngleDeg(E3), 0.2);
}

TEST(CliSetup, BadInputGetsOneClearError) {
  const std::string dir = test::freshDir("setup_bad");
  const std::string rec = dir + "/rec";
  ASSERT_EQ(cli("simulate " + rec + " --structure " + kRtss + " --plan " + kPlan + " --seconds 1 --static").code, 0);
  std::ofstream(dir + "/room_mm.json") << "{\"camera_from_room\": [1,0,0,0, 0,-1,0,0, 0,0,-1,1300, 0,0,0,1]}\n";
  std::ofstream(dir + "/not.dcm") << "this is not DICOM\n";
  const std::vector<ErrorCase> cases = {
      {"setup " + rec + " --reference " + kRtss + ":Spleen --plan " + kPlan + " --room " + rec + "/room.json", 1,
       "BODY"},  // lists the ROIs that are there
      {"setup " + rec + " --reference " + kRtss + " --room " + rec + "/room.json", 1, "--plan"},
      {"setup " + rec + " --reference " + kRtss + " --plan " + kPlan + " --room " + dir + "/room_mm.json", 1,
       "metres expected"},
      {"setup " + rec + " --reference " + dir + "/not.dcm --plan " + kPlan + " --room " + rec + "/room.json", 1,
       "not.dcm"},
      {"setup " + rec + " --reference " + kRtss + " --plan " + kRtss + " --room " + rec + "/room.json", 1, "rtss.dcm"},
      {"setup " + rec + " --reference " + kRtss + " --plan " + kPlan + " --room " + rec + "/room.json --frames 0", 2,
       "--frames"},
      {"setup " + rec + " --reference " + kRtss + " --plan " + kPlan + " --room " + rec + "/room.json --phase deep", 2,
       "--phase"},
      {"simulate " + dir + "/x --structure " + kRtss + " --shift-mm 1,2", 2, "--plan"},
      {"simulate " + dir + "/y --structure " + kRtss + " --plan " + kPlan + " --shift-mm 1,2", 2, "--shift-mm"},
      {"room-calibrate " + rec + " --out " + dir + "/room.json", 1, "chessboard"},  // a patient, not a board
      {"room-calibrate " + rec + " --board 8x6 --out " + dir + "/room.json", 1, ""},
  };
  expectErrors(cases);
  EXPECT_FALSE(fs::exists(dir + "/room.json"));
}

TEST(CliMonitor, AShiftHoldsTheBeamInTheGateStreamAndSignalsGivesTheLiveValues) {
  // Issue 34 end to end: a patient who shifts 4 mm towards the head within 0.2 s at 12 s
  // (simulate --step-mm), monitored against the real structure set: the gate stream of
  // `monitor` holds the beam with position-out-of-tolerance naming dev_* within one frame of the
  // true crossing; `signals --reference` gives the deviation channels with the live values.
  const std::string dir = test::freshDir("monitor_e2e");
  const std::string rec = dir + "/patient";
  const double fps = 20;
  Result s = cli("simulate " + rec + " --structure " + kRtss + " --plan " + kPlan +
                 " --shift-mm 0.5,-1,0.5 --seconds 13.5 --fps 20 --seed 11 --step-mm 0,4,0 --step-at 12 --step-s 0.2");
  ASSERT_EQ(s.code, 0) << s.err;
  const SignalsTable truth = readSignalsCsv(rec + "/motion_truth.csv");
  double t_cross = NAN;
  for (size_t k = 0; k < truth.rows() && std::isnan(t_cross); ++k) {
    const double lat = truth.values[1][k], lon = truth.values[2][k], vert = truth.values[3][k];
    if (std::fabs(lon) > 3 || std::sqrt(lat * lat + lon * lon + vert * vert) > 3) t_cross = truth.t()[k];
  }
  ASSERT_TRUE(std::isfinite(t_cross));
  const std::string mon = " --reference " + kRtss + " --plan " + kPlan + " --room " + rec + "/room.json";
  Result m = cli("monitor " + rec + mon);
  ASSERT_EQ(m.code, 0) << m.err;
  double t_hold = NAN, t_open = NAN;
  std::string hold_channel;
  std::map<long, double> live_mag;  // frame (t * fps) -> dev_mag on the open lines
  for (const auto& f : gateStreamLines(m.out)) {
    ASSERT_GE(f.size(), 6u);
    const double t = std::stod(f[0]);
    if (f[4] == "1" && std::isnan(t_open)) t_open = t;
    if (f[4] == "1" && f[1] == "dev_mag" && !f[2].empty()) live_mag[std::lround(t * fps)] = std::stod(f[2]);
    if (std::isnan(t_hold) && t >= 11.9 && f[5] == "position-out-of-tolerance") {
      t_hold = t;
      hold_channel = f[1];
    }
  }
  std::printf("monitor: beam on from %.2f s, true crossing %.2f s, held %.2f s (%s)\n", t_open, t_cross, t_hold,
              hold_channel.c_str());
  EXPECT_TRUE(std::isfinite(t_open) && t_open < 12.0);  // after learning the breathing (10 s)
  ASSERT_TRUE(std::isfinite(t_hold));
  EXPECT_EQ(hold_channel.rfind("dev_", 0), 0u) << hold_channel;
  EXPECT_LE(t_hold, t_cross + 1.0 / fps + 1e-6);
  EXPECT_GE(t_hold, 12.0);
  EXPECT_TRUE(m.last().at("monitor").at("gating").boolean());

  // Offline: the same channels, the same values as live.
  Result g = cli("signals " + rec + " --out " + dir + "/signals.csv" + mon);
  ASSERT_EQ(g.code, 0) << g.err;
  const SignalsTable sig = readSignalsCsv(dir + "/signals.csv");
  for (const char* c : {"dev_lat_mm", "dev_long_mm", "dev_vert_mm", "dev_pitch_deg", "dev_roll_deg", "dev_yaw_deg",
                        "dev_mag_mm", "dev_gate"})
    EXPECT_GE(sig.column(c), 0) << c;
  const int mag = sig.column("dev_mag_mm"), lon = sig.column("dev_long_mm");
  size_t compared = 0;
  double worst = 0, worst_truth = 0;
  for (size_t k = 0; k < sig.rows(); ++k) {
    const long frame = std::lround(sig.t()[k] * fps);
    if (std::isfinite(sig.values[mag][k]) && live_mag.count(frame)) {
      worst = std::max(worst, std::fabs(sig.values[mag][k] - live_mag[frame]));
      ++compared;
    }
    const bool shifting = sig.t()[k] >= 12.0 && sig.t()[k] <= 12.4;  // the filter follows a frame behind
    if (std::isfinite(sig.values[lon][k]) && k < truth.rows() && !shifting)
      worst_truth = std::max(worst_truth, std::fabs(sig.values[lon][k] - truth.values[2][k]));
  }
  std::printf(
      "signals vs live: %zu frames compared, worst dev_mag difference %.4f mm; dev_long worst %.3f mm from "
      "the truth (outside the shift's 0.2 s)\n",
      compared, worst, worst_truth);
  EXPECT_GT(compared, 20u);
  EXPECT_LE(worst, 0.05);
  EXPECT_LE(worst_truth, 0.6);

  // A room calibration from another room (the camera 1 m off): surface-not-matched throughout,
  // no deviation value, the gate never open.
  setup::RoomCalibration other = setup::readRoomJson(rec + "/room.json");
  other.camera_from_room_m.translation() += Eigen::Vector3d(0, 1.0, 0);
  setup::writeRoomJson(dir + "/other_room.json", other);
  Result bad = cli("signals " + rec + " --out " + dir + "/bad.csv --reference " + kRtss + " --plan " + kPlan +
                   " --room " + dir + "/other_room.json");
  ASSERT_EQ(bad.code, 0) << bad.err;
  const Json bm = bad.last().at("monitor");
  EXPECT_EQ(bm.at("valid_frames").number(), 0);
  EXPECT_EQ(bm.at("reasons").find("open"), nullptr);
  EXPECT_GT(bm.at("reasons").at("surface-not-matched").number(), 200);
  EXPECT_NE(bm.at("last_message").string().find("not matched"), std::string::npos);
  // Usage: a reference without a room.
  Result u = cli("signals " + rec + " --out " + dir + "/u.csv --reference " + kRtss + " --plan " + kPlan);
  EXPECT_EQ(u.code, 2);
  EXPECT_NE(u.err.find("--room"), std::string::npos) << u.err;
}

TEST(CliMonitor, ABreathHoldGatesTheBeamAndTheSummaryCountsIt) {
  // Issue 34 §4 end to end: simulate a DIBH fraction (free breathing 12 mm below the breath-hold
  // reference, a 14 s hold from 12 s sagging 3 mm), then `monitor --dibh -2,2`: the beam only in
  // the hold, held again before it ends (the sag leaves the window at ~21.3 s), and the summary's
  // breath holds: one, as long as the gate stream's dev_vert stayed in the window.
  const std::string dir = test::freshDir("monitor_dibh");
  const std::string rec = dir + "/patient";
  Result s = cli("simulate " + rec + " --structure " + kRtss + " --plan " + kPlan +
                 " --seconds 28 --fps 10 --seed 5 --hold-at 12 --hold-s 14 --hold-sag-mm 3 --free-offset-mm -12");
  ASSERT_EQ(s.code, 0) << s.err;
  Result m = cli("monitor " + rec + " --reference " + kRtss + " --plan " + kPlan + " --room " + rec +
                 "/room.json --dibh -2,2 --site breast");
  ASSERT_EQ(m.code, 0) << m.err;
  double first_on = NAN, last_on = NAN, in_from = NAN, in_until = NAN;
  bool was_in = false;
  for (const auto& f : gateStreamLines(m.out)) {
    ASSERT_GE(f.size(), 6u);
    const double t = std::stod(f[0]);
    if (f[4] == "1") {
      if (std::isnan(first_on)) first_on = t;
      last_on = t;
    }
    // The hold in the window, from the vertical deviation's lines (the deciding channel in DIBH).
    const bool in = f[1] == "dev_vert" && !f[2].empty() && std::stod(f[2]) >= -2 && std::stod(f[2]) <= 2;
    if (in && !was_in && std::isnan(in_from)) in_from = t;
    if (!in && was_in && std::isnan(in_until)) in_until = t;
    was_in = in;
  }
  const Json mon = m.last().at("monitor");
  ASSERT_TRUE(mon.find("breath_holds") != nullptr) << m.out;
  const Json h = mon.at("breath_holds");
  std::printf(
      "DIBH via the CLI: beam on %.1f-%.1f s, in the window %.1f-%.1f s; summary: %g hold(s), %.2f s, duty %.3f\n",
      first_on, last_on, in_from, in_until, h.at("count").number(), h.at("total_s").number(),
      mon.at("duty_cycle").number());
  ASSERT_TRUE(std::isfinite(first_on));
  EXPECT_GE(first_on, 12.0);  // never while breathing freely
  EXPECT_LT(first_on, 13.5);
  EXPECT_LT(last_on, 12 + 14 * 2.0 / 3.0 + 0.1 + 1e-6);  // held no later than the true sag's crossing
  EXPECT_EQ(h.at("count").number(), 1);
  ASSERT_TRUE(std::isfinite(in_from) && std::isfinite(in_until));
  EXPECT_NEAR(h.at("total_s").number(), in_until - in_from, 0.11);
  EXPECT_TRUE(mon.at("dibh").boolean());
  EXPECT_GT(mon.at("duty_cycle").number(), 0.15);
  EXPECT_LT(mon.at("duty_cycle").number(), 0.45);
}
