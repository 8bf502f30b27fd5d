#include "tofgate/session/registration_session.h"

#include <algorithm>
#include <cmath>

#include "tofgate/numbers.h"

namespace tofgate {

BreathPhase breathPhaseOf(const EngineResult& r) {
  // The channel that decides: the one driving the beam, else the ROI breathing the most.
  const RoiGating* g = nullptr;
  if (const RoiGating* b = r.beam.roi.empty() ? nullptr : r.gatingFor(r.beam.roi))
    if (b->gated && r.sample(b->roi)) g = b;
  if (!g)
    for (const RoiGating& o : r.gating)
      if (r.sample(o.roi) && std::isfinite(o.analysis.amplitude_mm) &&
          (!g || o.analysis.amplitude_mm > g->analysis.amplitude_mm))
        g = &o;
  BreathPhase out;
  if (!g) return out;
  out.channel = g->roi;
  const RoiSample* s = r.sample(g->roi);
  const double lo = g->analysis.end_exhale_mm, hi = g->analysis.end_inhale_mm;
  if (s && s->m.valid && std::isfinite(lo) && std::isfinite(hi) && hi - lo > 0.5)
    out.fraction = (s->m.height_mm - lo) / (hi - lo);
  return out;
}

std::vector<Eigen::Vector3d> operatorMarkerPoints(const Frame& f, const std::vector<Eigen::Vector2d>& pixels) {
  std::vector<Eigen::Vector3d> out;
  for (const Eigen::Vector2d& px : pixels)
    if (const Point3f* p = f.nearestValid(px.x(), px.y(), kOperatorMarkerRadiusPx)) out.emplace_back(p->x, p->y, p->z);
  return out;
}

std::optional<Eigen::Vector2d> pixelNearestPoint(const Frame& f, const Eigen::Vector3d& q, double max_m) {
  double best = INFINITY;
  size_t bi = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    const Point3f& p = f.points[i];
    if (!p.valid()) continue;
    const double d = (Eigen::Vector3d(p.x, p.y, p.z) - q).squaredNorm();
    if (d < best) {
      best = d;
      bi = i;
    }
  }
  if (!(best < max_m * max_m) || f.width <= 0) return std::nullopt;
  return Eigen::Vector2d(bi % f.width + 0.5, bi / f.width + 0.5);
}

std::vector<Marker> markersOfResult(const EngineResult& r, std::vector<Marker> markers,
                                    const std::optional<TrackerCalibration>& cal,
                                    const std::vector<Eigen::Vector2d>& operator_pixels) {
  if (r.has_tracker && cal)
    for (size_t t = 0; t < r.markers.size(); ++t)
      if (r.markers[t].valid)
        markers.push_back(Marker{kTrackerMarkerId0 + static_cast<int>(t),
                                 cal->camera_from_tracker * (1e-3 * r.markers[t].p_tracker_mm)});
  if (r.frame) {
    int id = kOperatorMarkerId0;
    for (const Eigen::Vector3d& p : operatorMarkerPoints(*r.frame, operator_pixels)) markers.push_back(Marker{id++, p});
  }
  return markers;
}

void PickHistory::keep(const ResultPtr& r, double window_s) {
  if (frozen_ || !r || !r->frame || r->frameless) return;
  const double frame_mb = r->frame->size() * (sizeof(Point3f) + sizeof(float) + 1) / 1e6;
  // Two windows' worth: the operator can scroll back one window and still pick.
  const double keep_s = 2 * window_s;
  step_s_ = std::max(0.1, keep_s * frame_mb / 256.0);
  if (!kept_.empty() && r->t_s < kept_.back()->t_s) kept_.clear();  // a new session / a seek back
  if (kept_.empty() || r->t_s - kept_.back()->t_s >= step_s_ - 1e-6) kept_.push_back(r);
  while (!kept_.empty() && kept_.front()->t_s < r->t_s - keep_s - 1.0) kept_.pop_front();
}

ResultPtr PickHistory::nearest(double t_s) const {
  ResultPtr best;
  for (const ResultPtr& r : kept_)
    if (!best || std::fabs(r->t_s - t_s) < std::fabs(best->t_s - t_s)) best = r;
  if (!best || !(std::fabs(best->t_s - t_s) <= std::max(0.25, step_s_))) return nullptr;
  return best;
}

std::string RegistrationSession::cannotCapture(const ResultPtr& r) {
  if (r && r->frameless) return "No fresh frame to capture (the camera is stalled)";
  if (!r || !r->frame || !r->patient_mask) return "No tracked patient to capture yet";
  return {};
}

std::string RegistrationSession::phaseProblem(const EngineResult& r, bool target) {
  const BreathPhase ph = breathPhaseOf(r);
  const std::string want = target ? "an end-inhale" : "an end-exhale";
  const std::string role = target ? "target" : "source";
  const std::string at = "t = " + formatFixed(r.t_s, 2) + " s";
  if (!ph.known())
    return "The breathing phase at " + at + " is not known (the analysis has not settled), so it cannot be checked " +
           "that this is " + want + ". Use this frame as the " + role + " anyway?";
  if (target ? ph.fraction >= 0.7 : ph.fraction <= 0.3) return {};
  return "At " + at + " " + ph.channel + " is at " + formatFixed(100 * ph.fraction, 0) +
         " % of its breath (0 % end-exhale, 100 % end-inhale): not " + want + ". Use this frame as the " + role +
         " anyway?";
}

std::string RegistrationSession::capture(const EngineResult& r, bool target, std::vector<Marker> markers) {
  const int k = target ? 1 : 0;
  Frame f = *r.frame;
  const auto& mask = *r.patient_mask;
  for (size_t i = 0; i < f.size(); ++i)
    if (i >= mask.size() || !mask[i]) f.points[i] = Point3f{};  // patient points only
  frames_[k] = std::move(f);
  markers_[k] = std::move(markers);
  t_s_[k] = r.t_s;
  have_[k] = true;
  return "t = " + formatFixed(r.t_s, 2) + " s, " + std::to_string(frames_[k].validCount()) + " patient points, " +
         std::to_string(markers_[k].size()) + " markers";
}

void RegistrationSession::clear() {
  for (int k = 0; k < 2; ++k) {
    frames_[k] = Frame{};
    markers_[k].clear();
    t_s_[k] = NAN;
    have_[k] = false;
  }
}

std::string RegistrationSession::blocker(Correspondence c, bool job_running) const {
  if (job_running) return "A background job is running";
  if (!have_[0] || !have_[1]) return "Capture or pick a source (exhale) and a target (inhale) frame first";
  if (c != Correspondence::Euclidean) {
    // Marker strategies pair markers by id: at least 3 in both frames.
    const size_t shared = pairMarkersById(markers_[0], markers_[1]).size();
    if (shared < 3)
      return std::string(toString(c)) + " needs >= 3 markers with the same ids in both frames (" +
             std::to_string(shared) + " shared); place markers or choose euclidean";
  }
  return {};
}

RegistrationSession::JobInputs RegistrationSession::jobInputs(Correspondence c) const {
  JobInputs in;
  in.source = frames_[0];
  in.target = frames_[1];
  in.params.correspondence = c;
  if (c == Correspondence::Euclidean) {
    in.params.beta = 0;  // no marker term without markers
  } else {
    MarkerPairs both = pairMarkersById(markers_[0], markers_[1]);
    in.source_markers = std::move(both.source);
    in.target_markers = std::move(both.target);
  }
  return in;
}

}  // namespace tofgate
