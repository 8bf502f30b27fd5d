// Patient setup (issue 33): DICOM RT import on the real structure set and plan, the room frame,
// reference meshes, room.json / setup.json, and the setup registration on simulated patients
// made from the real BODY contour with a known displacement (seeds vary the displacement, the
// camera pose, the noise and the flying pixels).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "setup_fixtures.h"
#include "test_util.h"
#include "tofgate/devices/simulated_setup_scene.h"
#include "tofgate/fs_util.h"
#include "tofgate/planning/dicom_rt.h"
#include "tofgate/setup/reference_surface.h"
#include "tofgate/setup/room_calibration.h"
#include "tofgate/setup/setup_files.h"
#include "tofgate/setup/setup_registration.h"
#include "tofgate/stereo/amplitude_board.h"

using namespace tofgate;
using namespace tofgate::setup;
using tofgate::planning::PlanningError;
using tofgate::test::freshDir;
using tofgate::test::kDicom;
using tofgate::test::kPlan;
using tofgate::test::kRtss;
using tofgate::test::realBody;
using tofgate::test::realPlan;
using tofgate::test::sceneBody;
namespace fs = std::filesystem;

namespace {

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

struct Trial {
  double err_mm = 0, err_deg = 0;
  SetupResult res;
};

/// One simulated setup: displacement drawn from the seed within +-shift_mm per axis and
/// +-rot_deg per angle, 10 frames averaged, registered from the planned position.
/// A displacement within +-mm per axis and +-deg per angle.
Eigen::Isometry3d randomDisplacement(std::mt19937_64& rng, double mm, double deg) {
  std::uniform_real_distribution<double> U(-1, 1);
  Pose6 p;
  p.lat_mm = mm * U(rng);
  p.long_mm = mm * U(rng);
  p.vert_mm = mm * U(rng);
  p.pitch_deg = deg * U(rng);
  p.roll_deg = deg * U(rng);
  p.yaw_deg = deg * U(rng);
  return fromPose6(p);
}

/// first_frame >= 0: 10 consecutive frames from it; < 0: the 10 nearest end-exhale of 8 s.
/// region: restrict the reference to within 30 mm of that structure's contour points.
Trial runTrial(std::uint64_t seed, double shift_mm, double rot_deg, bool breathing, int first_frame = 0,
               const std::string& region = "", bool hand = false) {
  std::mt19937_64 rng(seed * 31 + 5);
  SetupSceneConfig cfg;
  cfg.seed = seed;
  cfg.breathing = breathing;
  cfg.hand = hand;
  cfg.patient_from_reference = randomDisplacement(rng, shift_mm, rot_deg);
  SimulatedSetupScene scene(sceneBody(), cfg);
  std::vector<Frame> frames;
  if (first_frame >= 0) {
    for (int k = first_frame; k < first_frame + 10; ++k) frames.push_back(scene.render(k));
  } else {  // 8 s (two breaths), the 10 frames nearest end-exhale
    std::vector<Frame> all;
    for (int k = 0; k < 160; ++k) all.push_back(scene.render(k));
    for (size_t k : exhaleFrames(all, scene.cameraFromRoom(), 10)) frames.push_back(all[k]);
  }
  const LiveSurface live = liveSurface(averageFrames(frames), scene.cameraFromRoom());
  static const SetupReference whole = planning::setupReference(realBody());
  const SetupReference ref = region.empty() ? whole : planning::setupReference(realBody(), region);
  Trial t;
  t.res = registerSetup(live, ref);
  const Eigen::Isometry3d E = t.res.patient_from_reference.inverse() * cfg.patient_from_reference;
  t.err_mm = E.translation().norm();  // the residual's displacement of the isocentre (origin)
  t.err_deg = rotationAngleDeg(E);
  return t;
}

}  // namespace

TEST(Dicom, TheRealStructureSetHasItsRoisTypesAndContours) {
  const auto ss = planning::readStructureSet(kRtss);
  EXPECT_EQ(ss.structures.size(), 10u);
  const auto& body = planning::chooseStructure(ss, "");
  EXPECT_EQ(body.name, "BODY");
  EXPECT_EQ(body.interpreted_type, "EXTERNAL");
  EXPECT_EQ(body.contours.size(), 141u);
  EXPECT_EQ(body.pointCount(), 51846u);
  double z0 = 1e9, z1 = -1e9;
  for (auto& c : body.contours) z0 = std::min(z0, c.z_mm), z1 = std::max(z1, c.z_mm);
  EXPECT_NEAR(z0, -122.44, 0.01);
  EXPECT_NEAR(z1, 168.56, 0.01);
  EXPECT_EQ(planning::chooseStructure(ss, "breast").name, "Breast");  // case-insensitive
}

