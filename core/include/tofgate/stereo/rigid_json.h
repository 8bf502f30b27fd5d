#pragma once
// A rigid transform in a small JSON file: {"<key>": [16 numbers, row-major 4x4, metres],
// "note": "..."}. Named FromTo as everywhere (camera_from_stereo maps points of the stereo
// rig's left camera frame into the ToF camera frame).
#include <Eigen/Geometry>
#include <string>

namespace tofgate::stereo {

void writeRigidJson(const std::string& path, const std::string& key, const Eigen::Isometry3d& T,
                    const std::string& note);
/// Throws StereoError naming the file when the member is missing, not 16 finite numbers, or
/// not a rigid transform (rotation part orthonormal with det +1, last row 0 0 0 1).
Eigen::Isometry3d readRigidJson(const std::string& path, const std::string& key);

}  // namespace tofgate::stereo
