#pragma once
// Rigid paired-point registration, Horn's closed form (seed paper 001, initial alignment of
// normal shooting; also camera-to-tracker calibration): Eigen::umeyama without scale - the
// rotation from the SVD of the cross-covariance of the centred point sets, with the reflection
// fix (det = -1 -> flip the smallest singular direction), then t = mean(dst) - R mean(src). The
// input checks (counts, collinearity) and the FRE are ours.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <stdexcept>
#include <vector>

namespace tofgate {

class RegistrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RigidTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d apply(const Eigen::Vector3d& p) const { return R * p + t; }
};

/// dst ~ R src + t. Throws RegistrationError for fewer than 3 pairs, different counts, or
/// (nearly) collinear points. fre_rms_m: fiducial registration error (RMS residual, metres).
RigidTransform hornRigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                         double* fre_rms_m = nullptr);

}  // namespace tofgate
