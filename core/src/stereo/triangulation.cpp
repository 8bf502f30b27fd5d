#include "tofgate/stereo/triangulation.h"

#include <Eigen/Dense>
#include <cmath>
#include <map>

namespace tofgate::stereo {

namespace {

// Reprojection residuals (left u, v, right u, v) of X (left frame).
Eigen::Vector4d residuals(const StereoRig& rig, const Eigen::Vector3d& X, const Eigen::Vector2d& l,
                          const Eigen::Vector2d& r) {
  const Eigen::Vector2d pl = rig.left.project(X);
  const Eigen::Vector2d pr = rig.right.project(rig.R * X + rig.T);
  Eigen::Vector4d e;
  e << pl - l, pr - r;
  return e;
}

Eigen::Matrix<double, 4, 3> jacobian(const StereoRig& rig, const Eigen::Vector3d& X, const Eigen::Vector2d& l,
                                     const Eigen::Vector2d& r) {
  // Central differences: 3 parameters, smooth model; the step scales with the distance.
  Eigen::Matrix<double, 4, 3> J;
  const double h = std::max(1e-9, 1e-7 * X.norm());
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d a = X, b = X;
    a(k) += h;
    b(k) -= h;
    J.col(k) = (residuals(rig, a, l, r) - residuals(rig, b, l, r)) / (2 * h);
  }
  return J;
}

}  // namespace

TriangulatedPoint triangulatePoint(const StereoRig& rig, const Eigen::Vector2d& left_px,
                                   const Eigen::Vector2d& right_px, const TriangulationOptions& opt) {
  TriangulatedPoint out;
  if (!left_px.allFinite() || !right_px.allFinite()) return out;
  const Eigen::Vector2d nl = rig.left.undistortPixel(left_px), nr = rig.right.undistortPixel(right_px);
  // Linear DLT in normalised coordinates.
  Eigen::Matrix<double, 3, 4> PL = Eigen::Matrix<double, 3, 4>::Zero(), PR;
  PL.leftCols<3>().setIdentity();
  PR.leftCols<3>() = rig.R;
  PR.col(3) = rig.T;
  Eigen::Matrix4d A;
  A.row(0) = nl.x() * PL.row(2) - PL.row(0);
  A.row(1) = nl.y() * PL.row(2) - PL.row(1);
  A.row(2) = nr.x() * PR.row(2) - PR.row(0);
  A.row(3) = nr.y() * PR.row(2) - PR.row(1);
  Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  if (std::abs(h(3)) < 1e-15) return out;
  Eigen::Vector3d X = h.head<3>() / h(3);

  // Ray gap: closest distance between the two rays (left from the origin, right from its centre).
  const Eigen::Vector3d dl = Eigen::Vector3d(nl.x(), nl.y(), 1.0).normalized();
  const Eigen::Vector3d dr = (rig.R.transpose() * Eigen::Vector3d(nr.x(), nr.y(), 1.0)).normalized();
  const Eigen::Vector3d cr = rig.rightCentre();
  const Eigen::Vector3d n = dl.cross(dr);
  out.ray_gap = n.norm() > 1e-12 ? std::abs(cr.dot(n)) / n.norm() : (cr - cr.dot(dl) * dl).norm();

  // Gauss-Newton on the reprojection error in both distorted images.
  for (int it = 0; it < opt.max_iterations; ++it) {
    if (X.z() <= 0 || (rig.R * X + rig.T).z() <= 0) break;
    const Eigen::Vector4d e = residuals(rig, X, left_px, right_px);
    const Eigen::Matrix<double, 4, 3> J = jacobian(rig, X, left_px, right_px);
    const Eigen::Vector3d step = (J.transpose() * J).ldlt().solve(-J.transpose() * e);
    if (!step.allFinite()) break;
    X += step;
    if (step.norm() < 1e-10 * std::max(1.0, X.norm())) break;
  }
  const bool in_front = X.z() > 0 && (rig.R * X + rig.T).z() > 0;
  out.X = X;
  const Eigen::Vector4d e = residuals(rig, X, left_px, right_px);
  out.reprojection_rms_px = std::sqrt(e.squaredNorm() / 4.0);
  const Eigen::Matrix<double, 4, 3> J = jacobian(rig, X, left_px, right_px);
  const Eigen::Matrix3d JtJ = J.transpose() * J;
  out.covariance = opt.pixel_sigma * opt.pixel_sigma * JtJ.inverse();
  out.sigma = std::sqrt(out.covariance.trace());
  out.accepted = in_front && std::isfinite(out.ray_gap) && out.ray_gap <= opt.max_ray_gap && X.allFinite();
  return out;
}

std::vector<TriangulatedPoint> triangulate(const StereoRig& rig, const std::vector<int>& ids,
                                           const std::vector<Eigen::Vector2d>& left_px,
                                           const std::vector<Eigen::Vector2d>& right_px,
                                           const TriangulationOptions& opt) {
  if (ids.size() != left_px.size() || ids.size() != right_px.size())
    throw StereoError("triangulate: ids, left and right points differ in number");
  std::vector<TriangulatedPoint> out;
  out.reserve(ids.size());
  for (size_t i = 0; i < ids.size(); ++i) {
    out.push_back(triangulatePoint(rig, left_px[i], right_px[i], opt));
    out.back().id = ids[i];
  }
  return out;
}

GridFigures gridFigures(const std::vector<TriangulatedPoint>& pts, int cols, int rows) {
  GridFigures g;
  std::map<int, Eigen::Vector3d> by_id;
  for (auto& p : pts)
    if (p.accepted) by_id[p.id] = p.X;
  std::vector<double> d;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      auto a = by_id.find(r * cols + c);
      if (a == by_id.end()) continue;
      if (c + 1 < cols)
        if (auto b = by_id.find(r * cols + c + 1); b != by_id.end()) d.push_back((a->second - b->second).norm());
      if (r + 1 < rows)
        if (auto b = by_id.find((r + 1) * cols + c); b != by_id.end()) d.push_back((a->second - b->second).norm());
    }
  g.neighbour_pairs = static_cast<int>(d.size());
  if (!d.empty()) {
    double s = 0, s2 = 0;
    for (double v : d) s += v;
    g.spacing_mean = s / d.size();
    for (double v : d) s2 += (v - g.spacing_mean) * (v - g.spacing_mean);
    g.spacing_std = d.size() > 1 ? std::sqrt(s2 / (d.size() - 1)) : 0.0;
  }
  if (by_id.size() >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (auto& kv : by_id) mean += kv.second;
    mean /= static_cast<double>(by_id.size());
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (auto& kv : by_id) C += (kv.second - mean) * (kv.second - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    // Smallest eigenvalue = sum of squared distances to the best plane.
    g.planarity_rms = std::sqrt(std::max(0.0, es.eigenvalues()(0)) / by_id.size());
  }
  return g;
}

}  // namespace tofgate::stereo
