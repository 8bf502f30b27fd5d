#include "tofgate/devices/simulated_pair.h"

#include <cmath>
#include <random>

#include "tofgate/devices/simulated_patient_camera.h"

namespace tofgate {

namespace {
using Vec3 = Eigen::Vector3d;

struct Deformer {
  const SimulatedPatientCamera& cam;
  PairDeformation d;
  bool plain;
  double scale;
  double y_abdomen;   // body coordinate of the abdomen's centre
  double y_boundary;  // of the thorax/abdomen boundary
  double si_phase;

  // Inhale displacement (world frame, metres) of the exhale surface point w (world).
  Vec3 at(const Vec3& w) const {
    double xb, yb;
    cam.worldToBody(w.x(), w.y(), &xb, &yb);
    const double gx = std::exp(-0.5 * std::pow(xb / 0.11, 2));
    const double gy = std::exp(-0.5 * std::pow((yb - y_abdomen) / 0.13, 2));
    if (plain) {  // issue 5: 15 mm bulge, 4 mm SI and 2.5 mm lateral at the abdomen
      const Vec3 v(0.0025 * scale * std::tanh(xb / 0.08) * gy, 0.004 * scale * gy, 0.015 * scale * gx * gy);
      double X, Y;
      cam.bodyToWorldVector(v.x(), v.y(), &X, &Y);
      return {X, Y, v.z()};
    }
    const double bulge = 1e-3 * d.bulge_mm * gx * gy;
    const double profile = 0.5 * (1.0 - std::tanh((yb - y_boundary) / 0.05));  // 1 abdomen, 0 thorax
    const double si = 1e-3 * d.si_mm * profile * (1.0 + 0.25 * std::sin(2 * M_PI * (yb - y_abdomen) / 0.3 + si_phase));
    const double lat = 0.01 * d.lateral_percent * xb * gy;
    double X, Y;
    cam.bodyToWorldVector(lat, si, &X, &Y);
    return {X, Y, bulge};
  }
};
}  // namespace

SimulatedPair simulatePair(const PairConfig& pc) {
  SimulatedPatientConfig base;
  base.realtime = false;
  base.breathing.breathing = false;  // the deformation below is the breathing
  SimulatedPatientConfig cfg = pc.plain ? base : variedScene(pc.seed, base);
  cfg.breathing.seed = pc.seed;
  cfg.noise_mm = pc.noise_mm;

  const SimulatedPatientCamera cam(cfg);
  std::mt19937_64 rng(pc.seed * 0x9E3779B97F4A7C15ull + 4242);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  auto in = [&](double lo, double hi) { return lo + (hi - lo) * u01(rng); };
  SimulatedPair out;
  PairDeformation& d = out.deformation;
  if (pc.plain) {
    d = PairDeformation{15.0 * pc.scale, 4.0 * pc.scale, 0.0, 1.0, 1.0};
  } else {
    d.bulge_mm = in(14.0, 20.0) * pc.scale;
    d.si_mm = in(4.0, 10.0) * pc.scale;
    d.lateral_percent = in(2.0, 4.0) * pc.scale;
    d.flank_keep_left = in(0.85, 0.95);
    d.flank_keep_right = in(0.85, 0.95);
  }
  const Deformer def{cam, d, pc.plain, pc.scale, cam.boundaryBodyY() - 0.17, cam.boundaryBodyY(), in(0.0, 2 * M_PI)};

  const Frame measured = cam.render(0, pc.noise_mm > 0), exact = cam.render(0, false);
  const CameraIntrinsics K = cam.intrinsics();
  // Camera <-> world: world = R camera + C.
  const Eigen::Isometry3d Tw = cam.worldFromCamera();
  const Eigen::Matrix3d R = Tw.linear();
  const Vec3 C = Tw.translation();
  auto toWorld = [&](const Point3f& p) { return Vec3(R * Vec3(p.x, p.y, p.z) + C); };
  out.source = Frame(measured.width, measured.height);
  out.source_truth = Frame(measured.width, measured.height);
  out.source.intrinsics = out.source_truth.intrinsics = K;
  std::vector<Vec3> target_true;  // camera frame, m
  for (size_t i = 0; i < measured.size(); ++i) {
    const Point3f& m = measured.points[i];
    const Point3f& e = exact.points[i];
    if (!m.valid() || !e.valid()) continue;
    const Vec3 we = toWorld(e);
    if (we.z() < 0.03) continue;  // table, floor: patient points only
    const Vec3 dw = def.at(we);
    const Vec3 dc = R.transpose() * dw;  // the displacement in the camera frame
    out.max_displacement_mm = std::max(out.max_displacement_mm, 1e3 * dw.norm());
    out.source.points[i] = m;
    out.source.amplitude[i] = measured.amplitude[i];
    out.source_truth.points[i] =
        Point3f{static_cast<float>(m.x + dc.x()), static_cast<float>(m.y + dc.y()), static_cast<float>(m.z + dc.z())};
    // The flanks the inhale view loses (beyond flank_keep of the half-width at that level).
    const Vec3 wt = we + dw;
    double xb, yb;
    cam.worldToBody(wt.x(), wt.y(), &xb, &yb);
    const double keep = xb < 0 ? d.flank_keep_left : d.flank_keep_right;
    if (std::fabs(xb) > keep * cam.halfWidthAt(yb)) continue;
    target_true.push_back(Vec3(e.x, e.y, e.z) + dc);
  }
  out.source_points = out.source.validCount();
  // Target: the deformed surface seen by the same camera (its own pixels: nearest point per
  // pixel), fresh noise along the ray, the scene's range error and dropouts.
  Frame& target = out.target;
  target = Frame(measured.width, measured.height);
  target.intrinsics = K;
  std::vector<double> depth(target.size(), INFINITY);
  std::normal_distribution<double> nd(0, 1);
  const SimulatedScene& sc = cfg.scene;
  for (auto& p : target_true) {
    const int u = static_cast<int>(std::lround(K.fx * p.x() / p.z() + K.cx));
    const int v = static_cast<int>(std::lround(K.fy * p.y() / p.z() + K.cy));
    if (u < 0 || v < 0 || u >= target.width || v >= target.height) continue;
    const size_t i = static_cast<size_t>(v) * target.width + u;
    if (p.z() >= depth[i]) continue;
    depth[i] = p.z();
    const double r = p.norm();
    double dr = 1e-3 * pc.noise_mm * r * r * nd(rng);  // ~noise at 1 m, grows as r^2
    if (sc.range_error_mm != 0)
      dr += 1e-3 * sc.range_error_mm * std::sin(2 * M_PI * r / sc.range_error_period_m + sc.range_error_phase);
    const Vec3 q = p + dr * p.normalized();
    target.points[i] = Point3f{static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z())};
    target.amplitude[i] = 1000.0f;
  }
  if (sc.dropout_fraction > 0)
    for (auto& q : target.points)
      if (q.valid() && u01(rng) < sc.dropout_fraction) q = Point3f{};
  // Markers: a 3 x 3 grid over the abdomen (15 mm retro-reflective spheres, tracked at 0.3 mm),
  // on the exhale skin (the exact surface) and carried by the truth.
  std::normal_distribution<double> mn(0, 0.0003);
  int id = 1;
  for (double yb : {def.y_abdomen - 0.08, def.y_abdomen, def.y_abdomen + 0.08})
    for (double xb : {-0.07, 0.0, 0.07}) {
      double X, Y;
      cam.bodyToWorldVector(xb, yb, &X, &Y);
      X += cfg.scene.offset_x_m;
      double best = INFINITY;
      size_t bi = 0;
      for (size_t i = 0; i < exact.size(); ++i) {
        if (!out.source.points[i].valid()) continue;
        const Vec3 w = toWorld(exact.points[i]);
        const double dd = std::hypot(w.x() - X, w.y() - Y);
        if (dd < best) {
          best = dd;
          bi = i;
        }
      }
      const Point3f& e = exact.points[bi];
      const Vec3 p(e.x, e.y, e.z);
      const Vec3 dc = R.transpose() * def.at(toWorld(e));
      out.markers_source.push_back(Marker{id, p + Vec3(mn(rng), mn(rng), mn(rng))});
      out.markers_target.push_back(Marker{id, p + dc + Vec3(mn(rng), mn(rng), mn(rng))});
      ++id;
    }
  return out;
}

}  // namespace tofgate
