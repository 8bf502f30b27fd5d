#include "tofgate/signal/roi_signal.h"

#include <algorithm>
#include <cmath>

#include "../simd_points.h"
#include "tofgate/surface/mask_ops.h"

namespace tofgate {

void RoiSignal::reset() {
  idx_.clear();
  spans_.clear();
  h0_.clear();
  kap0_.clear();
  inv_kap0_.clear();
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
      const __m128 cnt =
          _mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&count_[i])), zero));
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
    if (roi[i]) {
      if (spans_.empty() || spans_.back().i0 + spans_.back().len != i)
        spans_.push_back(Span{static_cast<std::uint32_t>(idx_.size()), static_cast<std::uint32_t>(i), 0});
      ++spans_.back().len;
      idx_.push_back(static_cast<std::uint32_t>(i));
    }
  const size_t K = idx_.size();
  h0_.assign(K, 0.f);
  kap0_.assign(K, 1.f);
  inv_kap0_.assign(K, 1.f);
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

/// What the passes of one frame share: the update rates, the table plane (m, camera frame),
/// the consensus displacement so far, the variance cap, the time, the ROI plane's axes.
struct RoiSignal::FrameConstants {
  float alpha, beta;
  bool tof, have_kappa;
  float nx, ny, nz, d0, Lp, cap, t_f;
  float axx, axy, axz, ayx, ayy, ayz;
};

