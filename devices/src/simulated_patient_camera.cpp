#include "tofgate/devices/simulated_patient_camera.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <thread>

namespace tofgate {

namespace {
constexpr double kSpeedOfLight = 299792458.0;
constexpr double kSkinAlbedo = 0.5, kTableAlbedo = 0.4, kFloorAlbedo = 0.3, kMarkerAlbedo = 2.5;
constexpr double kAmplitudeScale = 10000.0;    // output counts per unit of albedo*cos/r^2
constexpr double kRefAmplitude = kSkinAlbedo;  // skin at 1 m, normal incidence
constexpr double kMinAmplitudeFraction = 0.06;
constexpr double kTableHalfWidth = 0.25, kFloorDepth = 0.8, kTorsoHalfLength = 1.0;
constexpr double kTorsoTopBound = 0.27;      // no surface point is higher than this (m)
constexpr double kTorsoLateralBound = 0.32;  // nor further from X = 0 (any offset and yaw)
constexpr double kMarkerRadius = 0.0075;
constexpr double kShapeStep = 0.00025;  // m, body-shape table spacing along Y

// Along the body (yb, head +): a little wider and thicker at the thorax.
double torsoHalfWidth(const SimulatedScene& s, double yb) { return s.half_width_m + 0.012 * std::tanh(yb / 0.15); }
double torsoThickness(const SimulatedScene& s, double yb) { return s.thickness_m + 0.012 * std::tanh(yb / 0.10); }

std::uint64_t mix(std::uint64_t a, std::uint64_t b) {
  std::uint64_t z = a * 0x9E3779B97F4A7C15ull ^ (b + 0x632BE59BD9B4E019ull + (a << 6) + (a >> 2));
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
}  // namespace

bool SimulatedScene::operator==(const SimulatedScene& o) const {
  return half_width_m == o.half_width_m && thickness_m == o.thickness_m && flank_exponent == o.flank_exponent &&
         offset_x_m == o.offset_x_m && yaw_deg == o.yaw_deg && boundary_width_m == o.boundary_width_m &&
         flying_edge_m == o.flying_edge_m && range_error_mm == o.range_error_mm &&
         range_error_period_m == o.range_error_period_m && range_error_phase == o.range_error_phase &&
         dropout_fraction == o.dropout_fraction;
}

SimulatedPatientConfig variedScene(std::uint64_t seed, SimulatedPatientConfig base) {
  std::mt19937_64 rng(mix(seed, 0x5CE4Eull));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto in = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  SimulatedScene& s = base.scene;
  s.half_width_m = in(0.15, 0.20);
  s.thickness_m = in(0.16, 0.22);
  s.flank_exponent = in(0.2, 0.6);
  s.offset_x_m = in(-0.04, 0.04);
  s.yaw_deg = in(-8.0, 8.0);
  s.boundary_width_m = in(0.002, 0.015);
  s.flying_edge_m = 0.015;
  s.range_error_mm = in(1.5, 3.0) * (u(rng) < 0.5 ? -1 : 1);
  s.range_error_period_m = in(1.0, 1.5);
  s.range_error_phase = in(0.0, 2 * M_PI);
  s.dropout_fraction = 0.003;
  base.camera_height_m = in(1.0, 1.3);
  base.tilt_deg = in(-8.0, 8.0);
  base.noise_mm = in(3.0, 4.0);
  base.flying_pixels = true;
  base.breathing.seed = seed;
  return base;
}

SimulatedPatientCamera::SimulatedPatientCamera(SimulatedPatientConfig cfg)
    : cfg_(std::move(cfg)), breathing_(cfg_.breathing) {
  const double hf = cfg_.hfov_deg * M_PI / 180.0, vf = cfg_.vfov_deg * M_PI / 180.0;
  intr_.fx = (cfg_.width / 2.0) / std::tan(hf / 2);
  intr_.fy = (cfg_.height / 2.0) / std::tan(vf / 2);
  intr_.cx = (cfg_.width - 1) / 2.0;
  intr_.cy = (cfg_.height - 1) / 2.0;
  const double t = cfg_.tilt_deg * M_PI / 180.0, H = cfg_.camera_height_m;
  // Columns of R: camera x, y, z axes expressed in the world frame.
  const double xc[3] = {1, 0, 0}, yc[3] = {0, -std::cos(t), -std::sin(t)}, zc[3] = {0, std::sin(t), -std::cos(t)};
  for (int i = 0; i < 3; ++i) {
    R_[i][0] = xc[i];
    R_[i][1] = yc[i];
    R_[i][2] = zc[i];
  }
  C_[0] = 0;
  C_[1] = -H * std::tan(t);
  C_[2] = H;
  const SimulatedScene& sc = cfg_.scene;
  cos_yaw_ = std::cos(sc.yaw_deg * M_PI / 180.0);
  sin_yaw_ = std::sin(sc.yaw_deg * M_PI / 180.0);
  // The boundary where the optical axis meets the torso top (world X = 0, Y = -thickness tan t).
  {
    double xb, yb;
    toBody(0.0, -torsoThickness(sc, 0) * std::tan(t), &xb, &yb);
    y_boundary_ = yb;
  }
  auto toWorld = [&](double xb, double yb) {
    return std::make_pair(sc.offset_x_m + cos_yaw_ * xb - sin_yaw_ * yb, sin_yaw_ * xb + cos_yaw_ * yb);
  };
  if (cfg_.markers) {
    for (double yb : {y_boundary_ + 0.12, y_boundary_ - 0.12})
      for (double xb : {-0.06, 0.0, 0.06}) marker_xy_.push_back(toWorld(xb, yb));
  }
  const size_t rows = static_cast<size_t>(2 * kTorsoHalfLength / kShapeStep) + 2;
  shape_.resize(rows);
  const double bw = std::max(1e-4, sc.boundary_width_m);
  for (size_t j = 0; j < rows; ++j) {
    const double yb = -kTorsoHalfLength + j * kShapeStep;
    shape_[j] =
        ShapeRow{torsoHalfWidth(sc, yb), torsoThickness(sc, yb), 0.5 * (1.0 + std::tanh((yb - y_boundary_) / bw))};
  }
  ray_dirs_.resize(static_cast<size_t>(cfg_.width) * cfg_.height * 3);
  for (int v = 0; v < cfg_.height; ++v)
    for (int u = 0; u < cfg_.width; ++u) {
      double d[3] = {(u - intr_.cx) / intr_.fx, (v - intr_.cy) / intr_.fy, 1.0};
      double n = std::sqrt(d[0] * d[0] + d[1] * d[1] + 1.0);
      size_t i = (static_cast<size_t>(v) * cfg_.width + u) * 3;
      for (int k = 0; k < 3; ++k) ray_dirs_[i + k] = d[k] / n;
    }
}

SimulatedPatientCamera::~SimulatedPatientCamera() { stop(); }

double SimulatedPatientCamera::surfaceZ(double Xw, double Yw, const BreathingSample& b) const {
  if (cfg_.empty_table) return NAN;
  double X, Y;
  toBody(Xw, Yw, &X, &Y);
  if (std::fabs(Y) > kTorsoHalfLength) return NAN;
  // Body shape along the body axis from tables (0.25 mm spacing, linear interpolation): the
  // exact functions (tanh) made rendering 5x slower. Truth and rendering use this function.
  const double fy = (Y + kTorsoHalfLength) / kShapeStep;
  const size_t j = std::min(shape_.size() - 2, static_cast<size_t>(fy));
  const double t = fy - j;
  const ShapeRow& s0 = shape_[j];
  const ShapeRow& s1 = shape_[j + 1];
  const double a = s0.a + t * (s1.a - s0.a);
  const double ax = std::fabs(X);
  if (ax >= a) return NAN;
  const double q = X / a;
  const double p = cfg_.scene.flank_exponent;
  const double c = 1.0 - q * q;
  const double base = (s0.b + t * (s1.b - s0.b)) * (p == 0.5 ? std::sqrt(c) : std::pow(c, p));
  const double ramp = std::min(1.0, (a - ax) / 0.01);
  const double wt = s0.wt + t * (s1.wt - s0.wt);
  const double lift_mm = wt * b.thorax_mm + (1.0 - wt) * b.abdomen_mm;
  return base + ramp * lift_mm * 1e-3;
}

double SimulatedPatientCamera::halfWidthAt(double yb) const { return torsoHalfWidth(cfg_.scene, yb); }

double SimulatedPatientCamera::torsoHeightM(double X, double Y, double t_s) const {
  return surfaceZ(X, Y, breathing_.at(t_s));
}

double SimulatedPatientCamera::markerCoverage(double X, double Y, double footprint_m) const {
  // The fraction of a pixel's footprint (a square of footprint_m in world X, Y around the hit;
  // the incidence's stretching is ignored) on a marker: a real pixel integrates its area, so a
  // sheet's edge pixels come out partly bright. 4 x 4 sub-samples near a marker, else 0 or 1.
  const double reach = footprint_m + std::max(kMarkerRadius, 0.03);
  bool near = false;
  if (!own_markers_off_.load(std::memory_order_relaxed))
    for (auto& m : marker_xy_) near = near || std::hypot(X - m.first, Y - m.second) < reach;
  for (auto& d : cfg_.marker_discs) near = near || std::hypot(X - d.X, Y - d.Y) < footprint_m + d.r;
  if (!near) return 0.0;
  int in = 0;
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b)
      in += onMarker(X + footprint_m * ((a + 0.5) / 4 - 0.5), Y + footprint_m * ((b + 0.5) / 4 - 0.5));
  return in / 16.0;
}

bool SimulatedPatientCamera::onMarker(double X, double Y) const {
  if (!own_markers_off_.load(std::memory_order_relaxed))
    for (auto& m : marker_xy_)
      if ((X - m.first) * (X - m.first) + (Y - m.second) * (Y - m.second) < kMarkerRadius * kMarkerRadius) return true;
  for (auto& d : cfg_.marker_discs)
    if ((X - d.X) * (X - d.X) + (Y - d.Y) * (Y - d.Y) < d.r * d.r) return true;
  return false;
}

SimulatedPatientCamera::Hit SimulatedPatientCamera::castRay(const double d[3], double t_s,
                                                            const BreathingSample& b) const {
  Hit hit;
  if (d[2] >= -1e-6) return hit;  // looking up: nothing
  const double H = C_[2];
  auto X = [&](double s) { return C_[0] + s * d[0]; };
  auto Y = [&](double s) { return C_[1] + s * d[1]; };
  auto g = [&](double s) {
    double z = surfaceZ(X(s), Y(s), b);
    return std::isnan(z) ? 1.0 : (H + s * d[2]) - z;  // > 0: above the surface
  };
  // Torso: march down from the bounding height to the table in 8 mm steps, then bisect.
  const double s_top = (H - kTorsoTopBound) / -d[2], s_table = H / -d[2];
  bool torso_possible = !cfg_.empty_table && std::min(std::fabs(X(s_top)), std::fabs(X(s_table))) < kTorsoLateralBound;
  if (torso_possible) {
    const double ds = 0.008 / -d[2];
    double s_prev = s_top, s = s_top;
    bool found = false;
    while (s < s_table) {
      s = std::min(s + ds, s_table);
      if (g(s) <= 0) {
        found = true;
        break;
      }
      s_prev = s;
    }
    if (found) {
      // Root of g in [s_prev, s]: false position with the Illinois modification, to the
      // precision 22 bisections gave (the bracket / 2^22, a few nm): 4-6 evaluations of g
      // instead of 22 on the smooth skin; the bracket is kept, so a torso edge (where g jumps)
      // still converges, at worst at bisection's pace.
      double lo = s_prev, hi = s, glo = g(lo), ghi = g(hi);
      const double tol = (hi - lo) * 0x1p-22;
      int side = 0;
      double sh = 0.5 * (lo + hi);
      for (int it = 0; it < 40 && hi - lo > tol; ++it) {
        double m = (glo - ghi) != 0 ? lo + glo * (hi - lo) / (glo - ghi) : 0.5 * (lo + hi);
        if (!(m > lo && m < hi) || it % 8 == 7) m = 0.5 * (lo + hi);  // a bisection now and then
        const double gm = g(m);
        sh = m;
        if (gm == 0) break;
        if (gm > 0) {
          lo = m;
          glo = gm;
          if (side == -1) ghi *= 0.5;
          side = -1;
        } else {
          hi = m;
          ghi = gm;
          if (side == 1) glo *= 0.5;
          side = 1;
        }
        if (std::fabs(gm) < 1e-10) break;  // 0.1 nm off the surface
      }
      const double hx = X(sh), hy = Y(sh);
      const double e = 5e-4;
      double zx1 = surfaceZ(hx + e, hy, b), zx0 = surfaceZ(hx - e, hy, b);
      double zy1 = surfaceZ(hx, hy + e, b), zy0 = surfaceZ(hx, hy - e, b);
      double z0 = surfaceZ(hx, hy, b);
      if (std::isnan(z0)) z0 = 0;
      double fx = (std::isnan(zx1) || std::isnan(zx0)) ? (std::isnan(zx1) ? (z0 - zx0) / e : (zx1 - z0) / e)
                                                       : (zx1 - zx0) / (2 * e);
      double fy = (std::isnan(zy1) || std::isnan(zy0)) ? 0.0 : (zy1 - zy0) / (2 * e);
      if (!std::isfinite(fx)) fx = 50;
      double nn = std::sqrt(fx * fx + fy * fy + 1.0);
      double n[3] = {-fx / nn, -fy / nn, 1.0 / nn};
      hit.r = sh;
      hit.cos_inc = std::max(0.0, -(d[0] * n[0] + d[1] * n[1] + d[2] * n[2]));
      hit.albedo = kSkinAlbedo + (kMarkerAlbedo - kSkinAlbedo) * markerCoverage(hx, hy, sh / intr_.fx);
      return hit;
    }
  }
  if (std::fabs(X(s_table)) < kTableHalfWidth) {
    hit.r = s_table;
    hit.cos_inc = -d[2];
    hit.albedo =
        kTableAlbedo + (kMarkerAlbedo - kTableAlbedo) * markerCoverage(X(s_table), Y(s_table), s_table / intr_.fx);
    return hit;
  }
  hit.r = (H + kFloorDepth) / -d[2];
  hit.cos_inc = -d[2];
  hit.albedo = kFloorAlbedo;
  return hit;
}

Frame SimulatedPatientCamera::render(std::int64_t k, bool noise) const {
  const double t_s = k / cfg_.fps;
  const BreathingSample b = breathing_.at(t_s);
  const int W = cfg_.width, Hh = cfg_.height;
  const size_t N = static_cast<size_t>(W) * Hh;
  std::vector<double> range(N), amp(N);
  for (size_t i = 0; i < N; ++i) {
    const double* dc = &ray_dirs_[i * 3];
    double dw[3];
    for (int r = 0; r < 3; ++r) dw[r] = R_[r][0] * dc[0] + R_[r][1] * dc[1] + R_[r][2] * dc[2];
    Hit h = castRay(dw, t_s, b);
    range[i] = h.r;
    amp[i] = std::isfinite(h.r) ? h.albedo * h.cos_inc / (h.r * h.r) : 0.0;
  }
  std::mt19937_64 rng(mix(cfg_.breathing.seed, static_cast<std::uint64_t>(k)));
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const SimulatedScene& sc = cfg_.scene;
  if (cfg_.flying_pixels) {
    // A pixel straddling a depth edge integrates both surfaces: its range is a mixture.
    const double edge = sc.flying_edge_m;
    std::vector<double> r0 = range, a0 = amp;
    for (int v = 0; v + 1 < Hh; ++v)
      for (int u = 0; u + 1 < W; ++u) {
        size_t i = static_cast<size_t>(v) * W + u;
        for (size_t j : {i + 1, i + static_cast<size_t>(W)}) {
          if (std::isfinite(r0[i]) && std::isfinite(r0[j]) && std::fabs(r0[i] - r0[j]) > edge && uni(rng) < 0.5) {
            double a = uni(rng);
            range[i] = a * r0[i] + (1 - a) * r0[j];
            amp[i] = a * a0[i] + (1 - a) * a0[j];
          }
        }
      }
  }
  const double ambiguity = kSpeedOfLight / (2.0 * cfg_.modulation_mhz * 1e6);
  Frame f(W, Hh);
  f.index = k;
  f.timestamp_s = t_s;
  f.intrinsics = intr_;
  f.amplitude_kind = AmplitudeKind::Tof;
  for (size_t i = 0; i < N; ++i) {
    f.amplitude[i] = static_cast<float>(amp[i] * kAmplitudeScale);
    if (!std::isfinite(range[i]) || amp[i] < kMinAmplitudeFraction * kRefAmplitude) {
      if (noise) (void)gauss(rng);
      continue;
    }
    if (noise && sc.dropout_fraction > 0 && uni(rng) < sc.dropout_fraction) continue;
    double sigma = std::min(0.2, cfg_.noise_mm * 1e-3 * kRefAmplitude / amp[i]);
    double r = range[i] + (noise ? sigma * gauss(rng) : 0.0);
    if (noise && sc.range_error_mm != 0)  // a measurement error: not in the exact geometry
      r += 1e-3 * sc.range_error_mm * std::sin(2 * M_PI * range[i] / sc.range_error_period_m + sc.range_error_phase);
    r = std::fmod(r, ambiguity);  // phase wrap past c/2f
    if (r < 0) r += ambiguity;
    const double* dc = &ray_dirs_[i * 3];
    f.points[i] = Point3f{static_cast<float>(r * dc[0]), static_cast<float>(r * dc[1]), static_cast<float>(r * dc[2])};
  }
  return f;
}

std::vector<double> SimulatedPatientCamera::noiseSigmaM(const Frame& f) const {
  std::vector<double> s(f.size(), NAN);
  for (size_t i = 0; i < f.size(); ++i) {
    if (!f.points[i].valid() || f.amplitude[i] <= 0) continue;
    double a = f.amplitude[i] / kAmplitudeScale;
    s[i] = std::min(0.2, cfg_.noise_mm * 1e-3 * kRefAmplitude / a);
  }
  return s;
}

SimTruth SimulatedPatientCamera::truth(std::int64_t k) const {
  SimTruth t;
  t.frame = k;
  t.t_s = k / cfg_.fps;
  BreathingSample b = breathing_.at(t.t_s);
  if (!cfg_.empty_table) {
    t.thorax_mm = b.thorax_mm;
    t.abdomen_mm = b.abdomen_mm;
  }
  int id = 1;
  for (auto& m : marker_xy_) {
    if (own_markers_off_.load(std::memory_order_relaxed)) break;
    double w[3] = {m.first, m.second, surfaceZ(m.first, m.second, b)};
    double q[3] = {w[0] - C_[0], w[1] - C_[1], w[2] - C_[2]};
    SimMarkerTruth mt{id++, 0, 0, 0};
    mt.x = R_[0][0] * q[0] + R_[1][0] * q[1] + R_[2][0] * q[2];
    mt.y = R_[0][1] * q[0] + R_[1][1] * q[1] + R_[2][1] * q[2];
    mt.z = R_[0][2] * q[0] + R_[1][2] * q[1] + R_[2][2] * q[2];
    t.markers.push_back(mt);
  }
  return t;
}

void SimulatedPatientCamera::cameraToWorld(const Point3f& p, double w[3]) const {
  for (int r = 0; r < 3; ++r) w[r] = C_[r] + R_[r][0] * p.x + R_[r][1] * p.y + R_[r][2] * p.z;
}

Eigen::Isometry3d SimulatedPatientCamera::worldFromCamera() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R_[r][c];
    T.translation()(r) = C_[r];
  }
  return T;
}

