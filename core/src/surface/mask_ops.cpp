#include "tofgate/surface/mask_ops.h"

namespace tofgate {

void erodeMask(const std::vector<std::uint8_t>& in, int W, int H, int r, std::vector<std::uint8_t>& out,
               std::vector<std::uint8_t>& tmp) {
  const size_t N = static_cast<size_t>(W) * H;
  out.assign(N, 0);
  tmp.assign(N, 0);
  if (in.size() < N || r < 0) return;
  const int win = 2 * r + 1;
  // Rows: tmp[u] = 1 iff in[u - r .. u + r] are all 1 (a running count of ones).
  for (int v = 0; v < H; ++v) {
    const std::uint8_t* a = &in[static_cast<size_t>(v) * W];
    std::uint8_t* b = &tmp[static_cast<size_t>(v) * W];
    int ones = 0;
    for (int u = 0; u < W + r; ++u) {
      if (u < W) ones += a[u] != 0;
      if (u - win >= 0) ones -= a[u - win] != 0;
      const int c = u - r;
      if (c >= r && c < W - r) b[c] = ones == win;
    }
  }
  // Columns.
  std::vector<int> ones(W, 0);
  for (int v = 0; v < H + r; ++v) {
    if (v < H)
      for (int u = 0; u < W; ++u) ones[u] += tmp[static_cast<size_t>(v) * W + u];
    if (v - win >= 0)
      for (int u = 0; u < W; ++u) ones[u] -= tmp[static_cast<size_t>(v - win) * W + u];
    const int c = v - r;
    if (c >= r && c < H - r)
      for (int u = 0; u < W; ++u) out[static_cast<size_t>(c) * W + u] = ones[u] == win;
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
