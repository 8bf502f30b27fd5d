#include "tofgate/devices/simulated_tracker.h"

#include <algorithm>
#include <cmath>
#include <thread>

namespace tofgate {

using Vec3 = Eigen::Vector3d;

namespace {
double deg(double rad) { return rad * 180.0 / M_PI; }
double angleDeg(const Vec3& a, const Vec3& b) { return deg(std::atan2(a.cross(b).norm(), a.dot(b))); }
}  // namespace

// ---------------------------------------------------------------------------------------------
// Templates and identification

bool MarkerTemplates::add(const std::string& name, const FacetTemplate& f, std::string* why) {
  auto fail = [&](const std::string& s) {
    if (why) *why = name + ": " + s;
    return false;
  };
  if (!(f.angle_deg >= 8.0 && f.angle_deg <= 172.0)) return fail("the vectors must be 8-172 deg apart");
  if (f.long_mm - f.short_mm <= 3 * length_tol_mm) return fail("the long and the short vector are too alike");
  if (f.short_mm < 5 * length_tol_mm) return fail("the short vector is too short to measure");
  // The facet's triangle read from each of its vertices, both ways: the canonical reading
  // (base, long end, short end) must be the only one that matches any template - its own or
  // another's - within twice the tolerances (a tracker sees three unlabelled XPoints).
  auto readings = [](const FacetTemplate& t) {
    const double a = t.angle_deg * M_PI / 180;
    const Vec3 b(0, 0, 0), l(t.long_mm, 0, 0), s(t.short_mm * std::cos(a), t.short_mm * std::sin(a), 0);
    const Vec3* v[3] = {&b, &l, &s};
    std::vector<FacetTemplate> out;  // [0] canonical
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const int k = 3 - i - j;
        if (j == i || k == i || k == j) continue;
        const Vec3 e1 = *v[j] - *v[i], e2 = *v[k] - *v[i];
        out.push_back(FacetTemplate{e1.norm(), e2.norm(), angleDeg(e1, e2)});
      }
    return out;
  };
  auto alike = [&](const FacetTemplate& a, const FacetTemplate& b) {
    return std::fabs(a.long_mm - b.long_mm) <= 2 * length_tol_mm &&
           std::fabs(a.short_mm - b.short_mm) <= 2 * length_tol_mm &&
           std::fabs(a.angle_deg - b.angle_deg) <= 2 * angle_tol_deg;
  };
  const std::vector<FacetTemplate> mine = readings(f);  // mine[0] is f itself
  for (size_t r = 1; r < mine.size(); ++r)
    if (alike(mine[r], f)) return fail("its own XPoints read from another corner look like it");
  for (size_t i = 0; i < facets_.size(); ++i) {
    if (names_[i] == name) return fail("the name is taken");
    const std::vector<FacetTemplate> theirs = readings(facets_[i]);
    for (size_t r = 0; r < mine.size(); ++r)
      if (alike(mine[r], facets_[i]) || alike(theirs[r], f)) return fail("could be taken for " + names_[i]);
  }
  names_.push_back(name);
  facets_.push_back(f);
  return true;
}

