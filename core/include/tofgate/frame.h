#pragma once
// Frame: one organized depth frame from a ToF / RGB-D camera.
//
// Frame of reference: camera frame as in PCL (x right, y down, z forward), metres.
// Organized: width x height points in row-major order; invalid pixels have NaN xyz.
// Immutable once published: share as FramePtr (shared_ptr<const Frame>).

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

namespace tofgate {

/// Seconds on the monotonic clock (for latency measurements only).
double steadyNowS();

/// Pinhole intrinsics in pixels. valid == false when unknown (e.g. a PCD from another tool).
struct CameraIntrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  bool valid() const { return fx > 0 && fy > 0; }
};

/// What the per-pixel amplitude channel means.
enum class AmplitudeKind : std::uint8_t {
  None,       ///< no amplitude channel (all 1)
  Tof,        ///< ToF modulation amplitude (noise sigma ~ 1/amplitude): usable as a weight
  Luminance,  ///< derived from RGB: display only, not a noise weight
};

/// Invalid points have NaN in all three coordinates (readers and sources guarantee it).
struct Point3f {
  float x = NAN, y = NAN, z = NAN;
  /// All three finite: x - x is 0 for a finite x and NaN for NaN or +-inf (one branch-free test).
  bool valid() const { return (x - x) + (y - y) + (z - z) == 0.0f; }
};

struct Frame {
  int width = 0;
  int height = 0;
  std::vector<Point3f> points;   ///< width*height, row-major, metres, camera frame
  std::vector<float> amplitude;  ///< width*height, arbitrary units (>= 0)
  AmplitudeKind amplitude_kind = AmplitudeKind::None;
  std::int64_t index = 0;         ///< frame number in the stream / recording
  double timestamp_s = 0.0;       ///< seconds from the stream's start
  CameraIntrinsics intrinsics;    ///< may be invalid
  double capture_steady_s = NAN;  ///< steady-clock time the device delivered it (latency), or NaN

  Frame() = default;
  Frame(int w, int h) { resize(w, h); }
  void resize(int w, int h) {
    width = w;
    height = h;
    points.assign(static_cast<size_t>(w) * h, Point3f{});
    amplitude.assign(static_cast<size_t>(w) * h, 0.0f);
  }
  size_t size() const { return points.size(); }
  const Point3f& at(int col, int row) const { return points[static_cast<size_t>(row) * width + col]; }
  Point3f& at(int col, int row) { return points[static_cast<size_t>(row) * width + col]; }
  size_t validCount() const;  ///< pixels with a valid point
  /// The valid pixel nearest image position (u, v) (column, row; pixel centres at integers,
  /// the position truncated to its pixel), searched within a square of +-radius_px pixels
  /// by Euclidean pixel distance, the first in row-major order on ties; nullptr when none is
  /// valid there. The one lookup of an image position on the surface (operator markers).
  const Point3f* nearestValid(double u, double v, int radius_px) const;
};

using FramePtr = std::shared_ptr<const Frame>;

}  // namespace tofgate
