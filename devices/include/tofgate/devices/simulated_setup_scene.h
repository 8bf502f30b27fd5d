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
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "tofgate/depth_source.h"
#include "tofgate/frame.h"
#include "tofgate/setup/mesh.h"
#include "tofgate/setup/room_frame.h"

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
  /// Intrafraction motion (issue 34): when set, the patient at time t is motion(t) *
  /// patient_from_reference (room, mm; the couch follows the translation). The scene is
  /// rasterised again for every new pose (about 0.1 s at 176x144).
  std::function<Eigen::Isometry3d(double t_s)> motion;
  /// Breath holds (DIBH, issue 34 §4): when set, the breathing level s(t) instead of sin^2 (0 =
  /// exhale, 1 = chest_mm / abdomen_mm), and the whole skin offset along the patient's anterior
  /// axis by surface_offset_mm(t) (0 = the reference, e.g. the CT in breath hold; -12 mm a
  /// patient breathing freely below it; a slow sag during a hold).
  std::function<double(double t_s)> breathing_level;
  std::function<double(double t_s)> surface_offset_mm;
};

/// A patient's intrafraction motion for SetupSceneConfig::motion: a linear drift of the six
/// numbers from 0 at t = 0 to drift at drift_s, then a step (the six numbers of step) made
/// smoothly (raised cosine) from step_at_s over step_s; pose = fromPose6(sum) about the
/// isocentre.
struct SetupMotion {
  setup::Pose6 drift;
  double drift_s = 60;
  setup::Pose6 step;
  double step_at_s = -1, step_s = 0.2;  ///< step_at_s < 0: no step
  setup::Pose6 at(double t_s) const;
  Eigen::Isometry3d transform(double t_s) const { return setup::fromPose6(at(t_s)); }
};

class SimulatedSetupScene {
 public:
  /// body_room: the reference surface in room coordinates (mm) at the planned position.
  SimulatedSetupScene(const setup::TriangleMesh& body_room, const SetupSceneConfig& cfg);
  /// Frame k (time k / fps). Thread-safe.
  Frame render(std::int64_t k) const;
  /// The true patient_from_reference at time t (room, mm).
  Eigen::Isometry3d truthAt(double t_s) const;
  const Eigen::Isometry3d& cameraFromRoom() const { return camera_from_room_; }
  CameraIntrinsics intrinsics() const { return intr_; }
  const SetupSceneConfig& config() const { return cfg_; }
  struct Tri {  ///< the scene's triangles (reference frame, mm) with their label
    Eigen::Vector3d a, b, c;
    char label;
  };

 private:
  SetupSceneConfig cfg_;
  CameraIntrinsics intr_;
  Eigen::Isometry3d camera_from_room_;  // metres
  // The scene per pixel for one pose: depth along the optical axis (mm, camera), the surface
  // normal (camera), the point in the reference body's frame (mm, room at the planned
  // position; for breathing), whether it is skin, and its reflectance.
  struct Raster {
    std::vector<double> z_mm;
    std::vector<Eigen::Vector3d> normal_cam, ref_point;
    std::vector<char> skin;
    std::vector<double> reflectance;
  };
  std::shared_ptr<const Raster> rasterise(const Eigen::Isometry3d& patient_from_reference) const;
  std::vector<Tri> tris_;  // the body and its continuations
  double couch_z_ = 0;
  Eigen::Vector3d hand_lo_ = Eigen::Vector3d::Zero(), hand_hi_ = Eigen::Vector3d::Zero();
  mutable std::mutex raster_mu_;
  mutable std::shared_ptr<const Raster> raster_;
  mutable Eigen::Isometry3d raster_pose_ = Eigen::Isometry3d::Identity();
  double y_caudal_end_ = 0;  // reference frame: where the CT ends caudally (mm)
};

/// The scene as a live camera (tofgate-cli monitor sim --reference): frame k rendered and
/// delivered at k / fps in real time, without end.
class SimulatedSetupCamera : public DepthSource {
 public:
  SimulatedSetupCamera(const setup::TriangleMesh& body_room, const SetupSceneConfig& cfg) : scene_(body_room, cfg) {}
  ~SimulatedSetupCamera() override { stop(); }
  std::string name() const override { return "simulated setup patient"; }
  int width() const override { return scene_.config().width; }
  int height() const override { return scene_.config().height; }
  double nominalFps() const override { return scene_.config().fps; }
  const SimulatedSetupScene& scene() const { return scene_; }

 protected:
  bool doOpen(std::string*) override {
    k_ = 0;
    return true;
  }
  GrabResult doGrab(Frame& out, std::string* error) override;
  void doClose() override {}

 private:
  SimulatedSetupScene scene_;
  std::int64_t k_ = 0;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace tofgate