TEST(Dicom, TheRealPlanGivesOneIsocentreAndHeadFirstSupine) {
  const auto& p = realPlan();
  EXPECT_EQ(p.position, PatientPosition::HFS);
  EXPECT_EQ(p.beams.size(), 4u);
  EXPECT_NEAR(p.isocentre_lps_mm.x(), 72.5305, 1e-3);
  EXPECT_NEAR(p.isocentre_lps_mm.y(), -304.3446, 1e-3);
  EXPECT_NEAR(p.isocentre_lps_mm.z(), -9.3092, 1e-3);
}

TEST(Dicom, TheBodySurfaceIsClosedAndWithinHalfAMillimetreOfTheContourPoints) {
  const auto ss = planning::readStructureSet(kRtss);
  const auto& body = planning::chooseStructure(ss, "");
  const TriangleMesh m = planning::meshFromContours(body);
  EXPECT_EQ(m.openEdgeCount(), 0u);
  EXPECT_GT(m.signedVolumeMm3(), 0);
  const auto fit = planning::contourFit(m, body);
  std::printf(
      "BODY mesh: %zu vertices, %zu triangles, volume %.3f l; contour points to mesh RMS %.3f mm, max %.3f mm\n",
      m.vertices.size(), m.triangles.size(), m.signedVolumeMm3() * 1e-6, fit.rms_mm, fit.max_mm);
  EXPECT_EQ(fit.points, 51846u);
  EXPECT_LE(fit.rms_mm, 0.5);
  // A coarser grid is worse but still closed: the measurement can tell surfaces apart.
  planning::ContourMeshOptions coarse;
  coarse.spacing_mm = 4.0;
  const auto fit4 = planning::contourFit(planning::meshFromContours(body, coarse), body);
  EXPECT_GT(fit4.rms_mm, fit.rms_mm);
}

TEST(RoomFrame, HeadFirstSupineIsTheDesignMappingAndEveryPositionIsARotation) {
  const Eigen::Vector3d iso(72.5, -304.3, -9.3), p(100, -350, 20);
  const Eigen::Vector3d r = roomFromPatient(PatientPosition::HFS, iso) * p;
  EXPECT_NEAR(r.x(), p.x() - iso.x(), 1e-9);     // patient left
  EXPECT_NEAR(r.y(), p.z() - iso.z(), 1e-9);     // superior, towards the gantry
  EXPECT_NEAR(r.z(), -(p.y() - iso.y()), 1e-9);  // anterior, up
  for (auto pos : {PatientPosition::HFS, PatientPosition::HFP, PatientPosition::FFS, PatientPosition::FFP,
                   PatientPosition::HFDL, PatientPosition::HFDR, PatientPosition::FFDL, PatientPosition::FFDR}) {
    const auto T = roomFromPatient(pos, iso);
    EXPECT_NEAR(T.linear().determinant(), 1.0, 1e-12) << toString(pos);
    EXPECT_NEAR((T * iso).norm(), 0.0, 1e-9) << toString(pos);
    EXPECT_EQ(parsePatientPosition(toString(pos)), pos);
  }
  // Prone: the patient's posterior is up; feet first: superior points away from the gantry.
  EXPECT_NEAR((roomFromPatient(PatientPosition::HFP, iso).linear() * Eigen::Vector3d(0, 1, 0)).z(), 1.0, 1e-12);
  EXPECT_NEAR((roomFromPatient(PatientPosition::FFS, iso).linear() * Eigen::Vector3d(0, 0, 1)).y(), -1.0, 1e-12);
  // Lying on the left side: the patient's right is up.
  EXPECT_NEAR((roomFromPatient(PatientPosition::HFDL, iso).linear() * Eigen::Vector3d(-1, 0, 0)).z(), 1.0, 1e-12);
  EXPECT_FALSE(parsePatientPosition("SITTING").has_value());
}