MarkerTemplates::Result MarkerTemplates::identify(const std::vector<Vec3>& x) const {
  const int n = static_cast<int>(x.size());
  std::vector<double> d(static_cast<size_t>(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) d[i * n + j] = (x[i] - x[j]).norm();
  Result res;
  std::vector<int> claims(n, 0);
  for (size_t t = 0; t < facets_.size(); ++t) {
    const FacetTemplate& f = facets_[t];
    std::vector<Identified> cand;
    for (int b = 0; b < n; ++b)
      for (int l = 0; l < n; ++l) {
        if (l == b || std::fabs(d[b * n + l] - f.long_mm) > length_tol_mm) continue;
        for (int s = 0; s < n; ++s) {
          if (s == b || s == l || std::fabs(d[b * n + s] - f.short_mm) > length_tol_mm) continue;
          if (std::fabs(angleDeg(x[l] - x[b], x[s] - x[b]) - f.angle_deg) > angle_tol_deg) continue;
          cand.push_back(Identified{t, b, l, s});
        }
      }
    if (cand.size() == 1) res.found.push_back(cand[0]);
    else if (cand.size() > 1) res.ambiguous.push_back(t);
  }
  for (const Identified& m : res.found)
    for (int k : {m.base, m.lng, m.shrt}) ++claims[k];
  std::vector<Identified> kept;
  for (const Identified& m : res.found) {
    if (claims[m.base] > 1 || claims[m.lng] > 1 || claims[m.shrt] > 1) res.ambiguous.push_back(m.marker);
    else kept.push_back(m);
  }
  res.found = kept;
  return res;
}

// ---------------------------------------------------------------------------------------------
// The tracker

SimulatedTracker::SimulatedTracker(SimulatedPatientConfig patient, SimulatedTrackerConfig cfg)
    : pcfg_([&] {
        patient.realtime = false;
        return patient;
      }()),
      cfg_(cfg),
      cam_(pcfg_),
      rng_(cfg.seed * 0x9E3779B97F4A7C15ull + 77) {
  // Templates: unique facets drawn from the seed (rejection of ambiguous ones is the check).
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int wanted = cfg_.skin_markers + (cfg_.reference_marker ? 1 : 0);
  for (int k = 0, tries = 0; k < wanted && tries < 10000; ++tries) {
    const FacetTemplate f{24.0 + 12.0 * u(rng_), 11.0 + 8.0 * u(rng_), 20.0 + 140.0 * u(rng_)};
    const std::string name = k < cfg_.skin_markers ? "Marker" + std::to_string(k + 1) : "Reference";
    if (templates_.add(name, f, nullptr)) ++k;
  }
  // Skin markers: up to 4 rows x 3 columns, 85 mm apart, over chest and abdomen.
  const double yb0 = cam_.boundaryBodyY();
  for (int k = 0; k < cfg_.skin_markers; ++k) {
    const int row = k / 3, col = k % 3;
    const double yb = yb0 + 0.13 - 0.085 * row, xb = -0.085 + 0.085 * col;
    double X, Y;
    cam_.bodyToWorldVector(xb, yb, &X, &Y);
    markers_.push_back(SkinMarker{X + pcfg_.scene.offset_x_m, Y, false, 2 * M_PI * u(rng_)});
  }
  if (cfg_.reference_marker) {
    double X, Y;
    // On the table beside the torso, its sheet clear of the table's edge (0.25 m from the
    // table's axis; flying pixels to the floor beyond) - on the side with more room.
    const double hw = cam_.halfWidthAt(yb0), off = pcfg_.scene.offset_x_m;
    const double right = std::min(hw + 0.035, 0.205 - off), left = std::min(hw + 0.035, 0.205 + off);
    cam_.bodyToWorldVector(right >= left ? right : -left, yb0, &X, &Y);
    markers_.push_back(SkinMarker{X + pcfg_.scene.offset_x_m, Y, true, 2 * M_PI * u(rng_)});
  }
  occluded_until_.assign(markers_.size(), -1.0);
  // Tracker pose: at position_w_m, looking down (-Z) tilted about X and Y; tracker axes: z along
  // the optical axis, x right, y down in its image.
  const Eigen::Matrix3d tilt = (Eigen::AngleAxisd(cfg_.tilt_y_deg * M_PI / 180, Vec3::UnitY()) *
                                Eigen::AngleAxisd(cfg_.tilt_x_deg * M_PI / 180, Vec3::UnitX()))
                                   .toRotationMatrix();
  Eigen::Matrix3d world_from_tracker_R;
  world_from_tracker_R.col(0) = tilt * Vec3(1, 0, 0);
  world_from_tracker_R.col(1) = tilt * Vec3(0, 1, 0);
  world_from_tracker_R.col(2) = tilt * Vec3(0, 0, -1);
  world_from_tracker_R.col(1) = world_from_tracker_R.col(2).cross(world_from_tracker_R.col(0));  // right-handed
  Eigen::Isometry3d w = Eigen::Isometry3d::Identity();
  w.linear() = world_from_tracker_R;
  w.translation() = cfg_.position_w_m;
  tracker_from_world_ = w.inverse();
}

SimulatedTracker::~SimulatedTracker() { stop(); }

std::vector<SimulatedPatientConfig::MarkerDisc> SimulatedTracker::markerDiscs() const {
  std::vector<SimulatedPatientConfig::MarkerDisc> out;
  for (const SkinMarker& m : markers_) out.push_back({m.X, m.Y, 0.020});
  return out;
}

TrackerCalibration SimulatedTracker::trueCalibration() const {
  TrackerCalibration c;
  c.camera_from_tracker = cameraFromTracker();
  c.lag_s = -cfg_.clock_offset_s;
  return c;
}

Eigen::Isometry3d SimulatedTracker::cameraFromTracker() const {
  return cam_.worldFromCamera().inverse() * tracker_from_world_.inverse();
}

void SimulatedTracker::facetWorld(size_t m, double t, Vec3* base, Vec3* lng, Vec3* shrt, Vec3* normal) const {
  const SkinMarker& sm = markers_[m];
  Vec3 n(0, 0, 1);
  double z = 0;
  if (!sm.on_table) {
    const double h = 0.002;
    z = cam_.torsoHeightM(sm.X, sm.Y, t);
    const double zx = cam_.torsoHeightM(sm.X + h, sm.Y, t) - cam_.torsoHeightM(sm.X - h, sm.Y, t);
    const double zy = cam_.torsoHeightM(sm.X, sm.Y + h, t) - cam_.torsoHeightM(sm.X, sm.Y - h, t);
    if (std::isfinite(zx) && std::isfinite(zy)) n = Vec3(-zx / (2 * h), -zy / (2 * h), 1).normalized();
    if (!std::isfinite(z)) z = 0;
  }
  *base = Vec3(sm.X, sm.Y, z);  // the printed sheet on the skin (its thickness neglected)
  Vec3 e1 = (Vec3(0, 1, 0) - Vec3(0, 1, 0).dot(n) * n).normalized();
  e1 = Eigen::AngleAxisd(sm.spin_rad, n) * e1;
  const Vec3 e2 = n.cross(e1);
  const FacetTemplate& f = templates_.facet(m);
  const double a = f.angle_deg * M_PI / 180;
  *lng = *base + 1e-3 * f.long_mm * e1;
  *shrt = *base + 1e-3 * f.short_mm * (std::cos(a) * e1 + std::sin(a) * e2);
  *normal = n;
}

Vec3 SimulatedTracker::truePositionMm(size_t m, double t) const {
  Vec3 b, l, s, n;
  facetWorld(m, t, &b, &l, &s, &n);
  return 1e3 * (tracker_from_world_ * b);
}

namespace {
Eigen::Quaterniond facetRotation(const Vec3& b, const Vec3& l, const Vec3& s) {
  const Vec3 x = (l - b).normalized(), z = x.cross(s - b).normalized(), y = z.cross(x);
  Eigen::Matrix3d R;
  R << x, y, z;
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();  // one sign per rotation, as poseFromMatrix
  return q;
}
}  // namespace

ToolPose SimulatedTracker::truePose(size_t m, double t) const {
  Vec3 b, l, s, n;
  facetWorld(m, t, &b, &l, &s, &n);
  ToolPose p;
  p.tool = templates_.name(m);
  p.status = ToolStatus::Ok;
  p.p_mm = 1e3 * (tracker_from_world_ * b);
  p.q = facetRotation(tracker_from_world_ * b, tracker_from_world_ * l, tracker_from_world_ * s);
  return p;
}

void SimulatedTracker::next(TrackerSample* sample, TrackerTruth* truth) {
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const size_t M = markers_.size();
  const Vec3 tracker_w = tracker_from_world_.inverse().translation();
  // Which facets the tracker sees.
  std::vector<bool> vis(M, false);
  std::vector<Vec3> xp;
  std::vector<std::pair<int, int>> owner;  // XPoint -> (marker, role 0 base / 1 long / 2 short)
  for (size_t m = 0; m < M; ++m) {
    Vec3 b, l, s, n;
    facetWorld(m, t_, &b, &l, &s, &n);
    const Vec3 pt = tracker_from_world_ * b;
    const bool fov = pt.z() > 0 && deg(std::atan2(std::fabs(pt.x()), pt.z())) < cfg_.fov_half_deg_x &&
                     deg(std::atan2(std::fabs(pt.y()), pt.z())) < cfg_.fov_half_deg_y;
    const bool facing = angleDeg(n, tracker_w - b) < cfg_.max_tilt_deg;
    vis[m] = fov && facing && t_ >= occluded_until_[m];
    if (!vis[m]) continue;
    int role = 0;
    for (const Vec3* q : {&b, &l, &s}) {
      Vec3 p = 1e3 * (tracker_from_world_ * *q);
      const Vec3 r = p.normalized();
      const Vec3 e1 = r.unitOrthogonal(), e2 = r.cross(e1);
      p += cfg_.noise_axial_mm * nd(rng_) * r + cfg_.noise_lateral_mm * (nd(rng_) * e1 + nd(rng_) * e2);
      xp.push_back(p);
      owner.emplace_back(static_cast<int>(m), role++);
    }
  }
  // Shuffle: the tracker's XPoints carry no labels.
  std::vector<int> order(xp.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::shuffle(order.begin(), order.end(), rng_);
  std::vector<Vec3> shuffled;
  for (int i : order) shuffled.push_back(xp[i]);
  const MarkerTemplates::Result id = templates_.identify(shuffled);
  ambiguous_ += id.ambiguous.size();

  sample->t_s = t_ + cfg_.clock_offset_s + cfg_.clock_jitter_s * nd(rng_);
  sample->tools.clear();
  std::vector<const MarkerTemplates::Identified*> by_marker(M, nullptr);
  for (const auto& f : id.found) by_marker[f.marker] = &f;
  for (size_t m = 0; m < M; ++m) {
    ToolPose p;
    p.tool = templates_.name(m);
    p.status = ToolStatus::OutOfView;
    if (const auto* f = by_marker[m]) {
      const Vec3& b = shuffled[f->base];
      p.status = ToolStatus::Ok;
      p.p_mm = b;
      p.q = facetRotation(b, shuffled[f->lng], shuffled[f->shrt]);
      const auto& own = owner[order[f->base]];
      if (own.first != static_cast<int>(m) || own.second != 0) ++wrong_;
    }
    sample->tools.push_back(p);
  }
  if (truth) {
    truth->t_sim_s = t_;
    truth->t_tracker_s = sample->t_s;
    truth->names.clear();
    truth->p_mm.clear();
    truth->visible = vis;
    for (size_t m = 0; m < M; ++m) {
      truth->names.push_back(templates_.name(m));
      truth->p_mm.push_back(truePositionMm(m, t_));
    }
  }
  // Occlusions start at random (1-4 neighbouring markers, 0.3-1.5 s).
  int nvis = 0;
  for (bool v : vis) nvis += v;
  const double period = 1.0 / 20.0 + std::max(0, nvis - 1) * (1.0 / 5.4 - 1.0 / 20.0) / 11.0;
  if (u(rng_) < cfg_.occlusions_per_min * period / 60.0) {
    const size_t first = static_cast<size_t>(u(rng_) * M) % M, count = 1 + static_cast<size_t>(u(rng_) * 4) % 4;
    const double until = t_ + 0.3 + 1.2 * u(rng_);
    for (size_t k = 0; k < count; ++k) occluded_until_[(first + k) % M] = until;
  }
  t_ += period;
}

bool SimulatedTracker::doOpen(std::string* error) {
  if (templates_.size() != markers_.size()) {
    *error = "could not define unambiguous marker templates";
    return false;
  }
  t_ = cfg_.start_s;
  start_ = std::chrono::steady_clock::now();
  return true;
}

MarkerSource::GrabResult SimulatedTracker::doGrab(TrackerSample& out, std::string* error) {
  if (cfg_.duration_s > 0 && t_ >= cfg_.start_s + cfg_.duration_s) {
    *error = "end of the simulated session";
    return GrabResult::End;
  }
  if (cfg_.realtime) {
    const auto due = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                  std::chrono::duration<double>(t_ - cfg_.start_s));
    std::this_thread::sleep_until(due);
  }
  next(&out, nullptr);
  return GrabResult::Sample;
}

}  // namespace tofgate
