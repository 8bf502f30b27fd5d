#pragma once
// Shared by the signal tests: the statistical limit of a ROI height on a simulated frame.
#include <cmath>
#include <cstdint>
#include <vector>

#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/surface/plane_detection.h"

namespace tofgate::test {

/// Statistical limit sigma/sqrt(N) in its weighted form: 1 / sqrt(sum 1/sigma_h^2) over the
/// ROI's patient pixels, with sigma_h the simulator's per-pixel noise projected on the table
/// normal (noise is along the ray). mm.
inline double statisticalLimitMm(const SimulatedPatientCamera& cam, const Frame& f, const Plane& table,
                                 const std::vector<std::uint8_t>& roi, const std::vector<std::uint8_t>& patient) {
  const std::vector<double> sig = cam.noiseSigmaM(f);
  double s = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    if (!roi[i] || !patient[i] || !std::isfinite(sig[i])) continue;
    const Point3f& p = f.points[i];
    const double sh = sig[i] * std::fabs(Eigen::Vector3d(p.x, p.y, p.z).normalized().dot(table.normal));
    s += 1.0 / (sh * sh);
  }
  return s > 0 ? 1e3 / std::sqrt(s) : NAN;
}

}  // namespace tofgate::test
