#include "tofgate/surface/table.h"

#include <algorithm>
#include <cmath>

namespace tofgate {

int chooseTable(std::vector<DetectedPlane>& planes, size_t valid_pixels, const TableDetectionParams& p) {
  const double cos_par = std::cos(p.parallel_deg * M_PI / 180.0);
  std::vector<size_t> cand;
  for (size_t i = 0; i < planes.size(); ++i) {
    planes[i].is_table = false;
    if (planes[i].inliers < p.min_fraction * valid_pixels) continue;
    bool behind = false;  // the floor seen past the table edge
    for (size_t j = 0; j < planes.size() && !behind; ++j) {
      if (i == j || planes[j].inliers * 10 < planes[i].inliers) continue;
      if (planes[i].plane.normal.dot(planes[j].plane.normal) < cos_par) continue;
      behind = planes[i].plane.distance_m > planes[j].plane.distance_m + p.behind_m;
    }
    if (!behind) cand.push_back(i);
  }
  if (cand.empty()) return -1;
  // The largest candidate sets the orientation; the table is the farthest plane parallel to it
  // (whatever lies on the table - a patient's flat chest, a box - is nearer the camera).
  size_t largest = cand[0];
  for (size_t i : cand)
    if (planes[i].inliers > planes[largest].inliers) largest = i;
  size_t best = largest;
  for (size_t i : cand)
    if (planes[i].plane.normal.dot(planes[largest].plane.normal) >= cos_par &&
        planes[i].plane.distance_m > planes[best].plane.distance_m)
      best = i;
  planes[best].is_table = true;
  return static_cast<int>(best);
}

void TableEstimator::add(const Plane& p) {
  if (est_.size() < 200) est_.push_back(p);
}

size_t TableEstimator::bestCluster(std::vector<size_t>* members) const {
  const double cos3 = std::cos(3.0 * M_PI / 180.0);
  auto agree = [&](const Plane& a, const Plane& b) {
    return a.normal.dot(b.normal) >= cos3 && std::fabs(a.distance_m - b.distance_m) <= 0.03;
  };
  size_t best = 0, best_n = 0;
  for (size_t i = 0; i < est_.size(); ++i) {
    size_t n = 0;
    for (const auto& e : est_) n += agree(est_[i], e);
    if (n > best_n) {
      best_n = n;
      best = i;
    }
  }
  if (members) {
    members->clear();
    for (size_t j = 0; j < est_.size(); ++j)
      if (agree(est_[best], est_[j])) members->push_back(j);
  }
  return best_n;
}

size_t TableEstimator::count() const { return est_.empty() ? 0 : bestCluster(nullptr); }

std::optional<Plane> TableEstimator::mean() const {
  if (est_.empty()) return std::nullopt;
  std::vector<size_t> m;
  bestCluster(&m);
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  double d = 0;
  for (size_t j : m) {
    n += est_[j].normal;
    d += est_[j].distance_m;
  }
  Plane out;
  out.normal = n.normalized();
  out.distance_m = d / m.size();
  return out;
}

PatientMask segmentPatient(const Frame& f, const Plane& table, const PatientSegmentationParams& p) {
  // Two-pass connected components with union-find over the candidate pixels (above the table
  // by more than min_height, below max_height), 4-connected and depth-continuous.
  PatientMask pm;
  const size_t N = f.size();
  const int W = f.width, H = f.height;
  pm.mask.assign(N, 0);
  if (N == 0) return pm;
  const float nx = static_cast<float>(table.normal.x()), ny = static_cast<float>(table.normal.y()),
              nz = static_cast<float>(table.normal.z()), d = static_cast<float>(table.distance_m);
  const float lo = static_cast<float>(p.min_height_mm * 1e-3), hi = static_cast<float>(p.max_height_mm * 1e-3);
  const float jump2 = static_cast<float>(std::pow(p.max_depth_jump_mm * 1e-3, 2));
  std::vector<std::int32_t> parent(N, -1);  // -1: not a candidate
  auto find = [&](std::int32_t x) {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];
      x = parent[x];
    }
    return x;
  };
  auto unite = [&](std::int32_t a, std::int32_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  };
  auto near = [&](const Point3f& a, const Point3f& b) {
    const float dx = a.x - b.x, dy = a.y - b.y, dz = a.z - b.z;
    return dx * dx + dy * dy + dz * dz <= jump2;
  };
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const size_t i = static_cast<size_t>(v) * W + u;
      const Point3f& q = f.points[i];
      if (!q.valid()) continue;
      const float h = nx * q.x + ny * q.y + nz * q.z + d;
      if (!(h > lo && h < hi)) continue;
      parent[i] = static_cast<std::int32_t>(i);
      if (u > 0 && parent[i - 1] >= 0 && near(q, f.points[i - 1])) unite(static_cast<std::int32_t>(i), static_cast<std::int32_t>(i - 1));
      if (v > 0 && parent[i - W] >= 0 && near(q, f.points[i - W])) unite(static_cast<std::int32_t>(i), static_cast<std::int32_t>(i - W));
    }
  }
  std::vector<std::uint32_t> size(N, 0);
  std::int32_t best = -1;
  std::uint32_t best_n = 0;
  for (size_t i = 0; i < N; ++i) {
    if (parent[i] < 0) continue;
    const std::int32_t r = find(static_cast<std::int32_t>(i));
    parent[i] = r;
    if (++size[r] > best_n) {
      best_n = size[r];
      best = r;
    }
  }
  if (best < 0 || static_cast<int>(best_n) < p.min_points) return pm;
  pm.row_min = H;
  pm.col_min = W;
  for (size_t i = 0; i < N; ++i) {
    if (parent[i] != best) continue;
    pm.mask[i] = 1;
    ++pm.count;
    const int u = static_cast<int>(i % W), v = static_cast<int>(i / W);
    pm.row_min = std::min(pm.row_min, v);
    pm.row_max = std::max(pm.row_max, v);
    pm.col_min = std::min(pm.col_min, u);
    pm.col_max = std::max(pm.col_max, u);
  }
  return pm;
}

}  // namespace tofgate
