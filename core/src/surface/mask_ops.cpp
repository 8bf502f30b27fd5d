#include "tofgate/surface/mask_ops.h"

#include <algorithm>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace tofgate {

namespace {
// out[i] = a[i] & b[i] & c[i], 16 bytes at a time where SSE2 is there.
void and3(const std::uint8_t* a, const std::uint8_t* b, const std::uint8_t* c, std::uint8_t* out, size_t n) {
  size_t i = 0;
#ifdef __SSE2__
  for (; i + 16 <= n; i += 16) {
    const __m128i x = _mm_and_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(a + i)),
                                    _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + i)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i),
                     _mm_and_si128(x, _mm_loadu_si128(reinterpret_cast<const __m128i*>(c + i))));
  }
#endif
  for (; i < n; ++i) out[i] = a[i] & b[i] & c[i];
}
}  // namespace

void erodeMask(const std::vector<std::uint8_t>& in, int W, int H, int r, std::vector<std::uint8_t>& out,
               std::vector<std::uint8_t>& tmp) {
  const size_t N = static_cast<size_t>(W) * H;
  out.assign(N, 0);
  if (in.size() < N || r < 0 || W < 3 || H < 3) return;
  // r erosions by the 3 x 3 square (= one by the (2r+1)^2 square), each a horizontal then a
  // vertical AND of three (SSE2, 16 pixels at a time).
  std::copy(in.begin(), in.begin() + static_cast<std::ptrdiff_t>(N), out.begin());
  tmp.assign(N, 0);
  for (int it = 0; it < r; ++it) {
    // Horizontal, over the whole image as one row-major run (the wrap-around columns are
    // cleared below).
    and3(out.data(), out.data() + 1, out.data() + 2, tmp.data() + 1, N - 2);
    for (int v = 0; v < H; ++v) {
      tmp[static_cast<size_t>(v) * W] = 0;
      tmp[static_cast<size_t>(v) * W + W - 1] = 0;
    }
    std::fill(out.begin(), out.begin() + W, 0);
    std::fill(out.end() - W, out.end(), 0);
    and3(tmp.data(), tmp.data() + W, tmp.data() + 2 * W, out.data() + W, N - 2 * static_cast<size_t>(W));
  }
}

std::vector<std::uint8_t> validMask(const Frame& f) {
  std::vector<std::uint8_t> m(f.size(), 0);
  for (size_t i = 0; i < f.size(); ++i) m[i] = f.points[i].valid();
  return m;
}

std::vector<std::uint8_t> borderMask(const Frame& f, int r) {
  const std::vector<std::uint8_t> v = validMask(f);
  std::vector<std::uint8_t> e, tmp;
  erodeMask(v, f.width, f.height, r, e, tmp);
  for (size_t i = 0; i < v.size(); ++i) e[i] = v[i] && !e[i];
  return e;
}

}  // namespace tofgate
