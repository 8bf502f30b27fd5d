#pragma once
// core/src/setup's private ICP pieces, one rule for the setup registration (setup_registration.cpp)
// and the per-frame motion monitor (motion_monitor.cpp): the correspondence of a live point and
// the robust point-to-plane step (Chen & Medioni 1992; the linearised 6-DoF step of Low 2004;
// Huber weights, k = 1.345 robust sigmas).
#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "kd_tree.h"
#include "tofgate/setup/setup_registration.h"

namespace tofgate::setup::detail {

inline double medianOf(std::vector<double> v) {
  if (v.empty()) return 0;
  auto m = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), m, v.end());
  return *m;
}

struct Correspondence {
  Vec3 q, n;     ///< the live point under A (reference frame), the reference normal
  double r = 0;  ///< point-to-plane residual, mm (+: outside the reference)
};

/// Live point p (normal n_live) under A (live -> reference): the nearest reference vertex within
/// gate, usable (region, border: Amberg et al. 2007 drop correspondences on the target's
/// border) and with a normal within acos(cos_max) of the live one.
inline bool correspond(const KdTree& tree, const SetupReference& ref, const Eigen::Isometry3d& A, const Vec3& p,
                       const Vec3& n_live, double gate, double cos_max, Correspondence* c, double* d2) {
  c->q = A * p;
  const int j = tree.nearest(c->q, gate, d2);
  if (j < 0 || !ref.usable[static_cast<size_t>(j)]) return false;
  c->n = ref.normals[static_cast<size_t>(j)];
  if ((A.linear() * n_live).dot(c->n) < cos_max) return false;
  c->r = (c->q - ref.points[static_cast<size_t>(j)]).dot(c->n);
  return true;
}

/// The Huber-weighted linear least-squares step of N parameters (k = 1.345 sigma): the x that
/// minimises sum w(r_i) (J_i x + r_i)^2, solved by LDLT; *H_out (optional) the weighted normal
/// matrix (sigma^2 H^-1 is the step's covariance).
template <int N>
Eigen::Matrix<double, N, 1> huberStep(const std::vector<Eigen::Matrix<double, N, 1>>& J, const std::vector<double>& r,
                                      double sigma, Eigen::Matrix<double, N, N>* H_out = nullptr) {
  const double k = 1.345 * sigma;
  Eigen::Matrix<double, N, N> H = Eigen::Matrix<double, N, N>::Zero();
  Eigen::Matrix<double, N, 1> g = Eigen::Matrix<double, N, 1>::Zero();
  for (size_t i = 0; i < J.size(); ++i) {
    const double w = std::fabs(r[i]) <= k ? 1.0 : k / std::fabs(r[i]);
    H.noalias() += w * J[i] * J[i].transpose();
    g.noalias() += w * r[i] * J[i];
  }
  if (H_out) *H_out = H;
  return -H.ldlt().solve(g);
}

/// The rigid increment of a step's first six parameters (rotation vector, translation), the
/// rotation exact: A <- rigidIncrement(x) * A.
template <typename V>
Eigen::Isometry3d rigidIncrement(const V& x) {
  Eigen::Isometry3d dA = Eigen::Isometry3d::Identity();
  const Vec3 w(x[0], x[1], x[2]);
  if (w.norm() > 0) dA.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  dA.translation() = Vec3(x[3], x[4], x[5]);
  return dA;
}

/// The point-to-plane step of the correspondences (Jacobian [q x n, n] about the origin).
inline Eigen::Isometry3d robustStep(const std::vector<Correspondence>& corr, double sigma,
                                    Eigen::Matrix<double, 6, 1>* x_out) {
  std::vector<Eigen::Matrix<double, 6, 1>> J(corr.size());
  std::vector<double> r(corr.size());
  for (size_t i = 0; i < corr.size(); ++i) {
    J[i].head<3>() = corr[i].q.cross(corr[i].n);
    J[i].tail<3>() = corr[i].n;
    r[i] = corr[i].r;
  }
  const Eigen::Matrix<double, 6, 1> x = huberStep<6>(J, r, sigma);
  if (x_out) *x_out = x;
  return rigidIncrement(x);
}

}  // namespace tofgate::setup::detail