RoiMeasurement RoiSignal::update(const Frame& f, const Plane& table, const std::vector<std::uint8_t>& roi,
                                 const std::vector<std::uint8_t>& usable, double t_s, const std::vector<float>* kappa) {
  RoiMeasurement m;
  m.plane = table;
  if (idx_.empty() || idx_.back() >= f.size() || roi.size() != f.size()) rebuild(roi, f.size());
  const size_t K = idx_.size();
  const double dt = std::isfinite(last_t_) ? std::max(0.0, t_s - last_t_) : 0.0;
  last_t_ = t_s;
  if (!std::isfinite(t_first_)) t_first_ = t_s;
  const Eigen::Vector3d& n = table.normal;
  const PlaneAxes axes(n);
  FrameConstants c;
  c.alpha = static_cast<float>(std::min(1.0, dt / p_.reference_time_constant_s));
  c.beta = static_cast<float>(std::min(1.0, dt / p_.variance_time_constant_s));
  c.tof = f.amplitude_kind == AmplitudeKind::Tof;
  c.have_kappa = kappa && kappa->size() == f.size();
  c.nx = static_cast<float>(n.x());
  c.ny = static_cast<float>(n.y());
  c.nz = static_cast<float>(n.z());
  c.d0 = static_cast<float>(table.distance_m);
  c.Lp = static_cast<float>(L_);
  c.cap = std::isfinite(s2_) ? static_cast<float>(p_.free_variance_ratio * s2_) : INFINITY;
  c.t_f = static_cast<float>(t_s);
  c.axx = float(axes.ax.x()), c.axy = float(axes.ax.y()), c.axz = float(axes.ax.z());
  c.ayx = float(axes.ay.x()), c.ayy = float(axes.ay.y()), c.ayz = float(axes.ay.z());
  float flo[2] = {INFINITY, INFINITY}, fhi[2] = {-INFINITY, -INFINITY};
  observePixels(f, usable, kappa, c, flo, fhi);       // pass 1
  const Displacement d = displacement(c.Lp);          // passes 2 and 3
  const ReferenceUpdate ru = updateReferences(d, c);  // pass 4
  const size_t observed = ru.observed, reference = ru.reference, outliers = ru.outliers;
  const double sww_var = ru.sww_var, sw_h0 = ru.sw_h0, sw_ref = ru.sw_ref;
  const double L = d.L, sw = d.sw;
  const bool measured = sw > 0;
  m.observed = observed;
  m.reference = reference;
  m.outliers = outliers;
  if (!std::isfinite(last_scale_t_) || t_s - last_scale_t_ >= 0.5) {
    last_scale_t_ = t_s;
    updateScale();
  }
  if (reference == 0 || static_cast<int>(observed) < p_.min_points || observed < p_.min_observed_fraction * reference ||
      !measured) {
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

// Pass 1 - every usable ROI pixel: height h, contribution u = kappa (h - h0), weight W, and
// the bounding box of the observed points on the ROI plane. A pixel seen for the first time
// joins at the current consensus (u = L); a pixel whose kappa was recomputed moves its
// reference so that its contribution stays.
void RoiSignal::observePixels(const Frame& f, const std::vector<std::uint8_t>& usable, const std::vector<float>* kappa,
                              const FrameConstants& c, float flo[2], float fhi[2]) {
  const bool tof = c.tof, have_kappa = c.have_kappa;
  const float nx = c.nx, ny = c.ny, nz = c.nz, d0 = c.d0, Lp = c.Lp, cap = c.cap, t_f = c.t_f;
  const float axx = c.axx, axy = c.axy, axz = c.axz, ayx = c.ayx, ayy = c.ayy, ayz = c.ayz;
  auto one = [&](size_t k) {
    const std::uint32_t i = idx_[k];
    const Point3f& p = f.points[i];
    const float kap = have_kappa ? (*kappa)[i] : 1.0f;
    if (!usable[i] || !p.valid() || !(kap > 0)) {
      u_[k] = NAN;
      return;
    }
    const float qn = p.x * nx + p.y * ny + p.z * nz;
    const float r2 = p.x * p.x + p.y * p.y + p.z * p.z;
    const float h = qn + d0;
    const float a = tof ? f.amplitude[i] : 1.0f;
    // w = a^2 / (c^2 kappa^2) with c^2 = |ray . normal|^2 = max(0.05^2, qn^2 / r2).
    float w = a * a * r2 / (std::max(0.0025f * r2, qn * qn) * kap * kap);
    if (!in_ref_[k]) {
      in_ref_[k] = 1;
      kap0_[k] = kap;
      inv_kap0_[k] = 1.0f / kap;
      h0_[k] = h - Lp * inv_kap0_[k];
      count_[k] = 0;
      var_[k] = 0;
    } else if (kap != kap0_[k]) {
      const float ik = 1.0f / kap;
      h0_[k] += Lp * (inv_kap0_[k] - ik);
      kap0_[k] = kap;
      inv_kap0_[k] = ik;
    }
    if (count_[k] >= 10 && var_[k] > 0) w = std::min(w, cap / var_[k]);
    w_[k] = w;
    u_[k] = kap * (h - h0_[k]);
    last_seen_[k] = t_f;
    const float bx = p.x * axx + p.y * axy + p.z * axz, by = p.x * ayx + p.y * ayy + p.z * ayz;
    flo[0] = std::min(flo[0], bx);
    fhi[0] = std::max(fhi[0], bx);
    flo[1] = std::min(flo[1], by);
    fhi[1] = std::max(fhi[1], by);
  };
  for (const Span& sp : spans_) {
    size_t j = 0;
#ifdef __SSE2__
    // Contiguous ROI pixels four at a time (the same arithmetic as one()); joining pixels
    // also reset their sample count, done after the vector step.
    using namespace simd;
    const __m128 vnx = _mm_set1_ps(nx), vny = _mm_set1_ps(ny), vnz = _mm_set1_ps(nz), vd = _mm_set1_ps(d0);
    const __m128 one4 = _mm_set1_ps(1.0f), vmin_c2 = _mm_set1_ps(0.0025f), vnan = _mm_set1_ps(NAN);
    const __m128 vt = _mm_set1_ps(t_f), vLp = _mm_set1_ps(Lp), vcap = _mm_set1_ps(cap), zero = _mm_setzero_ps();
    const __m128 ten = _mm_set1_ps(10.0f);
    const __m128i zi = _mm_setzero_si128();
    const __m128 vaxx = _mm_set1_ps(axx), vaxy = _mm_set1_ps(axy), vaxz = _mm_set1_ps(axz);
    const __m128 vayx = _mm_set1_ps(ayx), vayy = _mm_set1_ps(ayy), vayz = _mm_set1_ps(ayz);
    const __m128 vinf = _mm_set1_ps(INFINITY), vninf = _mm_set1_ps(-INFINITY);
    __m128 l0 = vinf, l1 = vinf, h0m = vninf, h1m = vninf;
    for (; j + 4 <= sp.len; j += 4) {
      const size_t k = sp.k0 + j, i = sp.i0 + j;
      __m128 X, Y, Z;
      load4(&f.points[i], X, Y, Z);
      const __m128 kap = have_kappa ? _mm_loadu_ps(&(*kappa)[i]) : one4;
      const __m128 obs = _mm_and_ps(_mm_and_ps(validMask4(X, Y, Z), byteMask4(&usable[i])), _mm_cmpgt_ps(kap, zero));
      const int m_obs = _mm_movemask_ps(obs);
      if (!m_obs) {
        _mm_storeu_ps(&u_[k], vnan);
        continue;
      }
      const __m128 qn = dot4(vnx, vny, vnz, X, Y, Z), r2 = dot4(X, Y, Z, X, Y, Z);
      const __m128 h = _mm_add_ps(qn, vd);
      const __m128 a = tof ? _mm_loadu_ps(&f.amplitude[i]) : one4;
      __m128 w = _mm_div_ps(_mm_mul_ps(_mm_mul_ps(a, a), r2),
                            _mm_mul_ps(_mm_max_ps(_mm_mul_ps(vmin_c2, r2), _mm_mul_ps(qn, qn)), _mm_mul_ps(kap, kap)));
      const __m128 inref = byteMask4(&in_ref_[k]);
      const __m128 join = _mm_andnot_ps(inref, obs);
      const __m128 ik = _mm_div_ps(one4, kap);
      const __m128 kap0 = _mm_loadu_ps(&kap0_[k]), ik0 = _mm_loadu_ps(&inv_kap0_[k]);
      const __m128 changed = _mm_and_ps(_mm_and_ps(obs, inref), _mm_cmpneq_ps(kap, kap0));
      __m128 h0 = _mm_loadu_ps(&h0_[k]);
      h0 = select4(changed, _mm_add_ps(h0, _mm_mul_ps(vLp, _mm_sub_ps(ik0, ik))), h0);
      h0 = select4(join, _mm_sub_ps(h, _mm_mul_ps(vLp, ik)), h0);
      _mm_storeu_ps(&h0_[k], h0);
      _mm_storeu_ps(&kap0_[k], select4(obs, kap, kap0));
      _mm_storeu_ps(&inv_kap0_[k], select4(obs, ik, ik0));
      storeByteMask4(&in_ref_[k], _mm_or_ps(inref, obs));
      // Variance cap once a pixel has 10 samples (a joining pixel has none).
      const __m128 cnt =
          _mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&count_[k])), zi));
      const __m128 var = _mm_loadu_ps(&var_[k]);
      const __m128 capm = _mm_andnot_ps(join, _mm_and_ps(_mm_cmpge_ps(cnt, ten), _mm_cmpgt_ps(var, zero)));
      w = select4(capm, _mm_min_ps(w, _mm_div_ps(vcap, var)), w);
      _mm_storeu_ps(&w_[k], select4(obs, w, _mm_loadu_ps(&w_[k])));
      _mm_storeu_ps(&u_[k], select4(obs, _mm_mul_ps(kap, _mm_sub_ps(h, h0)), vnan));
      _mm_storeu_ps(&last_seen_[k], select4(obs, vt, _mm_loadu_ps(&last_seen_[k])));
      const __m128 bx = dot4(vaxx, vaxy, vaxz, X, Y, Z), by = dot4(vayx, vayy, vayz, X, Y, Z);
      l0 = _mm_min_ps(l0, select4(obs, bx, vinf));
      h0m = _mm_max_ps(h0m, select4(obs, bx, vninf));
      l1 = _mm_min_ps(l1, select4(obs, by, vinf));
      h1m = _mm_max_ps(h1m, select4(obs, by, vninf));
      if (const int m_join = _mm_movemask_ps(join))
        for (int q = 0; q < 4; ++q)
          if (m_join & (1 << q)) {
            count_[k + q] = 0;
            var_[k + q] = 0;
          }
    }
    alignas(16) float mm[4][4];
    _mm_store_ps(mm[0], l0);
    _mm_store_ps(mm[1], h0m);
    _mm_store_ps(mm[2], l1);
    _mm_store_ps(mm[3], h1m);
    for (int q = 0; q < 4; ++q) {
      flo[0] = std::min(flo[0], mm[0][q]);
      fhi[0] = std::max(fhi[0], mm[1][q]);
      flo[1] = std::min(flo[1], mm[2][q]);
      fhi[1] = std::max(fhi[1], mm[3][q]);
    }
