#pragma once
// Internal to the registration (nicp.cpp): conjugate gradients on a reused factorisation.
#include <Eigen/Dense>
#include <Eigen/Sparse>

namespace tofgate::nicp_detail {

// Preconditioned conjugate gradients for A X = B (A symmetric, both triangles stored), all
// columns in one pass, preconditioned by the factorisation of a nearby matrix M (the previous
// iteration's: the same stiffness with some correspondences switched on or off, whose
// difference to A has low rank, or the previous stiffness). Starts from X. Returns the
// iterations used, or -1 when some column's residual is still above tol * |b| after max_it
// (then the caller factorises A itself).
template <class Factor>
int pcgWithFactor(const Eigen::SparseMatrix<double>& A, const Factor& M, const Eigen::MatrixXd& B, Eigen::MatrixXd& X,
                  double tol, int max_it) {
  const int nc = static_cast<int>(B.cols());
  Eigen::MatrixXd R = B;
  R.noalias() -= A * X;
  const Eigen::RowVectorXd limit = tol * B.colwise().norm();
  auto converged = [&] {
    for (int c = 0; c < nc; ++c)
      if (R.col(c).norm() > limit(c)) return false;
    return true;
  };
  if (converged()) return 0;
  Eigen::MatrixXd Z = M.solve(R), P = Z, AP(A.rows(), nc);
  Eigen::RowVectorXd rz = R.cwiseProduct(Z).colwise().sum();
  for (int k = 1; k <= max_it; ++k) {
    AP.noalias() = A * P;
    for (int c = 0; c < nc; ++c) {
      const double pap = P.col(c).dot(AP.col(c));
      if (!(pap > 0) || !(rz(c) > 0)) continue;  // this column has converged exactly
      const double a = rz(c) / pap;
      X.col(c) += a * P.col(c);
      R.col(c) -= a * AP.col(c);
    }
    if (converged()) return k;
    Z = M.solve(R);
    for (int c = 0; c < nc; ++c) {
      const double rz_new = R.col(c).dot(Z.col(c));
      const double beta = rz(c) > 0 ? rz_new / rz(c) : 0.0;
      P.col(c) = Z.col(c) + beta * P.col(c);
      rz(c) = rz_new;
    }
  }
  return -1;
}

}  // namespace tofgate::nicp_detail