TEST(RoomFrame, SixNumbersRoundTripAndTheCouchTextNamesDirections) {
  Pose6 p;
  p.lat_mm = 4.2, p.long_mm = -7.5, p.vert_mm = 1.0, p.pitch_deg = 1.5, p.roll_deg = -2.5, p.yaw_deg = 3.0;
  const Pose6 q = toPose6(fromPose6(p));
  EXPECT_NEAR(q.lat_mm, p.lat_mm, 1e-9);
  EXPECT_NEAR(q.pitch_deg, p.pitch_deg, 1e-9);
  EXPECT_NEAR(q.roll_deg, p.roll_deg, 1e-9);
  EXPECT_NEAR(q.yaw_deg, p.yaw_deg, 1e-9);
  // Rz(yaw) Ry(roll) Rx(pitch): a pure pitch turns the gantry end (+Y) up.
  Pose6 pitch;
  pitch.pitch_deg = 10;
  EXPECT_GT((fromPose6(pitch) * Eigen::Vector3d(0, 100, 0)).z(), 17.0);
  const std::string t = couchCorrectionText(p);
  EXPECT_NE(t.find("lat   +4.2 mm: couch towards +X"), std::string::npos) << t;
  EXPECT_NE(t.find("long  -7.5 mm: couch away from the gantry"), std::string::npos) << t;
  EXPECT_NE(t.find("yaw   +3.0 deg: about Z, counter-clockwise seen from above"), std::string::npos) << t;
}

TEST(Dicom, BadInputGetsOneErrorNamingTheFileAndTheProblem) {
  const std::string dir = tofgate::test::freshDir("setup_bad");
  const std::string text = dir + "/notes.dcm";
  std::ofstream(text) << "not a DICOM file at all\n";
  EXPECT_NE(errorOf([&] { planning::readStructureSet(text); }).find(text + ": not"), std::string::npos);
  // The CT slice is DICOM, but not a structure set.
  const std::string e1 = errorOf([&] { planning::readStructureSet(kDicom + "/ct.0.dcm"); });
  EXPECT_NE(e1.find("not a DICOM RT Structure Set but"), std::string::npos) << e1;
  const std::string e2 = errorOf([&] { planning::readPlan(kRtss); });
  EXPECT_NE(e2.find("not a DICOM RT Plan"), std::string::npos) << e2;
  // A ROI that is not there: the ones that are, listed.
  const auto ss = planning::readStructureSet(kRtss);
  const std::string e3 = errorOf([&] { planning::chooseStructure(ss, "Liver"); });
  EXPECT_NE(e3.find("no ROI named 'Liver'; the ROIs: "), std::string::npos) << e3;
  EXPECT_NE(e3.find("BODY (EXTERNAL)"), std::string::npos) << e3;
  EXPECT_NE(e3.find("Heart"), std::string::npos) << e3;
  const std::string e4 = errorOf([&] { planning::chooseStructure(ss, "Areola"); });
  EXPECT_NE(e4.find("ROI 'Areola' has no contours"), std::string::npos) << e4;
  // Truncated files: an error, never a crash or half a structure set read as whole.
  for (size_t keep : {size_t(100), size_t(5000), size_t(700000)}) {
    const std::string cut = dir + "/cut_" + std::to_string(keep) + ".dcm";
    std::ifstream in(kRtss, std::ios::binary);
    std::string bytes(keep, '\0');
    in.read(&bytes[0], static_cast<std::streamsize>(keep));
    std::ofstream(cut, std::ios::binary) << bytes;
    const std::string e = errorOf([&] { planning::chooseStructure(planning::readStructureSet(cut), ""); });
    EXPECT_EQ(e.rfind(cut + ": ", 0), 0u) << e;
  }
  EXPECT_NE(errorOf([&] { planning::readPlan(dir + "/absent.dcm"); }).find("no such file"), std::string::npos);
  // A structure set without the plan: the isocentre is unknown.
  EXPECT_NE(errorOf([&] { planning::loadReference(kRtss, nullptr); }).find("needs the plan"), std::string::npos);
}

