#pragma once
// Triangulated stereo corners shown over the ToF surface (issue 15 §5): a markers CSV in the
// stereo rig's left camera frame (metres) and the rigid camera_from_stereo transform (from
// align-points, or simulate-stereo's truth) put them into the ToF camera frame; each corner's
// distance to the live surface along the ToF camera's ray (ray_distance.h) is its colour.
// Qt-free: the workstation's model, tested without a window.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "tofgate/frame.h"

namespace tofgate::stereo {

struct CornerDistanceSummary {
  int corners = 0, on_surface = 0;  ///< all, and those with a surface under them
  double median_mm = NAN, max_abs_mm = NAN;
};

class StereoCornerOverlay {
 public:
  /// Reads corners.csv and, when transform_json is not empty, its camera_from_stereo. Throws
  /// (std::runtime_error naming the file) on a bad file; the overlay is unchanged then.
  void load(const std::string& corners_csv, const std::string& transform_json);
  void clear();
  bool empty() const { return camera_points_m_.empty(); }
  const std::vector<int>& ids() const { return ids_; }
  /// Corners in the ToF camera frame (m).
  const std::vector<Eigen::Vector3d>& cameraPoints() const { return camera_points_m_; }
  /// Signed distance of each corner beyond (+) the surface along the camera ray, mm (NaN: no
  /// surface under it).
  std::vector<double> distancesMm(const Frame& surface) const;
  static CornerDistanceSummary summarise(const std::vector<double>& distances_mm);
  const std::string& source() const { return source_; }
  bool transformed() const { return transformed_; }

 private:
  std::vector<int> ids_;
  std::vector<Eigen::Vector3d> camera_points_m_;
  std::string source_;
  bool transformed_ = false;
};

}  // namespace tofgate::stereo
