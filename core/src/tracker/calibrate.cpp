#include "tofgate/tracker/calibrate.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include <Eigen/Dense>

#include "tofgate/registration/horn.h"
#include "tofgate/tracker/marker_channels.h"

namespace tofgate {

using Vec3 = Eigen::Vector3d;

// ---------------------------------------------------------------------------------------------
// The sheets in the amplitude image

namespace {

/// Local contrast's reference: per pixel the median amplitude of a 15 x 15 window (every 2nd
/// pixel) of valid points, 0 where there are fewer than 10 - the amplitude itself falls with
/// range and incidence, a sheet is ~5x its surroundings.
std::vector<float> localBackground(const Frame& f) {
  const int W = f.width, H = f.height;
  std::vector<float> bg(f.size(), 0.0f), win;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      win.clear();
      for (int dv = -7; dv <= 7; dv += 2)
        for (int du = -7; du <= 7; du += 2) {
          const int uu = u + du, vv = v + dv;
          if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
          const size_t j = static_cast<size_t>(vv) * W + uu;
          if (f.points[j].valid()) win.push_back(f.amplitude[j]);
        }
      if (win.size() < 10) continue;
      std::nth_element(win.begin(), win.begin() + win.size() / 2, win.end());
      bg[static_cast<size_t>(v) * W + u] = win[win.size() / 2];
    }
  return bg;
}

/// The sheet's pixels px (labelled `start`) and its edge pixels (labelled -2 - start here) with
/// their coverage: a pixel partly on the sheet is partly bright, w = (A / background - 1) /
/// (contrast - 1), the contrast the median over the sheet's pixels.
std::vector<std::pair<int, double>> sheetCoverage(const Frame& f, const std::vector<float>& bg, std::vector<int>& label,
                                                  const std::vector<int>& px, int start) {
  const int W = f.width, H = f.height;
  std::vector<double> ratio;
  for (int i : px) ratio.push_back(f.amplitude[i] / bg[i]);
  std::nth_element(ratio.begin(), ratio.begin() + ratio.size() / 2, ratio.end());
  const double contrast = ratio[ratio.size() / 2];
  std::vector<std::pair<int, double>> cover;
  for (int i : px) cover.emplace_back(i, 1.0);
  for (int i : px) {
    const int u = i % W, v = i / W;
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du) {
        const int uu = u + du, vv = v + dv;
        if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
        const int j = vv * W + uu;
        if (label[j] == start || label[j] == -2 - start || !f.points[j].valid() || bg[j] <= 0) continue;
        label[j] = -2 - start;  // an edge pixel of this sheet
        const double w = std::clamp((f.amplitude[j] / bg[j] - 1.0) / (contrast - 1.0), 0.0, 1.0);
        if (w > 0) cover.emplace_back(j, w);
      }
  }
  for (int i : px) {
    const double w = std::clamp((f.amplitude[i] / bg[i] - 1.0) / (contrast - 1.0), 0.0, 1.0);
    for (auto& c : cover)
      if (c.first == i) c.second = w;
  }
  return cover;
}

/// The sheet's surface: a plane through c with normal n (robust: points more than 3 mm off are
/// flying pixels at an edge), then a quadric h = coef . (1, x1, x2, x1^2, x1 x2, x2^2) over it in
/// the plane's axes e1, e2 - the sheet follows the skin's curvature, and the chord plane of a
/// 40 mm sheet on a 0.2 m radius lies a millimetre below its centre. A plane (coef 0) with
/// fewer than 12 points.
struct SheetSurface {
  Vec3 c = Vec3::Zero(), n = Vec3(0, 0, -1), e1, e2;
  Eigen::VectorXd coef = Eigen::VectorXd::Zero(6);