TEST(ReferenceMesh, FilesRoundTripAndOpenOrEmptyMeshesAreRefused) {
  const std::string dir = tofgate::test::freshDir("setup_mesh");
  // A closed tetrahedron and an open one (one face missing).
  TriangleMesh tet;
  tet.vertices = {{0, 0, 0}, {100, 0, 0}, {0, 100, 0}, {0, 0, 100}};
  tet.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  planning::writeStlFile(dir + "/tet.stl", tet);
  const TriangleMesh back = planning::readMeshFile(dir + "/tet.stl");
  EXPECT_EQ(back.vertices.size(), 4u);
  EXPECT_EQ(back.triangles.size(), 4u);
  EXPECT_NEAR(back.signedVolumeMm3(), 1e6 / 6, 1.0);
  // The same body as OBJ and PLY (ASCII, written here by hand).
  std::ofstream(dir + "/tet.obj") << "v 0 0 0\nv 100 0 0\nv 0 100 0\nv 0 0 100\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  EXPECT_NEAR(planning::readMeshFile(dir + "/tet.obj").signedVolumeMm3(), 1e6 / 6, 1.0);
  std::ofstream(dir + "/tet.ply")
      << "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
         "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
         "end_header\n0 0 0\n100 0 0\n0 100 0\n0 0 100\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  EXPECT_NEAR(planning::readMeshFile(dir + "/tet.ply").signedVolumeMm3(), 1e6 / 6, 1.0);
  TriangleMesh open = tet;
  open.triangles.pop_back();
  planning::writeStlFile(dir + "/open.stl", open);
  const std::string e = errorOf([&] { planning::readMeshFile(dir + "/open.stl"); });
  EXPECT_NE(e.find("not closed (3 edges"), std::string::npos) << e;
  std::ofstream(dir + "/empty.stl") << "";
  EXPECT_NE(errorOf([&] { planning::readMeshFile(dir + "/empty.stl"); }).find("empty.stl: "), std::string::npos);
  std::ofstream(dir + "/junk.ply") << "this is not a ply file\n";
  EXPECT_NE(errorOf([&] { planning::readMeshFile(dir + "/junk.ply"); }).find("junk.ply: "), std::string::npos);
  EXPECT_NE(errorOf([&] { planning::readMeshFile(dir + "/tet.xyz"); }).find("no such file"), std::string::npos);
  // A captured live surface is open by nature: written as such, it is read without the
  // closed-body check (and only then).
  planning::writeStlFile(dir + "/captured.stl", open, true);
  bool captured = false;
  EXPECT_EQ(planning::readMeshFile(dir + "/captured.stl", &captured).triangles.size(), 3u);
  EXPECT_TRUE(captured);
  planning::readMeshFile(dir + "/tet.stl", &captured);
  EXPECT_FALSE(captured);
}

TEST(SetupFiles, RoomAndSetupJsonRoundTripAndMillimetresAreRefused) {
  const std::string dir = tofgate::test::freshDir("setup_json");
  RoomCalibration room;
  room.camera_from_room_m.linear() = Eigen::AngleAxisd(3.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
  room.camera_from_room_m.translation() = Eigen::Vector3d(0.05, -0.1, 1.3);
  room.residual_mm = 0.42;
  room.method = "test";
  writeRoomJson(dir + "/room.json", room);
  const RoomCalibration back = readRoomJson(dir + "/room.json");
  EXPECT_TRUE(back.camera_from_room_m.isApprox(room.camera_from_room_m, 1e-9));
  EXPECT_DOUBLE_EQ(back.residual_mm, 0.42);
  room.camera_from_room_m.translation() *= 1000;  // millimetres by mistake
  writeRoomJson(dir + "/room_mm.json", room);
  EXPECT_NE(errorOf([&] { readRoomJson(dir + "/room_mm.json"); }).find("metres expected"), std::string::npos);
  std::ofstream(dir + "/bad.json") << "{\"camera_from_room\": [1, 2, 3]}";
  EXPECT_NE(errorOf([&] { readRoomJson(dir + "/bad.json"); }).find("16 numbers"), std::string::npos);
  SetupResult r;
  Pose6 p;
  p.lat_mm = 3, p.yaw_deg = 2;
  r.patient_from_reference = fromPose6(p);
  r.translation_rotation = p;
  r.couch_correction = toPose6(r.patient_from_reference.inverse());
  const Json j = setupToJson(r, "ref", "plan");
  std::string err;
  ASSERT_TRUE(writeFileAtomic(dir + "/setup.json", j.dump(2), &err)) << err;
  EXPECT_TRUE(readSetupJson(dir + "/setup.json").isApprox(r.patient_from_reference, 1e-9));
  EXPECT_NEAR(j.at("translation_mm").at("lat").number(), 3, 1e-9);
  EXPECT_NEAR(j.at("couch_correction").at("yaw_deg").number(), -2, 1e-9);
}

TEST(SetupRegistration, RecoversDisplacementsWithinHalfAMillimetreAndAFifthOfADegree) {
  // Issue 33's target: +-20 mm, +-3 degrees, sigma 3 mm ToF noise, flying pixels, every seed.
  double worst_mm = 0, worst_deg = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const Trial t = runTrial(seed, 20, 3, false);
    std::printf("seed %2llu: error %.3f mm %.3f deg, rms %.2f mm, overlap %.2f, %d iterations, %.3f s\n",
                (unsigned long long)seed, t.err_mm, t.err_deg, t.res.rms_mm, t.res.overlap, t.res.iterations,
                t.res.seconds);
    worst_mm = std::max(worst_mm, t.err_mm);
    worst_deg = std::max(worst_deg, t.err_deg);
    EXPECT_LE(t.err_mm, 0.5) << "seed " << seed;
    EXPECT_LE(t.err_deg, 0.2) << "seed " << seed;
    EXPECT_TRUE(t.res.converged) << "seed " << seed;
  }
  std::printf("worst of 10 seeds: %.3f mm, %.3f deg\n", worst_mm, worst_deg);
}

