#pragma once
// The patient of patient setup (issue 33 §4): a reference body surface (a structure set's
// external contour, in room coordinates at the planned position) lying on the couch, seen by
// a ToF camera at a room pose, displaced by a known rigid transform about the isocentre - the
// ground truth of the setup tests.
//
// Room frame: IEC 61217 fixed, mm, origin at the isocentre (tofgate/setup/room_frame.h).
// Scene: the body mesh, the body continued beyond both ends of the CT (elliptic cylinders
// fitted to the body's cross-sections 5 mm inside each end: 300 mm caudally, 150 mm
// cranially), the couch top (530 mm wide) under the body and the floor; all of it moved by
// patient_from_reference (the couch by its translation). Breathing lifts the anterior surface
// along the patient's anterior axis by a(y) s(t): s = sin^2 of a period_s cycle (0 at exhale),
// a = chest_mm over the CT, ramping to abdomen_mm beyond its caudal end. ToF: depth rendered
// exactly (ray / triangle), Gaussian noise noise_mm along the ray, flying pixels (a fraction
// of the pixels on depth steps > 50 mm mixed with the neighbour across), random dropouts.
// Frame k is identical for the same seed. With config.board enabled the couch carries the room
// calibration's chessboard instead of the patient.
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/setup/mesh.h"

namespace tofgate {

/// The room calibration's board (issue 33 §2) instead of the patient: a chessboard lying on
/// the couch, its surface through the isocentre's height, aligned with the lasers: inner
/// corners cols along room X, rows along room Y, the first at origin_room_mm; the square
/// diagonally outside the first corner is black (squares alternate from there); a 20 mm white
/// margin. Reflectance black 0.08, white 0.9 (amplitude integrated over each pixel, 4x4 rays).
struct SetupBoardConfig {
  bool enabled = false;
  int cols = 8, rows = 5;  ///< inner corners
  double square_mm = 50;
  Eigen::Vector3d origin_room_mm = Eigen::Vector3d(-175, -100, 0);
};

struct SetupSceneConfig {
  int width = 176, height = 144;
  double hfov_deg = 43.6, vfov_deg = 34.6;
  double fps = 20;
  std::uint64_t seed = 1;
  double noise_mm = 3.0;
  double flying_fraction = 0.5;
  double dropout_fraction = 0.01;
  bool breathing = true;
  double chest_mm = 2.0, abdomen_mm = 8.0, period_s = 4.0;
  /// The truth: takes the planned (reference) body onto the displaced one (room, mm).
  Eigen::Isometry3d patient_from_reference = Eigen::Isometry3d::Identity();
  /// The camera's pose; when not set, drawn from the seed: 1.1-1.5 m above the isocentre,
  /// +-100 mm laterally and longitudinally, aimed within 60 mm of the isocentre.
  bool camera_given = false;
  SetupBoardConfig board;  ///< enabled: the board on the couch, no patient
  /// An operator's forearm and hand over the patient (in the room, not moved with the patient):
  /// a 90 x 220 x 45 mm box 70 mm above the body's highest point, over the chest, placed per seed.
  bool hand = false;
  Eigen::Isometry3d camera_from_room_m = Eigen::Isometry3d::Identity();
};

class SimulatedSetupScene {
 public:
  /// body_room: the reference surface in room coordinates (mm) at the planned position.
  SimulatedSetupScene(const setup::TriangleMesh& body_room, const SetupSceneConfig& cfg);
  Frame render(std::int64_t k) const;
  const Eigen::Isometry3d& cameraFromRoom() const { return camera_from_room_; }
  CameraIntrinsics intrinsics() const { return intr_; }
  const SetupSceneConfig& config() const { return cfg_; }

 private:
  SetupSceneConfig cfg_;
  CameraIntrinsics intr_;
  Eigen::Isometry3d camera_from_room_;  // metres
  // The static scene per pixel: depth along the optical axis (mm, camera), the surface normal
  // (camera), the point in the reference body's frame (mm, room at the planned position;
  // for breathing) and whether it is skin.
  std::vector<double> z_mm_;
  std::vector<Eigen::Vector3d> normal_cam_, ref_point_;
  std::vector<char> skin_;
  std::vector<double> reflectance_;
  double y_caudal_end_ = 0;  // reference frame: where the CT ends caudally (mm)
};

}  // namespace tofgate
