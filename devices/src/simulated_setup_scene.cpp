#include "tofgate/devices/simulated_setup_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <random>
#include <stdexcept>
#include <thread>

namespace tofgate {

namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;

enum Label : char { kNone = 0, kSkin = 1, kCouch = 2, kFloor = 3, kBoard = 4 };

using Tri = SimulatedSetupScene::Tri;

/// Upper half of an elliptic cylinder along Y from y0 to y1 (room, mm) as triangles.
void ellipticCylinder(double xc, double zb, double a, double b, double y0, double y1, std::vector<Tri>* out) {
  const int n = 96;
  for (int i = 0; i < n; ++i) {
    const double t0 = kPi * i / n, t1 = kPi * (i + 1) / n;
    const Vec3 p0(xc + a * std::cos(t0), 0, zb + b * std::sin(t0)), p1(xc + a * std::cos(t1), 0, zb + b * std::sin(t1));
    const Vec3 A = p0 + Vec3(0, y0, 0), B = p1 + Vec3(0, y0, 0), C = p1 + Vec3(0, y1, 0), D = p0 + Vec3(0, y1, 0);
    out->push_back({A, B, C, kSkin});
    out->push_back({A, C, D, kSkin});
  }
}

/// The body's cross-section at y (vertices within 2 mm): lateral centre and half-width, top.
bool crossSection(const setup::TriangleMesh& m, double y, double* xc, double* a, double* ztop) {
  double x0 = 1e300, x1 = -1e300, z1 = -1e300;
  for (auto& v : m.vertices)
    if (std::fabs(v.y() - y) < 2.0) {
      x0 = std::min(x0, v.x());
      x1 = std::max(x1, v.x());
      z1 = std::max(z1, v.z());
    }
  if (x1 <= x0) return false;
  *xc = 0.5 * (x0 + x1);
  *a = 0.5 * (x1 - x0);
  *ztop = z1;
  return true;
}

}  // namespace

SimulatedSetupScene::SimulatedSetupScene(const setup::TriangleMesh& body, const SetupSceneConfig& cfg) : cfg_(cfg) {
  const int W = cfg.width, H = cfg.height;
  intr_.fx = 0.5 * W / std::tan(0.5 * cfg.hfov_deg * kPi / 180);
  intr_.fy = 0.5 * H / std::tan(0.5 * cfg.vfov_deg * kPi / 180);
  intr_.cx = 0.5 * (W - 1);
  intr_.cy = 0.5 * (H - 1);
  std::mt19937_64 rng(cfg.seed * 7919 + 17);
  std::uniform_real_distribution<double> U(-1, 1);
  if (cfg.camera_given) {
    camera_from_room_ = cfg.camera_from_room_m;
  } else {
    const Vec3 C(100 * U(rng), 100 * U(rng), 1300 + 200 * U(rng));
    const Vec3 target(60 * U(rng), 60 * U(rng), 0);
    const Vec3 z = (target - C).normalized();
    const Vec3 y0(0, -1, 0);  // image down = towards the feet
    const Vec3 y = (y0 - y0.dot(z) * z).normalized();
    const Vec3 x = y.cross(z);
    Eigen::Matrix3d R;
    R.row(0) = x.transpose();
    R.row(1) = y.transpose();
    R.row(2) = z.transpose();
    camera_from_room_ = Eigen::Isometry3d::Identity();
    camera_from_room_.linear() = R;
    camera_from_room_.translation() = -R * (1e-3 * C);
  }
  // The scene in the reference frame, then moved by the truth.
  const SetupBoardConfig& bd = cfg.board;
  const Vec3 b_lo = bd.origin_room_mm - Vec3(bd.square_mm + 20, bd.square_mm + 20, 0);
  Vec3 lo, hi;
  double couch_z = 0;
  if (bd.enabled) {
    couch_z = bd.origin_room_mm.z() - 5.0;  // a 5 mm board on the couch
    lo = b_lo;
  } else {
    body.bounds(&lo, &hi);
    if (!(lo.x() <= hi.x())) throw std::invalid_argument("SimulatedSetupScene: an empty body mesh");
    y_caudal_end_ = lo.y();
    couch_z = lo.z() - 1.0;
    tris_.reserve(body.triangles.size() + 1000);
    for (auto& t : body.triangles)
      tris_.push_back({body.vertices[t[0]], body.vertices[t[1]], body.vertices[t[2]], kSkin});
    double xc, a, zt;
    if (crossSection(body, lo.y() + 5, &xc, &a, &zt))
      ellipticCylinder(xc, couch_z, a, zt - couch_z, lo.y() - 300, lo.y() + 2, &tris_);
    if (crossSection(body, hi.y() - 5, &xc, &a, &zt))
      ellipticCylinder(xc, couch_z, a, zt - couch_z, hi.y() - 2, hi.y() + 150, &tris_);
  }
  couch_z_ = couch_z;
  if (cfg.hand && !bd.enabled) {  // the operator's forearm: a box in the room frame, placed per seed
    const double hx = 80 * U(rng), hy = 0.5 * (lo.y() + hi.y()) + 60 * U(rng), hz = hi.z() + 70;
    hand_lo_ = Vec3(hx - 45, hy - 110, hz);
    hand_hi_ = Vec3(hx + 45, hy + 110, hz + 45);
  }
  raster_ = rasterise(cfg.patient_from_reference);
  raster_pose_ = cfg.patient_from_reference;
}