TEST(SetupRegistration, ConvergesFromThirtyMillimetresAndFiveDegreesInEverySeed) {
  double worst_mm = 0, worst_deg = 0;
  int worst_it = 0;
  for (std::uint64_t seed = 101; seed <= 110; ++seed) {
    const Trial t = runTrial(seed, 30, 5, false);
    std::printf("seed %3llu: error %.3f mm %.3f deg, %d iterations\n", (unsigned long long)seed, t.err_mm, t.err_deg,
                t.res.iterations);
    worst_mm = std::max(worst_mm, t.err_mm);
    worst_deg = std::max(worst_deg, t.err_deg);
    worst_it = std::max(worst_it, t.res.iterations);
    EXPECT_LE(t.err_mm, 0.5) << "seed " << seed;
    EXPECT_LE(t.err_deg, 0.2) << "seed " << seed;
  }
  std::printf("worst of 10 seeds from +-30 mm / +-5 deg: %.3f mm, %.3f deg, %d iterations\n", worst_mm, worst_deg,
              worst_it);
}

TEST(SetupRegistration, BreathingPatientRegistersAtEndExhaleWithinHalfAMillimetre) {
  // The CT is an end-exhale (or free-breathing average) surface; the live one breathes (chest 2
  // mm, abdomen 8 mm, 4 s). Ten frames chosen at end-exhale out of 8 s must give the target;
  // ten consecutive frames at mid-inhale must not be as good (the chest lifts the average), so
  // the test would see the exhale selection break.
  double worst_exhale = 0, sum_exhale = 0, sum_mid = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const Trial ex = runTrial(seed, 20, 3, true, -1);
    std::printf("breathing seed %2llu: end-exhale %.3f mm %.3f deg", (unsigned long long)seed, ex.err_mm, ex.err_deg);
    EXPECT_LE(ex.err_mm, 0.5) << "seed " << seed;
    EXPECT_LE(ex.err_deg, 0.2) << "seed " << seed;
    worst_exhale = std::max(worst_exhale, ex.err_mm);
    sum_exhale += ex.err_mm;
    if (seed <= 4) {
      const Trial mid = runTrial(seed, 20, 3, true, 15);
      std::printf(", mid-inhale %.3f mm %.3f deg", mid.err_mm, mid.err_deg);
      sum_mid += mid.err_mm;
    }
    std::printf("\n");
  }
  std::printf("breathing, worst of 10 seeds at end-exhale: %.3f mm\n", worst_exhale);
  EXPECT_GT(sum_mid / 4, 2 * (sum_exhale / 10));
}

TEST(SetupRegistration, AnOperatorsHandOverThePatientDoesNotMoveTheResult) {
  // A forearm-sized box 70 mm above the body over the chest (in the room, not moving with the
  // patient) hides part of the surface and offers points the CT does not have.
  double worst_mm = 0, worst_deg = 0;
  for (std::uint64_t seed = 401; seed <= 410; ++seed) {
    const Trial t = runTrial(seed, 20, 3, false, 0, "", true);
    const Trial bare = runTrial(seed, 20, 3, false, 0, "", false);
    std::printf("hand seed %3llu: error %.3f mm %.3f deg, overlap %.3f (without the hand %.3f)\n",
                (unsigned long long)seed, t.err_mm, t.err_deg, t.res.overlap, bare.res.overlap);
    worst_mm = std::max(worst_mm, t.err_mm);
    worst_deg = std::max(worst_deg, t.err_deg);
    EXPECT_LE(t.err_mm, 0.5) << "seed " << seed;
    EXPECT_LE(t.err_deg, 0.2) << "seed " << seed;
    EXPECT_LT(t.res.overlap, bare.res.overlap) << "seed " << seed;  // the hand hid part of the patient
  }
  std::printf("hand over the patient, worst of 10 seeds: %.3f mm, %.3f deg\n", worst_mm, worst_deg);
}

