#include "tofgate/setup/setup_files.h"

#include <cmath>

#include "tofgate/fs_util.h"
#include "tofgate/stereo/rigid_json.h"

namespace tofgate::setup {

namespace {

Json parseOrThrow(const std::string& path) {
  try {
    return Json::parseFile(path);
  } catch (const JsonError& e) {
    throw SetupError(e.what());
  }
}

Eigen::Isometry3d rigidMember(const Json& j, const std::string& path, const std::string& key, const char* units) {
  const Json* a = j.isObject() ? j.find(key) : nullptr;
  if (!a) throw SetupError(path + ": no '" + key + "' (16 numbers, row-major 4x4, " + units + ")");
  Eigen::Isometry3d T;
  std::string why;
  if (!stereo::rigidFromJsonArray(*a, &T, &why)) throw SetupError(path + ": '" + key + "' " + why);
  return T;
}

void writeOrThrow(const std::string& path, const Json& j) {
  std::string err;
  if (!writeFileAtomic(path, j.dump(2) + "\n", &err)) throw SetupError(path + ": " + err);
}

Json pose6Json(const Pose6& p, bool suffixed) {
  Json j = Json::object();
  j.set(suffixed ? "lat_mm" : "lat", p.lat_mm);
  j.set(suffixed ? "long_mm" : "long", p.long_mm);
  j.set(suffixed ? "vert_mm" : "vert", p.vert_mm);
  j.set(suffixed ? "pitch_deg" : "pitch", p.pitch_deg);
  j.set(suffixed ? "roll_deg" : "roll", p.roll_deg);
  j.set(suffixed ? "yaw_deg" : "yaw", p.yaw_deg);
  return j;
}

}  // namespace

RoomCalibration readRoomJson(const std::string& path) {
  const Json j = parseOrThrow(path);
  RoomCalibration r;
  r.camera_from_room_m = rigidMember(j, path, "camera_from_room", "metres");
  if (r.camera_from_room_m.translation().norm() > 20)
    throw SetupError(path + ": 'camera_from_room' puts the camera " +
                     std::to_string(r.camera_from_room_m.translation().norm()) +
                     " from the isocentre: metres expected, not millimetres");
  r.residual_mm = j.numberOr("residual_mm", NAN);
  r.method = j.stringOr("method", "");
  return r;
}

void writeRoomJson(const std::string& path, const RoomCalibration& room) {
  Json j = Json::object();
  j.set("camera_from_room", stereo::rigidToJsonArray(room.camera_from_room_m));
  j.set("units", "m");
  j.set("residual_mm", room.residual_mm);
  j.set("method", room.method);
  j.set("note",
        "camera_from_room maps points of the room (IEC 61217 fixed system, origin at the isocentre, "
        "metres) into the ToF camera frame (x right, y down, z forward)");
  writeOrThrow(path, j);
}

Json setupToJson(const SetupResult& r, const std::string& reference, const std::string& plan) {
  Json j = Json::object();
  j.set("command", "setup");
  j.set("reference", reference);
  j.set("plan", plan);
  j.set("frame", "IEC 61217 fixed, origin at the isocentre, mm");
  j.set("patient_from_reference_mm", stereo::rigidToJsonArray(r.patient_from_reference));
  const Pose6& p = r.translation_rotation;
  Json t = Json::object();
  t.set("lat", p.lat_mm);
  t.set("long", p.long_mm);
  t.set("vert", p.vert_mm);
  j.set("translation_mm", t);
  Json rot = Json::object();
  rot.set("pitch", p.pitch_deg);
  rot.set("roll", p.roll_deg);
  rot.set("yaw", p.yaw_deg);
  j.set("rotation_deg", rot);
  j.set("rotation_order", "R = Rz(yaw) * Ry(roll) * Rx(pitch), about the isocentre");
  Json c = pose6Json(r.couch_correction, true);
  c.set("matrix_mm", stereo::rigidToJsonArray(r.patient_from_reference.inverse()));
  Json text = Json::array();
  const std::string lines = couchCorrectionText(r.couch_correction);
  size_t a = 0;
  for (size_t b; (b = lines.find('\n', a)) != std::string::npos; a = b + 1) text.push(lines.substr(a, b - a));
  c.set("text", text);
  j.set("couch_correction", c);
  j.set("displacement_at_isocentre_mm", r.patient_from_reference.translation().norm());
  j.set("rotation_angle_deg", rotationAngleDeg(r.patient_from_reference));
  j.set("rms_mm", r.rms_mm);
  j.set("overlap", r.overlap);
  j.set("live_points", static_cast<unsigned long>(r.live_points));
  j.set("inliers", static_cast<unsigned long>(r.inliers));
  j.set("iterations", r.iterations);
  j.set("converged", r.converged);
  j.set("seconds", r.seconds);
  return j;
}

void writeSetupJson(const std::string& path, const Json& setup) { writeOrThrow(path, setup); }

Eigen::Isometry3d readSetupJson(const std::string& path) {
  return rigidMember(parseOrThrow(path), path, "patient_from_reference_mm", "mm");
}

}  // namespace tofgate::setup
