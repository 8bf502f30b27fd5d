#pragma once
// Simulated patient camera: a MESA SR4000-like ToF camera above a patient table.
//
// World frame W (used only inside the simulator): table top at Z = 0, Z anterior (up),
// Y along the body axis (head towards +Y, which the camera images towards row 0), X lateral.
// The camera sits camera_height_m above the table, tilted by tilt_deg about its x axis
// (towards the head), with its optical axis through the table at Y = 0. Output clouds are in
// the camera frame (x right, y down, z forward), metres.
//
// Scene: table (0.5 m wide, albedo 0.4), floor 0.8 m below the table (0.3), torso (skin, 0.5):
// an elliptic half-cylinder along Y extending past both image ends; thorax (Y > Yb) and
// abdomen (Y < Yb) move independently by the BreathingModel's displacements, lifting the
// anterior surface along Z (a 1 cm ramp at the flanks keeps it continuous). Yb is where the
// optical axis meets the torso top, so the image's middle row separates the two regions.
//
// ToF physics: amplitude = k * albedo * cos(incidence) / r^2; depth noise along the ray with
// sigma = noise_mm * A_ref / A (A_ref: skin at 1 m, normal incidence), i.e. noise grows as
// amplitude falls; pixels with A < 6 % of A_ref are invalid (NaN); flying pixels mix depths
// across edges > 10 cm; ranges wrap modulo c / (2 f_mod). Optional 15 mm retro-reflective skin
// markers (albedo 2.5). Noise is seeded per frame: frame k is identical for the same seed.
//
// Scene variation (issue 12): SimulatedScene holds what varies between patients and set-ups -
// torso size and flank shape (height ~ (1 - (x/a)^2)^p, p from 0.2 = steep sides to 0.6 =
// sides meeting the table at grazing incidence), lateral offset and yaw on the table, the
// sharpness of the thorax/abdomen boundary, the depth step above which a pixel straddling two
// surfaces becomes a flying pixel (every edge: torso/table and table/floor, also small steps),
// a range-dependent distance error (ToF "wiggling": A sin(2 pi r / period + phase)) and random
// dropouts. SimulatedScene{} is the plain scene of the earlier issues; variedScene(seed) draws
// one per seed so that the tests do not agree with the estimator by construction.
#include <Eigen/Geometry>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "tofgate/depth_source.h"
#include "tofgate/devices/breathing_model.h"

namespace tofgate {

struct SimulatedScene {
  double half_width_m = 0.17;      ///< torso half-width at the thorax/abdomen boundary
  double thickness_m = 0.19;       ///< torso top above the table at the boundary
  double flank_exponent = 0.5;     ///< cross-section height ~ (1 - q^2)^p (0.5: ellipse)
  double offset_x_m = 0.0;         ///< lateral position of the body axis on the table (world X)
  double yaw_deg = 0.0;            ///< body axis rotated about the table normal
  double boundary_width_m = 0.01;  ///< thorax/abdomen transition (tanh width along the body)
  double flying_edge_m = 0.10;     ///< neighbours whose ranges differ more: flying-pixel mix
  double range_error_mm = 0.0;     ///< amplitude of the range-dependent distance error
  double range_error_period_m = 1.25;
  double range_error_phase = 0.0;  ///< radians
  double dropout_fraction = 0.0;   ///< pixels lost at random each frame
  bool operator==(const SimulatedScene& o) const;
};

struct SimulatedPatientConfig {
  int width = 176, height = 144;
  double hfov_deg = 43.6, vfov_deg = 34.6;
  double fps = 25.0;
  double camera_height_m = 1.2;  ///< above the table top
  double tilt_deg = 0.0;         ///< about the camera x axis
  double noise_mm = 3.0;         ///< sigma along the ray, skin at 1 m, normal incidence
  double modulation_mhz = 30.0;  ///< unambiguous range c/(2f) = 5.0 m at 30 MHz
  bool flying_pixels = true;
  bool markers = false;
  /// Printed marker sheets seen in the amplitude image (the stereo tracker's markers: a white
  /// disc of radius r around each facet's base XPoint), world X, Y, r in metres; on the skin or
  /// the table. Issue 14 §6: the ToF side of the ToF-tracker calibration.
  struct MarkerDisc {
    double X, Y, r;
  };
  std::vector<MarkerDisc> marker_discs;
  bool empty_table = false;
  bool realtime = true;     ///< pace frames at fps in wall time (threaded use)
  double duration_s = 0.0;  ///< > 0: the stream ends (GrabResult::End) after this time
  BreathingConfig breathing;
  SimulatedScene scene;
};

/// A harder, varied patient and set-up drawn from the seed (deterministic): scene shape and
/// pose, camera height 1.0-1.3 m and tilt -8..8 deg, noise 3-4 mm, flying pixels at every depth
/// edge > 1.5 cm, a +-1.5-3 mm range error, 0.3 % dropouts, a thorax/abdomen boundary from
/// 2 mm (sharp) to 15 mm. Breathing and everything else are taken from base; base.breathing.seed
/// is set to seed as well.
SimulatedPatientConfig variedScene(std::uint64_t seed, SimulatedPatientConfig base = {});

struct SimMarkerTruth {
  int id;
  double x, y, z;  ///< camera frame, metres
};

struct SimTruth {
  std::int64_t frame = 0;
  double t_s = 0;
  double thorax_mm = 0;   ///< true anterior displacement of the thoracic region
  double abdomen_mm = 0;  ///< true anterior displacement of the abdominal region
  std::vector<SimMarkerTruth> markers;
};

class SimulatedPatientCamera : public DepthSource {
 public:
  explicit SimulatedPatientCamera(SimulatedPatientConfig cfg = {});
  ~SimulatedPatientCamera() override;

