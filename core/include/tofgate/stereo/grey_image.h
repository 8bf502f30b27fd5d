#pragma once
// An 8-bit grey image, row-major (what the stereo cameras deliver and the simulator renders).
#include <cstdint>
#include <vector>

namespace tofgate::stereo {

struct GreyImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels;  ///< width * height, row 0 first

  GreyImage() = default;
  GreyImage(int w, int h, std::uint8_t fill = 0) : width(w), height(h), pixels(static_cast<size_t>(w) * h, fill) {}
  std::uint8_t at(int x, int y) const { return pixels[static_cast<size_t>(y) * width + x]; }
  std::uint8_t& at(int x, int y) { return pixels[static_cast<size_t>(y) * width + x]; }
};

}  // namespace tofgate::stereo
