// tofgate-cli's patient setup end to end (issue 33): simulate a displaced patient from the real
// structure set and plan, room-calibrate from the simulated chessboard, set up against the
// structure set, and the errors of bad input.
#include <cmath>
#include <filesystem>
#include <fstream>

#include "cli_test_util.h"
#include "tofgate/setup/room_frame.h"
#include "tofgate/setup/setup_files.h"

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
