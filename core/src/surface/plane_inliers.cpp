// PlaneDetector's last stage (plane_stages.h): each plane's inliers at full resolution.
#include <algorithm>
#include <cmath>

#include "../simd_points.h"
#include "plane_stages.h"

namespace tofgate::plane_stages {

namespace {
#ifdef __SSE2__
using simd::load4;
#endif

/// Per-plane sums of the full-resolution inlier pass: the plane and its in-plane axes in
/// single precision, the inlier tolerance, and the running sums (single within a row, double
/// across rows).
struct InlierAcc {
  float nx, ny, nz, d, tight;
  float axx, axy, axz, ayx, ayy, ayz;
  float lo0 = INFINITY, lo1 = INFINITY, hi0 = -INFINITY, hi1 = -INFINITY;
  float rss = 0, rcx = 0, rcy = 0, rcz = 0;  // this row
  double ss = 0, cx = 0, cy = 0, cz = 0;     // all rows
  size_t n = 0;
  void flushRow() {
    ss += rss;
    cx += rcx;
    cy += rcy;
    cz += rcz;
    rss = rcx = rcy = rcz = 0;
  }

  /// Adds the inliers (|height| <= tight; invalid pixels are NaN and never inliers) among
  /// count consecutive points. Branch-free: inliers and outliers interleave on noisy surfaces.
  void addRun(const Point3f* p, int count) {
    int u = 0;
#ifdef __SSE2__
    const __m128 vnx = _mm_set1_ps(nx), vny = _mm_set1_ps(ny), vnz = _mm_set1_ps(nz), vd = _mm_set1_ps(d);
    const __m128 vaxx = _mm_set1_ps(axx), vaxy = _mm_set1_ps(axy), vaxz = _mm_set1_ps(axz);
    const __m128 vayx = _mm_set1_ps(ayx), vayy = _mm_set1_ps(ayy), vayz = _mm_set1_ps(ayz);
    const __m128 vtight = _mm_set1_ps(tight), vabs = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    const __m128 vinf = _mm_set1_ps(INFINITY), vninf = _mm_set1_ps(-INFINITY);
    __m128 sh = _mm_setzero_ps(), sx = _mm_setzero_ps(), sy = _mm_setzero_ps(), sz = _mm_setzero_ps();
    __m128 l0 = vinf, l1 = vinf, h0 = vninf, h1 = vninf;
    for (; u + 4 <= count; u += 4) {
      __m128 X, Y, Z;
      load4(p + u, X, Y, Z);
      const __m128 h =
          _mm_add_ps(_mm_add_ps(_mm_mul_ps(vnx, X), _mm_mul_ps(vny, Y)), _mm_add_ps(_mm_mul_ps(vnz, Z), vd));
      const __m128 in = _mm_cmple_ps(_mm_and_ps(h, vabs), vtight);  // false for NaN
      static constexpr std::uint8_t kBits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
      n += kBits[_mm_movemask_ps(in)];
      sh = _mm_add_ps(sh, _mm_and_ps(in, _mm_mul_ps(h, h)));
      sx = _mm_add_ps(sx, _mm_and_ps(in, X));
      sy = _mm_add_ps(sy, _mm_and_ps(in, Y));
      sz = _mm_add_ps(sz, _mm_and_ps(in, Z));
      const __m128 px = _mm_add_ps(_mm_add_ps(_mm_mul_ps(vaxx, X), _mm_mul_ps(vaxy, Y)), _mm_mul_ps(vaxz, Z));
      const __m128 py = _mm_add_ps(_mm_add_ps(_mm_mul_ps(vayx, X), _mm_mul_ps(vayy, Y)), _mm_mul_ps(vayz, Z));
      l0 = _mm_min_ps(l0, _mm_or_ps(_mm_and_ps(in, px), _mm_andnot_ps(in, vinf)));
      h0 = _mm_max_ps(h0, _mm_or_ps(_mm_and_ps(in, px), _mm_andnot_ps(in, vninf)));
      l1 = _mm_min_ps(l1, _mm_or_ps(_mm_and_ps(in, py), _mm_andnot_ps(in, vinf)));
      h1 = _mm_max_ps(h1, _mm_or_ps(_mm_and_ps(in, py), _mm_andnot_ps(in, vninf)));
    }
    alignas(16) float b[4][4], mm[4][4];
    _mm_store_ps(b[0], sh);
    _mm_store_ps(b[1], sx);
    _mm_store_ps(b[2], sy);
    _mm_store_ps(b[3], sz);
    _mm_store_ps(mm[0], l0);
    _mm_store_ps(mm[1], h0);
    _mm_store_ps(mm[2], l1);
    _mm_store_ps(mm[3], h1);
    for (int j = 0; j < 4; ++j) {
      rss += b[0][j];
      rcx += b[1][j];
      rcy += b[2][j];
      rcz += b[3][j];
      lo0 = std::min(lo0, mm[0][j]);
      hi0 = std::max(hi0, mm[1][j]);
      lo1 = std::min(lo1, mm[2][j]);
      hi1 = std::max(hi1, mm[3][j]);
    }
#endif
    for (; u < count; ++u) {
      const Point3f& q = p[u];
      const float h = nx * q.x + ny * q.y + nz * q.z + d;
      const bool in = std::fabs(h) <= tight;
      n += in;
      const float x = axx * q.x + axy * q.y + axz * q.z, y = ayx * q.x + ayy * q.y + ayz * q.z;
      rss += in ? h * h : 0.0f;
      rcx += in ? q.x : 0.0f;
      rcy += in ? q.y : 0.0f;
      rcz += in ? q.z : 0.0f;
      lo0 = std::min(lo0, in ? x : INFINITY);
      hi0 = std::max(hi0, in ? x : -INFINITY);
      lo1 = std::min(lo1, in ? y : INFINITY);
      hi1 = std::max(hi1, in ? y : -INFINITY);
    }
  }
  bool isInlier(const Point3f& q) const { return std::fabs(nx * q.x + ny * q.y + nz * q.z + d) <= tight; }
};

}  // namespace

std::vector<DetectedPlane> measureInliers(const Frame& f, const Frame& g, int s, const std::vector<GridPlane>& planes,
                                          const PlaneDetectionParams& prm, std::vector<std::int32_t>& label) {
  // --- full resolution: one fused pass counts each plane's inliers, their RMS and the
  // bounding box of their projections (the planes themselves are fitted on the analysis grid,
  // which at <= 7000 points is accurate to a small fraction of a degree). Each full-resolution
  // pixel takes the label of the grid cell it was decimated into; cells without a plane are
  // skipped whole. Per pixel in single precision (heights of ~1 m to 0.1 um), sums per row
  // in single and across rows in double. ---
  const int W = g.width, H = g.height;
  const size_t N = g.size();
  const size_t P = planes.size();
  std::vector<DetectedPlane> result;
  std::vector<DetectedPlane> dps(P);
  std::vector<InlierAcc> acc(P);
  std::vector<PlaneAxes> axes;
  axes.reserve(P);
  for (size_t k = 0; k < P; ++k) {
    dps[k].plane = planes[k].plane;
    axes.emplace_back(dps[k].plane.normal);
    InlierAcc& a = acc[k];
    const Eigen::Vector3d& n = dps[k].plane.normal;
    a.nx = float(n.x());
    a.ny = float(n.y());
    a.nz = float(n.z());
    a.d = float(dps[k].plane.distance_m);
    a.tight = float(std::max(prm.fill_tight_sigma * planes[k].rms, prm.fill_tight_min_mm * 1e-3));
    a.axx = float(axes[k].ax.x());
    a.axy = float(axes[k].ax.y());
    a.axz = float(axes[k].ax.z());
    a.ayx = float(axes[k].ay.x());
    a.ayy = float(axes[k].ay.y());
    a.ayz = float(axes[k].ay.z());
  }
  label.assign(N, -1);
  for (size_t k = 0; k < P; ++k)
    for (auto i : planes[k].px) label[i] = static_cast<int>(k);
  const int FW = f.width, FH = f.height;
  for (int v = 0; v < FH; ++v) {
    const int gv = std::min(v / s, H - 1);
    const int* lrow = &label[static_cast<size_t>(gv) * W];
    const Point3f* prow = &f.points[static_cast<size_t>(v) * FW];
    for (int gu = 0; gu < W;) {
      const int k = lrow[gu];
      if (k < 0) {
        ++gu;
        continue;
      }
      // A run of cells of the same plane.
      int gu1 = gu + 1;
      while (gu1 < W && lrow[gu1] == k) ++gu1;
      InlierAcc& a = acc[static_cast<size_t>(k)];
      const int u0 = gu * s, u1 = gu1 < W ? gu1 * s : FW;
      a.addRun(prow + u0, u1 - u0);
      if (prm.keep_pixels)
        for (int u = u0; u < u1; ++u)
          if (a.isInlier(prow[u])) dps[k].pixels.push_back(static_cast<std::uint32_t>(static_cast<size_t>(v) * FW + u));
      gu = gu1;
    }
    for (InlierAcc& a : acc) a.flushRow();
  }
  for (size_t k = 0; k < P; ++k) {
    const InlierAcc& a = acc[k];
    DetectedPlane& dp = dps[k];
    if (a.n < 3) continue;
    dp.inliers = a.n;
    dp.rms_mm = 1e3 * std::sqrt(a.ss / a.n);
    dp.centroid = Eigen::Vector3d(a.cx, a.cy, a.cz) / static_cast<double>(a.n);
    const double lo[2] = {a.lo0, a.lo1}, hi[2] = {a.hi0, a.hi1};
    axes[k].boxCorners(dp.plane, lo, hi, dp.bbox_corners);
    dp.bbox_size_m[0] = hi[0] - lo[0];
    dp.bbox_size_m[1] = hi[1] - lo[1];
    result.push_back(std::move(dp));
  }
  std::sort(result.begin(), result.end(),
            [](const DetectedPlane& a, const DetectedPlane& b) { return a.inliers > b.inliers; });
  return result;
}

}  // namespace tofgate::plane_stages
