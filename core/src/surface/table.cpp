#include "tofgate/surface/table.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "../simd_points.h"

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

namespace {

/// A maximal horizontal stretch of candidate pixels, each continuous with its left neighbour;
/// parent: union-find over runs (a root is its own parent).
struct Run {
  std::int32_t row, begin, end;  // [begin, end) columns
  std::int32_t parent;
};

std::int32_t findRoot(std::vector<Run>& runs, std::int32_t x) {
  while (runs[x].parent != x) {
    runs[x].parent = runs[runs[x].parent].parent;
    x = runs[x].parent;
  }
  return x;
}

/// Per pixel of a row: bit 0 = candidate (above the table by more than min_height, below
/// max_height), bit 1 = continuous in depth with the left neighbour, bit 2 = with the one above
/// (SIMD where available, four pixels at a time).
class RowFlags {
 public:
  RowFlags(const Plane& table, const PatientSegmentationParams& p, int width)
      : nx_(static_cast<float>(table.normal.x())),
        ny_(static_cast<float>(table.normal.y())),
        nz_(static_cast<float>(table.normal.z())),
        d_(static_cast<float>(table.distance_m)),
        lo_(static_cast<float>(p.min_height_mm * 1e-3)),
        hi_(static_cast<float>(p.max_height_mm * 1e-3)),
        jump2_(static_cast<float>(std::pow(p.max_depth_jump_mm * 1e-3, 2))),
        flags(width) {}

  void compute(const Point3f* row, const Point3f* up) {
    const int W = static_cast<int>(flags.size());
    const float nx = nx_, ny = ny_, nz = nz_, d = d_, lo = lo_, hi = hi_, jump2 = jump2_;
    auto near = [&](const Point3f& a, const Point3f& b) {
      const float dx = a.x - b.x, dy = a.y - b.y, dz = a.z - b.z;
      return dx * dx + dy * dy + dz * dz <= jump2;  // false if either is invalid (NaN)
    };
    auto one = [&](int u) {
      const Point3f& q = row[u];
      const float h = nx * q.x + ny * q.y + nz * q.z + d;  // NaN for invalid pixels
      flags[u] = static_cast<std::uint8_t>((h > lo && h < hi) | ((u > 0 && near(q, row[u - 1])) << 1) |
                                           ((up && near(q, up[u])) << 2));
    };
    int u = 0;
    one(u++);
#ifdef __SSE2__
    const __m128 vnx = _mm_set1_ps(nx), vny = _mm_set1_ps(ny), vnz = _mm_set1_ps(nz), vd = _mm_set1_ps(d);
    const __m128 vlo = _mm_set1_ps(lo), vhi = _mm_set1_ps(hi), vj2 = _mm_set1_ps(jump2);
    for (; u + 4 <= W; u += 4) {
      __m128 cx, cy, cz, lx, ly, lz;
      simd::load4(row + u, cx, cy, cz);
      simd::load4(row + u - 1, lx, ly, lz);
      const __m128 h = _mm_add_ps(simd::dot4(vnx, vny, vnz, cx, cy, cz), vd);
      const __m128 cand = _mm_and_ps(_mm_cmpgt_ps(h, vlo), _mm_cmplt_ps(h, vhi));
      const __m128 left = simd::near4(cx, cy, cz, lx, ly, lz, vj2);
      __m128 above = _mm_setzero_ps();
      if (up) {
        __m128 ux, uy, uz;
        simd::load4(up + u, ux, uy, uz);
        above = simd::near4(cx, cy, cz, ux, uy, uz, vj2);
      }
      // Lane masks to the flag bits, packed to four bytes.
      __m128i fl = _mm_or_si128(_mm_and_si128(_mm_castps_si128(cand), _mm_set1_epi32(1)),
                                _mm_or_si128(_mm_and_si128(_mm_castps_si128(left), _mm_set1_epi32(2)),
                                             _mm_and_si128(_mm_castps_si128(above), _mm_set1_epi32(4))));
      fl = _mm_packs_epi32(fl, fl);
      fl = _mm_packus_epi16(fl, fl);
      const std::int32_t packed = _mm_cvtsi128_si32(fl);
      std::memcpy(&flags[u], &packed, 4);
    }
#endif
    for (; u < W; ++u) one(u);
  }

