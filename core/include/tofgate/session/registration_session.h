#pragma once
// The workstation's registration session, without Qt (issue 13 §1): the frames of the curves'
// window kept for picking, the capture of a source (end-exhale) and a target (end-inhale)
// frame with its markers, the breathing-phase check of a capture, why a registration cannot
// start, and the inputs of the NICP job (Amberg et al. 2007 with the marker term of Bauer et
// al. 2012, seeds/, in registration/nicp.h). The window's registration panel and the curves
// call this; a test drives it without a QApplication.
//
// Units and frames: points and markers in metres, ToF camera frame; times in seconds of the
// session (EngineResult::t_s). Threads: one thread (the GUI thread); the job inputs are copies.

#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "tofgate/engine/pipeline.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate {

/// Where an instant lies in its breath: 0 at end-exhale, 1 at end-inhale, of the channel that
/// decides - the ROI driving the beam when it is gated and measured, else the ROI breathing the
/// most. fraction is NaN when it is not known (no analysis settled, amplitude <= 0.5 mm).
struct BreathPhase {
  std::string channel;
  double fraction = NAN;
  bool known() const { return std::isfinite(fraction); }
};
BreathPhase breathPhaseOf(const EngineResult& r);

/// Marker ids by origin in a captured frame: the source's own (simulated skin markers) keep
/// theirs; the stereo tracker's tools get kTrackerMarkerId0 + tool index (the same tool keeps
/// its id); the operator's placed markers kOperatorMarkerId0 + placing order.
constexpr int kOperatorMarkerId0 = 1001;
constexpr int kTrackerMarkerId0 = 2001;

/// Search radius of an operator marker on the surface (pixels): markers sit on valid skin.
constexpr int kOperatorMarkerRadiusPx = 3;

/// Operator markers (image positions, pixels) as 3-D points on frame f (camera frame, m): each
/// the valid pixel nearest it within kOperatorMarkerRadiusPx; a marker without one is left out.
std::vector<Eigen::Vector3d> operatorMarkerPoints(const Frame& f, const std::vector<Eigen::Vector2d>& pixels);

/// The pixel (column + 0.5, row + 0.5: its centre) of f's valid point nearest q (camera frame,
/// m), if that point is within max_m of q: a point picked on the 3-D surface as an image marker.
std::optional<Eigen::Vector2d> pixelNearestPoint(const Frame& f, const Eigen::Vector3d& q, double max_m);

/// The markers of one result: the source's own, then the tracker's valid ones through the
/// calibration (tracker mm -> camera m), then the operator's on r's frame - with the ids above.
std::vector<Marker> markersOfResult(const EngineResult& r, std::vector<Marker> source_markers,
                                    const std::optional<TrackerCalibration>& tracker_calibration,
                                    const std::vector<Eigen::Vector2d>& operator_pixels);

/// Frames of the curves' window kept for picking on the curves: one every step_s() (0.1 s, more
/// when frames are large: at most ~256 MB kept) over two windows plus a second, the older
/// dropped; a result earlier than the newest kept (a new session, a seek back) starts over.
class PickHistory {
 public:
  /// Keeps r if it is due (frame-carrying results only). While frozen nothing changes: the
  /// oldest frame the operator scrolls to must not be dropped while picking.
  void keep(const ResultPtr& r, double window_s);
  void setFrozen(bool frozen) { frozen_ = frozen; }
  bool frozen() const { return frozen_; }
  /// The kept result nearest t_s, or nullptr when none is within max(0.25 s, step_s()).
  ResultPtr nearest(double t_s) const;
  bool empty() const { return kept_.empty(); }
  double firstS() const { return kept_.empty() ? NAN : kept_.front()->t_s; }
  double lastS() const { return kept_.empty() ? NAN : kept_.back()->t_s; }
  double stepS() const { return step_s_; }
  size_t size() const { return kept_.size(); }
  void clear() { kept_.clear(); }

 private:
  std::deque<ResultPtr> kept_;
  double step_s_ = 0.1;
  bool frozen_ = false;
};

class RegistrationSession {
 public:
  /// Why a result cannot be captured (empty: it can): no frame with a tracked patient, or a
  /// frameless result (the camera stalled).
  static std::string cannotCapture(const ResultPtr& r);
  /// Empty when r's instant suits the source (end-exhale: phase <= 0.3) or the target
  /// (end-inhale: >= 0.7); else the question for the operator ("... Use this frame as the
  /// target anyway?"), also when the phase is not known.
  static std::string phaseProblem(const EngineResult& r, bool target);

  /// Stores r's patient points (the rest invalid) and `markers` as the source (target false)
  /// or the target. r must be capturable (cannotCapture empty). Returns the capture's summary
  /// "t = 12.30 s, 9876 patient points, 4 markers".
  std::string capture(const EngineResult& r, bool target, std::vector<Marker> markers);
  bool have(bool target) const { return have_[target ? 1 : 0]; }
  const Frame& frame(bool target) const { return frames_[target ? 1 : 0]; }
  const std::vector<Marker>& markers(bool target) const { return markers_[target ? 1 : 0]; }
  double capturedAtS(bool target) const { return t_s_[target ? 1 : 0]; }
  /// Forgets both captures (a new source).
  void clear();

  /// Why a registration with strategy c cannot start now (empty: it can): a job running, a
  /// frame missing, or a marker strategy with fewer than 3 markers of the same id in both.
  std::string blocker(Correspondence c, bool job_running) const;

  /// The NICP job's inputs: copies of both frames, the markers paired by id (none for
  /// Euclidean, whose marker weight beta is 0), the parameters with strategy c.
  struct JobInputs {
    Frame source, target;
    std::vector<Marker> source_markers, target_markers;
    NicpParams params;
  };
  JobInputs jobInputs(Correspondence c) const;

 private:
  Frame frames_[2];
  std::vector<Marker> markers_[2];
  double t_s_[2] = {NAN, NAN};
  bool have_[2] = {false, false};
};

}  // namespace tofgate