void SimulatedPatientCamera::tablePlane(double n[3], double* c) const {
  for (int k = 0; k < 3; ++k) n[k] = R_[2][k];
  *c = C_[2];
}

bool SimulatedPatientCamera::doOpen(std::string*) {
  next_index_ = 0;
  started_ = false;
  return true;
}

void SimulatedPatientCamera::setMarkerDiscs(std::vector<SimulatedPatientConfig::MarkerDisc> discs) {
  std::lock_guard<std::mutex> lk(discs_mu_);
  own_markers_off_ = !discs.empty();
  pending_discs_ = std::move(discs);
  discs_pending_ = true;
}

DepthSource::GrabResult SimulatedPatientCamera::doGrab(Frame& out, std::string* error) {
  {
    std::lock_guard<std::mutex> lk(discs_mu_);  // applied between frames: render() sees one set
    if (discs_pending_) cfg_.marker_discs = std::move(pending_discs_), discs_pending_ = false;
  }
  if (cfg_.realtime) {
    if (!started_) {
      t0_ = std::chrono::steady_clock::now();
      started_ = true;
    }
    // After a stall (unplugged, slow consumer) skip to the present: frames are live.
    double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    auto now_index = static_cast<std::int64_t>(std::floor(elapsed * cfg_.fps));
    if (now_index > next_index_ + 1) next_index_ = now_index;
  }
  const std::int64_t k = next_index_;
  const double t_s = k / cfg_.fps;
  if (cfg_.duration_s > 0 && t_s >= cfg_.duration_s) return GrabResult::End;
  if (cfg_.realtime) {
    std::this_thread::sleep_until(
        t0_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(t_s)));
  }
  ++next_index_;
  if (unplugged_) {
    if (error) *error = "simulated camera unplugged";
    return GrabResult::Lost;
  }
  out = render(k, true);
  return GrabResult::Frame;
}

void SimulatedPatientCamera::doClose() {}

}  // namespace tofgate