 private:
  float nx_, ny_, nz_, d_, lo_, hi_, jump2_;

 public:
  std::vector<std::uint8_t> flags;
};

/// The largest component of the runs (ties: the first in scan order) into pm (mask, count,
/// bounding rows and columns), if it has at least min_points pixels.
void keepLargestComponent(std::vector<Run>& runs, int W, int H, int min_points, PatientMask& pm) {
  std::vector<std::uint32_t> size(runs.size(), 0);
  std::int32_t best = -1;
  std::uint32_t best_n = 0;
  for (size_t r = 0; r < runs.size(); ++r) {
    const std::int32_t root = findRoot(runs, static_cast<std::int32_t>(r));
    size[root] += static_cast<std::uint32_t>(runs[r].end - runs[r].begin);
  }
  for (size_t r = 0; r < runs.size(); ++r)
    if (size[r] > best_n) {
      best_n = size[r];
      best = static_cast<std::int32_t>(r);
    }
  if (best < 0 || static_cast<int>(best_n) < min_points) return;
  int row_min = H, row_max = -1, col_min = W, col_max = -1;
  for (size_t r = 0; r < runs.size(); ++r) {
    if (runs[r].parent != best && findRoot(runs, static_cast<std::int32_t>(r)) != best) continue;
    const Run& run = runs[r];
    std::fill(pm.mask.begin() + static_cast<long>(run.row) * W + run.begin,
              pm.mask.begin() + static_cast<long>(run.row) * W + run.end, std::uint8_t{1});
    row_min = std::min(row_min, run.row);
    row_max = std::max(row_max, run.row);
    col_min = std::min(col_min, run.begin);
    col_max = std::max(col_max, run.end - 1);
  }
  pm.count = best_n;
  pm.row_min = row_min;
  pm.row_max = row_max;
  pm.col_min = col_min;
  pm.col_max = col_max;
}

}  // namespace

PatientMask segmentPatient(const Frame& f, const Plane& table, const PatientSegmentationParams& p) {
  // Connected components of the candidate pixels (above the table by more than min_height,
  // below max_height), 4-connected and depth-continuous, labelled by runs: a run is a maximal
  // horizontal stretch of candidates, each continuous with its left neighbour; runs of
  // consecutive rows join (union-find over runs) where a pixel is continuous with the one
  // above. One pass over the pixels; the rest is per run.
  PatientMask pm;
  const size_t N = f.size();
  const int W = f.width, H = f.height;
  pm.mask.assign(N, 0);
  if (N == 0) return pm;
  std::vector<Run> runs;
  runs.reserve(static_cast<size_t>(H) * 4);
  RowFlags rows(table, p, W);
  const std::vector<std::uint8_t>& flags = rows.flags;
  // Run id of each pixel of the previous and the current row (-1: not a candidate).
  std::vector<std::int32_t> prev(W, -1), cur(W, -1);
  for (int v = 0; v < H; ++v) {
    const Point3f* row = &f.points[static_cast<size_t>(v) * W];
    rows.compute(row, v > 0 ? row - W : nullptr);
    std::int32_t run = -1, last_up = -1;
    for (int u = 0; u < W; ++u) {
      const std::uint8_t fl = flags[u];
      if (!(fl & 1)) {
        if (run >= 0) runs[run].end = u;
        cur[u] = run = -1;
        continue;
      }
      if (run < 0 || !(fl & 2)) {
        if (run >= 0) runs[run].end = u;
        run = static_cast<std::int32_t>(runs.size());
        runs.push_back(Run{v, u, W, run});
        last_up = -1;
      }
      cur[u] = run;
      if ((fl & 4) && prev[u] >= 0 && prev[u] != last_up) {
        last_up = prev[u];  // the rest of this run next to the same upper run: already joined
        const std::int32_t a = findRoot(runs, run), b = findRoot(runs, prev[u]);
        if (a != b) runs[std::max(a, b)].parent = std::min(a, b);
      }
    }
    if (run >= 0) runs[run].end = W;
    std::swap(prev, cur);
  }
  if (runs.empty()) return pm;
  keepLargestComponent(runs, W, H, p.min_points, pm);
  return pm;
}

}  // namespace tofgate
