#include "tofgate/stereo/amplitude_board.h"

#include <algorithm>
#include <cmath>

namespace tofgate::stereo {

GreyImage amplitudeImage(const Frame& f, int scale) {
  scale = std::clamp(scale, 1, 8);
  std::vector<float> a;
  a.reserve(f.amplitude.size());
  for (size_t i = 0; i < f.amplitude.size(); ++i)
    if (f.points[i].valid() && std::isfinite(f.amplitude[i])) a.push_back(f.amplitude[i]);
  float lo = 0, hi = 1;
  if (!a.empty()) {
    std::sort(a.begin(), a.end());
    lo = a[a.size() / 100];
    hi = a[a.size() - 1 - a.size() / 100];
  }
  if (!(hi > lo)) hi = lo + 1;
  auto at = [&](int u, int v) {
    u = std::clamp(u, 0, f.width - 1);
    v = std::clamp(v, 0, f.height - 1);
    const float x = f.amplitude[static_cast<size_t>(v) * f.width + u];
    return std::isfinite(x) ? static_cast<double>(x) : static_cast<double>(lo);
  };
  GreyImage img(f.width * scale, f.height * scale);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      // The output pixel centre in the frame's pixels.
      const double u = (x + 0.5) / scale - 0.5, v = (y + 0.5) / scale - 0.5;
      const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
      const double s = u - u0, t = v - v0;
      const double val = (1 - s) * (1 - t) * at(u0, v0) + s * (1 - t) * at(u0 + 1, v0) + (1 - s) * t * at(u0, v0 + 1) +
                         s * t * at(u0 + 1, v0 + 1);
      img.at(x, y) = static_cast<std::uint8_t>(std::clamp(255.0 * (val - lo) / (hi - lo), 0.0, 255.0));
    }
  return img;
}

BoardDetection detectBoardInAmplitude(const Frame& f, const BoardSpec& board, int scale) {
  scale = std::clamp(scale, 1, 8);
  BoardDetection d = detectBoard(amplitudeImage(f, scale), board);
  for (auto& c : d.corners) c = Eigen::Vector2d((c.x() + 0.5) / scale - 0.5, (c.y() + 0.5) / scale - 0.5);
  return d;
}

}  // namespace tofgate::stereo