  std::string name() const override { return "Simulated patient (SR4000-like)"; }
  int width() const override { return cfg_.width; }
  int height() const override { return cfg_.height; }
  double nominalFps() const override { return cfg_.fps; }

  const SimulatedPatientConfig& config() const { return cfg_; }
  CameraIntrinsics intrinsics() const { return intr_; }

  /// Renders frame k deterministically (no pacing). noise false: exact geometry.
  Frame render(std::int64_t k, bool noise = true) const;
  /// Ground truth of frame k (time k / fps).
  SimTruth truth(std::int64_t k) const;
  /// Expected depth-noise sigma (metres, along the ray) of each pixel of a rendered frame,
  /// from its amplitude - the simulator's noise model (NaN for invalid pixels).
  std::vector<double> noiseSigmaM(const Frame& f) const;
  /// Height above the table (m) of the true surface at world (X, Y), time t; NaN off-torso.
  double torsoHeightM(double X, double Y, double t_s) const;
  /// The same surface for a given breathing state (the stereo rig renders exhale and inhale).
  double torsoHeightM(double X, double Y, const BreathingSample& b) const { return surfaceZ(X, Y, b); }
  /// Camera frame point -> world (X, Y, Z).
  void cameraToWorld(const Point3f& p, double w[3]) const;
  /// The same as a rigid transform: world = T * camera (linear part: the camera axes in W).
  Eigen::Isometry3d worldFromCamera() const;
  /// The true table plane in the camera frame: unit normal n (towards the camera) and c with
  /// height(p) = n . p + c (metres).
  void tablePlane(double n[3], double* c) const;

  /// World (X, Y) <-> body coordinates: xb lateral from the body axis, yb along it (head +).
  void worldToBody(double X, double Y, double* xb, double* yb) const { toBody(X, Y, xb, yb); }
  /// A body-frame horizontal vector (lateral, along the body) in world X, Y.
  void bodyToWorldVector(double lat, double along, double* X, double* Y) const {
    *X = cos_yaw_ * lat - sin_yaw_ * along;
    *Y = sin_yaw_ * lat + cos_yaw_ * along;
  }
  /// Body coordinate (yb) of the thorax/abdomen boundary; torso half-width at a body coordinate.
  double boundaryBodyY() const { return y_boundary_; }
  double halfWidthAt(double yb) const;

  /// Simulates unplugging the cable: while unplugged the stream delivers nothing (Lost).
  void setUnplugged(bool unplugged) { unplugged_ = unplugged; }
  bool unplugged() const { return unplugged_; }
  /// Sticks printed marker sheets on (a simulated tracker joined the session: its markers
  /// appear in the amplitude image from the next streamed frame). Any thread. While there are
  /// sheets, the patient's own skin markers (cfg.markers) are taken off: the tracker's markers
  /// are the landmarks then, and two markers stuck on top of each other merge into one bright
  /// blob whose centre is neither (measured: FRE 2.07 mm instead of 0.30 in the calibration).
  void setMarkerDiscs(std::vector<SimulatedPatientConfig::MarkerDisc> discs);

 protected:
  bool doOpen(std::string* error) override;
  GrabResult doGrab(Frame& out, std::string* error) override;
  void doClose() override;

 private:
  struct Hit {
    double r = INFINITY;  // range, m
    double cos_inc = 0;
    double albedo = 0;
  };
  Hit castRay(const double dir_w[3], double t_s, const BreathingSample& b) const;
  double surfaceZ(double X, double Y, const BreathingSample& b) const;  // NaN off-torso
  /// World (X, Y) -> body coordinates (lateral from the body axis, along the body axis).
  void toBody(double X, double Y, double* xb, double* yb) const {
    const double x = X - cfg_.scene.offset_x_m;
    *xb = cos_yaw_ * x + sin_yaw_ * Y;
    *yb = -sin_yaw_ * x + cos_yaw_ * Y;
  }
  bool onMarker(double X, double Y) const;
  double markerCoverage(double X, double Y, double footprint_m) const;

  SimulatedPatientConfig cfg_;
  CameraIntrinsics intr_;
  BreathingModel breathing_;
  double R_[3][3];         // columns: camera axes in world
  double C_[3];            // camera centre in world
  double y_boundary_ = 0;  // body coordinate of the thorax/abdomen boundary
  double cos_yaw_ = 1, sin_yaw_ = 0;
  std::vector<std::pair<double, double>> marker_xy_;
  std::vector<double> ray_dirs_;  // per pixel, camera frame, unit
  struct ShapeRow {
    double a, b, wt;  // half-width, thickness, thoracic weight at one body coordinate
  };
  std::vector<ShapeRow> shape_;
  std::atomic<bool> unplugged_{false};
  std::atomic<bool> own_markers_off_{false};
  std::mutex discs_mu_;
  std::vector<SimulatedPatientConfig::MarkerDisc> pending_discs_;
  bool discs_pending_ = false;
  std::int64_t next_index_ = 0;
  std::chrono::steady_clock::time_point t0_;
  bool started_ = false;
};

}  // namespace tofgate
