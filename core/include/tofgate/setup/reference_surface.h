#pragma once
// Reference surfaces beyond the planning CT (issue 33 §1, §5): a reference captured from the
// live surface (the first fraction's surface after a verified setup, e.g. by CBCT, is the
// reference of the later fractions), and the signed distance of any room point to a reference,
// for colouring the live surface while the couch is moved.
#include <atomic>
#include <cstdint>
#include <functional>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/setup/setup_registration.h"

namespace tofgate::setup {

/// The frame's surface as a triangle mesh in the room (mm): two triangles per 2x2 pixel block
/// whose four corners are valid, inside mask (when given, one char per pixel) and within 20 mm
/// of each other in depth; triangles face the camera (outward for the visible skin). Throws
/// SetupError when fewer than 100 triangles are left.
TriangleMesh surfaceMesh(const Frame& f, const Eigen::Isometry3d& camera_from_room_m,
                         const std::vector<std::uint8_t>* mask = nullptr);

/// A captured surface as a setup reference: its triangles sampled every ~1.5 mm (a live
/// surface has a vertex per pixel, ~6 mm apart) with interpolated vertex normals; samples of
/// triangles touching the mesh's open edges or their neighbours are not used (the surface's
/// border is where the camera's view ended, not where the body does - Amberg et al. 2007's
/// border rule). Throws SetupError for an empty mesh.
SetupReference capturedReference(const TriangleMesh& mesh);

/// The signed distance (mm) to a reference surface on a voxel grid around it (voxel_mm, the
/// grid margin_mm beyond the reference's bounds): at each voxel centre the distance to the
/// nearest reference vertex along that vertex's outward normal (+ in front of the skin, -
/// inside), trilinear in between. NaN outside the grid and where a corner voxel had no vertex
/// within margin_mm. Accuracy near the surface: the vertex spacing's curvature term and the
/// interpolation (measured in tests: <= 0.25 mm within 20 mm of the BODY at 4 mm voxels).
class ReferenceDistanceField {
 public:
  ReferenceDistanceField() = default;
  /// Throws SetupError "cancelled" when cancel becomes true; progress gets 0..1.
  ReferenceDistanceField(const SetupReference& ref, double voxel_mm = 4.0, double margin_mm = 40.0,
                         const std::atomic<bool>* cancel = nullptr, const std::function<void(double)>& progress = {});
  bool empty() const { return d_.empty(); }
  float at(const Eigen::Vector3d& p_room_mm) const;
  size_t voxels() const { return d_.size(); }

 private:
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  double voxel_ = 4;
  int nx_ = 0, ny_ = 0, nz_ = 0;
  std::vector<float> d_;
};

}  // namespace tofgate::setup
