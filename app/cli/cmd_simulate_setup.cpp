// simulate --structure: the patient of patient setup (issue 33 §4) - the structure set's external
// contour on the couch at the plan's isocentre, displaced by a known shift and rotation about
// the isocentre, seen by a ToF camera at a seed's room pose, breathing on its anterior surface.
// Writes the recording, room.json (the camera's true pose) and setup_truth.json (the truth in
// setup.json's layout). With --board (no structure set needed): the room calibration's 8x5
// chessboard (50 mm squares, first corner at -175,-100,0 mm) instead of the patient.
#include <cstdio>
#include <filesystem>

#include "command.h"
#include "commands.h"
#include "tofgate/devices/simulated_setup_scene.h"
#include "tofgate/numbers.h"
#include "tofgate/planning/dicom_rt.h"
#include "tofgate/recording.h"
#include "tofgate/setup/setup_files.h"

namespace tofgate::cli {

namespace {

Eigen::Vector3d tripleOption(const Command& a, const char* key, const char* example) {
  const std::string s = a.get(key, "0,0,0");
  Eigen::Vector3d v;
  size_t pos = 0;
  for (int k = 0; k < 3; ++k) {
    const size_t e = k < 2 ? s.find(',', pos) : s.size();
    double x = NAN;
    if (e == std::string::npos || !parseNumber(std::string_view(s).substr(pos, e - pos), &x) || !std::isfinite(x))
      throw UsageError(std::string("--") + key + " needs three numbers, e.g. " + example);
    v[k] = x;
    pos = e + 1;
  }
  return v;
}

}  // namespace

int runSimulateSetup(const Command& a) {
  namespace fs = std::filesystem;
  const std::string out = a.positional()[0];
  const double seconds = a.getDouble("seconds");
  if (seconds <= 0 || seconds > 600) throw UsageError("--seconds must be within (0, 600] with --structure");
  const bool board = a.has("board");
  if (!board && !a.has("plan")) throw UsageError("--structure needs --plan (the isocentre and the patient position)");
  const Eigen::Vector3d shift = tripleOption(a, "shift-mm", "3,-5,2 (lat,long,vert mm)");
  const Eigen::Vector3d rot = tripleOption(a, "rotate-deg", "1,-0.5,2 (pitch,roll,yaw degrees)");
  if (shift.cwiseAbs().maxCoeff() > 100) throw UsageError("--shift-mm must be within +-100 mm per axis");
  if (rot.cwiseAbs().maxCoeff() > 15) throw UsageError("--rotate-deg must be within +-15 degrees per angle");
  // The scene's body: the same contours on a finer, shifted grid than a reference built from them.
  planning::Reference body;
  if (!board) {
    const planning::Plan plan = planning::readPlan(a.get("plan"));
    planning::ContourMeshOptions mo;
    mo.spacing_mm = 0.8;
    mo.origin_shift_mm = 0.37;
    body = planning::loadReference(a.get("structure"), &plan, mo);
  }
  SetupSceneConfig cfg;
  cfg.seed = static_cast<std::uint64_t>(a.getInt("seed"));
  cfg.fps = a.getDouble("fps");
  if (cfg.fps < 1 || cfg.fps > 60) throw UsageError("--fps must be within 1..60 with --structure");
  cfg.noise_mm = a.getDouble("noise-mm");
  if (cfg.noise_mm < 0 || cfg.noise_mm > 50) throw UsageError("--noise-mm must be within 0..50");
  cfg.breathing = !a.has("static");
  cfg.abdomen_mm *= a.getDouble("breathing-scale");
  cfg.chest_mm *= a.getDouble("breathing-scale");
  setup::Pose6 p;
  p.lat_mm = shift.x();
  p.long_mm = shift.y();
  p.vert_mm = shift.z();
  p.pitch_deg = rot.x();
  p.roll_deg = rot.y();
  p.yaw_deg = rot.z();
  cfg.patient_from_reference = setup::fromPose6(p);
  cfg.board.enabled = board;
  SimulatedSetupScene scene(body.mesh, cfg);

  RecordingWriterOptions wo;
  wo.fps = cfg.fps;
  wo.source = cfg.board.enabled ? "tofgate-cli simulate --board (room calibration chessboard)"
                                : "tofgate-cli simulate --structure (patient setup)";
  wo.intrinsics = scene.intrinsics();
  if (!parseRecordingLayout(a.get("layout"), &wo.layout) || wo.layout == RecordingLayout::Auto)
    throw UsageError("--layout must be pcd or depth16");
  RecordingWriter writer(out, wo);
  const auto frames = static_cast<std::int64_t>(std::llround(seconds * cfg.fps));
  for (std::int64_t k = 0; k < frames; ++k) writer.append(scene.render(k));
  writer.close();

  setup::RoomCalibration room;
  room.camera_from_room_m = scene.cameraFromRoom();
  room.residual_mm = 0;
  room.method = "simulated (truth), seed " + std::to_string(cfg.seed);
  writeRoomJson((fs::path(out) / "room.json").string(), room);
  Json j = Json::object();
  if (!board) {
    setup::SetupResult truth;
    truth.patient_from_reference = cfg.patient_from_reference;
    truth.translation_rotation = setup::toPose6(cfg.patient_from_reference);
    truth.couch_correction = setup::toPose6(cfg.patient_from_reference.inverse());
    truth.converged = true;
    Json tj = setup::setupToJson(truth, body.description, a.get("plan"));
    tj.set("command", "simulate");
    tj.set("truth", true);
    setup::writeSetupJson((fs::path(out) / "setup_truth.json").string(), tj);
    j.set("truth", (fs::path(out) / "setup_truth.json").string());
    j.set("translation_mm", tj.at("translation_mm"));
    j.set("rotation_deg", tj.at("rotation_deg"));
  }
  j.set("command", "simulate");
  j.set("out", out);
  j.set("frames", static_cast<long long>(frames));
  j.set("layout", toString(writer.layout()));
  j.set("width", cfg.width);
  j.set("height", cfg.height);
  j.set("fps", cfg.fps);
  j.set("seconds", seconds);
  j.set("noise_mm", cfg.noise_mm);
  j.set("board", cfg.board.enabled);
  j.set("room", (fs::path(out) / "room.json").string());
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace tofgate::cli