  /// Where the ray (from the camera centre) meets the surface: Newton on the quadric.
  bool hit(const Vec3& ray, Vec3* P) const {
    double den = n.dot(ray);
    if (std::fabs(den) < 1e-6) return false;
    double t = n.dot(c) / den;
    for (int it = 0; it < 6; ++it) {
      const Vec3 d = t * ray - c;
      const double x1 = e1.dot(d), x2 = e2.dot(d);
      const double g = n.dot(d) - (coef(0) + coef(1) * x1 + coef(2) * x2 + coef(3) * x1 * x1 + coef(4) * x1 * x2 + coef(5) * x2 * x2);
      const double dg = n.dot(ray) - ((coef(1) + 2 * coef(3) * x1 + coef(4) * x2) * e1.dot(ray) +
                                      (coef(2) + coef(4) * x1 + 2 * coef(5) * x2) * e2.dot(ray));
      if (std::fabs(dg) < 1e-9) break;
      t -= g / dg;
    }
    *P = t * ray;
    return std::isfinite(t) && t > 0;
  }
};

/// The surface of the sheet's points; false with fewer than 6 points on the plane.
bool fitSheetSurface(const Frame& f, const std::vector<int>& px, SheetSurface* out) {
  std::vector<Vec3> pts;
  for (int i : px) pts.emplace_back(f.points[i].x, f.points[i].y, f.points[i].z);
  Vec3 c = Vec3::Zero(), n(0, 0, -1);
  std::vector<char> use(pts.size(), 1);
  for (int pass = 0; pass < 3; ++pass) {
    c.setZero();
    size_t k = 0;
    for (size_t q = 0; q < pts.size(); ++q)
      if (use[q]) c += pts[q], ++k;
    if (k < 6) break;
    c /= static_cast<double>(k);
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (size_t q = 0; q < pts.size(); ++q)
      if (use[q]) C += (pts[q] - c) * (pts[q] - c).transpose();
    n = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(C).eigenvectors().col(0);
    for (size_t q = 0; q < pts.size(); ++q) use[q] = std::fabs(n.dot(pts[q] - c)) < 0.003;
  }
  const Vec3 e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  Eigen::MatrixXd A(pts.size(), 6);
  Eigen::VectorXd hv(pts.size());
  int rows = 0;
  for (size_t q = 0; q < pts.size(); ++q) {
    if (!use[q]) continue;
    const Vec3 d = pts[q] - c;
    const double x1 = e1.dot(d), x2 = e2.dot(d);
    A.row(rows) << 1, x1, x2, x1 * x1, x1 * x2, x2 * x2;
    hv(rows++) = n.dot(d);
  }
  Eigen::VectorXd coef = Eigen::VectorXd::Zero(6);
  if (rows >= 12) coef = A.topRows(rows).colPivHouseholderQr().solve(hv.head(rows));
  else if (rows < 6) return false;
  out->c = c;
  out->n = n;
  out->e1 = e1;
  out->e2 = e2;
  out->coef = coef;
  return true;
}

/// The sheet's centre in 3-D: every covered pixel back-projected onto the surface, weighted by
/// its coverage and its footprint's area there (range^2 / cos incidence) - perspective shrinks
/// the far side of a sheet on a sloping flank, so the image centroid is biased. False if no
/// pixel meets the surface.
bool sheetCentre(const Frame& f, const std::vector<std::pair<int, double>>& cover, const SheetSurface& surf,
                 Vec3* centre) {
  const int W = f.width;
  const CameraIntrinsics& K = f.intrinsics;
  auto rayOf = [&](double u, double v) { return Vec3((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0); };
  Vec3 acc = Vec3::Zero();
  double wsum = 0;
  for (auto& [i, w] : cover) {
    const Vec3 r = rayOf(i % W, i / W);
    Vec3 P;
    if (!surf.hit(r, &P)) continue;
    const double cosi = std::max(0.2, std::fabs(surf.n.dot(r.normalized())));
    const double area = P.squaredNorm() / cosi;
    acc += w * area * P;
    wsum += w * area;
  }
  if (!(wsum > 0)) return false;
  *centre = acc / wsum;
  return true;
}

}  // namespace

