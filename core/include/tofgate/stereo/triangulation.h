#pragma once
// Two-view triangulation X = tau(P_L, P_R, x_L, x_R) (seed paper 001, "Stereo reconstruction":
// the corners of a projected chessboard seen by two calibrated monocular cameras).
//
// Method: the pixels are undistorted to normalised coordinates; a linear DLT (Hartley &
// Zisserman 12.2, P_L = [I|0], P_R = [R|T]) gives the start; Gauss-Newton then minimises the
// squared reprojection error in both distorted images (the maximum-likelihood estimate under
// isotropic pixel noise). The uncertainty is the first-order covariance
// sigma_px^2 (J^T J)^-1 of that estimate (J: 4x3 Jacobian of the two reprojections).
// Rays that pass farther apart than max_ray_gap (rig units) are rejected: the two pixels are
// not images of one point (a wrong correspondence, or a point seen by only one camera).
// Coordinates: the left camera's frame, in the rig's units (mm or squares).
#include <Eigen/Core>
#include <vector>

#include "tofgate/stereo/camera_model.h"

namespace tofgate::stereo {

struct TriangulationOptions {
  double pixel_sigma = 0.1;  ///< corner localisation noise (px, per axis) for the covariance
  double max_ray_gap = 2.0;  ///< rig units; rays farther apart are rejected
  int max_iterations = 20;
};

struct TriangulatedPoint {
  int id = 0;
  Eigen::Vector3d X = Eigen::Vector3d::Constant(NAN);           ///< left camera frame, rig units
  double reprojection_rms_px = NAN;                             ///< RMS over the 4 residual components (both images)
  double ray_gap = NAN;                                         ///< closest distance of the two rays, rig units
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Constant(NAN);  ///< rig units^2
  double sigma = NAN;                                           ///< sqrt(trace(covariance)), rig units
  bool accepted = false;                                        ///< false: ray gap too large or behind a camera
};

/// One correspondence. Never throws; a rejected point has accepted == false.
TriangulatedPoint triangulatePoint(const StereoRig& rig, const Eigen::Vector2d& left_px,
                                   const Eigen::Vector2d& right_px, const TriangulationOptions& opt = {});

/// Many correspondences, ids kept (left_px[i] with right_px[i]).
std::vector<TriangulatedPoint> triangulate(const StereoRig& rig, const std::vector<int>& ids,
                                           const std::vector<Eigen::Vector2d>& left_px,
                                           const std::vector<Eigen::Vector2d>& right_px,
                                           const TriangulationOptions& opt = {});

/// Board geometry figures of a triangulated grid of cols x rows corners (id = row*cols + col):
/// mean and standard deviation of the distances between horizontally and vertically
/// neighbouring corners, and the RMS distance of the corners to their least-squares plane.
struct GridFigures {
  int neighbour_pairs = 0;
  double spacing_mean = NAN, spacing_std = NAN, planarity_rms = NAN;
};
GridFigures gridFigures(const std::vector<TriangulatedPoint>& pts, int cols, int rows);

}  // namespace tofgate::stereo
