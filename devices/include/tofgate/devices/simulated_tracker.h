#pragma once
// A simulated MicronTracker-style stereo marker tracker (issue 14 §2; seed 001: Claron Hx40,
// 1024x768, 0.2 mm RMS, twelve skin markers at about 5.4 frames/s).
//
// Markers as the real ones: an XPoint is the corner where black and white regions of the
// printed pattern meet; a vector is two XPoints; a facet is a long and a short vector from one
// base XPoint, 8-172 deg apart. A marker's facet (long length, short length, angle) is unique:
// MarkerTemplates::add() rejects a template that could be taken for another within the
// identification tolerances. The tracker measures the XPoints of every visible facet (noise
// 0.2 mm RMS, anisotropic: larger along the viewing ray), then identifies markers from the
// unlabelled XPoints alone - every (base, long end, short end) triple matching a template -
// and rejects at run time a template matched more than once or an XPoint claimed by two
// markers (reported OUT_OF_VIEW, never a wrong identity).
//
// The scene is SimulatedPatientCamera's (same world frame, same breathing): skin markers sit on
// its surface at body coordinates and move with it; a reference marker is fixed to the table.
// A marker is visible while its facet is inside the tracker's field of view and tilted less
// than 60 deg from the tracker, and not occluded (random occlusions: an arm or a gantry passing,
// 0.3-1.5 s). The frame rate falls with the number of visible markers (20 Hz with one, 5.4 Hz
// with twelve). Its own clock: tracker time = simulation time + clock_offset_s + jitter.
//
// Frames: world W (table top Z = 0, Z up, Y to the head); tracker frame T (x right, y down,
// z along the tracker's optical axis, mm in samples); camera_from_tracker maps T (metres) into
// the ToF camera frame - the calibration's truth.
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/tracker/marker_source.h"
#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate {

struct FacetTemplate {
  double long_mm = 30, short_mm = 18, angle_deg = 90;
};

class MarkerTemplates {
 public:
  double length_tol_mm = 1.0, angle_tol_deg = 3.0;
  /// False (and why) when the template is ambiguous: its own vectors too alike (long - short
  /// <= 3 length tolerances), an angle outside 8-172 deg, or another template within twice the
  /// tolerances in length and angle.
  bool add(const std::string& name, const FacetTemplate& f, std::string* why);
  size_t size() const { return names_.size(); }
  const std::string& name(size_t i) const { return names_[i]; }
  const FacetTemplate& facet(size_t i) const { return facets_[i]; }

  struct Identified {
    size_t marker;        ///< template index
    int base, lng, shrt;  ///< XPoint indices
  };
  struct Result {
    std::vector<Identified> found;
    std::vector<size_t> ambiguous;  ///< templates matched twice or sharing an XPoint
  };
  /// Identifies markers among unlabelled XPoints (mm, any frame).
  Result identify(const std::vector<Eigen::Vector3d>& xpoints) const;

 private:
  std::vector<std::string> names_;
  std::vector<FacetTemplate> facets_;
};

struct SimulatedTrackerConfig {
  std::uint64_t seed = 1;
  int skin_markers = 12;                                  ///< on a grid over chest and abdomen
  bool reference_marker = true;                           ///< "Reference", fixed to the table beside the patient
  double noise_lateral_mm = 0.08, noise_axial_mm = 0.17;  ///< per XPoint (0.2 mm RMS)
  double fov_half_deg_x = 20.0, fov_half_deg_y = 15.0;
  double max_tilt_deg = 60.0;
  double occlusions_per_min = 4.0;  ///< random occlusion episodes (each hides 1-4 markers)
  double clock_offset_s = 1234.5, clock_jitter_s = 0.0005;
  /// Tracker pose above the table: position (m, world) and a tilt about world X and Y.
  Eigen::Vector3d position_w_m{0.25, -0.05, 1.35};
  double tilt_x_deg = 2.0, tilt_y_deg = 12.0;
  bool realtime = true;
  double duration_s = 0;  ///< > 0: the stream ends after this simulation time
  double start_s = 0;     ///< simulation time of the first sample (join a camera already running)
};

/// The truth of one tracker frame: per marker its true position (tracker frame, mm) and
/// whether the tracker could see it.
struct TrackerTruth {
  double t_sim_s = 0, t_tracker_s = 0;
  std::vector<std::string> names;
  std::vector<Eigen::Vector3d> p_mm;
  std::vector<bool> visible;
};

class SimulatedTracker : public MarkerSource {
 public:
  SimulatedTracker(SimulatedPatientConfig patient, SimulatedTrackerConfig cfg = {});
  ~SimulatedTracker() override;
  std::string name() const override { return "Simulated MicronTracker"; }
  const MarkerTemplates& templates() const { return templates_; }
  /// camera_from_tracker (metres): the calibration's truth.
  Eigen::Isometry3d cameraFromTracker() const;
  double clockOffsetS() const { return cfg_.clock_offset_s; }
  /// The calibration's truth: camera_from_tracker and lag = -clock offset (the camera's clock
  /// is the simulation time).
  TrackerCalibration trueCalibration() const;
  /// The next frame without pacing: the sample and its truth.
  void next(TrackerSample* sample, TrackerTruth* truth);
  /// True position (tracker frame, mm) of a marker at simulation time t.
  Eigen::Vector3d truePositionMm(size_t marker, double t_sim_s) const;
  /// True pose (tracker frame, mm; the facet frame: x along the long vector, z its normal).
  ToolPose truePose(size_t marker, double t_sim_s) const;
  /// Wrong identities so far (a marker reported where another one is): must stay 0.
  std::uint64_t wrongIdentities() const { return wrong_; }
  std::uint64_t ambiguousRejections() const { return ambiguous_; }
  /// The markers' printed sheets for the ToF simulator (world X, Y; radius 20 mm).
  std::vector<SimulatedPatientConfig::MarkerDisc> markerDiscs() const;

 protected:
  bool doOpen(std::string* error) override;
  GrabResult doGrab(TrackerSample& out, std::string* error) override;
  void doClose() override {}

 private:
  struct SkinMarker {
    double X, Y;  // world position on the table plane (m); skin: Z from the surface
    bool on_table = false;
    double spin_rad = 0;  // orientation of the facet about the surface normal
  };
  void facetWorld(size_t m, double t, Eigen::Vector3d* base, Eigen::Vector3d* lng, Eigen::Vector3d* shrt,
                  Eigen::Vector3d* normal) const;

  SimulatedPatientConfig pcfg_;
  SimulatedTrackerConfig cfg_;
  SimulatedPatientCamera cam_;
  MarkerTemplates templates_;
  std::vector<SkinMarker> markers_;
  Eigen::Isometry3d tracker_from_world_;  // metres
  std::mt19937_64 rng_;
  double t_ = 0;
  std::vector<double> occluded_until_;
  std::uint64_t wrong_ = 0, ambiguous_ = 0;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace tofgate