TEST(SetupRegistration, ARegionOfTheStructureSetRegistersTheBreastAlone) {
  // Restricted to the Breast structure (+30 mm, the default) the camera sees about 3 % of its
  // pixels there (~500 at 176x144): the six degrees of freedom are still fixed by the breast's
  // curvature, less tightly than by the whole BODY (measured worst 0.53 mm / 0.29 deg over
  // these seeds, docs/setup.md). Asserted: within 0.75 mm / 0.4 deg every seed, 0.3 mm mean.
  double worst_mm = 0, worst_deg = 0, sum_mm = 0;
  for (std::uint64_t seed = 201; seed <= 210; ++seed) {
    const Trial t = runTrial(seed, 20, 3, false, 0, "Breast");
    std::printf("Breast region seed %3llu: error %.3f mm %.3f deg, overlap %.3f\n", (unsigned long long)seed, t.err_mm,
                t.err_deg, t.res.overlap);
    worst_mm = std::max(worst_mm, t.err_mm);
    worst_deg = std::max(worst_deg, t.err_deg);
    sum_mm += t.err_mm;
    EXPECT_LE(t.err_mm, 0.75) << "seed " << seed;
    EXPECT_LE(t.err_deg, 0.4) << "seed " << seed;
    EXPECT_LT(t.res.overlap, 0.1) << "seed " << seed;  // the region, not the whole surface, took part
  }
  std::printf("Breast region, worst of 10 seeds: %.3f mm, %.3f deg, mean %.3f mm\n", worst_mm, worst_deg, sum_mm / 10);
  EXPECT_LE(sum_mm / 10, 0.3);
  EXPECT_THROW(planning::regionPoints(realBody(), "Spleen"), PlanningError);
}

TEST(RoomCalibration, TheChessboardAtTheIsocentreGivesTheCameraPoseInEverySeed) {
  // The 8x5 board (50 mm) at the isocentre, 20 frames averaged, sigma 3 mm depth noise, at the
  // camera pose of each seed (1.1-1.5 m, +-100 mm off the isocentre, aimed within 60 mm).
  double worst_mm = 0, worst_deg = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    SetupSceneConfig cfg;
    cfg.seed = seed;
    cfg.board.enabled = true;
    cfg.board.origin_room_mm = Eigen::Vector3d(-175 + 10.0 * (seed % 3), -100 - 7.0 * (seed % 4), 0);
    SimulatedSetupScene scene(TriangleMesh{}, cfg);
    std::vector<Frame> frames;
    for (int k = 0; k < 20; ++k) frames.push_back(scene.render(k));
    const Frame f = averageFrames(frames);
    stereo::BoardSpec spec;
    spec.cols = 8;
    spec.rows = 5;
    const stereo::BoardDetection d = stereo::detectBoardInAmplitude(f, spec);
    ASSERT_TRUE(d.found) << "seed " << seed;
    BoardPlacement b;
    b.origin_room_mm = cfg.board.origin_room_mm;
    const BoardRoomFit fit = roomFromBoard(f, d.corners, b);
    // The error where it matters: the isocentre and the room's axes, seen from the camera.
    const Eigen::Isometry3d D = scene.cameraFromRoom().inverse() * fit.room.camera_from_room_m;
    const double e_mm = 1e3 * D.translation().norm(), e_deg = rotationAngleDeg(D);
    std::printf(
        "board seed %2llu: isocentre %.3f mm, axes %.3f deg; corners RMS %.2f mm (max %.2f), plane RMS %.2f mm\n",
        (unsigned long long)seed, e_mm, e_deg, fit.room.residual_mm, fit.max_corner_residual_mm, fit.plane_rms_mm);
    worst_mm = std::max(worst_mm, e_mm);
    worst_deg = std::max(worst_deg, e_deg);
    EXPECT_LE(e_mm, 0.8) << "seed " << seed;
    EXPECT_LE(e_deg, 0.15) << "seed " << seed;
    // A wrong origin offset moves the room by exactly that offset (the board is the reference).
    BoardPlacement wrong = b;
    wrong.origin_room_mm.x() += 10;
    const Eigen::Isometry3d W =
        scene.cameraFromRoom().inverse() * roomFromBoard(f, d.corners, wrong).room.camera_from_room_m;
    EXPECT_NEAR(1e3 * W.translation().norm(), 10, 1.0) << "seed " << seed;
  }
  std::printf("room calibration, worst of 10 seeds: %.3f mm, %.3f deg\n", worst_mm, worst_deg);
}

