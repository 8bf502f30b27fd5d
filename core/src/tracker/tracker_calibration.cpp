#include "tofgate/tracker/tracker_calibration.h"

#include <cmath>

#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/tracker/tracker_sample.h"

namespace tofgate {

TrackerCalibration readTrackerCalibration(const std::string& path) {
  auto fail = [&](const std::string& why) { return TrackerFormatError(path + ": " + why); };
  Json j;
  try {
    j = Json::parseFile(path);
  } catch (const JsonError& e) {
    throw TrackerFormatError(e.what());
  }
  const Json* m = j.isObject() ? j.find("camera_from_tracker") : nullptr;
  if (!m || !m->isArray()) throw fail("no camera_from_tracker (4x4, metres)");
  std::vector<double> v;
  for (const Json& row : m->items()) {
    if (row.isArray()) {
      for (const Json& x : row.items())
        if (x.isNumber()) v.push_back(x.number());
        else throw fail("camera_from_tracker: not a number");
    } else if (row.isNumber()) {
      v.push_back(row.number());
    } else {
      throw fail("camera_from_tracker: not a number");
    }
  }
  if (v.size() != 16) throw fail("camera_from_tracker has " + std::to_string(v.size()) + " numbers, not 16");
  Eigen::Matrix4d M;
  for (int k = 0; k < 16; ++k) M(k / 4, k % 4) = v[k];
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if (!M.allFinite() || (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0 ||
      (M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-12)
    throw fail("camera_from_tracker is not a rigid transform");
  if (M.topRightCorner<3, 1>().norm() > 10.0)
    throw fail("camera_from_tracker translates by " + std::to_string(M.topRightCorner<3, 1>().norm()) +
               " m: millimetres written as metres?");
  TrackerCalibration c;
  c.camera_from_tracker.matrix() = M;
  const Json* lag = j.find("lag_s");
  if (!lag || !lag->isNumber() || !std::isfinite(lag->number())) throw fail("no finite lag_s");
  c.lag_s = lag->number();
  c.fre_mm = j.numberOr("fre_mm", -1);
  c.tre_mm = j.numberOr("tre_mm", -1);
  c.markers_used = static_cast<int>(j.numberOr("markers_used", 0));
  return c;
}

void writeTrackerCalibration(const std::string& path, const TrackerCalibration& c, bool truth_file) {
  Json j = Json::object();
  Json m = Json::array();
  for (int r = 0; r < 4; ++r) {
    Json row = Json::array();
    for (int k = 0; k < 4; ++k) row.push(c.camera_from_tracker.matrix()(r, k));
    m.push(row);
  }
  j.set("camera_from_tracker", m);
  j.set("units", "metres; maps tracker-frame points into the ToF camera frame");
  j.set("lag_s", c.lag_s);
  if (truth_file) {
    j.set("clock_offset_s", -c.lag_s);
    j.set("note", "simulator truth: tracker time = camera time + clock_offset_s");
  } else {
    j.set("fre_mm", c.fre_mm);
    j.set("tre_mm", c.tre_mm);
    j.set("markers_used", c.markers_used);
  }
  std::string err;
  if (!writeFileAtomic(path, j.dump(2) + "\n", &err)) throw TrackerFormatError(path + ": " + err);
}

}  // namespace tofgate
