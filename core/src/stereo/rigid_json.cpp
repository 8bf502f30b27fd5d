#include "tofgate/stereo/rigid_json.h"

#include <cmath>

#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/stereo/camera_model.h"

namespace tofgate::stereo {

Json rigidToJsonArray(const Eigen::Isometry3d& T) {
  Json a = Json::array();
  const Eigen::Matrix4d m = T.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push(m(r, c));
  return a;
}

bool rigidFromJsonArray(const Json& a, Eigen::Isometry3d* out, std::string* why) {
  if (!a.isArray() || a.items().size() != 16) {
    *why = "needs 16 numbers (row-major 4x4)";
    return false;
  }
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) {
    const Json& v = a.items()[i];
    if (!v.isNumber() || !std::isfinite(v.number())) {
      *why = "holds a non-number";
      return false;
    }
    m(i / 4, i % 4) = v.number();
  }
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-5 || R.determinant() < 0 ||
      m.row(3).head<3>().norm() > 1e-9 || std::abs(m(3, 3) - 1) > 1e-9) {
    *why = "is not a rigid transform";
    return false;
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = m.topRightCorner<3, 1>();
  *out = T;
  return true;
}

void writeRigidJson(const std::string& path, const std::string& key, const Eigen::Isometry3d& T,
                    const std::string& note) {
  Json j = Json::object();
  j.set(key, rigidToJsonArray(T));
  j.set("units", "m");
  j.set("note", note);
  std::string err;
  if (!writeFileAtomic(path, j.dump(2) + "\n", &err)) throw StereoError(path + ": " + err);
}

Eigen::Isometry3d readRigidJson(const std::string& path, const std::string& key) {
  Json j;
  try {
    j = Json::parseFile(path);
  } catch (const JsonError& e) {
    throw StereoError(e.what());
  }
  const Json* a = j.isObject() ? j.find(key) : nullptr;
  if (!a || !a->isArray() || a->items().size() != 16)
    throw StereoError(path + ": needs '" + key + "' as 16 numbers (row-major 4x4, metres)");
  Eigen::Isometry3d T;
  std::string why;
  if (!rigidFromJsonArray(*a, &T, &why)) throw StereoError(path + ": '" + key + "' " + why);
  return T;
}

}  // namespace tofgate::stereo
