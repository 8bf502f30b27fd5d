#include "tofgate/stereo/corner_overlay.h"

#include <algorithm>
#include <cmath>

#include "tofgate/registration/nicp.h"
#include "tofgate/stereo/rigid_json.h"
#include "tofgate/surface/ray_distance.h"

namespace tofgate::stereo {

void StereoCornerOverlay::load(const std::string& corners_csv, const std::string& transform_json) {
  const std::vector<Marker> m = readMarkersCsv(corners_csv);
  if (m.empty()) throw std::runtime_error(corners_csv + ": no corners in the file");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (!transform_json.empty()) T = readRigidJson(transform_json, "camera_from_stereo");
  ids_.clear();
  camera_points_m_.clear();
  for (auto& c : m) {
    ids_.push_back(c.id);
    camera_points_m_.push_back(T * c.p);
  }
  source_ = corners_csv;
  transformed_ = !transform_json.empty();
}

void StereoCornerOverlay::clear() {
  ids_.clear();
  camera_points_m_.clear();
  source_.clear();
  transformed_ = false;
}

std::vector<double> StereoCornerOverlay::distancesMm(const Frame& surface) const {
  std::vector<double> d = rayDistancesToSurfaceM(surface, camera_points_m_);
  for (double& v : d) v *= 1e3;
  return d;
}

CornerDistanceSummary StereoCornerOverlay::summarise(const std::vector<double>& distances_mm) {
  CornerDistanceSummary s;
  s.corners = static_cast<int>(distances_mm.size());
  std::vector<double> v;
  for (double x : distances_mm)
    if (std::isfinite(x)) v.push_back(x);
  s.on_surface = static_cast<int>(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.median_mm = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  s.max_abs_mm = std::max(std::abs(v.front()), std::abs(v.back()));
  return s;
}

}  // namespace tofgate::stereo
