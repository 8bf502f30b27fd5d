#pragma once
// Intrafraction motion monitoring (issue 34 §1): the live surface registered rigidly onto the
// planning reference at every camera frame, warm-started from the last frame's pose - the
// 6-DoF deviation of the patient from the plan in the room (IEC 61217 fixed, mm / degrees;
// DESIGN.md "Room and plan"), with the registration's own quality.
//
// Per frame: the pixels of a regular grid (every stride_px-th pixel in each direction) with a
// normal from their +-2 pixel neighbours and no depth step > 20 mm around them, mapped to the
// room (room_from_camera = camera_from_room^-1); the setup registration's correspondence rule
// and robust point-to-plane step (setup_registration.h: nearest reference vertex within a
// distance gate, normal gate, Amberg's border rule, Huber weights) for a few iterations from
// the last pose, on the reference thinned to one vertex per thin_mm cube. The first frame, and
// a frame after the surface was lost, start cold with the setup registration itself from the
// last good pose (or the start pose).
//
// Breathing is not a rigid motion, but a rigid fit to a breathing surface follows it in part
// (the chest rises: vert, pitch). It is kept out of the deviation by measurement: the body
// surface the reference does not contain (the abdomen beyond a thorax CT: live points above the
// couch top, facing up, not matched to a usable reference vertex) is a breathing surrogate that
// no rigid motion changes - each such pixel's point taken back by the frame's rigid pose against
// its mean over the first baseline_s, e = (A p - q0) . n0, combined by a matched filter (each
// pixel weighted by its own breathing gain). During the first learn_s seconds each of the six
// raw numbers is regressed on [1, t, s, s^2] of that surrogate s; every later frame's deviation
// is raw - k1 (s - s_ex) - k2 (s - s_ex)^2, with s_ex the 5th percentile of s smoothed over
// +-0.25 s (end-exhale). A drift or a shift is rigid: it leaves the surrogate alone and passes
// into the deviation whole, at once. A Kalman filter on the six numbers (random walk
// q_mm2_per_s / q_deg2_per_s) averages the camera noise; two frames running beyond its
// innovation test restart it at the measurement (docs/setup.md "Intrafraction monitoring").
//
// Quality: RMS point-to-plane residual of the inliers (|r| <= 3 robust sigmas), inliers, and the
// overlap = inliers / the median inliers of the learning frames (1 = the surface matched as at
// the start). The surface is "not matched" when the registration finds fewer than min_inliers,
// the overlap falls below min_overlap (staff in the view, the patient left it) or the RMS
// exceeds max_rms_factor x the learning RMS + rms_margin_mm (a wrong reference); a start that
// finds no overlap at all (a room calibration from another room) is not matched either.
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/setup/room_frame.h"
#include "tofgate/setup/setup_registration.h"

