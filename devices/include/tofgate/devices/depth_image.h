#pragma once
// Depth images -> organized frames: the conversion every depth-image camera backend shares
// (OpenNI2 structured-light and ToF cameras, and any driver that hands out a 16-bit depth map).
// Pinhole back-projection in the camera frame of DESIGN.md (x right, y down, z forward,
// metres): X = (u - cx) z / fx, Y = (v - cy) z / fy, Z = z, with z the depth along the optical
// axis (not the range along the ray: OpenNI2 and most RGB-D drivers report depth that way).
#include <cstdint>
#include <string>

#include "tofgate/frame.h"

namespace tofgate {

struct DepthImageView {
  const std::uint16_t* depth = nullptr;      ///< row-major, width x height
  const std::uint16_t* intensity = nullptr;  ///< optional: IR / amplitude, same size; null = none
  int width = 0, height = 0;
  double depth_unit_m = 1e-3;  ///< metres per depth count (OpenNI2 PIXEL_FORMAT_DEPTH_1_MM: 1 mm)
  /// Depth counts outside [min, max] are "no measurement" (0 is always: shadow / no return).
  double min_depth_m = 0.2, max_depth_m = 8.0;
  /// What the intensity channel means: a ToF camera's amplitude is a noise weight; a
  /// structured-light camera's IR image is for display only.
  AmplitudeKind intensity_kind = AmplitudeKind::Luminance;
};

/// Fills *out (resized to width x height) from the depth image: invalid pixels NaN, amplitude
/// from the intensity channel (1 when there is none), intrinsics set, index and timestamp as
/// given. False with *error on inconsistent input (sizes, intrinsics, unit) - never a partly
/// written frame.
bool depthImageToFrame(const DepthImageView& img, const CameraIntrinsics& k, std::int64_t index, double t_s, Frame* out,
                       std::string* error);

}  // namespace tofgate
