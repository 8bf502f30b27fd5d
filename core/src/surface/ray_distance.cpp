#include "tofgate/surface/ray_distance.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace tofgate {

namespace {

double rangeOf(const Point3f& q) { return std::sqrt(double(q.x) * q.x + double(q.y) * q.y + double(q.z) * q.z); }

double withIntrinsics(const Frame& f, const Eigen::Vector3d& p) {
  const CameraIntrinsics& k = f.intrinsics;
  if (p.z() <= 0) return NAN;
  const double u = k.fx * p.x() / p.z() + k.cx, v = k.fy * p.y() / p.z() + k.cy;
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  if (u0 < 0 || v0 < 0 || u0 + 1 >= f.width || v0 + 1 >= f.height) return NAN;
  const double fu = u - u0, fv = v - v0;
  double sw = 0, sr = 0, rmin = INFINITY, rmax = -INFINITY;
  for (int dv = 0; dv < 2; ++dv)
    for (int du = 0; du < 2; ++du) {
      const Point3f& q = f.at(u0 + du, v0 + dv);
      if (!q.valid()) continue;
      const double w = (du ? fu : 1 - fu) * (dv ? fv : 1 - fv) + 1e-9;
      const double r = rangeOf(q);
      sw += w;
      sr += w * r;
      rmin = std::min(rmin, r);
      rmax = std::max(rmax, r);
    }
  if (sw <= 0 || rmax - rmin > 0.02) return NAN;  // no surface, or a depth edge
  return p.norm() - sr / sw;
}

double byAngle(const Frame& f, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p.normalized();
  std::array<std::pair<double, size_t>, 4> best;
  best.fill({-2.0, 0});
  for (size_t i = 0; i < f.size(); ++i) {
    const Point3f& q = f.points[i];
    if (!q.valid()) continue;
    const double c = (d.x() * q.x + d.y() * q.y + d.z() * q.z) / rangeOf(q);
    if (c > best[3].first) {
      best[3] = {c, i};
      std::sort(best.begin(), best.end(), [](auto& a, auto& b) { return a.first > b.first; });
    }
  }
  const double limit = std::cos(0.5 * M_PI / 180.0);
  double sw = 0, sr = 0;
  for (auto& [c, i] : best) {
    if (c < limit) continue;
    const double w = 1.0 / (std::acos(std::min(1.0, c)) + 1e-6);
    sw += w;
    sr += w * rangeOf(f.points[i]);
  }
  return sw > 0 ? p.norm() - sr / sw : NAN;
}

}  // namespace

double rayDistanceToSurfaceM(const Frame& surface, const Eigen::Vector3d& p) {
  if (!p.allFinite()) return NAN;
  return surface.intrinsics.valid() ? withIntrinsics(surface, p) : byAngle(surface, p);
}

std::vector<double> rayDistancesToSurfaceM(const Frame& surface, const std::vector<Eigen::Vector3d>& pts) {
  std::vector<double> out;
  out.reserve(pts.size());
  for (auto& p : pts) out.push_back(rayDistanceToSurfaceM(surface, p));
  return out;
}

}  // namespace tofgate