#endif
    for (; j < sp.len; ++j) one(sp.k0 + j);
  }
}

// Passes 2 and 3 - the displacement L: weighted mean of u around the last L (90 mm), then
// around that (30 mm).
RoiSignal::Displacement RoiSignal::displacement(float Lp) const {
  const size_t K = idx_.size();
  const float outl = static_cast<float>(p_.outlier_mm * 1e-3);
  float centre = Lp, lim = 3 * outl, sel_centre = centre, sel_lim = lim;
  double L = Lp, sw = 0;
  for (int pass = 0; pass < 2; ++pass) {
    double sw_p = 0, su = 0;
    size_t k = 0;
#ifdef __SSE2__
    // Four at a time, single-precision sums over blocks of 256 pixels, double across blocks.
    const __m128 vc = _mm_set1_ps(centre), vlim = _mm_set1_ps(lim), vabs = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    while (k + 4 <= K) {
      __m128 bw = _mm_setzero_ps(), bu = _mm_setzero_ps();
      for (const size_t e = std::min(K & ~size_t{3}, k + 256); k < e; k += 4) {
        const __m128 u = _mm_loadu_ps(&u_[k]);
        const __m128 in = _mm_cmple_ps(_mm_and_ps(_mm_sub_ps(u, vc), vabs), vlim);  // false for NaN
        const __m128 w = _mm_and_ps(in, _mm_loadu_ps(&w_[k]));
        bw = _mm_add_ps(bw, w);
        bu = _mm_add_ps(bu, _mm_mul_ps(w, _mm_and_ps(in, u)));
      }
      alignas(16) float a[4], b[4];
      _mm_store_ps(a, bw);
      _mm_store_ps(b, bu);
      sw_p += double(a[0]) + a[1] + a[2] + a[3];
      su += double(b[0]) + b[1] + b[2] + b[3];
    }
#endif
    for (; k < K; ++k) {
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
  return Displacement{L, sw, sel_centre, sel_lim};
}

// Pass 4 - counts, the standard error, then the updates: the references move along the
// shape only (sum_k W_k kappa_k dh0_k = 0: the level is kept), the variances follow the
// residuals; unobserved pixels leave the set after stale_s.
RoiSignal::ReferenceUpdate RoiSignal::updateReferences(const Displacement& d, const FrameConstants& c) {
  const size_t K = idx_.size();
  const float alpha = c.alpha, beta = c.beta, t_f = c.t_f;
  const double L = d.L, sw = d.sw;
  const float sel_centre = d.sel_centre, sel_lim = d.sel_lim;
  size_t observed = 0, reference = 0, outliers = 0;
  double sww_var = 0, sw_h0 = 0, sw_ref = 0;
  const float Lf = static_cast<float>(L), s2f = std::isfinite(s2_) ? static_cast<float>(s2_) : NAN;
  const bool measured = sw > 0;
  const float stale_f = static_cast<float>(p_.stale_s);
  size_t k = 0;
#ifdef __SSE2__
  {
    // Four at a time, the same arithmetic as the scalar loop below; sums in double per pair.
    using namespace simd;
    static constexpr std::uint8_t kBits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
    const __m128 vc = _mm_set1_ps(sel_centre), vlim = _mm_set1_ps(measured ? sel_lim : -1.0f);
    const __m128 vL = _mm_set1_ps(Lf), va = _mm_set1_ps(alpha), vb = _mm_set1_ps(beta), vs2 = _mm_set1_ps(s2f);
    const __m128 vt = _mm_set1_ps(t_f), vstale = _mm_set1_ps(stale_f), one4 = _mm_set1_ps(1.0f);
    const __m128 zero = _mm_setzero_ps(), ten = _mm_set1_ps(10.0f), vmax = _mm_set1_ps(32767.0f);
    const __m128 vabs = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    const __m128i zi = _mm_setzero_si128();
    __m128d d_ref = _mm_setzero_pd(), d_h0 = _mm_setzero_pd(), d_var = _mm_setzero_pd();
    auto addPairs = [](__m128d acc, __m128 v) {
      return _mm_add_pd(acc, _mm_add_pd(_mm_cvtps_pd(v), _mm_cvtps_pd(_mm_movehl_ps(v, v))));
    };
    for (; k + 4 <= K; k += 4) {
      const __m128 inref = byteMask4(&in_ref_[k]);
      if (!_mm_movemask_ps(inref)) continue;
      const __m128 u = _mm_loadu_ps(&u_[k]);
      const __m128 seen = _mm_cmpeq_ps(u, u);
      const __m128 stale = _mm_andnot_ps(seen, _mm_cmpgt_ps(_mm_sub_ps(vt, _mm_loadu_ps(&last_seen_[k])), vstale));
      const __m128 act = _mm_andnot_ps(stale, inref);  // stale pixels leave the set for good
      storeByteMask4(&in_ref_[k], act);
      const __m128 inl = _mm_and_ps(_mm_and_ps(act, seen), _mm_cmple_ps(_mm_and_ps(_mm_sub_ps(u, vc), vabs), vlim));
      const __m128 w = _mm_loadu_ps(&w_[k]);
      const __m128 wref = select4(inl, w, _mm_loadu_ps(&wref_[k]));
      _mm_storeu_ps(&wref_[k], wref);
      const __m128 cnt =
          _mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&count_[k])), zi));
      __m128 h0 = _mm_loadu_ps(&h0_[k]);
      // The level over the reference set (before this frame's update, as in the scalar loop).
      const __m128 lvl = _mm_and_ps(act, _mm_or_ps(inl, _mm_cmpgt_ps(cnt, zero)));
      d_ref = addPairs(d_ref, _mm_and_ps(lvl, wref));
      d_h0 = addPairs(d_h0, _mm_and_ps(lvl, _mm_mul_ps(wref, h0)));
      reference += kBits[_mm_movemask_ps(act)];
      const int m_inl = _mm_movemask_ps(inl);
      observed += kBits[m_inl];
      outliers += kBits[_mm_movemask_ps(_mm_andnot_ps(inl, _mm_and_ps(act, seen)))];
      if (!m_inl) continue;
      const __m128 res = _mm_sub_ps(u, vL);
      const __m128 a = _mm_max_ps(va, _mm_div_ps(one4, _mm_add_ps(cnt, one4)));
      h0 = select4(inl, _mm_add_ps(h0, _mm_mul_ps(_mm_mul_ps(a, res), _mm_loadu_ps(&inv_kap0_[k]))), h0);
      _mm_storeu_ps(&h0_[k], h0);
      const __m128 b = _mm_max_ps(vb, _mm_div_ps(one4, _mm_max_ps(cnt, one4)));
      __m128 var = _mm_loadu_ps(&var_[k]);
      var = select4(_mm_and_ps(inl, _mm_cmpgt_ps(cnt, zero)),
                    _mm_add_ps(var, _mm_mul_ps(b, _mm_sub_ps(_mm_mul_ps(res, res), var))), var);
      _mm_storeu_ps(&var_[k], var);
      const __m128 cnt2 = select4(inl, _mm_min_ps(_mm_add_ps(cnt, one4), vmax), cnt);
      const __m128i c32 = _mm_cvttps_epi32(cnt2);
      _mm_storel_epi64(reinterpret_cast<__m128i*>(&count_[k]), _mm_packs_epi32(c32, c32));
      const __m128 vk = select4(_mm_and_ps(_mm_cmpge_ps(cnt2, ten), _mm_cmpgt_ps(var, zero)), var, _mm_div_ps(vs2, w));
      d_var = addPairs(d_var, _mm_and_ps(inl, _mm_mul_ps(_mm_mul_ps(w, w), vk)));
    }
    alignas(16) double r1[2], r2[2], r3[2];
    _mm_store_pd(r1, d_ref);
    _mm_store_pd(r2, d_h0);
    _mm_store_pd(r3, d_var);
    sw_ref += r1[0] + r1[1];
    sw_h0 += r2[0] + r2[1];
    sww_var += r3[0] + r3[1];
  }
