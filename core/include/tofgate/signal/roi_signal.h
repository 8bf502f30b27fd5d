#pragma once
// RoiSignal: one ROI's respiratory signal, the height (mm, anterior positive) above the table
// of a plane parallel to the table fitted through the ROI's patient points (seed paper 000:
// the ROI planes "have to be parallel to the patient table"; the signal is the plane distance
// d = n'.e^p of eq. 6, reported relative to the table plane so it is independent of the camera
// height).
//
// Estimator (issue 12: an absolute height, faithful down to DC, that keeps the single-frame
// noise at the statistical limit):
//  - The signal is H(t) = C + L(t): C is the ROI's reference height, fixed when the ROI has
//    settled, and L(t) its anterior displacement since the first frame, the weighted mean over
//    this frame's inlier pixels k of u_k = kappa_k (h_k - h0_k) - each pixel's height h_k above
//    the table against its own reference h0_k (the pixel's height at zero displacement), times
//    the perspective gain correction kappa_k (below).
//  - The per-pixel references follow the surface's *shape* but never its displacement: an
//    inlier's reference moves by alpha (h_k - L / kappa_k - h0_k), alpha = dt / 10 s (a running
//    mean over its first samples). Summed with the weights of L these updates cancel exactly
//    (sum_k W_k kappa_k dh0_k = alpha sum_k W_k (u_k - L) = 0), so the adaptation cannot turn
//    slow motion into a decaying error: a step, a drift or a static scene read true for good.
//    (The earlier estimator let the references absorb the displacement with the 10 s time
//    constant; unstable pixels at the ROI's edges then pulled the signal into a slow creep and
//    a 0.63-0.91 gain below 0.05 Hz.)
//  - Pixels enter and leave (dropouts, occlusion, the patient outline) without a jump: a pixel
//    joins with h0 = h - L / kappa, i.e. at the current consensus; a pixel unobserved for 10 s
//    leaves the set. A pixel is used only where the frame is well-posed: on the patient at least
//    2 pixels inside its outline (the outline flips between patient and table and carries the
//    flying pixels), with a surface normal within 60 deg of the table normal (grazing flanks
//    respond weakly and noisily to anterior motion).
//  - Weights: the model's inverse height variance w = A^2 / (c kappa)^2 for ToF amplitude A and
//    c = |ray . table normal| (uniform amplitude for non-ToF data), capped by each pixel's own
//    residual variance once it has 10 samples: W = min(w, 2 s^2 / var_k), s^2 the ROI's median
//    of var_k w_k. A pixel that scatters more than its amplitude predicts (a flying pixel, a
//    pixel that moves with the neighbouring region, a depth edge) loses weight; the others keep
//    the model's weight, so the static noise stays at the statistical limit.
//  - Robustness: two passes, the first around the last L (limit 90 mm), the second around the
//    first's result (30 mm, an arm across the chest is not this surface).
//  - Perspective gain correction: a pixel's ray meets a sloped surface element, so when the
//    surface moves anteriorly by L (along the table normal n) the height of the point on a
//    fixed ray changes by L / kappa with kappa = (m.r) / ((m.n)(r.n)) (m: surface normal, r:
//    ray). Each pixel's height change is multiplied by its kappa (from the smooth reference
//    surface, see ReferenceSurface), so the signal is the ROI's anterior displacement, not the
//    ray geometry's. When a pixel's kappa is recomputed its reference is moved so that its
//    current contribution is unchanged.
//  - Settling: the sample is invalid (settling) until the ROI has been seen for 1 s and 80 %
//    of its pixels have 10 residual samples, at most 3 s; C is then fixed as the weighted mean
//    of the references. A ROI that stays without a valid estimate for 10 s while its pixels are
//    seen (the patient moved by more than 90 mm) starts over.
// Thread: one instance per ROI, used by the engine thread only.
#include <cstdint>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/surface/plane_detection.h"