Eigen::Isometry3d SimulatedSetupScene::truthAt(double t_s) const {
  return cfg_.motion ? cfg_.motion(t_s) * cfg_.patient_from_reference : cfg_.patient_from_reference;
}

std::shared_ptr<const SimulatedSetupScene::Raster> SimulatedSetupScene::rasterise(const Eigen::Isometry3d& T) const {
  const int W = cfg_.width, H = cfg_.height;
  const SetupBoardConfig& bd = cfg_.board;
  const double margin = 20;
  const Vec3 b_lo = bd.origin_room_mm - Vec3(bd.square_mm + margin, bd.square_mm + margin, 0);
  const Vec3 b_hi = bd.origin_room_mm + Vec3(bd.cols * bd.square_mm + margin, bd.rows * bd.square_mm + margin, 0);
  const double couch_z = couch_z_;
  std::vector<Tri> tris;  // in the room: the couch, the floor, the board, the hand (after the body)
  auto R = std::make_shared<Raster>();
  const Vec3 shift = T.translation();
  auto quad = [&](double x0, double x1, double y0, double y1, double z, Label l) {
    const Vec3 A(x0, y0, z), B(x1, y0, z), C(x1, y1, z), D(x0, y1, z);
    tris.push_back({A + shift, B + shift, C + shift, l});
    tris.push_back({A + shift, C + shift, D + shift, l});
  };
  if (bd.enabled) quad(b_lo.x(), b_hi.x(), b_lo.y(), b_hi.y(), bd.origin_room_mm.z(), kBoard);
  if (cfg_.hand && !bd.enabled) {  // the operator's forearm: a box in the room frame
    const Vec3 c0 = hand_lo_, c1 = hand_hi_;
    Vec3 v[8];
    for (int k = 0; k < 8; ++k) v[k] = Vec3(k & 1 ? c1.x() : c0.x(), k & 2 ? c1.y() : c0.y(), k & 4 ? c1.z() : c0.z());
    const int f[6][4] = {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}};
    for (auto& q : f) {
      tris.push_back({v[q[0]], v[q[1]], v[q[2]], kCouch});
      tris.push_back({v[q[0]], v[q[2]], v[q[3]], kCouch});
    }
  }
  quad(-265, 265, -2000, 2000, couch_z, kCouch);
  quad(-3000, 3000, -3000, 3000, -1100, kFloor);

  // Rasterise: the nearest triangle per pixel centre, depth exact on its plane.
  const size_t N = static_cast<size_t>(W) * H;
  R->z_mm.assign(N, std::numeric_limits<double>::infinity());
  R->normal_cam.assign(N, Vec3::Zero());
  R->ref_point.assign(N, Vec3::Zero());
  R->skin.assign(N, 0);
  std::vector<char> label(N, kNone);
  Eigen::Isometry3d cam_mm = camera_from_room_;
  cam_mm.translation() *= 1e3;
  // The body moved by T, then the room's triangles, each at its place in the camera.
  const size_t n_body = tris_.size();
  for (size_t ti = 0; ti < n_body + tris.size(); ++ti) {
    const bool body_tri = ti < n_body;
    const Tri& t = body_tri ? tris_[ti] : tris[ti - n_body];
    const Vec3 A = body_tri ? Vec3(cam_mm * (T * t.a)) : Vec3(cam_mm * t.a);
    const Vec3 B = body_tri ? Vec3(cam_mm * (T * t.b)) : Vec3(cam_mm * t.b);
    const Vec3 C = body_tri ? Vec3(cam_mm * (T * t.c)) : Vec3(cam_mm * t.c);
    if (A.z() < 50 || B.z() < 50 || C.z() < 50) continue;
    auto proj = [&](const Vec3& p) {
      return Eigen::Vector2d(intr_.fx * p.x() / p.z() + intr_.cx, intr_.fy * p.y() / p.z() + intr_.cy);
    };
    const Eigen::Vector2d a2 = proj(A), b2 = proj(B), c2 = proj(C);
    const int u0 = std::max(0, static_cast<int>(std::ceil(std::min({a2.x(), b2.x(), c2.x()}))));
    const int u1 = std::min(W - 1, static_cast<int>(std::floor(std::max({a2.x(), b2.x(), c2.x()}))));
    const int v0 = std::max(0, static_cast<int>(std::ceil(std::min({a2.y(), b2.y(), c2.y()}))));
    const int v1 = std::min(H - 1, static_cast<int>(std::floor(std::max({a2.y(), b2.y(), c2.y()}))));
    if (u0 > u1 || v0 > v1) continue;
    auto edge = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, double x, double y) {
      return (q.x() - p.x()) * (y - p.y()) - (q.y() - p.y()) * (x - p.x());
    };
    const double area = edge(a2, b2, c2.x(), c2.y());
    if (std::fabs(area) < 1e-12) continue;
    Vec3 n = (B - A).cross(C - A);
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) {
        const double w0 = edge(b2, c2, u, v) / area, w1 = edge(c2, a2, u, v) / area, w2 = edge(a2, b2, u, v) / area;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const Vec3 r((u - intr_.cx) / intr_.fx, (v - intr_.cy) / intr_.fy, 1.0);
        const double den = n.dot(r);
        if (std::fabs(den) < 1e-12) continue;
        const double z = n.dot(A) / den;
        const size_t i = static_cast<size_t>(v) * W + u;
        if (!(z > 0) || z >= R->z_mm[i]) continue;
        R->z_mm[i] = z;
        R->normal_cam[i] = (den > 0 ? -n : n).normalized();
        label[i] = t.label;
      }
  }
  const Eigen::Isometry3d room_from_cam = cam_mm.inverse();
  const Eigen::Isometry3d ref_from_room = T.inverse();
  for (size_t i = 0; i < N; ++i) {
    if (label[i] == kNone) continue;
    const int u = static_cast<int>(i % W), v = static_cast<int>(i / W);
    const Vec3 p = R->z_mm[i] * Vec3((u - intr_.cx) / intr_.fx, (v - intr_.cy) / intr_.fy, 1.0);
    R->ref_point[i] = ref_from_room * (room_from_cam * p);
    R->skin[i] = label[i] == kSkin;
  }
  // Reflectance: skin 0.5, couch and floor 0.3, the board's squares integrated over the pixel.
  R->reflectance.assign(N, 0.3);
  for (size_t i = 0; i < N; ++i) {
    if (label[i] == kSkin) R->reflectance[i] = 0.5;
    if (label[i] != kBoard) continue;
    const int u = static_cast<int>(i % W), v = static_cast<int>(i / W);
    double sum = 0;
    for (int sv = 0; sv < 4; ++sv)
      for (int su = 0; su < 4; ++su) {
        const Vec3 dir_cam((u - 0.375 + 0.25 * su - intr_.cx) / intr_.fx, (v - 0.375 + 0.25 * sv - intr_.cy) / intr_.fy,
                           1);
        const Vec3 o = room_from_cam.translation(), d = room_from_cam.linear() * dir_cam;
        if (std::fabs(d.z()) < 1e-12) continue;
        const Vec3 q = o + d * ((bd.origin_room_mm.z() - o.z()) / d.z());
        const double bx = (q.x() - bd.origin_room_mm.x()) / bd.square_mm;
        const double by = (q.y() - bd.origin_room_mm.y()) / bd.square_mm;
        bool white = true;  // the margin
        if (bx >= -1 && bx < bd.cols && by >= -1 && by < bd.rows) {
          const long ix = static_cast<long>(std::floor(bx)) + 1, iy = static_cast<long>(std::floor(by)) + 1;
          white = (ix + iy) % 2 != 0;  // square (0, 0) - outside the first corner - black
        }
        sum += white ? 0.9 : 0.08;
      }
    R->reflectance[i] = sum / 16;
  }
  return R;
}

