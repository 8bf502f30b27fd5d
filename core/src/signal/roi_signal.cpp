#include "tofgate/signal/roi_signal.h"

#include <algorithm>
#include <cmath>

#include "../simd_points.h"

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
    spans_.clear();
    for (size_t i = 0; i < roi.size() && i < f.size(); ++i)
      if (roi[i]) {
        if (spans_.empty() || spans_.back().i0 + spans_.back().len != i)
          spans_.push_back(Span{static_cast<std::uint32_t>(idx_.size()), static_cast<std::uint32_t>(i), 0});
        ++spans_.back().len;
        idx_.push_back(static_cast<std::uint32_t>(i));
      }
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

  // Pass 1 - the observed pixels: height h, weight w, anterior displacement lift = kappa (h -
  // ref_h) from the pixel's reference height (NaN where unobserved), and the bounding box of
  // the observed points on the ROI plane. Single precision per pixel (heights are metres to
  // 1e-7, far below the 0.06 mm noise floor); sums below in double.
  const size_t K = idx_.size();
  const bool have_kappa = kappa && kappa->size() == f.size();
  h_.resize(K);
  w_.resize(K);
  lift_.resize(K);
  kap_.resize(K);
  const float nx = static_cast<float>(n.x()), ny = static_cast<float>(n.y()), nz = static_cast<float>(n.z());
  const float d0 = static_cast<float>(table.distance_m);
  const PlaneAxes axes(n);
  const float axx = float(axes.ax.x()), axy = float(axes.ax.y()), axz = float(axes.ax.z());
  const float ayx = float(axes.ay.x()), ayy = float(axes.ay.y()), ayz = float(axes.ay.z());
  float flo[2] = {INFINITY, INFINITY}, fhi[2] = {-INFINITY, -INFINITY};
  const float t_f = static_cast<float>(t_s);
  auto one = [&](size_t k) {
    const std::uint32_t i = idx_[k];
    const Point3f& p = f.points[i];
    const float kap = have_kappa ? (*kappa)[i] : 1.0f;
    kap_[k] = kap;
    if (!patient[i] || !p.valid()) {
      h_[k] = lift_[k] = NAN;
      return;
    }
    const float qn = p.x * nx + p.y * ny + p.z * nz;
    const float r2 = p.x * p.x + p.y * p.y + p.z * p.z;
    const float h = qn + d0;
    const float a = tof ? f.amplitude[i] : 1.0f;
    // w = a^2 / (c^2 kappa^2) with c^2 = |ray . normal|^2 = max(0.05^2, qn^2 / r2): one division.
    const float w = a * a * r2 / (std::max(0.0025f * r2, qn * qn) * kap * kap);
    h_[k] = h;
    w_[k] = w;
    if (!in_ref_[k]) {  // first sight: joins the reference set
      in_ref_[k] = 1;
      ref_h_[k] = h;
      ref_w_[k] = w;
    }
    lift_[k] = kap * (h - ref_h_[k]);
    last_seen_[k] = t_f;
    const float bx = p.x * axx + p.y * axy + p.z * axz, by = p.x * ayx + p.y * ayy + p.z * ayz;
    flo[0] = std::min(flo[0], bx); fhi[0] = std::max(fhi[0], bx);
    flo[1] = std::min(flo[1], by); fhi[1] = std::max(fhi[1], by);
  };
  for (const Span& sp : spans_) {
    size_t j = 0;
#ifdef __SSE2__
    // Contiguous ROI pixels four at a time (the same arithmetic as one()).
    using namespace simd;
    const __m128 vnx = _mm_set1_ps(nx), vny = _mm_set1_ps(ny), vnz = _mm_set1_ps(nz), vd = _mm_set1_ps(d0);
    const __m128 vaxx = _mm_set1_ps(axx), vaxy = _mm_set1_ps(axy), vaxz = _mm_set1_ps(axz);
    const __m128 vayx = _mm_set1_ps(ayx), vayy = _mm_set1_ps(ayy), vayz = _mm_set1_ps(ayz);
    const __m128 one4 = _mm_set1_ps(1.0f), vmin_c2 = _mm_set1_ps(0.0025f), vnan = _mm_set1_ps(NAN);
    const __m128 vt = _mm_set1_ps(t_f), vinf = _mm_set1_ps(INFINITY), vninf = _mm_set1_ps(-INFINITY);
    __m128 l0 = vinf, l1 = vinf, h0 = vninf, h1 = vninf;
    for (; j + 4 <= sp.len; j += 4) {
      const size_t k = sp.k0 + j, i = sp.i0 + j;
      __m128 X, Y, Z;
      load4(&f.points[i], X, Y, Z);
      const __m128 obs = _mm_and_ps(validMask4(X, Y, Z), byteMask4(&patient[i]));
      const __m128 kap = have_kappa ? _mm_loadu_ps(&(*kappa)[i]) : one4;
      _mm_storeu_ps(&kap_[k], kap);
      const __m128 qn = dot4(vnx, vny, vnz, X, Y, Z), r2 = dot4(X, Y, Z, X, Y, Z);
      const __m128 h = _mm_add_ps(qn, vd);
      const __m128 a = tof ? _mm_loadu_ps(&f.amplitude[i]) : one4;
      const __m128 w = _mm_div_ps(_mm_mul_ps(_mm_mul_ps(a, a), r2),
                                  _mm_mul_ps(_mm_max_ps(_mm_mul_ps(vmin_c2, r2), _mm_mul_ps(qn, qn)), _mm_mul_ps(kap, kap)));
      const __m128 inref = byteMask4(&in_ref_[k]);
      const __m128 first = _mm_andnot_ps(inref, obs);  // first sight: joins the reference set
      const __m128 rh = select4(first, h, _mm_loadu_ps(&ref_h_[k]));
      _mm_storeu_ps(&ref_h_[k], rh);
      _mm_storeu_ps(&ref_w_[k], select4(first, w, _mm_loadu_ps(&ref_w_[k])));
      storeByteMask4(&in_ref_[k], _mm_or_ps(inref, obs));
      _mm_storeu_ps(&h_[k], select4(obs, h, vnan));
      _mm_storeu_ps(&w_[k], w);
      _mm_storeu_ps(&lift_[k], select4(obs, _mm_mul_ps(kap, _mm_sub_ps(h, rh)), vnan));
      _mm_storeu_ps(&last_seen_[k], select4(obs, vt, _mm_loadu_ps(&last_seen_[k])));
      const __m128 bx = dot4(vaxx, vaxy, vaxz, X, Y, Z), by = dot4(vayx, vayy, vayz, X, Y, Z);
      l0 = _mm_min_ps(l0, select4(obs, bx, vinf));
      h0 = _mm_max_ps(h0, select4(obs, bx, vninf));
      l1 = _mm_min_ps(l1, select4(obs, by, vinf));
      h1 = _mm_max_ps(h1, select4(obs, by, vninf));
    }
    alignas(16) float mm[4][4];
    _mm_store_ps(mm[0], l0); _mm_store_ps(mm[1], h0); _mm_store_ps(mm[2], l1); _mm_store_ps(mm[3], h1);
    for (int q = 0; q < 4; ++q) {
      flo[0] = std::min(flo[0], mm[0][q]); fhi[0] = std::max(fhi[0], mm[1][q]);
      flo[1] = std::min(flo[1], mm[2][q]); fhi[1] = std::max(fhi[1], mm[3][q]);
    }
#endif
    for (; j < sp.len; ++j) one(sp.k0 + j);
  }
  // Common displacement: two passes, the second without outliers.
  const float gross = static_cast<float>(3.0 * p_.outlier_mm * 1e-3), outl = static_cast<float>(p_.outlier_mm * 1e-3);
  double common = 0;
  for (int pass = 0; pass < 2; ++pass) {
    double sw = 0, sd = 0;
    const float lim = pass == 0 ? gross : outl, c = static_cast<float>(common);
    size_t k = 0;
#ifdef __SSE2__
    // Four at a time, single-precision sums over blocks of 256 pixels, double across blocks.
    const __m128 vc = _mm_set1_ps(c), vlim = _mm_set1_ps(lim), vabs = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    while (k + 4 <= K) {
      __m128 bw = _mm_setzero_ps(), bd = _mm_setzero_ps();
      for (const size_t e = std::min(K & ~size_t{3}, k + 256); k < e; k += 4) {
        const __m128 lift = _mm_loadu_ps(&lift_[k]);
        const __m128 in = _mm_cmple_ps(_mm_and_ps(_mm_sub_ps(lift, vc), vabs), vlim);  // false for NaN
        const __m128 rw = _mm_and_ps(in, _mm_loadu_ps(&ref_w_[k]));
        bw = _mm_add_ps(bw, rw);
        bd = _mm_add_ps(bd, _mm_mul_ps(rw, _mm_and_ps(in, lift)));
      }
      alignas(16) float a[4], b[4];
      _mm_store_ps(a, bw);
      _mm_store_ps(b, bd);
      sw += double(a[0]) + a[1] + a[2] + a[3];
      sd += double(b[0]) + b[1] + b[2] + b[3];
    }
#endif
    for (; k < K; ++k) {  // branch-free: outliers are scattered
      const float lift = lift_[k];
      const bool in = std::fabs(lift - c) <= lim;  // false for the unobserved (NaN)
      const float rw = in ? ref_w_[k] : 0.0f;
      sw += rw;
      sd += static_cast<double>(rw) * (in ? lift : 0.0f);
    }
    if (sw > 0) common = sd / sw;
  }
  // The estimate over the fixed reference set, imputing unobserved or outlying pixels.
  double sw = 0, sh = 0;
  size_t observed = 0, reference = 0, outliers = 0;
  const float common_f = static_cast<float>(common), alpha_f = static_cast<float>(alpha);
  size_t k0 = 0;