TEST(RoomCalibration, TheCornerOrderIsResolvedAndBadBoardsAreRefused) {
  SetupSceneConfig cfg;
  cfg.seed = 3;
  cfg.board.enabled = true;
  SimulatedSetupScene scene(TriangleMesh{}, cfg);
  std::vector<Frame> frames;
  for (int k = 0; k < 10; ++k) frames.push_back(scene.render(k));
  const Frame f = averageFrames(frames);
  stereo::BoardSpec spec;
  spec.cols = 8;
  spec.rows = 5;
  stereo::BoardDetection d = stereo::detectBoardInAmplitude(f, spec);
  ASSERT_TRUE(d.found);
  BoardPlacement b;
  const Eigen::Isometry3d T0 = roomFromBoard(f, d.corners, b).room.camera_from_room_m;
  // The detector's corners in the reverse order (the board seen from its other end) give the same room.
  std::vector<Eigen::Vector2d> rev(d.corners.rbegin(), d.corners.rend());
  const Eigen::Isometry3d T1 = roomFromBoard(f, rev, b).room.camera_from_room_m;
  EXPECT_LT(1e3 * (T0.inverse() * T1).translation().norm(), 1e-6);
  EXPECT_LT(rotationAngleDeg(T0.inverse() * T1), 1e-6);
  BoardPlacement sym = b;
  sym.cols = 7;  // 7x5: cols + rows even, the origin ambiguous
  EXPECT_NE(errorOf([&] { roomFromBoard(f, d.corners, sym); }).find("180 degrees"), std::string::npos);
  std::vector<Eigen::Vector2d> few(d.corners.begin(), d.corners.begin() + 10);
  EXPECT_NE(errorOf([&] { roomFromBoard(f, few, b); }).find("10 corners"), std::string::npos);
  Frame empty = f;
  for (auto& p : empty.points) p = Point3f{NAN, NAN, NAN};
  EXPECT_NE(errorOf([&] { roomFromBoard(empty, d.corners, b); }).find("valid depth pixels"), std::string::npos);
}

TEST(RoomCalibration, ATrackedToolAtTheIsocentreGivesTheRoomThroughTheTrackerCalibration) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> G(0, 1);
  Eigen::Isometry3d camera_from_tracker = Eigen::Isometry3d::Identity();
  camera_from_tracker.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix();
  camera_from_tracker.translation() = Eigen::Vector3d(0.3, -0.1, 0.2);
  SetupSceneConfig cfg;
  cfg.seed = 5;
  cfg.board.enabled = true;
  const Eigen::Isometry3d camera_from_room = SimulatedSetupScene(TriangleMesh{}, cfg).cameraFromRoom();
  // The tool's frame is the room's (aligned with the lasers at the isocentre); 50 noisy samples.
  const Eigen::Isometry3d tracker_from_tool = camera_from_tracker.inverse() * camera_from_room;
  std::vector<Eigen::Isometry3d> samples;
  for (int k = 0; k < 50; ++k) {
    Eigen::Isometry3d T = tracker_from_tool;
    T.translation() += 2e-4 * Eigen::Vector3d(G(rng), G(rng), G(rng));  // 0.2 mm
    T.linear() = T.linear() * Eigen::AngleAxisd(0.001 * G(rng), Eigen::Vector3d::UnitX()).toRotationMatrix();
    samples.push_back(T);
  }
  const RoomCalibration r = roomFromTrackedTool(camera_from_tracker, samples);
  const Eigen::Isometry3d D = camera_from_room.inverse() * r.camera_from_room_m;
  EXPECT_LT(1e3 * D.translation().norm(), 0.15);
  EXPECT_LT(rotationAngleDeg(D), 0.05);
  EXPECT_NEAR(r.residual_mm, 0.2 * std::sqrt(3.0), 0.1);
  // A tool origin 30 mm towards +Y of the isocentre: the room moves accordingly.
  const RoomCalibration r2 = roomFromTrackedTool(camera_from_tracker, samples, Eigen::Vector3d(0, 30, 0));
  const Eigen::Vector3d iso = 1e3 * (r2.camera_from_room_m.inverse() * (camera_from_room * Eigen::Vector3d::Zero()));
  EXPECT_NEAR(iso.y(), 30, 0.3);  // the true isocentre is the tool origin: room (0, 30, 0)
  EXPECT_THROW(roomFromTrackedTool(camera_from_tracker, {}), SetupError);
}

