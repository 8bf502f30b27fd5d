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
  if (n_ >= 3) {
    Plane m = *mean();
    if (m.normal.dot(p.normal) < std::cos(3.0 * M_PI / 180.0) || std::fabs(m.distance_m - p.distance_m) > 0.03)
      return;  // an outlier estimate (a frame where something else won)
  }
  sum_n_ += p.normal;
  sum_d_ += p.distance_m;
  ++n_;
}

std::optional<Plane> TableEstimator::mean() const {
  if (n_ == 0) return std::nullopt;
  Plane m;
  m.normal = sum_n_.normalized();
  m.distance_m = sum_d_ / n_;
  return m;
}

PatientMask segmentPatient(const Frame& f, const Plane& table, const PatientSegmentationParams& p) {
  PatientMask pm;
  const size_t N = f.size();
  const int W = f.width, H = f.height;
  std::vector<std::int32_t> comp(N, -1);
  std::vector<std::uint8_t> cand(N, 0);
  const double lo = p.min_height_mm * 1e-3, hi = p.max_height_mm * 1e-3;
  for (size_t i = 0; i < N; ++i) {
    const Point3f& q = f.points[i];
    if (!q.valid()) continue;
    const double h = table.heightOf(Eigen::Vector3d(q.x, q.y, q.z));
    cand[i] = h > lo && h < hi;
  }
  const float jump2 = static_cast<float>(std::pow(p.max_depth_jump_mm * 1e-3, 2));
  std::vector<std::uint32_t> queue;
  std::vector<size_t> sizes;
  for (size_t s = 0; s < N; ++s) {
    if (!cand[s] || comp[s] >= 0) continue;
    const int id = static_cast<int>(sizes.size());
    queue.clear();
    queue.push_back(static_cast<std::uint32_t>(s));
    comp[s] = id;
    for (size_t head = 0; head < queue.size(); ++head) {
      const std::uint32_t i = queue[head];
      const int u = static_cast<int>(i % W), v = static_cast<int>(i / W);
      const Point3f& a = f.points[i];
      auto visit = [&](std::uint32_t j) {
        if (!cand[j] || comp[j] >= 0) return;
        const Point3f& b = f.points[j];
        const float dx = a.x - b.x, dy = a.y - b.y, dz = a.z - b.z;
        if (dx * dx + dy * dy + dz * dz > jump2) return;
        comp[j] = id;
        queue.push_back(j);
      };
      if (u > 0) visit(i - 1);
      if (u + 1 < W) visit(i + 1);
      if (v > 0) visit(i - W);
      if (v + 1 < H) visit(i + W);
    }
    sizes.push_back(queue.size());
  }
  if (sizes.empty()) {
    pm.mask.assign(N, 0);
    return pm;
  }
  const int best = static_cast<int>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
  pm.mask.assign(N, 0);
  if (static_cast<int>(sizes[best]) < p.min_points) return pm;
  pm.row_min = H;
  pm.col_min = W;
  for (size_t i = 0; i < N; ++i) {
    if (comp[i] != best) continue;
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