Frame SimulatedSetupScene::render(std::int64_t k) const {
  const int W = cfg_.width, H = cfg_.height;
  Frame f(W, H);
  f.index = k;
  f.timestamp_s = k / cfg_.fps;
  f.intrinsics = intr_;
  f.amplitude_kind = AmplitudeKind::Tof;
  std::mt19937_64 rng(cfg_.seed * 1000003ULL + static_cast<std::uint64_t>(k) * 7919ULL + 1);
  std::normal_distribution<double> G(0, 1);
  std::uniform_real_distribution<double> U(0, 1);
  const double s = !cfg_.breathing        ? 0.0
                   : cfg_.breathing_level ? cfg_.breathing_level(f.timestamp_s)
                                          : std::pow(std::sin(kPi * f.timestamp_s / cfg_.period_s), 2);
  const double offset = cfg_.surface_offset_mm ? cfg_.surface_offset_mm(f.timestamp_s) : 0.0;
  const Eigen::Isometry3d pose = truthAt(f.timestamp_s);
  std::shared_ptr<const Raster> raster;
  {
    std::lock_guard<std::mutex> lk(raster_mu_);
    if (!pose.isApprox(raster_pose_, 1e-12)) {
      raster_ = rasterise(pose);
      raster_pose_ = pose;
    }
    raster = raster_;
  }
  const Raster& ras = *raster;
  Eigen::Isometry3d cam_mm = camera_from_room_;
  cam_mm.translation() *= 1e3;
  // The patient's anterior axis in the camera frame.
  const Vec3 anterior_cam = cam_mm.linear() * (pose.linear() * Vec3::UnitZ());
  std::vector<double> range(static_cast<size_t>(W) * H, NAN);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const size_t i = static_cast<size_t>(v) * W + u;
      if (!std::isfinite(ras.z_mm[i])) continue;
      const Vec3 r((u - intr_.cx) / intr_.fx, (v - intr_.cy) / intr_.fy, 1.0);
      double z = ras.z_mm[i];
      if (ras.skin[i] && (s != 0 || offset != 0)) {
        const double y = ras.ref_point[i].y();
        // chest_mm over the CT, abdomen_mm 40 mm beyond its caudal end, linear between.
        const double q = std::clamp((y_caudal_end_ + 40 - y) / 80.0, 0.0, 1.0);
        const double amp = (1 - q) * cfg_.chest_mm + q * cfg_.abdomen_mm;
        const Vec3& n = ras.normal_cam[i];
        const double up = std::max(0.0, n.dot(cam_mm.linear() * Vec3::UnitZ()));  // anterior-facing
        const Vec3 d = (amp * s * up + offset) * anterior_cam;
        const Vec3 p = z * r + d;
        z = n.dot(p) / n.dot(r);
      }
      range[i] = z * r.norm() + cfg_.noise_mm * G(rng);
    }
  // Flying pixels: on a step > 50 mm, a mix of the two ranges.
  std::vector<double> out = range;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const size_t i = static_cast<size_t>(v) * W + u;
      if (!std::isfinite(range[i])) continue;
      const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
      for (int kk = 0; kk < 4; ++kk) {
        const int uu = u + du[kk], vv = v + dv[kk];
        if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
        const double rn = range[static_cast<size_t>(vv) * W + uu];
        if (std::isfinite(rn) && std::fabs(rn - range[i]) > 50 && U(rng) < cfg_.flying_fraction) {
          const double al = 0.2 + 0.6 * U(rng);
          out[i] = (1 - al) * range[i] + al * rn;
          break;
        }
      }
      if (U(rng) < cfg_.dropout_fraction) out[i] = NAN;
    }
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const size_t i = static_cast<size_t>(v) * W + u;
      if (!std::isfinite(out[i])) continue;
      const Vec3 r((u - intr_.cx) / intr_.fx, (v - intr_.cy) / intr_.fy, 1.0);
      const Vec3 p = (out[i] / r.norm()) * r * 1e-3;
      f.points[i] = Point3f{static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())};
      const double cosi = std::fabs(ras.normal_cam[i].dot(r.normalized()));
      f.amplitude[i] = static_cast<float>(ras.reflectance[i] * cosi * 1e6 / (out[i] * out[i]) * 1e3);
    }
  return f;
}

}  // namespace tofgate

