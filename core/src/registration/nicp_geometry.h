#pragma once
// Internal to core/src/registration: the geometry NICP works on - a uniform-grid nearest-point
// index, the organized cloud (smoothed and measured points, normals, border ring), its grid
// spacing and the markers' influence. Millimetres, the frames' camera frame.
#include <Eigen/Core>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/registration/nicp.h"

namespace tofgate::nicp_detail {

using Vec3 = Eigen::Vector3d;

// Uniform-grid nearest-neighbour index over 3-D points (mm).
class PointGrid {
 public:
  void build(const std::vector<Vec3>& pts, double cell);
  /// Nearest point index within max_dist (or -1).
  int nearest(const Vec3& q, double max_dist, double* dist = nullptr) const;

 private:
  size_t cellIndex(const Vec3& p) const;
  const std::vector<Vec3>* pts_ = nullptr;
  double cell_ = 1;
  Vec3 lo_;
  int dims_[3] = {1, 1, 1};
  std::vector<size_t> start_;
  std::vector<int> items_;
};

// The valid points of an organized frame (mm), their pixels, normals and boundary flags.
// p: each point smoothed (the mean of its 5 x 5 neighbours within 30 mm of it, at least 9):
// the registration estimates the displacement of the underlying surface, not of each point's
// measurement noise (at grazing flanks 10-20 mm along the ray, which the affine part of a
// per-vertex transform would otherwise turn); raw: the measured points.
struct Cloud {
  std::vector<Vec3> p, raw;
  std::vector<Vec3> n;
  std::vector<int> pixel;
  std::vector<int> index_of_pixel;  // -1 where invalid
  std::vector<char> boundary;
  int width = 0, height = 0;
};

Cloud makeCloud(const Frame& f);

/// Median distance between horizontal grid neighbours (mm; 5 when unknown).
double medianSpacing(const Cloud& c);

// Marker influence: for each marker, the source points it drives (and their weights).
struct Influence {
  std::vector<std::vector<std::pair<int, double>>> by_point;  // point -> (marker, weight)
};

Influence markerInfluence(const Cloud& src, const std::vector<Vec3>& markers_mm, const NicpParams& prm);

}  // namespace tofgate::nicp_detail
