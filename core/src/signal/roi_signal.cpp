#include "tofgate/signal/roi_signal.h"

#include <algorithm>
#include <cmath>

namespace tofgate {

void RoiSignal::reset() {
  idx_.clear();
  ref_h_.clear();
  ref_w_.clear();
  last_seen_.clear();
  in_ref_.clear();
  last_t_ = NAN;
}

void ReferenceSurface::reset() {
  ref_ = Frame();
  kappa_.clear();
  count_.clear();
  last_t_ = last_kappa_t_ = NAN;
}

void ReferenceSurface::update(const Frame& f, const std::vector<std::uint8_t>& patient, const Plane& table,
                              double t_s) {
  if (ref_.width != f.width || ref_.height != f.height) {
    ref_ = Frame(f.width, f.height);
    count_.assign(f.size(), 0);
    kappa_.clear();
    last_t_ = last_kappa_t_ = NAN;
  }
  const double dt = std::isfinite(last_t_) ? std::max(0.0, t_s - last_t_) : 0.0;
  last_t_ = t_s;
  const float alpha_min = static_cast<float>(std::min(1.0, dt / 10.0));
  for (size_t i = 0; i < f.size(); ++i) {
    const Point3f& p = f.points[i];
    if (!p.valid() || !patient[i]) continue;
    Point3f& r = ref_.points[i];
    if (!r.valid()) {
      r = p;
      count_[i] = 1;
      continue;
    }
    // Running mean for the first samples, then the EMA.
    if (count_[i] < 65535) ++count_[i];
    const float a = std::max(alpha_min, 1.0f / count_[i]);
    r.x += a * (p.x - r.x);
    r.y += a * (p.y - r.y);
    r.z += a * (p.z - r.z);
  }
  if (std::isfinite(last_kappa_t_) && t_s - last_kappa_t_ < 1.0) return;
  last_kappa_t_ = t_s;
  NormalMap nm;
  computeNormals(ref_, 2, 30.0, nm);
  kappa_.assign(f.size(), 1.0f);
  const Eigen::Vector3f n = table.normal.cast<float>();
  for (size_t i = 0; i < f.size(); ++i) {
    const Eigen::Vector3f& m = nm.normals[i];
    const Point3f& p = ref_.points[i];
    if (!m.allFinite() || !p.valid()) continue;
    const Eigen::Vector3f r = Eigen::Vector3f(p.x, p.y, p.z).normalized();
    const float mn = m.dot(n), rn = r.dot(n), mr = m.dot(r);
    if (mn < 0.2f || std::fabs(rn) < 0.2f) continue;
    kappa_[i] = std::clamp(mr / (mn * rn), 0.25f, 2.0f);
  }
}

RoiMeasurement RoiSignal::update(const Frame& f, const Plane& table, const std::vector<std::uint8_t>& roi,
                                 const std::vector<std::uint8_t>& patient, double t_s,
                                 const std::vector<float>* kappa) {
  RoiMeasurement m;
  m.plane = table;
  if (idx_.empty() || idx_.size() > f.size()) {
    idx_.clear();
    for (size_t i = 0; i < roi.size() && i < f.size(); ++i)
      if (roi[i]) idx_.push_back(static_cast<std::uint32_t>(i));
    ref_h_.assign(idx_.size(), 0.f);
    ref_w_.assign(idx_.size(), 0.f);
    last_seen_.assign(idx_.size(), 0.f);
    in_ref_.assign(idx_.size(), 0);
  }
  const double dt = std::isfinite(last_t_) ? std::max(0.0, t_s - last_t_) : 0.0;
  last_t_ = t_s;
  const double alpha = std::min(1.0, dt / p_.reference_time_constant_s);
  const bool tof = f.amplitude_kind == AmplitudeKind::Tof;
  const Eigen::Vector3d& n = table.normal;

  // Current heights and weights of the observed pixels.
  const size_t K = idx_.size();
  const bool have_kappa = kappa && kappa->size() == f.size();
  auto kk = [&](size_t k) -> double { return have_kappa ? (*kappa)[idx_[k]] : 1.0; };
  std::vector<float> h(K, NAN), w(K, 0.f);
  // Single precision here (heights are metres to 1e-7, far below the 0.06 mm noise floor).
  const float nx = static_cast<float>(n.x()), ny = static_cast<float>(n.y()), nz = static_cast<float>(n.z());
  const float d0 = static_cast<float>(table.distance_m);
  for (size_t k = 0; k < K; ++k) {
    const std::uint32_t i = idx_[k];
    const Point3f& p = f.points[i];
    if (!p.valid() || !patient[i]) continue;
    const float qn = p.x * nx + p.y * ny + p.z * nz;
    const float r2 = p.x * p.x + p.y * p.y + p.z * p.z;
    const float c2 = std::max(0.0025f, qn * qn / r2);  // |ray . normal|^2, at least 0.05^2
    h[k] = qn + d0;
    const float a = tof ? f.amplitude[i] : 1.0f;
    const float kap = static_cast<float>(kk(k));
    w[k] = a * a / (c2 * kap * kap);
    if (!in_ref_[k]) {  // first sight: joins the reference set
      in_ref_[k] = 1;
      ref_h_[k] = h[k];
      ref_w_[k] = w[k];
    }
    last_seen_[k] = static_cast<float>(t_s);
  }
  // Common displacement: two passes, the second without outliers.
  const double gross = 3.0 * p_.outlier_mm * 1e-3, outl = p_.outlier_mm * 1e-3;
  double common = 0;
  for (int pass = 0; pass < 2; ++pass) {
    double sw = 0, sd = 0;
    const double lim = pass == 0 ? gross : outl;
    for (size_t k = 0; k < K; ++k) {
      if (!std::isfinite(h[k]) || !in_ref_[k]) continue;
      const double lift = kk(k) * (h[k] - ref_h_[k]);  // anterior displacement estimate
      if (std::fabs(lift - common) > lim) continue;
      sw += ref_w_[k];
      sd += ref_w_[k] * lift;
    }
    if (sw > 0) common = sd / sw;
  }
  // The estimate over the fixed reference set, imputing unobserved or outlying pixels.
  double sw = 0, sh = 0;
  size_t observed = 0, reference = 0, outliers = 0;
  for (size_t k = 0; k < K; ++k) {
    if (!in_ref_[k]) continue;
    if (!std::isfinite(h[k]) && t_s - last_seen_[k] > p_.stale_s) {
      in_ref_[k] = 0;  // gone for good (the patient moved): leaves the set
      continue;
    }
    ++reference;
    const double kap = kk(k);
    const bool inlier = std::isfinite(h[k]) && std::fabs(kap * (h[k] - ref_h_[k]) - common) <= outl;
    if (std::isfinite(h[k]) && !inlier) ++outliers;
    // Reference height plus this pixel's anterior displacement (its own, or the ROI's common one).
    const double hk = ref_h_[k] + (inlier ? kap * (h[k] - ref_h_[k]) : common);
    sw += ref_w_[k];
    sh += ref_w_[k] * hk;
    if (inlier) {
      ++observed;
      ref_h_[k] += static_cast<float>(alpha * (h[k] - ref_h_[k]));
      ref_w_[k] += static_cast<float>(alpha * (w[k] - ref_w_[k]));
    } else {
      ref_h_[k] += static_cast<float>(alpha * common / kap);
    }
  }
  m.observed = observed;
  m.reference = reference;
  m.outliers = outliers;
  if (reference == 0 || static_cast<int>(observed) < p_.min_points ||
      observed < p_.min_observed_fraction * reference || !(sw > 0))
    return m;
  const double H = sh / sw;
  m.valid = true;
  m.height_mm = H * 1e3;
  m.plane.normal = n;
  m.plane.distance_m = table.distance_m - H;
  // Bounding box of the observed ROI points projected on the ROI plane.
  const PlaneAxes axes(n);
  double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
  const Eigen::Vector3f ax = axes.ax.cast<float>(), ay = axes.ay.cast<float>();
  float flo[2] = {INFINITY, INFINITY}, fhi[2] = {-INFINITY, -INFINITY};
  for (size_t k = 0; k < K; ++k) {
    if (!std::isfinite(h[k])) continue;
    const Point3f& p = f.points[idx_[k]];
    const float a = p.x * ax.x() + p.y * ax.y() + p.z * ax.z(), b = p.x * ay.x() + p.y * ay.y() + p.z * ay.z();
    flo[0] = std::min(flo[0], a); fhi[0] = std::max(fhi[0], a);
    flo[1] = std::min(flo[1], b); fhi[1] = std::max(fhi[1], b);
  }
  for (int j = 0; j < 2; ++j) {
    lo[j] = flo[j];
    hi[j] = fhi[j];
  }
  axes.boxCorners(m.plane, lo, hi, m.corners);
  return m;
}

}  // namespace tofgate
