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
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "tofgate/depth_source.h"
#include "tofgate/devices/breathing_model.h"

namespace tofgate {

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
  bool empty_table = false;
  bool realtime = true;          ///< pace frames at fps in wall time (threaded use)
  double duration_s = 0.0;       ///< > 0: the stream ends (GrabResult::End) after this time
  BreathingConfig breathing;
};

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
  /// The true table plane in the camera frame: unit normal n (towards the camera) and c with
  /// height(p) = n . p + c (metres).
  void tablePlane(double n[3], double* c) const;

  /// Simulates unplugging the cable: while unplugged the stream delivers nothing (Lost).
  void setUnplugged(bool unplugged) { unplugged_ = unplugged; }
  bool unplugged() const { return unplugged_; }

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
  bool onMarker(double X, double Y) const;

  SimulatedPatientConfig cfg_;
  CameraIntrinsics intr_;
  BreathingModel breathing_;
  double R_[3][3];  // columns: camera axes in world
  double C_[3];     // camera centre in world
  double y_boundary_ = 0;
  std::vector<std::pair<double, double>> marker_xy_;
  std::vector<double> ray_dirs_;  // per pixel, camera frame, unit
  struct ShapeRow {
    double a, b, wt;  // half-width, thickness, thoracic weight at one Y
  };
  std::vector<ShapeRow> shape_;
  std::atomic<bool> unplugged_{false};
  std::int64_t next_index_ = 0;
  std::chrono::steady_clock::time_point t0_;
  bool started_ = false;
};

}  // namespace tofgate
