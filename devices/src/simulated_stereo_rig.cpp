#include "tofgate/devices/simulated_stereo_rig.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

namespace tofgate {

namespace {
constexpr double kTorsoTopBoundM = 0.30;  // above every torso point (ToF simulator: 0.27 m)
constexpr double kTableHalfWidthM = 0.25, kFloorDepthM = 0.8;
constexpr double kMarchStepZ = 0.003;  // vertical step of the ray march (m)
constexpr double kSkinAlbedo = 0.75, kTableAlbedo = 0.5, kFloorAlbedo = 0.3;
constexpr double kRoomLight = 0.12;  // share of the projector's white level
constexpr double kSlideDark = 0.30;  // dark squares: leakage of the projector
constexpr double kPaperDark = 0.08, kPaperWhite = 0.90, kWall = 0.35;
constexpr int kSuper = 4;  // supersamples per pixel and axis

std::uint64_t mix(std::uint64_t a, std::uint64_t b) {
  std::uint64_t z = a * 0x9E3779B97F4A7C15ull ^ (b + 0x632BE59BD9B4E019ull + (a << 6) + (a >> 2));
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Device axes looking from C at target: z towards the target, y as close to -Y (head up in
// the image) as the view allows, x = y cross z.
Eigen::Matrix3d lookAt(const Eigen::Vector3d& C, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - C).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, -1, 0).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

// Box-filtered square wave s(x) = +1 on [2k, 2k+1), -1 on [2k+1, 2k+2): the mean of s over
// [x - w, x + w], from its antiderivative, the triangle wave T(x) = 1 - |1 - (x mod 2)|.
double boxSquareWave(double x, double w) {
  auto T = [](double t) {
    const double m = t - 2.0 * std::floor(t / 2.0);
    return 1.0 - std::abs(1.0 - m);
  };
  if (w < 1e-9) return std::fmod(std::floor(x), 2.0) == 0.0 ? 1.0 : -1.0;
  return (T(x + w) - T(x - w)) / (2.0 * w);
}

// A checkerboard of dark and light squares, square (0,0) at [0,1)^2 dark, box-filtered over
// [a -+ wa] x [b -+ wb]: exact and symmetric, so edges and corners are not moved by the
// anti-aliasing (plain supersampling moved corners by 0.1 px RMS, a bias of the detector's
// input, not of the detector).
double filteredChecker(double a, double b, double wa, double wb, double dark, double light) {
  return 0.5 * (light + dark) - 0.5 * (light - dark) * boxSquareWave(a, wa) * boxSquareWave(b, wb);
}

// Sample of the scene at one pixel-corner ray: grey = amb + lit * value(a, b).
struct RaySample {
  bool ok = false;
  int kind = 0;
  double a = 0, b = 0, lit = 0, amb = 0;
};
}  // namespace

SimulatedStereoRig::SimulatedStereoRig(SimulatedStereoConfig cfg)
    : cfg_(cfg), body_([&] {
        SimulatedPatientConfig pc;
        pc.breathing.seed = cfg.seed;
        pc.realtime = false;
        return pc;
      }()) {
  if (cfg_.inhale) {
    BreathingModel bm(body_.config().breathing);
    double th = 0, ab = 0;
    bm.patternAmplitudes(0.0, &th, &ab);
    breath_.thorax_mm = th;
    breath_.abdomen_mm = ab;
    breath_.phase = 0.5;
  }
  std::mt19937_64 rng(mix(cfg_.seed, 0x5737));
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double torso_top = body_.torsoHeightM(0.0, 0.0, BreathingSample{});
  const Eigen::Vector3d target(0.01 * u(rng), 0.02 * u(rng), torso_top);
  const Eigen::Vector3d mid = target + Eigen::Vector3d(0.03 * u(rng), 0.03 * u(rng), cfg_.skin_distance_m);
  pose_l_.C = mid - Eigen::Vector3d(cfg_.baseline_m / 2, 0, 0);
  pose_r_.C = mid + Eigen::Vector3d(cfg_.baseline_m / 2, 0, 0);
  pose_l_.R = lookAt(pose_l_.C, target);
  pose_r_.R = lookAt(pose_r_.C, target);
  projector_.C = mid + Eigen::Vector3d(0.02 * u(rng), -0.08, 0.02);
  projector_.R = lookAt(projector_.C, target);
  slide_square_rad_ = cfg_.slide_square_m / (target - projector_.C).norm();

  const double f = (cfg_.width / 2.0) / std::tan(cfg_.hfov_deg * M_PI / 360.0);
  for (auto* c : {&cam_l_, &cam_r_}) {
    c->width = cfg_.width;
    c->height = cfg_.height;
    c->fx = f * (1.0 + 0.004 * u(rng));
    c->fy = c->fx * (1.0 + 0.001 * u(rng));
    c->cx = (cfg_.width - 1) / 2.0 + 6.0 * u(rng);
    c->cy = (cfg_.height - 1) / 2.0 + 6.0 * u(rng);
    c->dist = {-0.08 + 0.01 * u(rng), 0.02, 0, 0, 0, 0, 0, 0};
  }
  for (int k = 0; k < cfg_.calib_poses; ++k) calib_.push_back(calibrationBoardPose(k));
}

stereo::StereoRig SimulatedStereoRig::trueRig() const {
  stereo::StereoRig rig;
  rig.left = cam_l_;
  rig.right = cam_r_;
  rig.R = pose_r_.R.transpose() * pose_l_.R;
  rig.T = 1000.0 * (pose_r_.R.transpose() * (pose_l_.C - pose_r_.C));
  rig.units = "mm";
  rig.square_size = cfg_.calib_square_mm;
  return rig;
}

Eigen::Isometry3d SimulatedStereoRig::tofCameraFromLeft() const {
  const Eigen::Isometry3d W = body_.worldFromCamera();  // ToF camera axes and centre in W
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = W.linear().transpose() * pose_l_.R;
  T.translation() = W.linear().transpose() * (pose_l_.C - W.translation());
  return T;
}

double SimulatedStereoRig::height(double X, double Y) const { return body_.torsoHeightM(X, Y, breath_); }

SimulatedStereoRig::Hit SimulatedStereoRig::castScene(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
  Hit h;
  if (d.z() >= -1e-6) return h;
  auto above = [&](const Eigen::Vector3d& p) {
    const double z = height(p.x(), p.y());
    return !std::isfinite(z) || p.z() > z;
  };
  double t0 = o.z() > kTorsoTopBoundM ? (o.z() - kTorsoTopBoundM) / -d.z() : 0.0;
  const double dt = kMarchStepZ / -d.z();
  const double t_table = o.z() / -d.z();
  for (double t = t0 + dt; t <= t_table + dt; t0 = t, t += dt) {
    const double tt = std::min(t, t_table);
    if (above(o + tt * d)) continue;
    double lo = t0, hi = tt;  // above at lo, below at hi
    for (int i = 0; i < 40; ++i) {
      const double m = 0.5 * (lo + hi);
      (above(o + m * d) ? lo : hi) = m;
    }
    h.W = o + hi * d;
    const double e = 1e-4;
    const double hx = (height(h.W.x() + e, h.W.y()) - height(h.W.x() - e, h.W.y())) / (2 * e);
    const double hy = (height(h.W.x(), h.W.y() + e) - height(h.W.x(), h.W.y() - e)) / (2 * e);
    h.N = std::isfinite(hx) && std::isfinite(hy) ? Eigen::Vector3d(-hx, -hy, 1).normalized() : Eigen::Vector3d(0, 0, 1);
    h.kind = 1;
    h.ok = true;
    return h;
  }
  Eigen::Vector3d p = o + t_table * d;
  if (std::abs(p.x()) < kTableHalfWidthM) {
    h.W = p;
    h.kind = 2;
  } else {
    h.W = o + ((o.z() + kFloorDepthM) / -d.z()) * d;
    h.kind = 3;
  }
  h.N = Eigen::Vector3d(0, 0, 1);
  h.ok = true;
  return h;
}

bool SimulatedStereoRig::litByProjector(const Eigen::Vector3d& W) const {
  const Eigen::Vector3d L = (projector_.C - W).normalized();
  if (L.z() <= 0) return false;
  const double dt = kMarchStepZ / L.z();
  for (double t = 0.002 / L.z();; t += dt) {
    const Eigen::Vector3d p = W + t * L;
    if (p.z() > kTorsoTopBoundM) return true;
    const double z = height(p.x(), p.y());
    if (std::isfinite(z) && p.z() < z - 1e-4) return false;
  }
}

Eigen::Vector2d SimulatedStereoRig::slideCoords(const Eigen::Vector3d& W) const {
  const Eigen::Vector3d p = projector_.R.transpose() * (W - projector_.C);
  const double un = p.x() / p.z(), vn = p.y() / p.z();
  const double a0 = (cfg_.board_cols + 1) / 2.0, b0 = (cfg_.board_rows + 1) / 2.0;
  return {a0 - vn / slide_square_rad_, b0 + un / slide_square_rad_};
}

double SimulatedStereoRig::slideValue(double a, double b, double wa, double wb) const {
  const int na = cfg_.board_cols + 1, nb = cfg_.board_rows + 1;
  if (a - wa >= 0 && b - wb >= 0 && a + wa < na && b + wb < nb) return filteredChecker(a, b, wa, wb, kSlideDark, 1.0);
  // The slide is lit around the board too, past the flanks onto the table: the far flank is
  // in the projector's shadow, the near one at grazing incidence.
  if (a < -2 || b < -3 || a > na + 2 || b > nb + 3) return 0.0;  // outside the slide: no light
  if (a < 0 || b < 0 || a >= na || b >= nb) return 1.0;          // lit surround
  const int i = static_cast<int>(std::floor(a)), j = static_cast<int>(std::floor(b));
  return ((i + j) % 2 == 0) ? kSlideDark : 1.0;
}

template <class Sampler>
stereo::GreyImage SimulatedStereoRig::render(bool right, const Sampler& sample,
                                             const std::vector<Eigen::Vector2d>& corners_px, double noise_px,
                                             std::uint64_t noise_key) const {
  const stereo::CameraModel& cam = camera(right);
  const Pose& ps = pose(right);
  const int W = cam.width, H = cam.height, GW = W + 1, GH = H + 1;
  // Scene samples at the pixel corners (pixel coordinates i - 0.5, j - 0.5).
  std::vector<RaySample> grid(static_cast<size_t>(GW) * GH);
  for (int j = 0; j < GH; ++j)
    for (int i = 0; i < GW; ++i) {
      const Eigen::Vector3d d = ps.R * cam.ray(Eigen::Vector2d(i - 0.5, j - 0.5));
      grid[static_cast<size_t>(j) * GW + i] = sample(ps.C, d);
    }
  // Corner displacement field at the pixel centres (compact bump per corner, exact at it).
  std::mt19937_64 rng(mix(cfg_.seed, noise_key));
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<Eigen::Vector2f> shift(static_cast<size_t>(W) * H, Eigen::Vector2f::Zero());
  const double sigma_axis = noise_px / std::sqrt(2.0);
  double spacing = 1e9;
  for (size_t k = 0; k + 1 < corners_px.size(); ++k)
    spacing = std::min(spacing, (corners_px[k + 1] - corners_px[k]).norm());
  const double radius = std::clamp(0.45 * spacing, 3.0, 25.0);
  for (const auto& c : corners_px) {
    const Eigen::Vector2d off(sigma_axis * n01(rng), sigma_axis * n01(rng));
    if (!c.allFinite()) continue;
    for (int y = std::max(0, int(c.y() - radius)); y <= std::min(H - 1, int(c.y() + radius) + 1); ++y)
      for (int x = std::max(0, int(c.x() - radius)); x <= std::min(W - 1, int(c.x() + radius) + 1); ++x) {
        const double r2 = ((x - c.x()) * (x - c.x()) + (y - c.y()) * (y - c.y())) / (radius * radius);
        if (r2 >= 1) continue;
        const double w = (1 - r2) * (1 - r2);
        shift[static_cast<size_t>(y) * W + x] += (w * off).cast<float>();
      }
  }
  stereo::GreyImage img(W, H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const Eigen::Vector2f sh = shift[static_cast<size_t>(y) * W + x];
      double acc = 0;
      for (int sy = 0; sy < kSuper; ++sy)
        for (int sx = 0; sx < kSuper; ++sx) {
          // Sub-sample position, moved against the local corner displacement.
          const double qx = x - 0.5 + (sx + 0.5) / kSuper - sh.x(), qy = y - 0.5 + (sy + 0.5) / kSuper - sh.y();
          const double gx = std::clamp(qx + 0.5, 0.0, GW - 1.001), gy = std::clamp(qy + 0.5, 0.0, GH - 1.001);
          const int i0 = static_cast<int>(gx), j0 = static_cast<int>(gy);
          const double fx = gx - i0, fy = gy - j0;
          const RaySample& s00 = grid[static_cast<size_t>(j0) * GW + i0];
          const RaySample& s10 = grid[static_cast<size_t>(j0) * GW + i0 + 1];
          const RaySample& s01 = grid[static_cast<size_t>(j0 + 1) * GW + i0];
          const RaySample& s11 = grid[static_cast<size_t>(j0 + 1) * GW + i0 + 1];
          double a, b, lit, amb, wa = 0, wb = 0;
          if (s00.ok && s10.ok && s01.ok && s11.ok && s00.kind == s10.kind && s00.kind == s01.kind &&
              s00.kind == s11.kind) {
            auto bl = [&](double v00, double v10, double v01, double v11) {
              return (1 - fy) * ((1 - fx) * v00 + fx * v10) + fy * ((1 - fx) * v01 + fx * v11);
            };
            a = bl(s00.a, s10.a, s01.a, s11.a);
            b = bl(s00.b, s10.b, s01.b, s11.b);
            lit = bl(s00.lit, s10.lit, s01.lit, s11.lit);
            amb = bl(s00.amb, s10.amb, s01.amb, s11.amb);
            // Footprint of this sub-sample in pattern coordinates (half-widths).
            const double h = 0.5 / kSuper;
            wa =
                h * (std::abs(0.5 * (s10.a - s00.a + s11.a - s01.a)) + std::abs(0.5 * (s01.a - s00.a + s11.a - s10.a)));
            wb =
                h * (std::abs(0.5 * (s10.b - s00.b + s11.b - s01.b)) + std::abs(0.5 * (s01.b - s00.b + s11.b - s10.b)));
          } else {  // a silhouette: the nearest pixel corner
            const RaySample& s = fx < 0.5 ? (fy < 0.5 ? s00 : s01) : (fy < 0.5 ? s10 : s11);
            a = s.a;
            b = s.b;
            lit = s.lit;
            amb = s.amb;
          }
          acc += amb + lit * sample.value(a, b, wa, wb);
        }
      const double v = 255.0 * 1.1 * acc / (kSuper * kSuper) + cfg_.grey_noise * n01(rng);
      img.at(x, y) = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
  return img;
}

namespace {
// Samplers: operator() gives the interpolable sample of a ray, value(a, b, wa, wb) the
// pattern box-filtered over a footprint of half-widths wa, wb.
struct ProjectedSampler {
  std::function<RaySample(const Eigen::Vector3d&, const Eigen::Vector3d&)> cast;
  std::function<double(double, double, double, double)> pattern;
  RaySample operator()(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const { return cast(o, d); }
  double value(double a, double b, double wa, double wb) const { return pattern(a, b, wa, wb); }
};
}  // namespace

stereo::GreyImage SimulatedStereoRig::renderProjected(bool right) const {
  ProjectedSampler s;
  // Light falls with the square of the distance, 1 at the projector's distance to the torso top.
  const double ref = projector_.C.z() - body_.torsoHeightM(0.0, 0.0, BreathingSample{});
  s.cast = [this, ref](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    RaySample r;
    const Hit h = castScene(o, d);
    if (!h.ok) return r;
    r.ok = true;
    r.kind = h.kind;
    const double albedo = h.kind == 1 ? kSkinAlbedo : (h.kind == 2 ? kTableAlbedo : kFloorAlbedo);
    r.amb = albedo * kRoomLight;
    const Eigen::Vector3d L = projector_.C - h.W;
    const double dist = L.norm(), cosi = h.N.dot(L / dist);
    if (cosi > 0 && (h.kind != 1 || litByProjector(h.W))) r.lit = albedo * cosi * (ref * ref) / (dist * dist);
    const Eigen::Vector2d ab = slideCoords(h.W);
    r.a = ab.x();
    r.b = ab.y();
    return r;
  };
  s.pattern = [this](double a, double b, double wa, double wb) { return slideValue(a, b, wa, wb); };
  std::vector<Eigen::Vector2d> px;
  // True image positions of every slide corner that lands on the scene (visible or not).
  const Pose& ps = pose(right);
  for (int r = 0; r < cfg_.board_rows; ++r)
    for (int c = 0; c < cfg_.board_cols; ++c) {
      const Hit h = slideCornerHit(r, c);
      const Eigen::Vector3d pc = ps.R.transpose() * (h.W - ps.C);
      px.push_back(h.ok && pc.z() > 0 ? camera(right).project(pc) : Eigen::Vector2d(NAN, NAN));
    }
  return render(right, s, px, cfg_.noise_px, (cfg_.inhale ? 0x100 : 0x200) + (right ? 1 : 0));
}

SimulatedStereoRig::Hit SimulatedStereoRig::slideCornerHit(int r, int c) const {
  // Inner corner (r, c) sits at slide coordinates (a, b) = (c + 1, r + 1); slideCoords inverted.
  const double a0 = (cfg_.board_cols + 1) / 2.0, b0 = (cfg_.board_rows + 1) / 2.0;
  const double un = (r + 1 - b0) * slide_square_rad_, vn = (a0 - (c + 1)) * slide_square_rad_;
  return castScene(projector_.C, projector_.R * Eigen::Vector3d(un, vn, 1).normalized());
}

Eigen::Vector3d SimulatedStereoRig::boardCorner(const Pose& board, int r, int c) const {
  // Inner corner (r, c) of the printed board: 2 squares (margin + first square) from the paper's corner.
  const double s = cfg_.calib_square_mm * 1e-3;
  return board.C + board.R.col(0) * s * (c + 2) + board.R.col(1) * s * (r + 2);
}

std::vector<Marker> SimulatedStereoRig::projectedCornersTruth() const {
  std::vector<Marker> out;
  for (int r = 0; r < cfg_.board_rows; ++r)
    for (int c = 0; c < cfg_.board_cols; ++c) {
      const Hit h = slideCornerHit(r, c);
      if (!h.ok) continue;
      bool seen = true;
      for (bool right : {false, true}) {
        const Pose& ps = pose(right);
        const Eigen::Vector3d pc = ps.R.transpose() * (h.W - ps.C);
        if (pc.z() <= 0) {
          seen = false;
          break;
        }
        const Eigen::Vector2d px = camera(right).project(pc);
        if (px.x() < 5 || px.y() < 5 || px.x() > cfg_.width - 6 || px.y() > cfg_.height - 6) {
          seen = false;
          break;
        }
        // The camera's own ray must reach this point first (not hidden behind the body).
        const Hit v = castScene(ps.C, (h.W - ps.C).normalized());
        if (!v.ok || (v.W - h.W).norm() > 1e-3) {
          seen = false;
          break;
        }
      }
      if (!seen) continue;
      Marker m;
      m.id = r * cfg_.board_cols + c;
      m.p = pose_l_.R.transpose() * (h.W - pose_l_.C);
      out.push_back(m);
    }
  return out;
}

SimulatedStereoRig::Pose SimulatedStereoRig::calibrationBoardPose(int k) const {
  // A printed board held in front of the rig: centre 0.7-1.3 m along the rig's viewing
  // direction, spread over the field of view, tilted up to 43 deg, turned in its plane up to
  // 25 deg; redrawn until all
  // corners are in both images with a 20 px margin.
  std::mt19937_64 rng(mix(cfg_.seed, 0xCA11B + k));
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector3d mid = 0.5 * (pose_l_.C + pose_r_.C);
  const Eigen::Vector3d view = (pose_l_.R.col(2) + pose_r_.R.col(2)).normalized();
  const double s = cfg_.calib_square_mm * 1e-3;
  Pose best{};
  for (int attempt = 0; attempt < 200; ++attempt) {
    const double dist = 0.7 + 0.3 * (1 + u(rng));
    const double half_w = dist * std::tan(cfg_.hfov_deg * M_PI / 360.0);
    const Eigen::Vector3d centre =
        mid + dist * view + pose_l_.R.col(0) * 0.6 * half_w * u(rng) + pose_l_.R.col(1) * 0.45 * half_w * u(rng);
    // Board axes: start facing the rig (normal towards it), then tilt and turn.
    Eigen::Matrix3d R0 = lookAt(mid, centre);  // columns x, y, z (z from the rig to the board)
    const Eigen::AngleAxisd tilt_x(0.75 * u(rng), R0.col(0)), tilt_y(0.75 * u(rng), R0.col(1));
    const Eigen::AngleAxisd turn(0.44 * u(rng), R0.col(2));
    Pose p;
    p.R = (tilt_x * tilt_y * turn).toRotationMatrix() * R0;
    // Origin at the paper's corner: the board is (cols + 3) x (rows + 3) squares of paper.
    p.C = centre - p.R.col(0) * s * (cfg_.board_cols + 3) / 2.0 - p.R.col(1) * s * (cfg_.board_rows + 3) / 2.0;
    bool inside = true;
    for (int r = 0; r < cfg_.board_rows && inside; ++r)
      for (int c = 0; c < cfg_.board_cols && inside; ++c) {
        const Eigen::Vector3d W = boardCorner(p, r, c);
        for (bool right : {false, true}) {
          const Eigen::Vector3d pc = pose(right).R.transpose() * (W - pose(right).C);
          const Eigen::Vector2d px = camera(right).project(pc);
          if (pc.z() <= 0 || px.x() < 20 || px.y() < 20 || px.x() > cfg_.width - 21 || px.y() > cfg_.height - 21)
            inside = false;
        }
      }
    best = p;
    if (inside) break;
  }
  return best;
}

stereo::GreyImage SimulatedStereoRig::renderCalibration(int k, bool right) const {
  const Pose& bp = calib_.at(static_cast<size_t>(k));
  const double s = cfg_.calib_square_mm * 1e-3;
  const Eigen::Vector3d n = bp.R.col(2);
  ProjectedSampler smp;
  smp.cast = [&](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    RaySample r;
    r.ok = true;
    r.kind = 1;
    const double den = n.dot(d);
    if (std::abs(den) < 1e-9) {
      r.a = r.b = -100;
      return r;
    }
    const double t = n.dot(bp.C - o) / den;
    const Eigen::Vector3d q = o + t * d - bp.C;
    r.a = t > 0 ? q.dot(bp.R.col(0)) / s : -100;
    r.b = t > 0 ? q.dot(bp.R.col(1)) / s : -100;
    r.lit = 0.85 + 0.15 * std::abs(den);  // mild shading with the viewing angle
    return r;
  };
  const int na = cfg_.board_cols + 3, nb = cfg_.board_rows + 3;
  smp.pattern = [na, nb](double a, double b, double wa, double wb) {
    if (a - wa >= 1 && b - wb >= 1 && a + wa < na - 1 && b + wb < nb - 1)
      return filteredChecker(a - 1, b - 1, wa, wb, kPaperDark, kPaperWhite);
    if (a < 0 || b < 0 || a >= na || b >= nb) return kWall;
    if (a < 1 || b < 1 || a >= na - 1 || b >= nb - 1) return kPaperWhite;
    const int i = static_cast<int>(std::floor(a - 1)), j = static_cast<int>(std::floor(b - 1));
    return ((i + j) % 2 == 0) ? kPaperDark : kPaperWhite;
  };
  std::vector<Eigen::Vector2d> px;
  for (int r = 0; r < cfg_.board_rows; ++r)
    for (int c = 0; c < cfg_.board_cols; ++c) {
      const Eigen::Vector3d W = boardCorner(bp, r, c);
      px.push_back(camera(right).project(pose(right).R.transpose() * (W - pose(right).C)));
    }
  return render(right, smp, px, cfg_.calib_noise_px, 0x1000 + 2 * static_cast<std::uint64_t>(k) + (right ? 1 : 0));
}

}  // namespace tofgate
