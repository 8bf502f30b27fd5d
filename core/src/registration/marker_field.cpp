#include "tofgate/registration/marker_field.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "tofgate/numbers.h"
#include "tofgate/registration/horn.h"

namespace tofgate {

using Vec3 = Eigen::Vector3d;

void MarkerField::fit(const std::vector<Vec3>& from, const std::vector<Vec3>& to) {
  if (from.empty() || from.size() != to.size()) throw RegistrationError("marker field: no or unpaired markers");
  const int m = static_cast<int>(from.size());
  std::vector<double> nn;
  for (int i = 0; i < m; ++i) {
    double best = INFINITY;
    for (int j = 0; j < m; ++j)
      if (j != i) best = std::min(best, (from[i] - from[j]).norm());
    if (std::isfinite(best)) nn.push_back(best);
  }
  if (nn.empty()) {
    length_mm_ = 100.0;
  } else {
    std::nth_element(nn.begin(), nn.begin() + nn.size() / 2, nn.end());
    length_mm_ = std::max(30.0, 1.25 * nn[nn.size() / 2]);
  }
  centres_ = from;
  const double iso = 1.0 / (2 * length_mm_ * length_mm_);
  q_n_ = q_t_ = iso * Eigen::Matrix3d::Identity();
  normal_ = sliding_ = Vec3::Zero();
  if (m >= 3) {
    // The markers' plane (smallest principal axis) and their mean tangential displacement.
    Vec3 c = Vec3::Zero();
    for (auto& p : from) c += p;
    c /= m;
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (auto& p : from) C += (p - c) * (p - c).transpose();
    const Vec3 n = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(C).eigenvectors().col(0);
    Vec3 tangential = Vec3::Zero();
    for (int i = 0; i < m; ++i) {
      const Vec3 d = to[i] - from[i];
      tangential += d - d.dot(n) * n;
    }
    tangential /= m;
    if (tangential.norm() >= 2.0) {
      normal_ = n;
      sliding_ = tangential.normalized();
      const Vec3 across = n.cross(sliding_).normalized();
      q_t_ = iso * (sliding_ * sliding_.transpose() + 0.25 * across * across.transpose());
    }
  }
  Eigen::MatrixXd Phi_t(m, m), Phi_n(m, m), Dt(m, 3);
  Eigen::VectorXd Dn(m);
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < m; ++j) {
      const Vec3 e = from[i] - from[j];
      Phi_t(i, j) = std::exp(-e.dot(q_t_ * e));
      Phi_n(i, j) = std::exp(-e.dot(q_n_ * e));
    }
    Phi_t(i, i) += 1e-3;
    Phi_n(i, i) += 1e-3;
    const Vec3 d = to[i] - from[i];
    Dn(i) = d.dot(normal_);  // 0 for the isotropic field: Dt carries the whole displacement
    Dt.row(i) = (d - Dn(i) * normal_).transpose();
  }
  coef_t_ = Phi_t.ldlt().solve(Dt);
  coef_n_ = Phi_n.ldlt().solve(Dn);
}

Vec3 MarkerField::at(const Vec3& p) const {
  Vec3 d = Vec3::Zero();
  for (size_t m = 0; m < centres_.size(); ++m) {
    const int k = static_cast<int>(m);
    const Vec3 e = p - centres_[m];
    d += coef_t_.row(k).transpose() * std::exp(-e.dot(q_t_ * e));
    if (coef_n_(k) != 0) d += normal_ * (coef_n_(k) * std::exp(-e.dot(q_n_ * e)));
  }
  return d;
}

std::vector<bool> screenMarkerPairs(const std::vector<int>& ids, const std::vector<Vec3>& from,
                                    const std::vector<Vec3>& to, const std::vector<double>& dist,
                                    std::vector<std::string>* warnings) {
  const size_t n = from.size();
  std::vector<bool> use(n, true);
  if (n == 0) return use;
  auto warn = [&](const std::string& s) {
    if (warnings) warnings->push_back(s);
  };
  size_t on = 0;
  for (size_t i = 0; i < n; ++i) on += dist[i] <= 15.0;
  if (on == 0)
    throw RegistrationError("every source marker is farther than 15 mm from the source surface (nearest " +
                            formatFixed(*std::min_element(dist.begin(), dist.end()), 1) +
                            " mm): markers and surface are not in the same frame or units");
  std::vector<double> disp;
  for (size_t i = 0; i < n; ++i) disp.push_back((to[i] - from[i]).norm());
  std::vector<double> s = disp;
  std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
  const double med = s[s.size() / 2];
  for (size_t i = 0; i < n; ++i) {
    if (dist[i] > 15.0) {
      use[i] = false;
      warn("marker " + std::to_string(ids[i]) + " is " + formatFixed(dist[i], 1) +
           " mm from the source surface: not used");
    } else if (n >= 3 && disp[i] > 40.0 && disp[i] > 3 * med) {
      use[i] = false;
      warn("marker " + std::to_string(ids[i]) + " moves " + formatFixed(disp[i], 1) + " mm (median of the markers " +
           formatFixed(med, 1) + " mm): swapped ids? not used");
    }
  }
  if (n >= 3) {
    std::vector<Vec3> a, b;
    for (size_t i = 0; i < n; ++i)
      if (use[i]) {
        a.push_back(from[i]);
        b.push_back(to[i]);
      }
    if (a.size() >= 3) {
      bool rigid_ok = true;
      RigidTransform T;
      try {
        T = hornRigid(a, b);
      } catch (const RegistrationError&) {
        rigid_ok = false;  // collinear: the registration reports it where it needs the rotation
      }
      if (rigid_ok) {
        const double angle = 180.0 / M_PI * Eigen::AngleAxisd(T.R).angle();
        Vec3 ca = Vec3::Zero();
        for (auto& p : a) ca += p;
        ca /= static_cast<double>(a.size());
        const double move = (T.apply(ca) - ca).norm();
        if (angle > 20.0 || move > 60.0)
          throw RegistrationError(
              "the marker pairs imply a rigid motion of " + formatFixed(angle, 0) + " deg and " + formatFixed(move, 0) +
              " mm between the phases, not breathing: are the marker ids or their order mismatched?");
      }
    }
  }
  return use;
}

}  // namespace tofgate