namespace tofgate::setup {

struct MonitorParams {
  int stride_px = 1;           ///< the pixel grid
  int max_points = 6000;       ///< grid points used per frame (a regular subsample beyond)
  int max_iterations = 6;      ///< per frame, warm-started
  double gate_max_mm = 12.0;   ///< the warm distance gate's ceiling (a 4 mm shift in 0.2 s = 0.8 mm per frame)
  double gate_min_mm = 4.0;    ///< its floor
  double converged_mm = 0.01;  ///< the step, at 100 mm from the isocentre, that ends a frame's iterations
  double thin_mm = 2.0;        ///< the reference thinned to one vertex per cube of this edge
  double learn_s = 10.0;       ///< breathing learning, s of tracking (>= 2 breaths)
  int min_inliers = 150;
  double min_overlap = 0.5;     ///< of the learning frames' median inliers
  double max_rms_factor = 1.6;  ///< RMS above factor x learning RMS + margin: not matched
  double rms_margin_mm = 0.5;
  double cold_retry_s = 1.0;  ///< while not matched, a cold start at most this often
  /// The deviation's filter: random-walk process noise (mm^2/s, deg^2/s) and the innovation
  /// test (chi-square of 6 degrees of freedom) beyond which it restarts at the measurement.
  double q_mm2_per_s = 0.05, q_deg2_per_s = 0.01;
  double innovation_chi2 = 25.0;
  /// Free breathing: the breathing coupling of the rigid fit taken out (see above). Off for a
  /// breath-hold reference (DIBH), where the surface's rise is what is gated.
  bool remove_breathing = true;
  double baseline_s = 2.0;  ///< the breathing surrogate's baseline: the first seconds of learning
};

enum class MonitorState : std::uint8_t {
  Starting,    ///< no frame registered yet
  Learning,    ///< tracking; the breathing coupling is being learned (deviation not yet valid)
  Tracking,    ///< the deviation is valid
  NotMatched,  ///< the live surface does not match the reference (see message)
};
const char* toString(MonitorState s);

/// One frame's deviation (patient_from_reference's six numbers, DESIGN.md "Room and plan").
struct DeviationSample {
  double t_s = 0;
  MonitorState state = MonitorState::Starting;
  bool valid = false;  ///< state == Tracking
  Pose6 deviation;     ///< breathing removed (valid when Tracking)
  Pose6 raw;           ///< the registration as is (breathing included)
  Pose6 measured;      ///< this frame's own measurement, breathing removed, before the filter
  /// The measurement left the filter's prediction (innovation test) without the filter following
  /// it yet (it does on the second such frame): the patient may be moving - a tolerance test
  /// looks at `measured` too (when in doubt, hold).
  bool jump = false;
  double mag_mm = NAN;  ///< |translation| of the deviation: the isocentre's displacement
  double rms_mm = NAN;
  double overlap = NAN;  ///< relative to the learning frames (1 = as at the start)
  std::size_t inliers = 0, points = 0;
  double breathing_score = NAN;  ///< c - c_exhale (mm-like units of the residual mode)
  int iterations = 0;
  bool cold = false;    ///< this frame started cold (setup registration)
  double ms = 0;        ///< wall time of this frame's monitoring
  std::string message;  ///< why not matched / learning progress
  Eigen::Isometry3d patient_from_reference = Eigen::Isometry3d::Identity();  ///< breathing removed
  /// The room calibration the frame was registered with (a consumer maps the frame's points to
  /// the room with its inverse: the OpenIGTLink live surface).
  Eigen::Isometry3d camera_from_room_m = Eigen::Isometry3d::Identity();
};

/// The seven channel names of the signals CSV and the gate stream, in order:
/// dev_lat_mm, dev_long_mm, dev_vert_mm, dev_pitch_deg, dev_roll_deg, dev_yaw_deg, dev_mag_mm.
const std::vector<std::string>& deviationColumns();
/// One of a pose's six numbers by index: lat, long, vert (mm), pitch, roll, yaw (degrees).
double poseValue(const Pose6& p, int k);
void setPoseValue(Pose6& p, int k, double v);
/// Channel k's value (k as in deviationColumns()).
double deviationValue(const DeviationSample& s, int k);

/// What the monitor registers against: the reference (shared, read-only), the room
/// calibration, and the start pose (setup.json's patient_from_reference, or identity).
struct MonitorSetup {
  std::shared_ptr<const SetupReference> reference;
  Eigen::Isometry3d camera_from_room_m = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d start = Eigen::Isometry3d::Identity();
  std::string description;  ///< e.g. "rtss.dcm: BODY (EXTERNAL) + rtplan.dcm, room.json"
  MonitorParams params;
};

class MotionMonitor {
 public:
  explicit MotionMonitor(MonitorSetup setup);
  ~MotionMonitor();
  MotionMonitor(const MotionMonitor&) = delete;
  MotionMonitor& operator=(const MotionMonitor&) = delete;
  DeviationSample process(const Frame& f);
  void reset();
  const MonitorSetup& setup() const { return setup_; }

 private:
  struct Impl;
  MonitorSetup setup_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tofgate::setup
