#pragma once
// Patient setup: the live surface registered rigidly onto the reference surface (issue 33 §3).
//
// Method: robust point-to-plane ICP (Chen & Medioni 1992; the linearised 6-DoF step of Low
// 2004) from the live points (room frame, mm) to the reference's vertices with the reference
// mesh's normals. What the camera sees and the reference does not contain (abdomen beyond the
// CT, arms, couch, hands) is kept out by (1) a distance gate that shrinks from gate_start_mm to
// 3 robust sigmas (>= gate_min_mm), (2) a normal gate (live and reference normals within
// max_normal_angle_deg: the couch under and beside the body, the far side of the body) and
// (3) dropping every correspondence whose reference point lies on the reference's border
// (where the CT ends: Amberg et al. 2007 drop correspondences on the target's border), and
// the survivors are weighted by Huber's function (k = 1.345 robust sigmas). The step solves for
// the pose that takes the live points onto the reference; the result is its inverse,
// patient_from_reference (takes the reference onto the live surface).
#include <Eigen/Geometry>
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/setup/mesh.h"
#include "tofgate/setup/room_frame.h"

namespace tofgate::setup {

class SetupError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The reference surface as ICP uses it: vertices (room, mm), outward normals and which of
/// them may take part (region and border).
struct SetupReference {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d> normals;
  std::vector<char> usable;  ///< 1: in the region and not on the border
  std::string description;   ///< e.g. "rtss.dcm: BODY (EXTERNAL), 312004 vertices"
  size_t usableCount() const;
};

/// From a mesh in room coordinates: every vertex, normals from the mesh; border = vertices
/// within border_mm (along the room's Y axis) of the mesh's ends when open_ends_y (a CT's
/// external contour ends where the scan does), otherwise none.
SetupReference makeReference(const TriangleMesh& room_mesh, bool open_ends_y, double border_mm = 6.0);
/// Restricts the usable vertices to those within radius_mm of any of the region's points
/// (e.g. a structure's contour points in room coordinates). Throws SetupError when none is left.
void restrictReference(SetupReference& ref, const std::vector<Eigen::Vector3d>& region_mm, double radius_mm,
                       const std::string& region_name);

/// The live surface in the room (mm) with normals, from one (averaged) frame.
struct LiveSurface {
  std::vector<Eigen::Vector3d> points, normals;
};
/// Pixel-wise mean of frames of the same size (a pixel valid in at least half of them; its
/// samples beyond 3 robust sigmas of their median left out). Throws SetupError on no frames or
/// different sizes.
Frame averageFrames(const std::vector<Frame>& frames);
/// The n frames nearest end-exhale (a CT's usual phase; breathing otherwise lifts the chest
/// by its amplitude in the average): the lowest mean room height Z of the pixels valid in every
/// frame. All frames (in order) when there are at most n. Indices in time order.
std::vector<size_t> exhaleFrames(const std::vector<Frame>& frames, const Eigen::Isometry3d& camera_from_room_m,
                                 size_t n);
/// Valid pixels with a normal and no depth step > 20 mm to a 4-neighbour (flying pixels sit on
/// the steps), mapped to the room: p_room = 1000 * camera_from_room^-1 * p_camera.
LiveSurface liveSurface(const Frame& f, const Eigen::Isometry3d& camera_from_room_m);

struct SetupParams {
  int max_iterations = 60;
  int max_live_points = 6000;   ///< a regular subsample of the live points
  double gate_start_mm = 60.0;  ///< first distance gate (covers +-30 mm and +-5 degrees)
  double gate_min_mm = 4.0;
  double max_normal_angle_deg = 50.0;
  double converged_mm = 0.005;  ///< step below this at 100 mm from the isocentre
};

struct SetupResult {
  Eigen::Isometry3d patient_from_reference = Eigen::Isometry3d::Identity();  ///< room, mm
  Pose6 translation_rotation;                                                ///< of patient_from_reference
  Pose6 couch_correction;                                                    ///< of its inverse
  double rms_mm = 0;  ///< point-to-plane RMS of the final inliers
  /// The share of the whole live surface matched: inliers / points used, times the share of
  /// the live points that started within the first gate of a usable reference vertex.
  double overlap = 0;
  size_t live_points = 0, inliers = 0;  ///< live points used (the subsample of the candidates)
  int iterations = 0;
  bool converged = false;
  double seconds = 0;  ///< wall time of the registration
};

/// Registers the live surface onto the reference. init: a start for patient_from_reference
/// (identity: the patient as planned). cancel (optional) stops it (SetupError "cancelled");
/// progress (optional) gets 0..1. Throws SetupError when fewer than 50 live points or when
/// no correspondence survives.
SetupResult registerSetup(const LiveSurface& live, const SetupReference& ref, const SetupParams& prm = {},
                          const Eigen::Isometry3d& init = Eigen::Isometry3d::Identity(),
                          const std::atomic<bool>* cancel = nullptr, const std::function<void(double)>& progress = {});

}  // namespace tofgate::setup
