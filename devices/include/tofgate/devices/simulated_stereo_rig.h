#pragma once
// Simulated stereo rig with a chessboard projector (seed paper 001, Fig. 4): two 1024x768
// monocular cameras on a bar ~1.2 m from the skin, converging on the torso, and a projector
// between them that throws a chessboard slide onto the chest and abdomen of the same body
// model as the ToF simulator (SimulatedPatientCamera), at end-exhale or end-inhale.
//
// World frame W as in the ToF simulator: table top Z = 0, Z anterior, Y towards the head, X
// lateral. Each camera (and the projector): x ~ +X, y ~ -Y (head towards row 0), z towards the
// torso. The left camera is at -X, so the right camera's centre is at +x in the left frame.
// Lenses have mild radial distortion (k1 = -0.08, k2 = 0.02), the OpenCV model.
//
// Slide: a board of (cols+1) x (rows+1) squares with a lit margin of one square, square (0,0)
// dark; the cols-corner direction runs towards the head and the rows direction towards +X, so
// that the canonical ids of stereo_calibration.h are the slide's (id = row * cols + col).
// Contrast is low (dark squares get 30 % of the projector's light: leakage and room light),
// light falls off with the incidence angle, and points the projector does not see (the far
// flank) get only room light.
//
// Corner noise: every corner of every image is displaced by a random 2-D offset of RMS
// noise_px (a smooth local warp of the image around the corner), then sensor noise of
// grey_noise levels is added. The printed calibration board (square calib_square_mm, paper of
// (cols + 3) x (rows + 3) squares) is rendered the same way, with calib_noise_px (a printed,
// flat, high-contrast board localises better than a pattern projected on skin), in
// calib_poses poses 0.7-1.3 m away, tilted up to 43 deg, spread over the field of view, that
// keep all its corners in both images.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/stereo/camera_model.h"
#include "tofgate/stereo/grey_image.h"

namespace tofgate {

struct SimulatedStereoConfig {
  std::uint64_t seed = 1;
  bool inhale = false;
  double noise_px = 0.1;         ///< RMS 2-D displacement of each projected corner in each image
  double calib_noise_px = 0.05;  ///< the same for the printed board (high contrast, flat)
  double grey_noise = 1.5;       ///< sensor noise, grey levels (sigma)
  int width = 1024, height = 768;
  double hfov_deg = 26.0;
  double skin_distance_m = 1.2;  ///< rig centre to the torso top
  double baseline_m = 0.40;
  int board_cols = 9, board_rows = 6;  ///< inner corners of the slide and the printed board
  double slide_square_m = 0.030;       ///< projected square on a plane at the torso top
  double calib_square_mm = 40.0;
  int calib_poses = 20;
};

class SimulatedStereoRig {
 public:
  explicit SimulatedStereoRig(SimulatedStereoConfig cfg = {});

  const SimulatedStereoConfig& config() const { return cfg_; }
  /// The true calibration (units mm), as stereo-calibrate should find it.
  stereo::StereoRig trueRig() const;
  /// The projected chessboard on the torso as seen by the left or the right camera.
  stereo::GreyImage renderProjected(bool right) const;
  /// Slide corners whose surface point both cameras see (id as in the header; left camera
  /// frame, metres).
  std::vector<Marker> projectedCornersTruth() const;
  /// The printed board in calibration pose k (0 <= k < calib_poses).
  stereo::GreyImage renderCalibration(int k, bool right) const;
  /// Maps the left camera's frame into the ToF simulator's camera frame (default
  /// SimulatedPatientConfig): for overlaying triangulated corners on the simulated ToF surface.
  Eigen::Isometry3d tofCameraFromLeft() const;

 private:
  struct Pose {
    Eigen::Matrix3d R;  // columns: the device's axes in W
    Eigen::Vector3d C;  // centre in W
  };
  struct Hit {
    bool ok = false;
    Eigen::Vector3d W;
    Eigen::Vector3d N;
    int kind = 0;  // 1 torso, 2 table, 3 floor
  };
  Hit castScene(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const;
  double height(double X, double Y) const;  // torso height, NaN off-torso
  bool litByProjector(const Eigen::Vector3d& W) const;
  // Slide light (0 none .. 1 lit) at slide coordinates (a, b) in squares, box-filtered over
  // half-widths (wa, wb).
  double slideValue(double a, double b, double wa, double wb) const;
  Eigen::Vector2d slideCoords(const Eigen::Vector3d& W) const;  // (a, b) in squares
  const stereo::CameraModel& camera(bool right) const { return right ? cam_r_ : cam_l_; }
  const Pose& pose(bool right) const { return right ? pose_r_ : pose_l_; }
  // Renders with a per-pixel-corner sampler returning a grey value in [0, 1] for a camera ray;
  // corners_px: the true image positions of the corners to displace.
  template <class Sampler>
  stereo::GreyImage render(bool right, const Sampler& sample, const std::vector<Eigen::Vector2d>& corners_px,
                           double noise_px, std::uint64_t noise_key) const;
  Pose calibrationBoardPose(int k) const;
  Hit slideCornerHit(int r, int c) const;                              // projector ray of a slide corner
  Eigen::Vector3d boardCorner(const Pose& board, int r, int c) const;  // printed board, world

  SimulatedStereoConfig cfg_;
  SimulatedPatientCamera body_;
  BreathingSample breath_;
  stereo::CameraModel cam_l_, cam_r_;
  Pose pose_l_, pose_r_, projector_;
  double slide_square_rad_ = 0;  // angular size of one slide square at the projector
  std::vector<Pose> calib_;
};

}  // namespace tofgate
