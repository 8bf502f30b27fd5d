#pragma once
// room.json and setup.json (DESIGN.md "Room and plan"): one reader and writer each, for the
// CLI and the workstation. Numbers are written without the locale.
//
// room.json: {"camera_from_room": [16 numbers, row-major 4x4, metres; maps room points into the
//   ToF camera frame], "residual_mm": r, "method": "...", "note": "..."}
// setup.json: {"patient_from_reference_mm": [16, row-major, room mm: takes the reference onto
//   the live surface], "translation_mm": {"lat","long","vert"}, "rotation_deg": {"pitch",
//   "roll","yaw"}, "rotation_order": "R = Rz(yaw) Ry(roll) Rx(pitch)", "couch_correction":
//   {"lat_mm",...,"yaw_deg", "matrix_mm": [16], "text": [...]}, "rms_mm", "overlap", ...}
#include <Eigen/Geometry>
#include <string>

#include "tofgate/json.h"
#include "tofgate/setup/setup_registration.h"

namespace tofgate::setup {

struct RoomCalibration {
  Eigen::Isometry3d camera_from_room_m = Eigen::Isometry3d::Identity();
  double residual_mm = 0;
  std::string method;  ///< e.g. "simulated (truth)", "chessboard"
};

/// Throws SetupError naming the file (missing member, not 16 finite numbers, not rigid).
RoomCalibration readRoomJson(const std::string& path);
/// Atomic write; throws SetupError.
void writeRoomJson(const std::string& path, const RoomCalibration& room);

/// The setup result as setup.json's object (also the CLI's summary line); reference and plan
/// describe the inputs.
Json setupToJson(const SetupResult& r, const std::string& reference, const std::string& plan);
/// Writes setupToJson's object (with whatever the caller added) as setup.json, atomically.
/// Throws SetupError.
void writeSetupJson(const std::string& path, const Json& setup);
/// Reads setup.json's patient_from_reference_mm (the rest is derived). Throws SetupError.
Eigen::Isometry3d readSetupJson(const std::string& path);

}  // namespace tofgate::setup
