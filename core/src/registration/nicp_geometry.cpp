#include "nicp_geometry.h"

#include <algorithm>
#include <cmath>

#include "tofgate/stats.h"
#include "tofgate/surface/mask_ops.h"
#include "tofgate/surface/plane_detection.h"

namespace tofgate {
namespace nicp_detail {

void PointGrid::build(const std::vector<Vec3>& pts, double cell) {
  pts_ = &pts;
  cell_ = cell;
  lo_ = Vec3::Constant(INFINITY);
  Vec3 hi = Vec3::Constant(-INFINITY);
  for (auto& p : pts) {
    lo_ = lo_.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  for (int k = 0; k < 3; ++k) dims_[k] = std::max(1, static_cast<int>(std::floor((hi[k] - lo_[k]) / cell)) + 1);
  const size_t ncell = static_cast<size_t>(dims_[0]) * dims_[1] * dims_[2];
  start_.assign(ncell + 1, 0);
  std::vector<size_t> cid(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) {
    cid[i] = cellIndex(pts[i]);
    ++start_[cid[i] + 1];
  }
  for (size_t c = 0; c < ncell; ++c) start_[c + 1] += start_[c];
  items_.resize(pts.size());
  std::vector<size_t> fill(start_.begin(), start_.end() - 1);
  for (size_t i = 0; i < pts.size(); ++i) items_[fill[cid[i]]++] = static_cast<int>(i);
}

int PointGrid::nearest(const Vec3& q, double max_dist, double* dist) const {
  int c[3];
  for (int k = 0; k < 3; ++k) c[k] = static_cast<int>(std::floor((q[k] - lo_[k]) / cell_));
  const int rings = static_cast<int>(std::ceil(max_dist / cell_));
  double best = max_dist * max_dist;
  int bi = -1;
  for (int r = 0; r <= rings; ++r) {
    if (bi >= 0 && (r - 1) * cell_ > std::sqrt(best)) break;
    for (int dx = -r; dx <= r; ++dx)
      for (int dy = -r; dy <= r; ++dy)
        for (int dz = -r; dz <= r; ++dz) {
          if (std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != r) continue;
          const int x = c[0] + dx, y = c[1] + dy, z = c[2] + dz;
          if (x < 0 || y < 0 || z < 0 || x >= dims_[0] || y >= dims_[1] || z >= dims_[2]) continue;
          const size_t id = (static_cast<size_t>(z) * dims_[1] + y) * dims_[0] + x;
          for (size_t j = start_[id]; j < start_[id + 1]; ++j) {
            const double d = ((*pts_)[items_[j]] - q).squaredNorm();
            if (d < best) {
              best = d;
              bi = items_[j];
            }
          }
        }
  }
  if (dist) *dist = std::sqrt(best);
  return bi;
}

size_t PointGrid::cellIndex(const Vec3& p) const {
  int c[3];
  for (int k = 0; k < 3; ++k) c[k] = std::clamp(static_cast<int>(std::floor((p[k] - lo_[k]) / cell_)), 0, dims_[k] - 1);
  return (static_cast<size_t>(c[2]) * dims_[1] + c[1]) * dims_[0] + c[0];
}

Cloud makeCloud(const Frame& f) {
  Cloud c;
  c.width = f.width;
  c.height = f.height;
  c.index_of_pixel.assign(f.size(), -1);
  NormalMap nm;
  computeNormals(f, 2, 30.0, nm);
  for (int i = 0; i < static_cast<int>(f.size()); ++i) {
    const Point3f& q = f.points[i];
    if (!q.valid()) continue;
    c.index_of_pixel[i] = static_cast<int>(c.p.size());
    c.raw.emplace_back(1e3 * q.x, 1e3 * q.y, 1e3 * q.z);
    {
      const int u = i % f.width, v = i / f.width;
      Vec3 sum = Vec3::Zero();
      int cnt = 0;
      for (int dv = -2; dv <= 2; ++dv)
        for (int du = -2; du <= 2; ++du) {
          const int uu = u + du, vv = v + dv;
          if (uu < 0 || vv < 0 || uu >= f.width || vv >= f.height) continue;
          const Point3f& r = f.points[static_cast<size_t>(vv) * f.width + uu];
          if (!r.valid() || std::fabs(r.z - q.z) > 0.03f) continue;
          sum += Vec3(r.x, r.y, r.z);
          ++cnt;
        }
      c.p.push_back(cnt >= 9 ? Vec3(1e3 * sum / cnt) : c.raw.back());
    }
    Vec3 n = nm.normals.empty() ? Vec3(NAN, NAN, NAN) : nm.normals[i].cast<double>();
    if (!n.allFinite()) n = Vec3(0, 0, -1);
    if (n.z() > 0) n = -n;  // towards the camera
    c.n.push_back(n.normalized());
    c.pixel.push_back(i);
  }
  // The border ring (2 pixels): closest points there are where the cloud ends, not where
  // the surface is.
  const std::vector<std::uint8_t> ring = borderMask(f, 2);
  c.boundary.assign(c.p.size(), 0);
  for (size_t k = 0; k < c.p.size(); ++k) c.boundary[k] = ring[c.pixel[k]];
  return c;
}

double medianSpacing(const Cloud& c) {
  std::vector<double> d;
  for (size_t k = 0; k < c.p.size(); k += 7) {
    const int i = c.pixel[k];
    if ((i + 1) % c.width != 0 && c.index_of_pixel[i + 1] >= 0)
      d.push_back((c.p[c.index_of_pixel[i + 1]] - c.p[k]).norm());
  }
  return d.empty() ? 5.0 : medianOf(d);
}

Influence markerInfluence(const Cloud& src, const std::vector<Vec3>& markers_mm, const NicpParams& prm) {
  Influence inf;
  inf.by_point.assign(src.p.size(), {});
  double xmin = INFINITY, xmax = -INFINITY;
  for (auto& p : src.p) {
    xmin = std::min(xmin, p.x());
    xmax = std::max(xmax, p.x());
  }
  const double width = xmax - xmin;
  for (size_t m = 0; m < markers_mm.size(); ++m) {
    std::vector<std::pair<double, int>> d;
    d.reserve(src.p.size());
    for (size_t i = 0; i < src.p.size(); ++i) d.emplace_back((src.p[i] - markers_mm[m]).norm(), static_cast<int>(i));
    std::vector<int> chosen;
    if (prm.marker_knn_percent > 0) {
      const size_t k = std::max<size_t>(1, static_cast<size_t>(prm.marker_knn_percent / 100.0 * src.p.size()));
      std::nth_element(d.begin(), d.begin() + std::min(k, d.size() - 1), d.end());
      for (size_t j = 0; j < std::min(k, d.size()); ++j) chosen.push_back(d[j].second);
    } else {
      const double r = (prm.marker_radius_percent > 0 ? prm.marker_radius_percent : 10.0) / 100.0 * width;
      for (auto& x : d)
        if (x.first <= r) chosen.push_back(x.second);
    }
    for (int i : chosen) {
      const double w = 1.0 / std::max(1.0, (src.p[i] - markers_mm[m]).norm());  // inverse distance
      inf.by_point[i].emplace_back(static_cast<int>(m), w);
    }
  }
  return inf;
}

}  // namespace nicp_detail

using nicp_detail::PointGrid;
using nicp_detail::Vec3;

NicpMetrics evaluateRegistration(const Frame& registered, const Frame& target,
                                 const std::vector<Marker>& source_markers, const std::vector<Marker>& target_markers,
                                 const Frame& source, const Frame* source_truth) {
  NicpMetrics m;
  std::vector<Vec3> tp;
  for (auto& q : target.points)
    if (q.valid()) tp.emplace_back(1e3 * q.x, 1e3 * q.y, 1e3 * q.z);
  if (tp.empty()) return m;
  PointGrid g;
  g.build(tp, 8.0);
  std::vector<double> d, truth, before, truth_border, truth_interior, before_border;
  std::vector<unsigned> chosen(tp.size(), 0);
  const std::vector<std::uint8_t> border = borderMask(source, 3);
  m.distance_histogram.assign(41, 0);
  m.distance_map_mm.assign(registered.size(), NAN);
  for (size_t i = 0; i < registered.size(); ++i) {
    const Point3f& r = registered.points[i];
    if (!r.valid()) continue;
    const Vec3 p(1e3 * r.x, 1e3 * r.y, 1e3 * r.z);
    double dist;
    const int q = g.nearest(p, 200.0, &dist);
    if (q < 0) dist = 200.0;
    else ++chosen[q];
    d.push_back(dist);
    m.distance_map_mm[i] = static_cast<float>(dist);
    ++m.distance_histogram[std::min<size_t>(40, static_cast<size_t>(dist / 0.5))];
    if (source_truth && i < source_truth->size() && source_truth->points[i].valid()) {
      const Point3f& t = source_truth->points[i];
      const Vec3 tv(1e3 * t.x, 1e3 * t.y, 1e3 * t.z);
      const double e = (p - tv).norm();
      truth.push_back(e);
      (i < border.size() && border[i] ? truth_border : truth_interior).push_back(e);
      const Point3f& s = source.points[i];
      if (s.valid()) {
        const double b = (Vec3(1e3 * s.x, 1e3 * s.y, 1e3 * s.z) - tv).norm();
        before.push_back(b);
        if (i < border.size() && border[i]) before_border.push_back(b);
      }
    }
  }
  m.points = d.size();
  m.distance_mean_mm = meanOf(d);
  m.distance_p95_mm = percentileOf(d, 0.95);
  unsigned maxc = 0;
  for (unsigned c : chosen) maxc = std::max(maxc, c);
  m.correspondence_histogram.assign(maxc + 1, 0);
  for (unsigned c : chosen) ++m.correspondence_histogram[c];
  m.truth_mean_mm = meanOf(truth);
  m.truth_p95_mm = percentileOf(truth, 0.95);
  m.before_truth_mean_mm = meanOf(before);
  m.truth_border_mean_mm = meanOf(truth_border);
  m.truth_interior_mean_mm = meanOf(truth_interior);
  m.before_truth_border_mean_mm = meanOf(before_border);
  // Markers: the registered position of the source points nearest each source marker,
  // carried by the marker's offset, against the target marker.
  std::vector<double> me, ae;
  for (auto& sm : source_markers)
    for (auto& tm : target_markers) {
      if (sm.id != tm.id) continue;
      std::vector<std::pair<double, size_t>> near;
      for (size_t i = 0; i < source.size(); ++i)
        if (source.points[i].valid() && registered.points[i].valid()) {
          const Point3f& s = source.points[i];
          near.emplace_back((Vec3(s.x, s.y, s.z) - sm.p).norm(), i);
        }
      if (near.empty()) continue;
      const size_t k = std::min<size_t>(9, near.size());
      std::partial_sort(near.begin(), near.begin() + k, near.end());
      for (size_t j = 0; j < k; ++j) {
        const size_t i = near[j].second;
        const Point3f& s = source.points[i];
        const Point3f& r = registered.points[i];
        const Vec3 moved = Vec3(r.x, r.y, r.z) + (sm.p - Vec3(s.x, s.y, s.z));
        const double e = 1e3 * (moved - tm.p).norm();
        if (j == 0) me.push_back(e);
        ae.push_back(e);
      }
    }
  m.marker_error_mm = meanOf(me);
  m.marker_assignment_error_mm = meanOf(ae);
  return m;
}

}  // namespace tofgate
