#include "tofgate/tracker/calibrate.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include <Eigen/Dense>

#include "tofgate/registration/horn.h"
#include "tofgate/signal/trace_compare.h"
#include "tofgate/tracker/marker_channels.h"

namespace tofgate {

using Vec3 = Eigen::Vector3d;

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
  PairSums p;
  size_t k = 0;
  for (size_t j = 0; j < tt.size(); ++j) {
    const double t = tt[j] + lag;
    while (k + 1 < tc.size() && tc[k + 1] < t) ++k;
    if (!std::isfinite(x[j]) || k + 1 >= tc.size() || tc[k] > t || tc[k + 1] - tc[k] > 0.1) continue;
    if (!std::isfinite(sig[k]) || !std::isfinite(sig[k + 1])) continue;
    const double w = (t - tc[k]) / (tc[k + 1] - tc[k]);
    p.add(x[j], (1 - w) * sig[k] + w * sig[k + 1]);
  }
  if (p.n < 20) return 0;
  const double r = p.pearson();
  return std::isfinite(r) ? r : 0;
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
      if (!std::isfinite(sig[i - 1]) || !std::isfinite(sig[i]) || !std::isfinite(sig[i + 1]) ||
          !std::isfinite(sig[i + 2]))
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