#ifdef __SSE2__
  {
    // Four at a time, the same arithmetic as the loop below; the sums in double per lane pair.
    using namespace simd;
    static constexpr std::uint8_t kBits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
    const __m128 vc = _mm_set1_ps(common_f), va = _mm_set1_ps(alpha_f), voutl = _mm_set1_ps(outl);
    const __m128 vt = _mm_set1_ps(static_cast<float>(t_s)), vstale = _mm_set1_ps(static_cast<float>(p_.stale_s));
    const __m128 vabs = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    __m128d sw2 = _mm_setzero_pd(), sh2 = _mm_setzero_pd();
    for (; k0 + 4 <= K; k0 += 4) {
      const size_t k = k0;
      const __m128 inref = byteMask4(&in_ref_[k]);
      if (!_mm_movemask_ps(inref)) continue;
      const __m128 lift = _mm_loadu_ps(&lift_[k]);
      const __m128 seen = _mm_cmpeq_ps(lift, lift);
      const __m128 stale = _mm_andnot_ps(seen, _mm_cmpgt_ps(_mm_sub_ps(vt, _mm_loadu_ps(&last_seen_[k])), vstale));
      const __m128 act = _mm_andnot_ps(stale, inref);  // stale pixels leave the set for good
      storeByteMask4(&in_ref_[k], act);
      const __m128 inl = _mm_and_ps(_mm_and_ps(act, seen), _mm_cmple_ps(_mm_and_ps(_mm_sub_ps(lift, vc), vabs), voutl));
      const int m_act = _mm_movemask_ps(act), m_inl = _mm_movemask_ps(inl);
      reference += kBits[m_act];
      observed += kBits[m_inl];
      outliers += kBits[_mm_movemask_ps(_mm_andnot_ps(inl, _mm_and_ps(act, seen)))];
      const __m128 rh = _mm_loadu_ps(&ref_h_[k]), rw = _mm_loadu_ps(&ref_w_[k]);
      const __m128 hk = _mm_add_ps(rh, select4(inl, lift, vc));
      const __m128 w_act = _mm_and_ps(act, rw), wh = _mm_and_ps(act, _mm_mul_ps(rw, hk));
      sw2 = _mm_add_pd(sw2, _mm_add_pd(_mm_cvtps_pd(w_act), _mm_cvtps_pd(_mm_movehl_ps(w_act, w_act))));
      sh2 = _mm_add_pd(sh2, _mm_add_pd(_mm_cvtps_pd(wh), _mm_cvtps_pd(_mm_movehl_ps(wh, wh))));
      const __m128 rh_in = _mm_add_ps(rh, _mm_mul_ps(va, _mm_sub_ps(_mm_loadu_ps(&h_[k]), rh)));
      const __m128 rh_out = _mm_add_ps(rh, _mm_div_ps(_mm_mul_ps(va, vc), _mm_loadu_ps(&kap_[k])));
      _mm_storeu_ps(&ref_h_[k], select4(inl, rh_in, select4(act, rh_out, rh)));
      _mm_storeu_ps(&ref_w_[k], select4(inl, _mm_add_ps(rw, _mm_mul_ps(va, _mm_sub_ps(_mm_loadu_ps(&w_[k]), rw))), rw));
    }
    alignas(16) double a[2], b[2];
    _mm_store_pd(a, sw2);
    _mm_store_pd(b, sh2);
    sw += a[0] + a[1];
    sh += b[0] + b[1];
  }
