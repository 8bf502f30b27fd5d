#include "tofgate/devices/depth_image.h"

#include <cmath>

namespace tofgate {

bool depthImageToFrame(const DepthImageView& img, const CameraIntrinsics& k, std::int64_t index, double t_s, Frame* out,
                       std::string* error) {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!img.depth || img.width <= 0 || img.height <= 0) return fail("depth image is empty");
  if (!k.valid() || !std::isfinite(k.cx) || !std::isfinite(k.cy))
    return fail("depth camera intrinsics are missing or invalid (fx, fy must be > 0)");
  if (!(img.depth_unit_m > 0) || !std::isfinite(img.depth_unit_m)) return fail("depth unit must be > 0 m per count");
  if (!(img.max_depth_m > img.min_depth_m)) return fail("depth range is empty");
  const int W = img.width, H = img.height;
  Frame f(W, H);
  f.index = index;
  f.timestamp_s = t_s;
  f.intrinsics = k;
  f.amplitude_kind = img.intensity ? img.intensity_kind : AmplitudeKind::None;
  const float inv_fx = static_cast<float>(1.0 / k.fx), inv_fy = static_cast<float>(1.0 / k.fy);
  const float cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  const float unit = static_cast<float>(img.depth_unit_m);
  const float zmin = static_cast<float>(img.min_depth_m), zmax = static_cast<float>(img.max_depth_m);
  for (int v = 0; v < H; ++v) {
    const float yv = (static_cast<float>(v) - cy) * inv_fy;
    for (int u = 0; u < W; ++u) {
      const size_t i = static_cast<size_t>(v) * W + u;
      const std::uint16_t d = img.depth[i];
      f.amplitude[i] = img.intensity ? static_cast<float>(img.intensity[i]) : 1.0f;
      const float z = d * unit;
      if (d == 0 || z < zmin || z > zmax) continue;  // Frame(W, H) starts all invalid (NaN)
      f.points[i] = Point3f{(static_cast<float>(u) - cx) * inv_fx * z, yv * z, z};
    }
  }
  *out = std::move(f);
  return true;
}

}  // namespace tofgate
