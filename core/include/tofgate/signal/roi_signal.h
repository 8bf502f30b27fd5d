#pragma once
// RoiSignal: one ROI's respiratory signal, the height (mm, anterior positive) above the table
// of a plane parallel to the table fitted through the ROI's patient points (seed paper 000:
// the ROI planes "have to be parallel to the patient table"; the signal is the plane distance
// d = n'.e^p of eq. 6, reported relative to the table plane so it is independent of the camera
// height).
//
// Estimator (better than the paper's unweighted fit, and the reason static noise reaches the
// statistical limit):
//  - Weighted least squares with a fixed normal is a weighted mean of point heights. Weights
//    are the inverse height variance of each pixel, w = A^2 / (r.n)^2, for ToF amplitude A
//    (depth noise along the ray ~ 1/A) and ray direction r; uniform for non-ToF data.
//  - The mean is taken over a fixed reference set of pixels (every pixel of the ROI seen on
//    the patient), so the set does not change from frame to frame: a pixel that is invalid
//    this frame, or an outlier (an arm across the chest: > 30 mm off its reference), is
//    imputed as its slow per-pixel reference plus the ROI's common displacement. Pixels
//    entering or leaving the valid set therefore add no jump (a curved torso makes a plain
//    mean over a changing set jump by (h_i - mean) / N).
//  - The per-pixel reference follows the surface with a time constant (10 s); because the
//    estimate equals the plain weighted mean whenever all pixels are observed, the reference
//    introduces no lag or gain of its own.
//  - Perspective gain correction: a pixel's ray meets a sloped surface element, so when the
//    surface moves anteriorly by L (along the table normal n) the height of the point on a
//    fixed ray changes by L / kappa with kappa = (m.r) / ((m.n)(r.n)) (m: surface normal, r:
//    ray). On the flanks seen by outward rays 1/kappa reaches 1.5: a plain plane fit
//    overstates the motion by several percent. Each pixel's height change is multiplied by
//    its kappa (from the smooth reference surface, see ReferenceSurface) and weighted by
//    w / kappa^2, so the signal is the ROI's anterior displacement, not the ray geometry's.
// Thread: one instance per ROI, used by the engine thread only.
#include <cstdint>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/surface/plane_detection.h"

namespace tofgate {

struct RoiSignalParams {
  double reference_time_constant_s = 10.0;
  double outlier_mm = 30.0;           ///< |h - (ref + common)| beyond this: not this surface
  double min_observed_fraction = 0.3; ///< of the reference set; fewer: sample invalid
  int min_points = 20;
  double stale_s = 10.0;              ///< unobserved this long: leaves the reference set
};

struct RoiMeasurement {
  bool valid = false;
  double height_mm = NAN;        ///< the signal: ROI plane height above the table
  double statistical_sigma_mm = NAN;  ///< 1/sqrt(sum w) in the weights' units when calibrated
  size_t observed = 0;           ///< pixels measured this frame (inliers)
  size_t reference = 0;          ///< pixels in the reference set
  size_t outliers = 0;
  Plane plane;                   ///< the ROI plane (parallel to the table)
  Eigen::Vector3d corners[4];    ///< bounding box of the ROI points on the ROI plane
};

/// The slowly updated (time constant 10 s) reference surface of the patient, shared by all
/// ROIs: per-pixel EMA of the measured points, and from it, once a second, the normals and the
/// gain-correction map kappa (see RoiSignal). Noise on the reference is ~20x below a frame's.
class ReferenceSurface {
 public:
  void reset();
  void update(const Frame& f, const std::vector<std::uint8_t>& patient, const Plane& table, double t_s);
  /// width*height kappa map (1 where unknown); empty until the first computation.
  const std::vector<float>& kappa() const { return kappa_; }

 private:
  Frame ref_;
  std::vector<float> kappa_;
  double last_t_ = NAN, last_kappa_t_ = NAN;
  std::vector<std::uint16_t> count_;
};

class RoiSignal {
 public:
  explicit RoiSignal(RoiSignalParams p = {}) : p_(p) {}
  void reset();
  /// roi_mask and patient_mask are width*height (1 = in). dt_s: time since the last update.
  /// kappa: per-pixel gain correction (width*height) or nullptr (all 1).
  RoiMeasurement update(const Frame& f, const Plane& table, const std::vector<std::uint8_t>& roi_mask,
                        const std::vector<std::uint8_t>& patient_mask, double t_s,
                        const std::vector<float>* kappa = nullptr);
  /// The reference set (read-only, for inspection): ROI pixel indices in order and each one's
  /// reference height above the table (m); meaningful where the pixel is in the set.
  const std::vector<std::uint32_t>& referencePixels() const { return idx_; }
  const std::vector<float>& referenceHeights() const { return ref_h_; }

 private:
  RoiSignalParams p_;
  std::vector<std::uint32_t> idx_;  // ROI pixels
  struct Span {
    std::uint32_t k0, i0, len;  // idx_[k0 + j] = i0 + j for j < len
  };
  std::vector<Span> spans_;
  std::vector<float> ref_h_, ref_w_, last_seen_;
  std::vector<std::uint8_t> in_ref_;
  std::vector<float> h_, w_, lift_, kap_;  // per-frame scratch: height, weight, displacement, kappa
  double last_t_ = NAN;
};

}  // namespace tofgate
