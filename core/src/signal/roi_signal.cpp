#include "tofgate/signal/roi_signal.h"

#include <algorithm>
#include <cmath>

#include "../simd_points.h"
#include "tofgate/surface/mask_ops.h"

namespace tofgate {

void RoiSignal::reset() {
  idx_.clear();
  h0_.clear();
  kap0_.clear();
  var_.clear();
  last_seen_.clear();
  count_.clear();
  in_ref_.clear();
  L_ = 0;
  C_ = s2_ = NAN;
  t_first_ = last_t_ = last_scale_t_ = last_valid_t_ = NAN;
  settled_ = false;
}

void ReferenceSurface::reset() {
  ref_ = Frame();
  kappa_.clear();
  interior_.clear();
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
  // Running mean for the first samples, then the EMA (the count saturates long after
  // 1 / count < alpha_min at any frame rate).
  constexpr std::uint16_t kMaxCount = 32767;
  auto one = [&](size_t i) {
    if (!patient[i]) return;
    const Point3f& p = f.points[i];
    if (!p.valid()) return;
    Point3f& r = ref_.points[i];
    if (!r.valid()) {
      r = p;
      count_[i] = 1;
      return;
    }
    if (count_[i] < kMaxCount) ++count_[i];
    const float a = std::max(alpha_min, 1.0f / count_[i]);
    r.x += a * (p.x - r.x);
    r.y += a * (p.y - r.y);
    r.z += a * (p.z - r.z);
  };
  size_t i = 0;
  const size_t N = f.size();
#ifdef __SSE2__
  {
    using namespace simd;
    const __m128 vamin = _mm_set1_ps(alpha_min), one4 = _mm_set1_ps(1.0f), vmax = _mm_set1_ps(kMaxCount);
    const __m128i zero = _mm_setzero_si128();
    for (; i + 4 <= N; i += 4) {
      const __m128 pat = byteMask4(&patient[i]);
      if (!_mm_movemask_ps(pat)) continue;  // no patient pixel here (whole runs off the patient)
      __m128 px, py, pz, rx, ry, rz;
      load4(&f.points[i], px, py, pz);
      load4(&ref_.points[i], rx, ry, rz);
      const __m128 obs = _mm_and_ps(pat, validMask4(px, py, pz)), known = validMask4(rx, ry, rz);
      const __m128 first = _mm_andnot_ps(known, obs), upd = _mm_and_ps(known, obs);
      const __m128 cnt = _mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&count_[i])), zero));
      const __m128 inc = _mm_min_ps(_mm_add_ps(cnt, one4), vmax);
      const __m128 a = _mm_max_ps(vamin, _mm_div_ps(one4, inc));
      rx = select4(first, px, select4(upd, _mm_add_ps(rx, _mm_mul_ps(a, _mm_sub_ps(px, rx))), rx));
      ry = select4(first, py, select4(upd, _mm_add_ps(ry, _mm_mul_ps(a, _mm_sub_ps(py, ry))), ry));
      rz = select4(first, pz, select4(upd, _mm_add_ps(rz, _mm_mul_ps(a, _mm_sub_ps(pz, rz))), rz));
      store4(&ref_.points[i], rx, ry, rz);
      const __m128i c = _mm_cvttps_epi32(select4(first, one4, select4(upd, inc, cnt)));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(&count_[i]), _mm_packs_epi32(c, c));
    }
  }
#endif
  for (; i < N; ++i) one(i);
  erodeMask(patient, f.width, f.height, 2, interior_, scratch_);
  if (std::isfinite(last_kappa_t_) && t_s - last_kappa_t_ < 1.0) return;
  last_kappa_t_ = t_s;
  NormalMap nm;
  computeNormals(ref_, 2, 30.0, nm);
  kappa_.assign(f.size(), 0.0f);
  const Eigen::Vector3f n = table.normal.cast<float>();
  for (size_t i = 0; i < f.size(); ++i) {
    const Eigen::Vector3f& m = nm.normals[i];
    const Point3f& p = ref_.points[i];
    if (!m.allFinite() || !p.valid()) continue;
    const Eigen::Vector3f r = Eigen::Vector3f(p.x, p.y, p.z).normalized();
    const float mn = m.dot(n), rn = r.dot(n), mr = m.dot(r);
    if (mn < 0.5f || std::fabs(rn) < 0.2f) continue;  // steeper than 60 deg, grazing ray: unused
    const float k = mr / (mn * rn);
    if (k >= 0.5f && k <= 2.0f) kappa_[i] = k;
  }
}

void RoiSignal::rebuild(const std::vector<std::uint8_t>& roi, size_t n) {
  reset();
  for (size_t i = 0; i < roi.size() && i < n; ++i)
    if (roi[i]) idx_.push_back(static_cast<std::uint32_t>(i));
  const size_t K = idx_.size();
  h0_.assign(K, 0.f);
  kap0_.assign(K, 1.f);
  var_.assign(K, 0.f);
  last_seen_.assign(K, 0.f);
  count_.assign(K, 0);
  in_ref_.assign(K, 0);
  u_.assign(K, NAN);
  w_.assign(K, 0.f);
  wref_.assign(K, 0.f);
}

