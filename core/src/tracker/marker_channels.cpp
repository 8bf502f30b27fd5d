#include "tofgate/tracker/marker_channels.h"

#include <algorithm>
#include <cmath>

namespace tofgate {

TableFrame TableFrame::from(const Plane& table, HeadDirection head) {
  TableFrame f;
  f.ap = table.normal.normalized();
  Eigen::Vector3d img(0, -1, 0);
  switch (head) {
    case HeadDirection::Up: img = {0, -1, 0}; break;
    case HeadDirection::Down: img = {0, 1, 0}; break;
    case HeadDirection::Left: img = {-1, 0, 0}; break;
    case HeadDirection::Right: img = {1, 0, 0}; break;
  }
  f.si = (img - img.dot(f.ap) * f.ap).normalized();
  f.rl = f.si.cross(f.ap);
  f.origin_m = -table.distance_m * f.ap;  // height(origin) = n.origin + d = 0
  return f;
}

Eigen::Vector3d TableFrame::apSiRlMm(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d q = p - origin_m;
  return 1e3 * Eigen::Vector3d(ap.dot(q), si.dot(q), rl.dot(q));
}

TrackerSync::TrackerSync(const TrackerRecording& rec, double lag_s, double max_gap_s)
    : rec_(rec), lag_s_(lag_s), max_gap_s_(max_gap_s) {
  for (const TrackerSample& s : rec.samples) t_camera_.push_back(s.t_s + lag_s_);
}

bool TrackerSync::at(const std::string& tool, double t, Eigen::Vector3d* p, std::string* why) const {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (t_camera_.empty()) return fail("no tracker data");
  const size_t hi0 = static_cast<size_t>(std::lower_bound(t_camera_.begin(), t_camera_.end(), t) - t_camera_.begin());
  // The nearest OK sample at or before t, and at or after t, within the gap.
  long before = -1, after = -1;
  ToolStatus last_status = ToolStatus::Missing;
  bool seen = false;
  for (long k = static_cast<long>(std::min(hi0, t_camera_.size() - 1)); k >= 0 && t - t_camera_[k] <= max_gap_s_; --k) {
    if (t_camera_[k] > t) continue;
    const ToolPose* tp = rec_.samples[k].find(tool);
    if (tp && !seen) {
      last_status = tp->status;
      seen = true;
    }
    if (tp && tp->ok()) {
      before = k;
      break;
    }
  }
  for (size_t k = hi0; k < t_camera_.size() && t_camera_[k] - t <= max_gap_s_; ++k) {
    const ToolPose* tp = rec_.samples[k].find(tool);
    if (tp && tp->ok()) {
      after = static_cast<long>(k);
      break;
    }
  }
  if (before < 0 || after < 0 || t_camera_[after] - t_camera_[before] > max_gap_s_) {
    if (seen && last_status == ToolStatus::OutOfView) return fail(tool + " out of view");
    if (seen && last_status == ToolStatus::Missing) return fail(tool + " missing");
    return fail("no tracker data for " + tool + " within " + std::to_string(static_cast<int>(max_gap_s_ * 1000)) +
                " ms");
  }
  const Eigen::Vector3d& a = rec_.samples[before].find(tool)->p_mm;
  const Eigen::Vector3d& b = rec_.samples[after].find(tool)->p_mm;
  const double span = t_camera_[after] - t_camera_[before];
  const double w = span > 0 ? (t - t_camera_[before]) / span : 0.0;
  *p = (1 - w) * a + w * b;
  return true;
}

std::vector<Marker> trackerLandmarks(const TrackerRecording& rec, const TrackerCalibration& cal, double t) {
  const TrackerSync sync(rec, cal.lag_s);
  std::vector<Marker> out;
  for (size_t k = 0; k < rec.tools.size(); ++k) {
    Eigen::Vector3d p;
    if (sync.at(rec.tools[k], t, &p))
      out.push_back(Marker{static_cast<int>(k) + 1, cal.camera_from_tracker * (1e-3 * p)});
  }
  return out;
}

std::vector<std::string> markerChannelColumns(const std::string& tool) {
  return {tool + "_ap_mm", tool + "_si_mm", tool + "_rl_mm"};
}

}  // namespace tofgate
