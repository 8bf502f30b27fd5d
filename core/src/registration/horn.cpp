#include "tofgate/registration/horn.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

namespace tofgate {

RigidTransform hornRigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                         double* fre_rms_m) {
  if (src.size() != dst.size())
    throw RegistrationError("rigid registration: " + std::to_string(src.size()) + " source and " +
                            std::to_string(dst.size()) + " target points");
  if (src.size() < 3) throw RegistrationError("rigid registration needs at least 3 point pairs");
  const size_t n = src.size();
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), md = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    ms += src[i];
    md += dst[i];
  }
  ms /= n;
  md /= n;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero(), Cs = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    H += (src[i] - ms) * (dst[i] - md).transpose();
    Cs += (src[i] - ms) * (src[i] - ms).transpose();
  }
  // Collinear (or coincident) points leave the rotation about their line undetermined.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Cs / n);
  const Eigen::Vector3d ev = es.eigenvalues();  // ascending
  if (ev(2) <= 0 || ev(1) < 1e-6 * ev(2) || std::sqrt(std::max(0.0, ev(1))) < 1e-4)
    throw RegistrationError("rigid registration: the points are collinear (or coincide)");
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1;  // reflection fix
  RigidTransform T;
  T.R = svd.matrixV() * D * svd.matrixU().transpose();
  T.t = md - T.R * ms;
  if (fre_rms_m) {
    double s = 0;
    for (size_t i = 0; i < n; ++i) s += (T.apply(src[i]) - dst[i]).squaredNorm();
    *fre_rms_m = std::sqrt(s / n);
  }
  return T;
}

}  // namespace tofgate
