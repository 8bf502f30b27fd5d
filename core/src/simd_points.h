#pragma once
// SSE2 helpers for the per-pixel passes over organized frames (private to core/src).
// Every user keeps a scalar path for targets without SSE2 and for row remainders.
#include <cstdint>
#include <cstring>

#include "tofgate/frame.h"

#ifdef __SSE2__
#include <emmintrin.h>

namespace tofgate::simd {

static_assert(sizeof(Point3f) == 12, "packed xyz expected");

/// Four consecutive xyz points (12 floats) to x, y and z lanes.
inline void load4(const Point3f* p, __m128& X, __m128& Y, __m128& Z) {
  const float* q = &p->x;
  const __m128 m0 = _mm_loadu_ps(q), m1 = _mm_loadu_ps(q + 4), m2 = _mm_loadu_ps(q + 8);
  const __m128 t1 = _mm_shuffle_ps(m1, m2, _MM_SHUFFLE(2, 1, 3, 2));  // x2 y2 x3 y3
  const __m128 t2 = _mm_shuffle_ps(m0, m1, _MM_SHUFFLE(1, 0, 2, 1));  // y0 z0 y1 z1
  X = _mm_shuffle_ps(m0, t1, _MM_SHUFFLE(2, 0, 3, 0));
  Y = _mm_shuffle_ps(t2, t1, _MM_SHUFFLE(3, 1, 2, 0));
  Z = _mm_shuffle_ps(t2, m2, _MM_SHUFFLE(3, 0, 3, 1));
}

/// x, y and z lanes back to four consecutive xyz points (the inverse of load4).
inline void store4(Point3f* p, __m128 X, __m128 Y, __m128 Z) {
  float* q = &p->x;
  const __m128 a = _mm_unpacklo_ps(X, Y), b = _mm_unpackhi_ps(X, Y);  // x0 y0 x1 y1 | x2 y2 x3 y3
  const __m128 t0 = _mm_shuffle_ps(Z, a, _MM_SHUFFLE(2, 2, 0, 0));    // z0 z0 x1 x1
  const __m128 t1 = _mm_shuffle_ps(a, Z, _MM_SHUFFLE(1, 1, 3, 3));    // y1 y1 z1 z1
  const __m128 t2 = _mm_shuffle_ps(Z, b, _MM_SHUFFLE(2, 2, 2, 2));    // z2 z2 x3 x3
  const __m128 t3 = _mm_shuffle_ps(b, Z, _MM_SHUFFLE(3, 3, 3, 3));    // y3 y3 z3 z3
  _mm_storeu_ps(q, _mm_shuffle_ps(a, t0, _MM_SHUFFLE(2, 0, 1, 0)));
  _mm_storeu_ps(q + 4, _mm_shuffle_ps(t1, b, _MM_SHUFFLE(1, 0, 2, 0)));
  _mm_storeu_ps(q + 8, _mm_shuffle_ps(t2, t3, _MM_SHUFFLE(2, 0, 2, 0)));
}

/// Lanes where the squared distance between the two point sets is <= lim2 (false for NaN).
inline __m128 near4(__m128 ax, __m128 ay, __m128 az, __m128 bx, __m128 by, __m128 bz, __m128 lim2) {
  const __m128 dx = _mm_sub_ps(ax, bx), dy = _mm_sub_ps(ay, by), dz = _mm_sub_ps(az, bz);
  return _mm_cmple_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz)), lim2);
}

/// n . p + d per lane.
inline __m128 dot4(__m128 nx, __m128 ny, __m128 nz, __m128 x, __m128 y, __m128 z) {
  return _mm_add_ps(_mm_add_ps(_mm_mul_ps(nx, x), _mm_mul_ps(ny, y)), _mm_mul_ps(nz, z));
}

/// Lanes where x, y and z are all finite (as Point3f::valid).
inline __m128 validMask4(__m128 x, __m128 y, __m128 z) {
  return _mm_cmpeq_ps(_mm_add_ps(_mm_add_ps(_mm_sub_ps(x, x), _mm_sub_ps(y, y)), _mm_sub_ps(z, z)), _mm_setzero_ps());
}

/// Four bytes (0 / non-zero) to lane masks.
inline __m128 byteMask4(const std::uint8_t* b) {
  std::int32_t v;
  std::memcpy(&v, b, 4);
  const __m128i z = _mm_setzero_si128();
  const __m128i w = _mm_unpacklo_epi16(_mm_unpacklo_epi8(_mm_cvtsi32_si128(v), z), z);
  return _mm_castsi128_ps(_mm_cmpgt_epi32(w, z));
}

/// Lane masks to four bytes 0 / 1.
inline void storeByteMask4(std::uint8_t* b, __m128 m) {
  __m128i w = _mm_and_si128(_mm_castps_si128(m), _mm_set1_epi32(1));
  w = _mm_packs_epi32(w, w);
  w = _mm_packus_epi16(w, w);
  const std::int32_t v = _mm_cvtsi128_si32(w);
  std::memcpy(b, &v, 4);
}

/// m ? a : b per lane.
inline __m128 select4(__m128 m, __m128 a, __m128 b) { return _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b)); }

}  // namespace tofgate::simd
#endif
