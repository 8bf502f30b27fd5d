#include "tofgate/registration/horn.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

namespace tofgate {

RigidTransform hornRigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                         double* fre_rms_m) {
  if (src.size() != dst.size())
    throw RegistrationError("rigid registration: " + std::to_string(src.size()) + " source and " +
                            std::to_string(dst.size()) + " target points");
  if (src.size() < 3) throw RegistrationError("rigid registration needs at least 3 point pairs");
  const size_t n = src.size();
  Eigen::Matrix3Xd S(3, n), D(3, n);
  for (size_t i = 0; i < n; ++i) {
    S.col(i) = src[i];
    D.col(i) = dst[i];
  }
  // Collinear (or coincident) points leave the rotation about their line undetermined.
  const Eigen::Matrix3Xd Sc = S.colwise() - S.rowwise().mean();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Sc * Sc.transpose() / n);
  const Eigen::Vector3d ev = es.eigenvalues();  // ascending
  if (ev(2) <= 0 || ev(1) < 1e-6 * ev(2) || std::sqrt(std::max(0.0, ev(1))) < 1e-4)
    throw RegistrationError("rigid registration: the points are collinear (or coincide)");
  // Eigen's Umeyama (1991) without scale: the SVD of the centred cross-covariance with the
  // reflection fix - the closed form of Horn's problem.
  const Eigen::Matrix4d M = Eigen::umeyama(S, D, false);
  RigidTransform T;
  T.R = M.topLeftCorner<3, 3>();
  T.t = M.topRightCorner<3, 1>();
  if (fre_rms_m) {
    double s = 0;
    for (size_t i = 0; i < n; ++i) s += (T.apply(src[i]) - dst[i]).squaredNorm();
    *fre_rms_m = std::sqrt(s / n);
  }
  return T;
}

}  // namespace tofgate
