#pragma once
// 16-bit greyscale PNG in memory (libpng), for the compact recording layout (recording.h).
// Internal to tofgate_core. Pixels are host-order uint16, row-major; text chunks are tEXt
// key/value pairs (Latin-1, keys <= 79 bytes).
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace tofgate::png16 {

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint16_t> pixels;
  std::vector<std::pair<std::string, std::string>> text;
  std::string textValue(const std::string& key) const {
    for (auto& kv : text)
      if (kv.first == key) return kv.second;
    return {};
  }
};

/// PNG bytes of a 16-bit grey image; zlib_level 0..9. Throws std::runtime_error.
std::string encode(const Image& image, int zlib_level);
/// Decodes a 16-bit grey PNG (anything else is refused). `what` names it in errors. Throws
/// std::runtime_error.
Image decode(const std::string& bytes, const std::string& what);

struct Header {
  int width = 0, height = 0, bit_depth = 0, color_type = 0;
};
/// Without decoding: the signature, the IHDR chunk, and the IEND chunk at the very end (a
/// truncated file fails). false with a reason naming the file.
bool checkComplete(const std::string& path, Header* header, std::string* error);

}  // namespace tofgate::png16
