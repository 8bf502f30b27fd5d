#pragma once
// A rigid transform in a small JSON file: {"<key>": [16 numbers, row-major 4x4, metres],
// "note": "..."}. Named FromTo as everywhere (camera_from_stereo maps points of the stereo
// rig's left camera frame into the ToF camera frame).
#include <Eigen/Geometry>
#include <string>

#include "tofgate/json.h"

namespace tofgate::stereo {

void writeRigidJson(const std::string& path, const std::string& key, const Eigen::Isometry3d& T,
                    const std::string& note);
/// Throws StereoError naming the file when the member is missing, not 16 finite numbers, or
/// not a rigid transform (rotation part orthonormal with det +1, last row 0 0 0 1).
Eigen::Isometry3d readRigidJson(const std::string& path, const std::string& key);

/// The 4x4 as a JSON array of 16 numbers, row-major (every rigid transform tofgate writes:
/// stereo.json, room.json, setup.json).
Json rigidToJsonArray(const Eigen::Isometry3d& T);
/// The inverse of rigidToJsonArray: false, with the reason in *why, when a is not 16 finite
/// numbers or not a rigid transform (rotation orthonormal with det +1, last row 0 0 0 1).
bool rigidFromJsonArray(const Json& a, Eigen::Isometry3d* out, std::string* why);

}  // namespace tofgate::stereo
