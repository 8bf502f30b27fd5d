// simulate --structure: the patient of patient setup (issue 33 §4) - the structure set's external
// contour on the couch at the plan's isocentre, displaced by a known shift and rotation about
// the isocentre, seen by a ToF camera at a seed's room pose, breathing on its anterior surface.
// Writes the recording, room.json (the camera's true pose) and setup_truth.json (the truth in
// setup.json's layout). With --board (no structure set needed): the room calibration's 8x5
// chessboard (50 mm squares, first corner at -175,-100,0 mm) instead of the patient.
#include <cmath>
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
  const std::vector<double> v = numberList(a.get(key, "0,0,0"), 3, std::string("--") + key, example);
  return Eigen::Vector3d(v[0], v[1], v[2]);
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
  // Intrafraction motion (issue 34): a drift and a sudden shift on top of the displacement.
  const bool moving = a.has("drift-mm") || a.has("drift-deg") || a.has("step-mm") || a.has("step-deg");
  SetupMotion motion;
  if (moving) {
    if (board) throw UsageError("--drift-* and --step-* need --structure, not --board");
    auto pose = [&](const char* mm, const char* deg) {
      const Eigen::Vector3d t = tripleOption(a, mm, "0,2,0 (lat,long,vert mm)");
      const Eigen::Vector3d r = tripleOption(a, deg, "0,1,0 (pitch,roll,yaw degrees)");
      if (t.cwiseAbs().maxCoeff() > 50 || r.cwiseAbs().maxCoeff() > 10)
        throw UsageError(std::string("--") + mm + " / --" + deg + " must be within +-50 mm and +-10 degrees");
      setup::Pose6 q;
      q.lat_mm = t.x(), q.long_mm = t.y(), q.vert_mm = t.z();
      q.pitch_deg = r.x(), q.roll_deg = r.y(), q.yaw_deg = r.z();
      return q;
    };
    motion.drift = pose("drift-mm", "drift-deg");
    motion.drift_s = a.getDouble("drift-s", seconds);
    if (!(motion.drift_s > 0)) throw UsageError("--drift-s must be > 0");
    if (a.has("step-mm") || a.has("step-deg")) {
      motion.step = pose("step-mm", "step-deg");
      motion.step_at_s = a.getDouble("step-at");
      motion.step_s = a.getDouble("step-s");
      if (!(motion.step_at_s >= 0 && motion.step_s >= 0 && motion.step_s <= 10))
        throw UsageError("--step-at must be >= 0 and --step-s within 0..10 s");
    }
    cfg.motion = [motion](double t) { return motion.transform(t); };
  }
  // Deep-inspiration breath hold (issue 34 §4): the reference is the breath-hold surface; the
  // patient breathes freely --free-offset-mm below it, holds from --hold-at for --hold-s while the
  // chest sags by --hold-sag-mm (linearly), then breathes freely again.
  const bool dibh = a.has("hold-at");
  if (dibh) {
    if (board) throw UsageError("--hold-at needs --structure, not --board");
    const double at = a.getDouble("hold-at"), len = a.getDouble("hold-s"), sag = a.getDouble("hold-sag-mm");
    const double free_mm = a.getDouble("free-offset-mm");
    if (!(at >= 0 && len > 0 && len <= 120 && std::fabs(sag) <= 20 && free_mm <= 0 && free_mm >= -40))
      throw UsageError(
          "--hold-at must be >= 0, --hold-s within (0, 120], --hold-sag-mm within +-20, --free-offset-mm within "
          "-40..0 mm");
    const double period = cfg.period_s;
    cfg.breathing_level = [=](double t) {
      return t >= at && t < at + len ? 0.0 : std::pow(std::sin(3.14159265358979 * t / period), 2);
    };
    cfg.surface_offset_mm = [=](double t) { return t >= at && t < at + len ? -sag * (t - at) / len : free_mm; };
  }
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
  // The truth of every frame when the patient moves: motion_truth.csv, t in s and the six numbers
  // of patient_from_reference (room, mm and degrees), the dev_* channels' truth.
  std::string truth_csv = "t,lat_mm,long_mm,vert_mm,pitch_deg,roll_deg,yaw_deg\n";
  for (std::int64_t k = 0; k < frames; ++k) {
    const Frame f = scene.render(k);
    if (moving) {
      const setup::Pose6 q = setup::toPose6(scene.truthAt(f.timestamp_s));
      truth_csv += formatFixed(f.timestamp_s, 6);
      for (double v : {q.lat_mm, q.long_mm, q.vert_mm, q.pitch_deg, q.roll_deg, q.yaw_deg})
        truth_csv += "," + formatFixed(v, 4);
      truth_csv += "\n";
    }
    writer.append(f);
  }
  writer.close();
  if (moving) writeTextOrThrow((fs::path(out) / "motion_truth.csv").string(), truth_csv);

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
  if (moving) j.set("motion_truth", (fs::path(out) / "motion_truth.csv").string());
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace tofgate::cli
