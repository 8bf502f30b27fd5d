#pragma once
// Surface analysis of one organized frame (seed paper 000, Schaller et al. 2008):
//   1. unit normals from central differences on the grid, n = h x v / |h x v| (eq. 3),
//      skipping invalid pixels and depth jumps (flying pixels), oriented towards the camera;
//   2. the two angles per normal (alpha_x = atan(n_x / -n_z), alpha_y = atan(n_y / -n_z)) and
//      their 2-D histogram with bin size delta_B, each normal adding its amplitude (the
//      "Hough-like" step); peaks above delta_H (a fraction of the total weight) are candidates;
//   3. the mean of each peak's points (eq. 5) seeds a flood fill over connected pixels with
//      similar normals; a weighted least-squares plane through the filled set, the projection
//      of its points onto it, and its bounding box.
// Beyond the paper (which is vague here): the seed is the peak pixel nearest the mean (the mean
// of two disjoint coplanar patches lies on neither), peaks are re-seeded until their points are
// used up (table strips left and right of a patient), the fill is refined against the fitted
// plane, coplanar patches are merged, and large frames are analysed on a decimated grid.
//
// Units: metres in, angles in degrees and distances in millimetres in the parameters.
// Frame: camera frame. Thread: functions are reentrant; PlaneDetector keeps scratch buffers,
// so use one instance per thread.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "tofgate/frame.h"

namespace tofgate {

struct PlaneDetectionParams {
  int normal_step_px = 4;           ///< half-baseline of the central differences (full-res px)
  double max_depth_jump_mm = 50;    ///< neighbours farther apart than this: no normal / no fill
  double bin_deg = 5.0;             ///< delta_B, histogram bin size
  double peak_fraction = 0.01;      ///< delta_H as a fraction of the histogram's total weight
  double fill_normal_deg = 30.0;    ///< flood fill: max angle between a normal and the reference
  double fill_loose_mm = 40.0;      ///< first fill: max distance to the seed plane
  double fill_tight_sigma = 4.0;    ///< refined fill: max distance in units of the fit's RMS ...
  double fill_tight_min_mm = 12.0;  ///< ... but at least this
  double merge_deg = 10.0;          ///< merge candidates: normals within this, offsets within
  double merge_mm = 25.0;           ///< 2x this, and the union's fit RMS <= 1.2x the worse patch's
  int min_points = 60;              ///< smallest plane (analysis-grid points)
  int max_planes = 6;
  bool keep_pixels = false;           ///< fill DetectedPlane::pixels (full resolution)
  int target_analysis_points = 7000;  ///< frames are decimated to about this many for the search
};

/// A plane in Hessian normal form: normal . p = -distance_m for points p on it, with the unit
/// normal oriented towards the camera; height(p) = normal . p + distance_m (m) is positive on
/// the camera's side. distance_m is the distance of the optical centre to the plane (eq. 6).
struct Plane {
  Eigen::Vector3d normal{0, 0, -1};
  double distance_m = 0;
  double heightOf(const Eigen::Vector3d& p) const { return normal.dot(p) + distance_m; }
};

/// Orthonormal axes in a plane: ax is the camera x axis projected onto the plane (the y axis
/// when x is along the normal), ay = normal x ax. Used for the planes' bounding boxes.
struct PlaneAxes {
  Eigen::Vector3d ax, ay;
  explicit PlaneAxes(const Eigen::Vector3d& normal);
  /// Corners of the box [lo0, hi0] x [lo1, hi1] (coordinates along ax, ay) on the plane.
  void boxCorners(const Plane& plane, const double lo[2], const double hi[2], Eigen::Vector3d out[4]) const;
};

struct DetectedPlane {
  Plane plane;
  size_t inliers = 0;  ///< full-resolution pixels of the plane
  double rms_mm = 0;   ///< RMS distance of the inliers to the plane
  Eigen::Vector3d centroid{0, 0, 0};
  Eigen::Vector3d bbox_corners[4];  ///< projected points' bounding box in the plane (camera frame)
  double bbox_size_m[2] = {0, 0};   ///< extent along the box's two in-plane axes
  bool is_table = false;
  std::vector<std::uint32_t> pixels;  ///< full-resolution inlier pixels (if params.keep_pixels)
};

struct NormalMap {
  int width = 0, height = 0;
  std::vector<Eigen::Vector3f> normals;  ///< NaN where no normal
};

/// Normals on the frame's own grid (eq. 3) with the given half-baseline.
void computeNormals(const Frame& f, int step_px, double max_depth_jump_mm, NormalMap& out);

/// Weighted least-squares plane (PCA) through the given pixels; weights may be empty (uniform).
/// Returns false if fewer than 3 valid points or degenerate.
bool fitPlane(const Frame& f, const std::vector<std::uint32_t>& pixels, const std::vector<float>* weights, Plane* out,
              Eigen::Vector3d* centroid = nullptr);

class PlaneDetector {
 public:
  explicit PlaneDetector(PlaneDetectionParams p = {}) : p_(p) {}
  /// Detects planes, largest first (the stages: core/src/surface/plane_stages.h). Does not
  /// choose the table (chooseTable, surface/table.h).
  std::vector<DetectedPlane> detect(const Frame& f);
  const PlaneDetectionParams& params() const { return p_; }

 private:
  PlaneDetectionParams p_;
  Frame grid_;  // decimated analysis grid (unused when the frame is small enough)
  NormalMap normals_;
  std::vector<int> bin_of_;             // each grid pixel's histogram bin (-1: none)
  std::vector<std::int32_t> label_;     // plane id per grid pixel (-1: free)
  std::vector<std::uint8_t> link_;      // depth continuity to the right (bit 0) and below (bit 1)
  std::vector<std::uint32_t> scratch_;  // the fills' queue
  std::vector<std::int16_t> lut_;       // compressed tangent -> angle bin
  double lut_bin_deg_ = -1;             // the bin size lut_ was built for
};

}  // namespace tofgate