namespace tofgate {

DepthSource::GrabResult SimulatedSetupCamera::doGrab(Frame& out, std::string*) {
  if (k_ == 0) t0_ = std::chrono::steady_clock::now();
  else std::this_thread::sleep_until(t0_ + std::chrono::duration<double>(k_ / scene_.config().fps));
  out = scene_.render(k_);
  out.capture_steady_s = NAN;
  ++k_;
  return GrabResult::Frame;
}

setup::Pose6 SetupMotion::at(double t_s) const {
  const double f = drift_s > 0 ? std::clamp(t_s / drift_s, 0.0, 1.0) : 1.0;
  double g = 0;
  if (step_at_s >= 0 && t_s > step_at_s)
    g = step_s > 0 && t_s < step_at_s + step_s ? 0.5 - 0.5 * std::cos(kPi * (t_s - step_at_s) / step_s) : 1.0;
  setup::Pose6 p;
  p.lat_mm = f * drift.lat_mm + g * step.lat_mm;
  p.long_mm = f * drift.long_mm + g * step.long_mm;
  p.vert_mm = f * drift.vert_mm + g * step.vert_mm;
  p.pitch_deg = f * drift.pitch_deg + g * step.pitch_deg;
  p.roll_deg = f * drift.roll_deg + g * step.roll_deg;
  p.yaw_deg = f * drift.yaw_deg + g * step.yaw_deg;
  return p;
}

}  // namespace tofgate
