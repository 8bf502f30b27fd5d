#pragma once
// Distance of 3-D points to a ToF surface along the camera's viewing rays: how far an
// independently measured point (a triangulated chessboard corner, a tracked marker) lies
// beyond (+) or in front of (-) the surface the camera saw, in the camera frame.
//
// With the frame's intrinsics the point is projected to a pixel and the surface range there is
// interpolated bilinearly from the 2x2 valid neighbours (depth edges > 2 cm excluded); without
// intrinsics the four pixels whose rays are closest in angle are averaged, weighted by the
// inverse angle. NaN when no valid surface lies within one pixel (or 0.5 deg) of the ray.
#include <Eigen/Core>
#include <vector>

#include "tofgate/frame.h"

namespace tofgate {

/// Signed distance (m) along the ray through p (camera frame, metres): |p| - surface range.
double rayDistanceToSurfaceM(const Frame& surface, const Eigen::Vector3d& p);
std::vector<double> rayDistancesToSurfaceM(const Frame& surface, const std::vector<Eigen::Vector3d>& pts);

}  // namespace tofgate
