#pragma once
// The skin markers' displacement field, carried to the whole surface (issue 12 §3), and the
// screening of marker pairs before a registration uses them.
//
// Why: the torso is nearly invariant along the body axis where it runs past both image ends,
// so the surface alone does not show superior-inferior sliding - only the markers do; and a
// registration driven by closest points alone carries the markers' pull only a few grid
// spacings. MarkerField interpolates the marker displacements (target - source) with Gaussian
// radial basis functions, d(p) = sum_m c_m exp(-(p - s_m)^T Q (p - s_m)), (Phi + lambda I) c = D
// (lambda = 1e-3: the tracker noise of 0.3 mm is not fitted exactly), L = 1.25 x the median
// distance from a marker to its nearest neighbour (>= 30 mm). Two fields, split along the normal
// n of the markers' plane:
//  - the normal part (the bulge, d.n) with the isotropic Q = I / (2 L^2);
//  - the tangential part (the sliding) with Q = (t t^T + l l^T / 4) / (2 L^2): L along the mean
//    tangential displacement t, 2 L across it (l = n x t), and no decay along n. The abdominal
//    wall slides as a sheet driven along the body axis: its sliding changes along t (it fades
//    into the thorax) but hardly across the body, and the flanks, which drop away from the
//    markers along n at grazing incidence, slide with it. The surface alone cannot show that
//    motion there (it is nearly invariant along the body axis).
// With fewer than 3 markers, or a mean tangential displacement below 2 mm (no sliding to orient
// the metric), one isotropic field. Away from the markers the field falls to zero (no motion is
// invented where nothing was measured). Measured on simulated pairs (scale 1, seeds 1-6, worst
// seed): one isotropic field p95 5.37 mm (the lateral-caudal corners kept 6-8 mm of the ~10 mm
// sliding); split, across-scale 2 L, normal ignored: p95 2.97 mm; across-scale 2.5 L: 3.25 mm
// (the bulge-free flanks over-slide); isotropic L of 1.0 / 1.5 / 2.0 spacings: mean 1.43 / 1.88 /
// 3.59 mm (longer scales carry the sliding into the thorax). NICP starts from the field.
// Units: millimetres, any frame (both point sets in the same one).
#include <string>
#include <vector>

#include <Eigen/Core>

namespace tofgate {

class MarkerField {
 public:
  /// Throws RegistrationError for fewer than 1 pair or different counts.
  void fit(const std::vector<Eigen::Vector3d>& from_mm, const std::vector<Eigen::Vector3d>& to_mm);
  Eigen::Vector3d at(const Eigen::Vector3d& p_mm) const;
  double lengthMm() const { return length_mm_; }
  /// The markers' mean sliding direction (unit, tangential), or zero when the field is isotropic.
  const Eigen::Vector3d& slidingDirection() const { return sliding_; }
  bool empty() const { return centres_.empty(); }

 private:
  std::vector<Eigen::Vector3d> centres_;
  Eigen::MatrixXd coef_t_;  // tangential (or, isotropic, the whole) displacement: markers x 3
  Eigen::VectorXd coef_n_;  // normal displacement: markers
  Eigen::Matrix3d q_t_, q_n_;
  Eigen::Vector3d normal_ = Eigen::Vector3d::Zero(), sliding_ = Eigen::Vector3d::Zero();
  double length_mm_ = 0;
};

/// Screening of marker pairs (source/target positions in mm, paired by id; distance of each
/// source marker to the source surface in mm). Returns which pairs to use; appends a warning
/// per dropped pair. In this order:
///  - every source marker farther than 15 mm from the source surface: RegistrationError
///    ("outside the surface": another frame or other units);
///  - a single pair off the surface (> 15 mm), or moving more than 3x the median marker
///    displacement and more than 40 mm (two ids swapped): dropped, with a warning;
///  - the rigid motion the remaining pairs imply turns by more than 20 deg or moves by more than
///    60 mm: RegistrationError (a flipped or shuffled marker order - a 3 x 3 grid read
///    backwards is a 180 deg turn - is not breathing).
std::vector<bool> screenMarkerPairs(const std::vector<int>& ids, const std::vector<Eigen::Vector3d>& from_mm,
                                    const std::vector<Eigen::Vector3d>& to_mm,
                                    const std::vector<double>& surface_distance_mm, std::vector<std::string>* warnings);

}  // namespace tofgate