namespace tofgate {

struct RoiSignalParams {
  double reference_time_constant_s = 10.0;  ///< per-pixel shape reference (never the level)
  double variance_time_constant_s = 5.0;    ///< per-pixel residual variance
  double outlier_mm = 30.0;                 ///< |u - L| beyond this: not this surface
  double min_observed_fraction = 0.3;       ///< of the reference set; fewer: sample invalid
  int min_points = 20;
  double stale_s = 10.0;             ///< unobserved this long: leaves the reference set
  double settle_min_s = 1.0;         ///< settling lasts at least ...
  double settle_max_s = 3.0;         ///< ... and at most this long
  double free_variance_ratio = 2.0;  ///< residual variance up to this x the model's: full weight
};

struct RoiMeasurement {
  bool valid = false;
  bool settling = false;              ///< still learning the ROI (height_mm provisional, not valid)
  double height_mm = NAN;             ///< the signal: ROI plane height above the table
  double statistical_sigma_mm = NAN;  ///< standard error of height_mm from the pixels' variances
  size_t observed = 0;                ///< pixels used this frame (inliers)
  size_t reference = 0;               ///< pixels in the reference set
  size_t outliers = 0;
  Plane plane;                 ///< the ROI plane (parallel to the table)
  Eigen::Vector3d corners[4];  ///< bounding box of the ROI points on the ROI plane
};

/// The slowly updated (time constant 10 s) reference surface of the patient, shared by all
/// ROIs: per-pixel EMA of the measured points, and from it, once a second, the normals and the
/// gain-correction map kappa (see RoiSignal). Noise on the reference is ~20x below a frame's.
/// Per frame it also gives the patient's interior (the mask eroded by 2 pixels).
class ReferenceSurface {
 public:
  void reset();
  void update(const Frame& f, const std::vector<std::uint8_t>& patient, const Plane& table, double t_s);
  /// width*height kappa map: 0 where the geometry is unusable (no normal, normal more than
  /// 60 deg from the table normal, ray at grazing angle); empty until the first computation.
  const std::vector<float>& kappa() const { return kappa_; }
  /// width*height: patient pixels at least 2 pixels inside the patient's outline (this frame).
  const std::vector<std::uint8_t>& interior() const { return interior_; }

 private:
  Frame ref_;
  std::vector<float> kappa_;
  std::vector<std::uint8_t> interior_, scratch_;
  double last_t_ = NAN, last_kappa_t_ = NAN;
  std::vector<std::uint16_t> count_;
};

class RoiSignal {
 public:
  explicit RoiSignal(RoiSignalParams p = {}) : p_(p) {}
  void reset();
  /// roi_mask and usable are width*height (1 = in); usable: the patient pixels to measure on
  /// (ReferenceSurface::interior(), or the patient mask). kappa: per-pixel gain correction
  /// (width*height, 0 = do not use) or nullptr (all 1).
  RoiMeasurement update(const Frame& f, const Plane& table, const std::vector<std::uint8_t>& roi_mask,
                        const std::vector<std::uint8_t>& usable, double t_s, const std::vector<float>* kappa = nullptr);
  /// The reference set (read-only, for inspection): ROI pixel indices in order and each one's
  /// reference height above the table at zero displacement (m); meaningful where joined.
  const std::vector<std::uint32_t>& referencePixels() const { return idx_; }
  const std::vector<float>& referenceHeights() const { return h0_; }
  double displacementMm() const { return 1e3 * L_; }  ///< L of the last valid frame
  bool settled() const { return settled_; }

 private:
  void rebuild(const std::vector<std::uint8_t>& roi, size_t n);
  void updateScale();
  // The passes of update(), in order.
  struct FrameConstants;
  /// Pass 1: each usable ROI pixel's contribution u = kappa (h - h0) and weight, joining and
  /// re-referenced pixels; the bounding box of the observed points on the ROI plane.
  void observePixels(const Frame& f, const std::vector<std::uint8_t>& usable, const std::vector<float>* kappa,
                     const FrameConstants& c, float flo[2], float fhi[2]);
  /// Passes 2 and 3: the displacement L (m) and its weight sum; the window of its inliers.
  struct Displacement {
    double L, sw;
    float sel_centre, sel_lim;
  };
  Displacement displacement(float previous_L) const;
  /// Pass 4: counts, the standard error's sum, the level's sums; the references, variances
  /// and the reference set updated.
  struct ReferenceUpdate {
    size_t observed, reference, outliers;
    double sww_var, sw_h0, sw_ref;
  };
  ReferenceUpdate updateReferences(const Displacement& d, const FrameConstants& c);

  RoiSignalParams p_;
  std::vector<std::uint32_t> idx_;  // ROI pixels
  struct Span {
    std::uint32_t k0, i0, len;  // idx_[k0 + j] = i0 + j for j < len
  };
  std::vector<Span> spans_;
  // Per ROI pixel: reference height, kappa it is consistent with, residual variance (m^2),
  // last inlier weight, last time seen, samples, joined.
  std::vector<float> h0_, kap0_, inv_kap0_, var_, wref_, last_seen_;
  std::vector<std::uint16_t> count_;
  std::vector<std::uint8_t> in_ref_;
  std::vector<float> u_, w_, scratch_;  // per-frame: contribution (NaN: unused), weight
  double L_ = 0;                        // displacement (m) since the first frame
  double C_ = NAN;                      // reference height (m), fixed at settling
  double s2_ = NAN;                     // median of var_k * w_k: the model's variance scale
  double t_first_ = NAN, last_t_ = NAN, last_scale_t_ = NAN, last_valid_t_ = NAN;
  bool settled_ = false;
};

}  // namespace tofgate