// s^2: the median over the pixels with a variance estimate of var_k * w_k (the model weight
// w_k = A^2 / (c kappa)^2 predicts var_k = s^2 / w_k), refreshed twice a second.
void RoiSignal::updateScale() {
  scratch_.clear();
  for (size_t k = 0; k < idx_.size(); ++k)
    if (in_ref_[k] && count_[k] >= 10 && w_[k] > 0 && std::isfinite(u_[k])) scratch_.push_back(var_[k] * w_[k]);
  if (scratch_.size() < 20) return;
  auto mid = scratch_.begin() + scratch_.size() / 2;
  std::nth_element(scratch_.begin(), mid, scratch_.end());
  if (*mid > 0) s2_ = *mid;
}

RoiMeasurement RoiSignal::update(const Frame& f, const Plane& table, const std::vector<std::uint8_t>& roi,
                                 const std::vector<std::uint8_t>& usable, double t_s,
                                 const std::vector<float>* kappa) {
  RoiMeasurement m;
  m.plane = table;
  if (idx_.empty() || idx_.back() >= f.size() || roi.size() != f.size()) rebuild(roi, f.size());
  const size_t K = idx_.size();
  const double dt = std::isfinite(last_t_) ? std::max(0.0, t_s - last_t_) : 0.0;
  last_t_ = t_s;
  if (!std::isfinite(t_first_)) t_first_ = t_s;
  const float alpha = static_cast<float>(std::min(1.0, dt / p_.reference_time_constant_s));
  const float beta = static_cast<float>(std::min(1.0, dt / p_.variance_time_constant_s));
  const bool tof = f.amplitude_kind == AmplitudeKind::Tof;
  const bool have_kappa = kappa && kappa->size() == f.size();
  const Eigen::Vector3d& n = table.normal;
  const float nx = static_cast<float>(n.x()), ny = static_cast<float>(n.y()), nz = static_cast<float>(n.z());
  const float d0 = static_cast<float>(table.distance_m);
  const float Lp = static_cast<float>(L_);
  const float cap = std::isfinite(s2_) ? static_cast<float>(p_.free_variance_ratio * s2_) : INFINITY;
  const float t_f = static_cast<float>(t_s);

  // Pass 1 - every usable ROI pixel: height h, contribution u = kappa (h - h0), weight W. A
  // pixel seen for the first time joins at the current consensus (u = L); a pixel whose kappa
  // was recomputed moves its reference so that its contribution stays.
  for (size_t k = 0; k < K; ++k) {
    const std::uint32_t i = idx_[k];
    const Point3f& p = f.points[i];
    const float kap = have_kappa ? (*kappa)[i] : 1.0f;
    if (!usable[i] || !p.valid() || !(kap > 0)) {
      u_[k] = NAN;
      continue;
    }
    const float qn = p.x * nx + p.y * ny + p.z * nz;
    const float r2 = p.x * p.x + p.y * p.y + p.z * p.z;
    const float h = qn + d0;
    const float a = tof ? f.amplitude[i] : 1.0f;
    // w = a^2 / (c^2 kappa^2) with c^2 = |ray . normal|^2 = max(0.05^2, qn^2 / r2).
    float w = a * a * r2 / (std::max(0.0025f * r2, qn * qn) * kap * kap);
    if (!in_ref_[k]) {
      in_ref_[k] = 1;
      h0_[k] = h - Lp / kap;
      kap0_[k] = kap;
      count_[k] = 0;
      var_[k] = 0;
    } else if (kap != kap0_[k]) {
      h0_[k] += Lp * (1.0f / kap0_[k] - 1.0f / kap);
      kap0_[k] = kap;
    }
    if (count_[k] >= 10 && var_[k] > 0) w = std::min(w, cap / var_[k]);
    w_[k] = w;
    u_[k] = kap * (h - h0_[k]);
    last_seen_[k] = t_f;
  }
  // Passes 2 and 3 - the displacement L: weighted mean of u around the last L (90 mm), then
  // around that (30 mm).
  const float outl = static_cast<float>(p_.outlier_mm * 1e-3);
  float centre = Lp, lim = 3 * outl, sel_centre = centre, sel_lim = lim;
  double L = Lp, sw = 0;
  for (int pass = 0; pass < 2; ++pass) {
    double sw_p = 0, su = 0;
    for (size_t k = 0; k < K; ++k) {
      const float u = u_[k];
      const bool in = std::fabs(u - centre) <= lim;  // false for NaN
      const float w = in ? w_[k] : 0.0f;
      sw_p += w;
      su += static_cast<double>(w) * (in ? u : 0.0f);
    }
    if (!(sw_p > 0)) break;
    L = su / sw_p;
    sw = sw_p;
    sel_centre = centre;  // the inliers of L: pass 4 updates exactly these
    sel_lim = lim;
    centre = static_cast<float>(L);
    lim = outl;
  }
  // Pass 4 - counts, the standard error, the bounding box, then the updates: the references
  // move along the shape only (sum_k W_k kappa_k dh0_k = 0: the level is kept), the variances
  // follow the residuals; unobserved pixels leave the set after stale_s.
  size_t observed = 0, reference = 0, outliers = 0;
  double sww_var = 0, sw_h0 = 0;
  const PlaneAxes axes(n);
  float flo[2] = {INFINITY, INFINITY}, fhi[2] = {-INFINITY, -INFINITY};
  const float Lf = static_cast<float>(L), s2f = std::isfinite(s2_) ? static_cast<float>(s2_) : NAN;
  const bool measured = sw > 0;
  double sw_ref = 0;
  for (size_t k = 0; k < K; ++k) {
    if (!in_ref_[k]) continue;
    const float u = u_[k];
    const bool inlier = u == u && measured && std::fabs(u - sel_centre) <= sel_lim;
    if (inlier) wref_[k] = w_[k];
    if (count_[k] > 0 || inlier) {
      // The level: over the whole reference set with each pixel's last inlier weight, so that
      // it does not depend on which pixels this frame happens to see.
      sw_ref += wref_[k];
      sw_h0 += static_cast<double>(wref_[k]) * h0_[k];
    }
    if (!(u == u)) {
      if (t_f - last_seen_[k] > p_.stale_s) in_ref_[k] = 0;  // gone for good: leaves the set
      else ++reference;
      continue;
    }
    ++reference;
    const float res = u - Lf;
    if (!inlier) {
      ++outliers;
      continue;
    }
    ++observed;
    const float w = w_[k];
    const float kap = kap0_[k];
    const float a = std::max(alpha, 1.0f / (count_[k] + 1.0f));
    h0_[k] += a * res / kap;
    if (count_[k] > 0) {  // the joining sample has res = 0 by construction: no variance sample
      const float b = std::max(beta, 1.0f / count_[k]);
      var_[k] += b * (res * res - var_[k]);
    }
    if (count_[k] < 65535) ++count_[k];
    const float vk = count_[k] >= 10 && var_[k] > 0 ? var_[k] : s2f / w;
    sww_var += static_cast<double>(w) * w * vk;
    const Point3f& p = f.points[idx_[k]];
    const float bx = float(p.x * axes.ax.x() + p.y * axes.ax.y() + p.z * axes.ax.z());
    const float by = float(p.x * axes.ay.x() + p.y * axes.ay.y() + p.z * axes.ay.z());
    flo[0] = std::min(flo[0], bx); fhi[0] = std::max(fhi[0], bx);
    flo[1] = std::min(flo[1], by); fhi[1] = std::max(fhi[1], by);
  }
  m.observed = observed;
  m.reference = reference;
  m.outliers = outliers;
  if (!std::isfinite(last_scale_t_) || t_s - last_scale_t_ >= 0.5) {
    last_scale_t_ = t_s;
    updateScale();
  }
  if (reference == 0 || static_cast<int>(observed) < p_.min_points ||
      observed < p_.min_observed_fraction * reference || !measured) {
    // Nothing to measure on for stale_s although the ROI's pixels are seen (all outliers: the
    // patient moved by more than the outlier limits): start over.
    if (std::isfinite(last_valid_t_) && t_s - last_valid_t_ > p_.stale_s && outliers > observed) {
      std::vector<std::uint8_t> keep(f.size(), 0);
      for (std::uint32_t i : idx_) keep[i] = 1;
      rebuild(keep, f.size());
    }
    return m;
  }
  L_ = L;
  last_valid_t_ = t_s;
  // Settling: at least settle_min_s, until 80 % of the used pixels have a variance estimate
  // (their weights are then final), at most settle_max_s; then the level C is fixed.
  if (!settled_) {
    size_t with_var = 0;
    for (size_t k = 0; k < K; ++k) with_var += std::isfinite(u_[k]) && count_[k] >= 10;
    const double age = t_s - t_first_;
    if (sw_ref > 0) C_ = sw_h0 / sw_ref;  // provisional: the weighted mean reference height
    if (age >= p_.settle_max_s || (age >= p_.settle_min_s && with_var >= 0.8 * observed)) settled_ = true;
  }
  const double H = C_ + L;
  m.valid = settled_;
  m.settling = !settled_;
  m.height_mm = H * 1e3;
  m.statistical_sigma_mm = sww_var > 0 ? 1e3 * std::sqrt(sww_var) / sw : NAN;
  m.plane.normal = n;
  m.plane.distance_m = table.distance_m - H;
  const double lo[2] = {flo[0], flo[1]}, hi[2] = {fhi[0], fhi[1]};
  axes.boxCorners(m.plane, lo, hi, m.corners);
  return m;
}

}  // namespace tofgate