std::vector<SheetDetection> detectMarkerSheets(const Frame& f) {
  std::vector<SheetDetection> out;
  const int W = f.width, H = f.height;
  if (f.amplitude.size() != f.size() || f.size() == 0) return out;
  const std::vector<float> bg = localBackground(f);
  auto bright = [&](int i) { return f.points[i].valid() && bg[i] > 0 && f.amplitude[i] > 2.5f * bg[i]; };
  std::vector<int> label(f.size(), -1);
  std::vector<int> stack;
  for (int start = 0; start < W * H; ++start) {
    if (label[start] >= 0 || !bright(start)) continue;
    std::vector<int> px;
    stack.assign(1, start);
    label[start] = start;
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      px.push_back(i);
      const int u = i % W, v = i / W;
      const int nb[4] = {u > 0 ? i - 1 : -1, u + 1 < W ? i + 1 : -1, v > 0 ? i - W : -1, v + 1 < H ? i + W : -1};
      for (int j : nb)
        if (j >= 0 && label[j] < 0 && bright(j)) {
          label[j] = start;
          stack.push_back(j);
        }
    }
    if (px.size() < 6 || px.size() > 300) continue;
    const std::vector<std::pair<int, double>> cover = sheetCoverage(f, bg, label, px, start);
    // The centroid of the sheet's coverage in the image (by coverage, not amplitude: the
    // amplitude across a sheet on curved skin varies with the incidence and would pull it).
    double sw = 0, su = 0, sv = 0;
    for (auto& [i, w] : cover) {
      sw += w;
      su += w * (i % W);
      sv += w * (i / W);
    }
    SheetSurface surf;
    Vec3 centre;
    if (!fitSheetSurface(f, px, &surf) || !sheetCentre(f, cover, surf, &centre)) continue;
    SheetDetection s;
    s.u = su / sw;
    s.v = sv / sw;
    s.pixels = static_cast<int>(px.size());
    if (!surf.hit(centre, &s.p_m)) continue;  // onto the surface along the centre's ray
    out.push_back(s);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Temporal

std::vector<ToolTrace> toolTraces(const TrackerRecording& rec) {
  std::map<std::string, ToolTrace> by;
  for (const TrackerSample& s : rec.samples)
    for (const ToolPose& p : s.tools)
      if (p.ok()) {
        ToolTrace& t = by[p.tool];
        t.tool = p.tool;
        t.t_s.push_back(s.t_s);
        t.p_mm.push_back(p.p_mm);
      }
  std::vector<ToolTrace> out;
  for (const std::string& tool : rec.tools) {
    auto it = by.find(tool);
    if (it != by.end() && it->second.t_s.size() >= 10) out.push_back(it->second);
  }
  return out;
}

namespace {

// The trace along its first principal axis (mm, mean removed).
std::vector<double> mainMotion(const ToolTrace& tr, double* range_mm) {
  Vec3 m = Vec3::Zero();
  for (auto& p : tr.p_mm) m += p;
  m /= static_cast<double>(tr.p_mm.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (auto& p : tr.p_mm) C += (p - m) * (p - m).transpose();
  const Vec3 axis = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(C).eigenvectors().col(2);
  std::vector<double> x;
  double lo = INFINITY, hi = -INFINITY;
  for (auto& p : tr.p_mm) {
    x.push_back(axis.dot(p - m));
    lo = std::min(lo, x.back());
    hi = std::max(hi, x.back());
  }
  *range_mm = hi - lo;
  return x;
}

// Pearson r between the trace's samples x(t_tracker) and the ROI signal at camera time
// t_tracker + lag, linearly interpolated between the two ToF frames around it (frames 40-50 ms
// apart: the interpolation error of breathing is < 1 um). This way round every tracker sample
// counts once with the same weight; interpolating the sparse, noisy trace (5 Hz) onto the dense
// frames instead made the cost ripple with the lag's phase against the tracker's sample grid
// (shallow breathing: lag errors up to 9.6 ms over seeds 1-6; see docs/tracker.md).
double correlationAt(const std::vector<double>& tt, const std::vector<double>& x, const std::vector<double>& tc,
                     const std::vector<double>& sig, double lag) {
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  size_t n = 0, k = 0;
  for (size_t j = 0; j < tt.size(); ++j) {
    const double t = tt[j] + lag;
    while (k + 1 < tc.size() && tc[k + 1] < t) ++k;
    if (!std::isfinite(x[j]) || k + 1 >= tc.size() || tc[k] > t || tc[k + 1] - tc[k] > 0.1) continue;
    if (!std::isfinite(sig[k]) || !std::isfinite(sig[k + 1])) continue;
    const double w = (t - tc[k]) / (tc[k + 1] - tc[k]);
    const double a = x[j], b = (1 - w) * sig[k] + w * sig[k + 1];
    sa += a;
    sb += b;
    saa += a * a;
    sbb += b * b;
    sab += a * b;
    ++n;
  }
  if (n < 20) return 0;
  const double cov = sab / n - sa / n * sb / n, va = saa / n - sa / n * sa / n, vb = sbb / n - sb / n * sb / n;
  return va > 0 && vb > 0 ? cov / std::sqrt(va * vb) : 0;
}

}  // namespace

namespace {
// The maximum of a unimodal f on [lo, hi] by golden-section search, to tol.
template <typename F>
double goldenMax(F f, double lo, double hi, double tol, double* f_max = nullptr) {
  const double g = (std::sqrt(5.0) - 1) / 2;
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo), f1 = f(x1), f2 = f(x2);
  while (hi - lo > tol) {
    if (f1 > f2) hi = x2, x2 = x1, f2 = f1, x1 = hi - g * (hi - lo), f1 = f(x1);
    else lo = x1, x1 = x2, f1 = f2, x2 = lo + g * (hi - lo), f2 = f(x2);
  }
  if (f_max) *f_max = std::max(f1, f2);
  return 0.5 * (lo + hi);
}

// The lag maximising |r| between one trace and one signal: a 10 ms grid within +-2 s of the
// streams' start-time difference, then golden-section search to 0.1 ms.
double bestLag(const ToolTrace& tr, const std::vector<double>& x, const std::vector<double>& tc,
               const std::vector<double>& sig, double* r_out) {
  auto r = [&](double lag) { return std::fabs(correlationAt(tr.t_s, x, tc, sig, lag)); };
  const double lag0 = tc.front() - tr.t_s.front();
  double best = -1, best_lag = lag0;
  for (double d = -2.0; d <= 2.0 + 1e-9; d += 0.01) {
    const double v = r(lag0 + d);
    if (v > best) best = v, best_lag = lag0 + d;
  }
  return goldenMax(r, best_lag - 0.02, best_lag + 0.02, 1e-4, r_out);
}
}  // namespace

namespace {
// The lag's own precision (1 sigma, s), from the Fisher information of the least-squares model
// x_m(t_j) = a_m + b_m s(t_j + lag) + e, e ~ N(0, sigma_m^2) per marker: I = sum_m b_m^2 / sigma_m^2
// sum_j s'(t_j + lag)^2, sigma = 1 / sqrt(I). b_m, sigma_m from each marker's regression at the
// lag; s' by central differences of the ROI signal. The noise of the ROI signal is left out (its
// 25 Hz samples average thousands of pixels): a lower bound where the tracker's noise dominates.
double lagSigma(const std::vector<const ToolTrace*>& who, const std::vector<std::vector<double>>& motion,
                const std::vector<size_t>& good, const std::vector<double>& tc,
                const std::vector<const std::vector<double>*>& roi, double lag) {
  double info = 0;
  for (size_t k : good) {
    const std::vector<double>& tt = who[k]->t_s;
    const std::vector<double>& x = motion[k];
    const std::vector<double>& sig = *roi[k];
    std::vector<double> xs, ss, ds;
    size_t i = 0;
    for (size_t j = 0; j < tt.size(); ++j) {
      const double t = tt[j] + lag;
      while (i + 1 < tc.size() && tc[i + 1] < t) ++i;
      if (!std::isfinite(x[j]) || i == 0 || i + 2 >= tc.size() || tc[i] > t || tc[i + 1] - tc[i] > 0.1) continue;
      if (!std::isfinite(sig[i - 1]) || !std::isfinite(sig[i]) || !std::isfinite(sig[i + 1]) || !std::isfinite(sig[i + 2]))
        continue;
      const double w = (t - tc[i]) / (tc[i + 1] - tc[i]);
      const double d0 = (sig[i + 1] - sig[i - 1]) / (tc[i + 1] - tc[i - 1]);
      const double d1 = (sig[i + 2] - sig[i]) / (tc[i + 2] - tc[i]);
      xs.push_back(x[j]);
      ss.push_back((1 - w) * sig[i] + w * sig[i + 1]);
      ds.push_back((1 - w) * d0 + w * d1);
    }
    const double n = static_cast<double>(xs.size());
    if (n < 20) continue;
    double mx = 0, ms = 0;
    for (size_t j = 0; j < xs.size(); ++j) mx += xs[j], ms += ss[j];
    mx /= n, ms /= n;
    double sxs = 0, sss = 0;
    for (size_t j = 0; j < xs.size(); ++j) sxs += (xs[j] - mx) * (ss[j] - ms), sss += (ss[j] - ms) * (ss[j] - ms);
    if (sss <= 0) continue;
    const double b = sxs / sss;
    double rss = 0, dd = 0;
    for (size_t j = 0; j < xs.size(); ++j) {
      const double e = xs[j] - mx - b * (ss[j] - ms);
      rss += e * e;
      dd += ds[j] * ds[j];
    }
    const double s2 = rss / std::max(1.0, n - 2);
    if (s2 > 0) info += b * b * dd / s2;
  }
  return info > 0 ? 1.0 / std::sqrt(info) : NAN;
}
}  // namespace

LagEstimate estimateLag(const std::vector<ToolTrace>& traces, const std::vector<double>& tc,
                        const std::vector<std::vector<double>>& signals_in, const std::vector<int>* roi_of_trace) {
  LagEstimate est;
  if (traces.empty() || tc.size() < 50 || signals_in.empty()) {
    est.why = "too little data (need a tracker trace, an ROI signal and >= 50 ToF frames)";
    return est;
  }
  const std::vector<std::vector<double>>& signals = signals_in;
  // Each marker against the ROI it follows best (the one beneath it: thorax and abdomen breathe
  // with a phase difference, so a marker timed against the other region is biased).
  std::vector<double> lags, rs;
  std::vector<const ToolTrace*> who;
  std::vector<std::vector<double>> motion;
  std::vector<const std::vector<double>*> roi;
  for (size_t ti = 0; ti < traces.size(); ++ti) {
    const ToolTrace& tr = traces[ti];
    double range = 0;
    std::vector<double> x = mainMotion(tr, &range);
    if (range < 1.0) continue;  // a static tool (the reference): no timing information
    const int assigned = roi_of_trace && ti < roi_of_trace->size() ? (*roi_of_trace)[ti] : -2;
    if (assigned == -1 || assigned >= static_cast<int>(signals.size())) continue;  // beneath no ROI
    double best_r = -1, best_lag = 0;
    const std::vector<double>* best_sig = nullptr;
    for (size_t si = 0; si < signals.size(); ++si) {
      if (assigned >= 0 && static_cast<int>(si) != assigned) continue;
      double r = 0;
      const double lag = bestLag(tr, x, tc, signals[si], &r);
      if (r > best_r) best_r = r, best_lag = lag, best_sig = &signals[si];
    }
    lags.push_back(best_lag);
    rs.push_back(best_r);
    who.push_back(&tr);
    motion.push_back(std::move(x));
    roi.push_back(best_sig);
  }
  if (lags.empty()) {
    est.why = "no marker moves by 1 mm or more (beneath an ROI)";
    return est;
  }
  // Without the ROIs beneath the markers: the markers that follow their best signal closest (|r|
  // within 0.02 of the best: a marker near the thorax/abdomen boundary moves with a mix of both
  // and would bias the lag); with them, every marker well inside an ROI with |r| >= 0.5 - jointly,
  // since shallow breathing leaves each marker's own peak noisy (0.2 mm tracker noise against
  // 2 mm peak-to-peak).
  const double rmax = *std::max_element(rs.begin(), rs.end());
  std::vector<size_t> good;
  std::vector<double> glags;
  const double floor_r = roi_of_trace ? std::min(0.5, rmax) : rmax - 0.02;
  for (size_t k = 0; k < lags.size(); ++k)
    if (rs[k] >= floor_r) good.push_back(k), glags.push_back(lags[k]);
  std::nth_element(glags.begin(), glags.begin() + glags.size() / 2, glags.end());
  const double start = glags[glags.size() / 2];
  // Least squares over all of them, x_m = a_m + b_m s(t + lag) + noise: the lag minimising the
  // total residual maximises sum_m var(x_m) r_m^2 - a marker that moves more carries more timing
  // information (the sum of |r| weighted a 1 mm marker like a 10 mm one).
  std::vector<double> var(motion.size(), 0);
  for (size_t k = 0; k < motion.size(); ++k) {
    double m = 0, q = 0, c = 0;
    for (double v : motion[k])
      if (std::isfinite(v)) m += v, q += v * v, ++c;
    var[k] = c > 0 ? q / c - (m / c) * (m / c) : 0.0;
  }
  auto J = [&](double lag) {
    double sum = 0;
    for (size_t k : good) {
      const double r = correlationAt(who[k]->t_s, motion[k], tc, *roi[k], lag);
      sum += var[k] * r * r;
    }
    return sum;
  };
  est.lag_s = goldenMax(J, start - 0.03, start + 0.03, 1e-4);
  est.sigma_s = lagSigma(who, motion, good, tc, roi, est.lag_s);
  est.r = rmax;
  est.markers = static_cast<int>(good.size());
  est.ok = rmax >= 0.9;
  if (!est.ok) est.why = "the best marker correlates with an ROI signal at r = " + std::to_string(rmax) + " only";
  return est;
}

std::vector<int> roisBeneath(const std::vector<ToolTrace>& traces, const Eigen::Isometry3d& T,
                             const CameraIntrinsics& K, const std::vector<Roi>& rois, double margin) {
  std::vector<int> out;
  for (const ToolTrace& tr : traces) {
    Vec3 m = Vec3::Zero();
    for (auto& p : tr.p_mm) m += p;
    m /= static_cast<double>(tr.p_mm.size());
    const Vec3 c = T * (1e-3 * m);
    int found = -1;
    if (c.z() > 0) {
      const double u = K.fx * c.x() / c.z() + K.cx, v = K.fy * c.y() / c.z() + K.cy;
      for (size_t r = 0; r < rois.size() && found < 0; ++r) {
        bool inside = true;
        for (double du : {-margin, 0.0, margin})
          for (double dv : {-margin, 0.0, margin}) inside = inside && rois[r].contains(u + du, v + dv);
        if (inside) found = static_cast<int>(r);
      }
    }
    out.push_back(found);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Spatial

namespace {

struct Pair {
  int marker;
  Vec3 tracker_m, camera_m;
};

bool initialPairing(const std::vector<Vec3>& trk, const std::vector<Vec3>& tof, RigidTransform* T) {
  const int n = static_cast<int>(trk.size()), m = static_cast<int>(tof.size());
  if (n < 3 || m < 3) return false;
  const double tol = 0.008;
  size_t best_inliers = 0;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      for (int c = b + 1; c < n; ++c) {
        const double dab = (trk[a] - trk[b]).norm(), dac = (trk[a] - trk[c]).norm(), dbc = (trk[b] - trk[c]).norm();
        if (std::min({dab, dac, dbc}) < 0.05) continue;  // a well-spread triangle ...
        if ((trk[b] - trk[a]).cross(trk[c] - trk[a]).norm() < 0.2 * std::pow(std::max({dab, dac, dbc}), 2))
          continue;  // ... not three markers of one row
        for (int i = 0; i < m; ++i)
          for (int j = 0; j < m; ++j) {
            if (j == i || std::fabs((tof[i] - tof[j]).norm() - dab) > tol) continue;
            for (int k = 0; k < m; ++k) {
              if (k == i || k == j || std::fabs((tof[i] - tof[k]).norm() - dac) > tol ||
                  std::fabs((tof[j] - tof[k]).norm() - dbc) > tol)
                continue;
              const RigidTransform t = hornRigid({trk[a], trk[b], trk[c]}, {tof[i], tof[j], tof[k]});
              size_t inl = 0;
              for (const Vec3& p : trk) {
                double dmin = INFINITY;
                for (const Vec3& q : tof) dmin = std::min(dmin, (t.apply(p) - q).norm());
                inl += dmin < tol;
              }
              if (inl > best_inliers) best_inliers = inl, *T = t;
            }
          }
      }
  return best_inliers >= 4;
}

}  // namespace

SpatialEstimate estimateCameraFromTracker(const std::vector<const Frame*>& frames, const std::vector<double>& tc,
                                          const TrackerRecording& rec, double lag_s) {
  SpatialEstimate est;
  const TrackerSync sync(rec, lag_s);
  // Per frame: tracker positions at the frame's time, and the sheets.
  struct FrameData {
    std::vector<int> marker;
    std::vector<Vec3> trk, tof;
  };
  std::vector<FrameData> fd(frames.size());
  size_t best_frame = 0, best_count = 0;
  for (size_t k = 0; k < frames.size(); ++k) {
    for (size_t m = 0; m < rec.tools.size(); ++m) {
      Vec3 p;
      if (sync.at(rec.tools[m], tc[k], &p)) {
        fd[k].marker.push_back(static_cast<int>(m));
        fd[k].trk.push_back(1e-3 * p);
      }
    }
    for (const SheetDetection& s : detectMarkerSheets(*frames[k])) fd[k].tof.push_back(s.p_m);
    const size_t c = std::min(fd[k].trk.size(), fd[k].tof.size());
    if (c > best_count) best_count = c, best_frame = k;
  }
  RigidTransform T;
  if (best_count < 4 || !initialPairing(fd[best_frame].trk, fd[best_frame].tof, &T)) {
    est.why = "no frame where >= 4 tracker markers match >= 4 marker sheets in the ToF amplitude image";
    return est;
  }
  std::vector<Pair> pairs;
  for (double gate : {0.008, 0.005, 0.004}) {
    pairs.clear();
    for (const FrameData& f : fd)
      for (size_t i = 0; i < f.trk.size(); ++i) {
        const Vec3 q = T.apply(f.trk[i]);
        int best = -1;
        double d1 = INFINITY, d2 = INFINITY;
        for (size_t j = 0; j < f.tof.size(); ++j) {
          const double d = (f.tof[j] - q).norm();
          if (d < d1) d2 = d1, d1 = d, best = static_cast<int>(j);
          else d2 = std::min(d2, d);
        }
        if (best >= 0 && d1 < gate && d2 > 3 * gate) pairs.push_back(Pair{f.marker[i], f.trk[i], f.tof[best]});
      }
    if (pairs.size() < 10) break;
    std::vector<Vec3> a, b;
    for (auto& p : pairs) a.push_back(p.tracker_m), b.push_back(p.camera_m);
    T = hornRigid(a, b);
  }
  std::map<int, size_t> per_marker;
  for (auto& p : pairs) ++per_marker[p.marker];
  if (pairs.size() < 10 || per_marker.size() < 3) {
    est.why = "too few marker pairs (" + std::to_string(pairs.size()) + ")";
    return est;
  }
  double fre2 = 0;
  for (auto& p : pairs) fre2 += (T.apply(p.tracker_m) - p.camera_m).squaredNorm();
  est.fre_mm = 1e3 * std::sqrt(fre2 / pairs.size());
  // Leave one marker out.
  double tre2 = 0;
  size_t tre_n = 0;
  for (auto& [marker, count] : per_marker) {
    std::vector<Vec3> a, b;
    for (auto& p : pairs)
      if (p.marker != marker) a.push_back(p.tracker_m), b.push_back(p.camera_m);
    if (a.size() < 3) continue;
    const RigidTransform t = hornRigid(a, b);
    for (auto& p : pairs)
      if (p.marker == marker) tre2 += (t.apply(p.tracker_m) - p.camera_m).squaredNorm(), ++tre_n;
    (void)count;
  }
  est.tre_mm = tre_n ? 1e3 * std::sqrt(tre2 / tre_n) : NAN;
  est.camera_from_tracker = Eigen::Isometry3d::Identity();
  est.camera_from_tracker.linear() = T.R;
  est.camera_from_tracker.translation() = T.t;
  est.markers_used = static_cast<int>(per_marker.size());
  est.pairs = pairs.size();
  est.ok = true;
  return est;
}

}  // namespace tofgate
