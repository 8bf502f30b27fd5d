// LZF compressor/decompressor compatible with liblzf's stream format (used by PCD
// binary_compressed). Written from the format description: a control byte < 32 starts a literal
// run of ctrl+1 bytes; otherwise the top 3 bits are a length (7 = extended by one byte) and the
// low 5 bits plus the next byte a back offset - 1; a back reference copies length + 2 bytes.
#include "tofgate/lzf.h"

#include <cstring>
#include <vector>

namespace tofgate::lzf {

namespace {
constexpr size_t kMaxLiteral = 32;
constexpr size_t kMaxOffset = 1 << 13;
constexpr size_t kMaxRef = (1 << 8) + (1 << 3);  // 264
constexpr int kHashBits = 14;

inline std::uint32_t hash3(const std::uint8_t* p) {
  std::uint32_t v = (std::uint32_t(p[0]) << 16) | (std::uint32_t(p[1]) << 8) | p[2];
  return (v * 2654435761u) >> (32 - kHashBits);
}
}  // namespace

std::string compress(const std::uint8_t* in, size_t n) {
  std::string out;
  out.reserve(n + n / 16 + 64);
  std::vector<std::int64_t> table(size_t(1) << kHashBits, -1);
  size_t lit_start = 0;  // start of the pending literal run
  auto flush_literals = [&](size_t end) {
    while (lit_start < end) {
      size_t run = std::min(kMaxLiteral, end - lit_start);
      out.push_back(static_cast<char>(run - 1));
      out.append(reinterpret_cast<const char*>(in + lit_start), run);
      lit_start += run;
    }
  };
  size_t i = 0;
  while (i + 2 < n) {
    std::uint32_t h = hash3(in + i);
    std::int64_t ref = table[h];
    table[h] = static_cast<std::int64_t>(i);
    if (ref >= 0 && i - static_cast<size_t>(ref) <= kMaxOffset && std::memcmp(in + ref, in + i, 3) == 0) {
      size_t off = i - static_cast<size_t>(ref) - 1;
      size_t maxlen = std::min(kMaxRef, n - i);
      size_t len = 3;
      while (len < maxlen && in[ref + len] == in[i + len]) ++len;
      flush_literals(i);
      size_t l = len - 2;
      if (l < 7) {
        out.push_back(static_cast<char>((l << 5) | (off >> 8)));
      } else {
        out.push_back(static_cast<char>((7 << 5) | (off >> 8)));
        out.push_back(static_cast<char>(l - 7));
      }
      out.push_back(static_cast<char>(off & 0xff));
      // Index a few positions inside the match so later data can refer to it.
      size_t end = i + len;
      for (size_t k = i + 1; k + 2 < n && k < end; k += (len > 16 ? 4 : 1)) table[hash3(in + k)] = k;
      i = end;
      lit_start = i;
    } else {
      ++i;
    }
  }
  flush_literals(n);
  return out;
}

bool decompress(const std::uint8_t* in, size_t n, std::uint8_t* out, size_t out_size) {
  size_t ip = 0, op = 0;
  while (ip < n) {
    unsigned ctrl = in[ip++];
    if (ctrl < 32) {
      size_t run = ctrl + 1;
      if (ip + run > n || op + run > out_size) return false;
      std::memcpy(out + op, in + ip, run);
      ip += run;
      op += run;
    } else {
      size_t len = ctrl >> 5;
      if (len == 7) {
        if (ip >= n) return false;
        len += in[ip++];
      }
      if (ip >= n) return false;
      size_t off = ((ctrl & 0x1f) << 8) + in[ip++] + 1;
      len += 2;
      if (off > op || op + len > out_size) return false;
      for (size_t k = 0; k < len; ++k, ++op) out[op] = out[op - off];  // may overlap
    }
  }
  return op == out_size;
}

}  // namespace tofgate::lzf
