#pragma once
// The stages of PlaneDetector::detect (plane_detection.h; seed paper 000, Schaller et al. 2008,
// steps 2-3), one function each, on the analysis grid g (the decimated frame) unless named
// otherwise. Internal to core: the detector owns the buffers and passes them in.
// Units: metres; parameters as in PlaneDetectionParams. Frame: camera frame.
#include <cmath>
#include <cstdint>
#include <vector>

#include "tofgate/surface/plane_detection.h"

namespace tofgate::plane_stages {

inline Eigen::Vector3f vec(const Point3f& p) { return {p.x, p.y, p.z}; }
inline double deg2rad(double d) { return d * M_PI / 180.0; }

/// A pixel's weight in the histogram and the fits: the squared ToF amplitude (1 without one).
inline float weightOf(const Frame& f, size_t i) {
  if (f.amplitude_kind != AmplitudeKind::Tof) return 1.0f;
  const float a = f.amplitude[i];
  return a > 0 ? a * a : 0.0f;
}

/// The detector's fit: weighted least squares with weightOf (fitPlane's weighting).
bool fitPlaneAmplitudeWeighted(const Frame& g, const std::vector<std::uint32_t>& px, Plane* out);

/// Step 2: the 2-D histogram of the normals' angles (alpha_x, alpha_y) in bins of delta_B,
/// each normal adding its weight, and the grid's pixels bucketed by bin.
struct NormalBins {
  int nb = 0;                            ///< bins per angle (180 degrees / delta_B)
  std::vector<double> hist;              ///< nb x nb, index alpha_y bin * nb + alpha_x bin
  double total = 0;                      ///< the histogram's total weight
  std::vector<std::uint32_t> bin_start;  ///< pixels of bin b: bin_px[bin_start[b] .. bin_start[b + 1])
  std::vector<std::uint32_t> bin_px;
};
/// False when no pixel has a usable normal. lut / lut_bin_deg: the angle table, rebuilt when
/// the bin size changes; bin_of: each pixel's bin (-1: no normal, or grazing).
bool binNormals(const Frame& g, const NormalMap& normals, double bin_deg, std::vector<std::int16_t>& lut,
                double& lut_bin_deg, std::vector<int>& bin_of, NormalBins& out);

/// Step 2: local maxima of the histogram above delta_H (peak_fraction of the total), the
/// strongest first.
std::vector<int> histogramPeaks(const NormalBins& bins, double peak_fraction);

/// A plane found on the grid: its fit, member pixels and the fit's RMS (m).
struct GridPlane {
  Plane plane;
  std::vector<std::uint32_t> px;
  double rms = 0;
};

/// Depth continuity between 4-neighbours: bit 0 = continuous with the right neighbour, bit 1
/// = with the one below (both valid and within sqrt(jump2) m).
void linkNeighbours(const Frame& g, float jump2, std::vector<std::uint8_t>& link);

/// Step 3: from each peak (re-seeded until its points are used up), the seed nearest the
/// peak's mean (eq. 5), a fill over continuous pixels with similar normals near the seed
/// plane, a fit, and a second fill against the fitted plane. s: the decimation step.
/// label, link, scratch: the detector's buffers (label: plane id per grid pixel, -1 free).
std::vector<GridPlane> growPlanes(const Frame& g, int s, const NormalMap& normals, const NormalBins& bins,
                                  const std::vector<int>& peaks, const PlaneDetectionParams& prm,
                                  std::vector<std::int32_t>& label, std::vector<std::uint8_t>& link,
                                  std::vector<std::uint32_t>& scratch);

/// Merges coplanar patches (the table strips left and right of a patient).
void mergeCoplanar(const Frame& g, const PlaneDetectionParams& prm, std::vector<GridPlane>& planes);

/// Full resolution (frame f, decimated by s into g): each plane's inliers, their RMS, centroid
/// and bounding box; planes with fewer than 3 inliers are left out. label: a buffer.
std::vector<DetectedPlane> measureInliers(const Frame& f, const Frame& g, int s, const std::vector<GridPlane>& planes,
                                          const PlaneDetectionParams& prm, std::vector<std::int32_t>& label);

}  // namespace tofgate::plane_stages
