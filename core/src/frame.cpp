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

}  // namespace tofgate