#endif
  for (; k < K; ++k) {
    if (!in_ref_[k]) continue;
    const float u = u_[k];
    const bool seen = u == u;
    if (!seen && t_f - last_seen_[k] > stale_f) {
      in_ref_[k] = 0;  // gone for good: leaves the set
      continue;
    }
    const bool inlier = seen && measured && std::fabs(u - sel_centre) <= sel_lim;
    if (inlier) wref_[k] = w_[k];
    if (count_[k] > 0 || inlier) {
      // The level: over the whole reference set with each pixel's last inlier weight, so that
      // it does not depend on which pixels this frame happens to see.
      sw_ref += wref_[k];
      sw_h0 += static_cast<double>(wref_[k]) * h0_[k];
    }
    ++reference;
    if (!seen) continue;
    if (!inlier) {
      ++outliers;
      continue;
    }
    ++observed;
    const float res = u - Lf;
    const float w = w_[k];
    const std::uint16_t cnt = count_[k];
    const float a = std::max(alpha, 1.0f / (cnt + 1.0f));
    h0_[k] += a * res * inv_kap0_[k];
    if (cnt > 0) {  // the joining sample has res = 0 by construction: no variance sample
      const float b = std::max(beta, 1.0f / cnt);
      var_[k] += b * (res * res - var_[k]);
    }
    if (count_[k] < 32767) ++count_[k];
    const float vk = count_[k] >= 10 && var_[k] > 0 ? var_[k] : s2f / w;
    sww_var += static_cast<double>(w) * w * vk;
  }
  return ReferenceUpdate{observed, reference, outliers, sww_var, sw_h0, sw_ref};
}

}  // namespace tofgate