TEST(ReferenceSurface, TheDistanceFieldGivesTheSignedDistanceNearTheBody) {
  // Points offset along the BODY's outward normals by d in -5..+5 mm, away from the CT's ends
  // (its caps) by 20 mm: the field reads d (the colour of the live surface in the Plan panel).
  const SetupReference ref = planning::setupReference(realBody());
  const auto t0 = std::chrono::steady_clock::now();
  const ReferenceDistanceField field(ref);
  const double build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
  for (auto& p : ref.points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<size_t> pick(0, ref.points.size() - 1);
  std::uniform_real_distribution<double> off(-5, 5);
  std::vector<double> err;
  while (err.size() < 3000) {
    const size_t i = pick(rng);
    if (!ref.usable[i] || ref.points[i].y() < lo.y() + 20 || ref.points[i].y() > hi.y() - 20) continue;
    const double d = off(rng);
    const float v = field.at(ref.points[i] + d * ref.normals[i]);
    ASSERT_TRUE(std::isfinite(v));
    err.push_back(std::fabs(v - d));
  }
  std::sort(err.begin(), err.end());
  const double p50 = err[err.size() / 2], p95 = err[err.size() * 95 / 100];
  std::printf(
      "distance field (4 mm voxels, %zu voxels, built in %.2f s): |error| median %.3f mm, p95 %.3f mm, "
      "max %.3f mm over %zu points within 5 mm\n",
      field.voxels(), build_s, p50, p95, err.back(), err.size());
  EXPECT_LE(p50, 0.15);
  EXPECT_LE(p95, 1.0);                                             // the display's ±10 mm colour scale
  EXPECT_TRUE(std::isnan(field.at(Eigen::Vector3d(0, 0, 2000))));  // beyond the grid
}

TEST(ReferenceSurface, ACapturedReferenceGivesTheDisplacementSinceTheCapture) {
  // Fraction 1: the patient as set up (a displacement A), its surface captured as the reference.
  // Fraction 2: the patient elsewhere (B). Registered onto the captured reference the result is
  // the displacement from A to B: B * A^-1.
  for (std::uint64_t seed = 301; seed <= 310; ++seed) {
    std::mt19937_64 rng(seed);
    const Eigen::Isometry3d A = randomDisplacement(rng, 5, 1);
    const Eigen::Isometry3d B = randomDisplacement(rng, 15, 2);
    SetupSceneConfig ca;
    ca.seed = seed;
    ca.breathing = false;
    ca.patient_from_reference = A;
    SimulatedSetupScene sa(sceneBody(), ca);
    std::vector<Frame> fa;
    for (int k = 0; k < 10; ++k) fa.push_back(sa.render(k));
    // The patient's skin only: the pixels within 5 mm of the BODY at A (as `setup
    // --capture-reference` takes them; the couch beside the body moves with the couch, not the
    // patient, and must not be in the reference).
    const Frame avg = averageFrames(fa);
    std::vector<std::uint8_t> mask(avg.size(), 0);
    static const ReferenceDistanceField planned(planning::setupReference(realBody()));
    const Eigen::Isometry3d room_from_cam = sa.cameraFromRoom().inverse();
    for (size_t i = 0; i < avg.size(); ++i) {
      const Point3f& p = avg.points[i];
      if (!p.valid()) continue;
      const float d = planned.at(A.inverse() * (1e3 * (room_from_cam * Eigen::Vector3d(p.x, p.y, p.z))));
      mask[i] = std::isfinite(d) && std::fabs(d) < 5;
    }
    const TriangleMesh captured = surfaceMesh(avg, sa.cameraFromRoom(), &mask);
    EXPECT_EQ(captured.openEdgeCount() > 0, true);
    const SetupReference ref = capturedReference(captured);
    EXPECT_LT(ref.usableCount(), ref.points.size());  // its border is not used
    SetupSceneConfig cb = ca;
    cb.seed = seed + 1000;  // other noise
    cb.camera_given = true;
    cb.camera_from_room_m = sa.cameraFromRoom();
    cb.patient_from_reference = B;
    SimulatedSetupScene sb(sceneBody(), cb);
    std::vector<Frame> fb;
    for (int k = 0; k < 10; ++k) fb.push_back(sb.render(k));
    const SetupResult r = registerSetup(liveSurface(averageFrames(fb), sb.cameraFromRoom()), ref);
    const Eigen::Isometry3d E = r.patient_from_reference.inverse() * (B * A.inverse());
    std::printf(
        "captured reference seed %llu: %.3f mm (%+.2f %+.2f %+.2f), %.3f deg from B A^-1 (%.1f mm, %.1f deg); %zu "
        "vertices, %zu usable, rms %.2f, overlap %.2f, %d it\n",
        (unsigned long long)seed, E.translation().norm(), E.translation().x(), E.translation().y(), E.translation().z(),
        rotationAngleDeg(E), (B * A.inverse()).translation().norm(), rotationAngleDeg(B * A.inverse()),
        ref.points.size(), ref.usableCount(), r.rms_mm, r.overlap, r.iterations);
    EXPECT_LE(E.translation().norm(), 0.5) << "seed " << seed;
    EXPECT_LE(rotationAngleDeg(E), 0.2) << "seed " << seed;
  }
}