#endif
  for (size_t k = k0; k < K; ++k) {
    if (!in_ref_[k]) continue;
    const float lift = lift_[k];
    const bool seen = lift == lift;
    if (!seen && t_s - last_seen_[k] > p_.stale_s) {
      in_ref_[k] = 0;  // gone for good (the patient moved): leaves the set
      continue;
    }
    ++reference;
    const bool inlier = seen && std::fabs(lift - common_f) <= outl;
    if (seen && !inlier) ++outliers;
    // Reference height plus this pixel's anterior displacement (its own, or the ROI's common one).
    const float hk = ref_h_[k] + (inlier ? lift : common_f);
    sw += ref_w_[k];
    sh += static_cast<double>(ref_w_[k]) * hk;
    if (inlier) {
      ++observed;
      ref_h_[k] += alpha_f * (h_[k] - ref_h_[k]);
      ref_w_[k] += alpha_f * (w_[k] - ref_w_[k]);
    } else {
      ref_h_[k] += alpha_f * common_f / kap_[k];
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
  // Bounding box of the observed ROI points projected on the ROI plane (pass 1).
  const double lo[2] = {flo[0], flo[1]}, hi[2] = {fhi[0], fhi[1]};
  axes.boxCorners(m.plane, lo, hi, m.corners);
  return m;
}

}  // namespace tofgate
