#include "tofgate/frame.h"

#include "simd_points.h"

namespace tofgate {

size_t Frame::validCount() const {
  size_t n = 0, i = 0;
  const size_t N = points.size();
#ifdef __SSE2__
  // Four points at a time: x - x is 0 for finite x, NaN for NaN or +-inf (as Point3f::valid).
  static constexpr std::uint8_t kBits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
  const __m128 zero = _mm_setzero_ps();
  for (; i + 4 <= N; i += 4) {
    __m128 x, y, z;
    simd::load4(&points[i], x, y, z);
    const __m128 s = _mm_add_ps(_mm_add_ps(_mm_sub_ps(x, x), _mm_sub_ps(y, y)), _mm_sub_ps(z, z));
    n += kBits[_mm_movemask_ps(_mm_cmpeq_ps(s, zero))];
  }
#endif
  for (; i < N; ++i) n += points[i].valid();
  return n;
}

const Point3f* Frame::nearestValid(double u, double v, int radius_px) const {
  if (!(std::isfinite(u) && std::isfinite(v)) || radius_px < 0) return nullptr;
  const int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
  int best = -1;
  const Point3f* bp = nullptr;
  for (int dv = -radius_px; dv <= radius_px; ++dv)
    for (int du = -radius_px; du <= radius_px; ++du) {
      const int c = u0 + du, r = v0 + dv;
      if (c < 0 || r < 0 || c >= width || r >= height) continue;
      const Point3f& p = at(c, r);
      const int d2 = du * du + dv * dv;
      if (p.valid() && (best < 0 || d2 < best)) {
        best = d2;
        bp = &p;
      }
    }
  return bp;
}

}  // namespace tofgate
