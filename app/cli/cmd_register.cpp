// simulate-pair: an exhale/inhale surface pair with known deformation (ground truth).
// register: Amberg NICP with the seed paper 001's correspondence strategies (core/registration).
#include <cmath>
#include <cstdio>
#include <random>

#include "cli_args.h"
#include "commands.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/pcd_io.h"
#include "tofgate/registration/nicp.h"

namespace tofgate::cli {

namespace {
using Vec3 = Eigen::Vector3d;

// True inhale displacement (world frame: X lateral, Y towards the head, Z anterior; metres)
// of the exhale surface point w: an anterior abdominal bulge, superior-inferior and lateral
// skin motion. far: about twice as large (like the paper's M1 pair).
Vec3 displacement(const Vec3& w, double y_abdomen, bool far) {
  const double s = far ? 2.0 : 1.0;
  const double gx = std::exp(-0.5 * std::pow(w.x() / 0.11, 2)), gy = std::exp(-0.5 * std::pow((w.y() - y_abdomen) / 0.13, 2));
  const double bulge = 0.015 * s * gx * gy;                       // up to 15 mm (30 mm far)
  const double si = 0.004 * s * gy;                               // 4 mm towards the head
  const double lat = 0.0025 * s * std::tanh(w.x() / 0.08) * gy;  // 2.5 mm outwards
  return {lat, si, bulge};
}

std::string writeCsvOrThrow(const std::string& path, const std::string& text) {
  std::string err;
  if (!writeFileAtomic(path, text, &err)) throw std::runtime_error(path + ": " + err);
  return path;
}
}  // namespace

int cmdSimulatePair(int argc, char** argv) {
  Args a(argc, argv, 2, {"seed", "noise-mm"}, {"far"});
  if (a.positional().size() != 1) throw UsageError("simulate-pair needs exactly one OUT directory");
  const std::string out = a.positional()[0];
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  cfg.breathing.seed = static_cast<std::uint64_t>(a.getInt("seed", 1));
  cfg.breathing.breathing = false;  // the deformation below is the breathing
  cfg.noise_mm = a.getDouble("noise-mm", 3.0);
  if (cfg.noise_mm < 0 || cfg.noise_mm > 50) throw UsageError("--noise-mm must be 0..50");
  const bool far = a.has("far");
  SimulatedPatientCamera cam(cfg);
  std::string err;
  if (!makeDirectories(out, &err)) throw std::runtime_error(out + ": " + err);
  const Frame measured = cam.render(0, true), exact = cam.render(0, false);
  const CameraIntrinsics K = cam.intrinsics();
  // Camera <-> world (affine): columns of R from the images of the unit vectors.
  double o[3], ex[3], ey[3], ez[3];
  cam.cameraToWorld(Point3f{0, 0, 0}, o);
  cam.cameraToWorld(Point3f{1, 0, 0}, ex);
  cam.cameraToWorld(Point3f{0, 1, 0}, ey);
  cam.cameraToWorld(Point3f{0, 0, 1}, ez);
  Eigen::Matrix3d R;
  R << ex[0] - o[0], ey[0] - o[0], ez[0] - o[0], ex[1] - o[1], ey[1] - o[1], ez[1] - o[1], ex[2] - o[2], ey[2] - o[2],
      ez[2] - o[2];
  const Vec3 C(o[0], o[1], o[2]);
  auto toWorld = [&](const Point3f& p) { return Vec3(R * Vec3(p.x, p.y, p.z) + C); };
  const double y_abdomen = -0.17;  // world Y of the abdomen's centre (the thorax is Y > 0)
  Frame source(measured.width, measured.height), truth(measured.width, measured.height);
  source.intrinsics = truth.intrinsics = K;
  std::vector<Vec3> target_true;  // camera frame, m
  size_t patient = 0;
  double max_disp = 0;
  for (size_t i = 0; i < measured.size(); ++i) {
    const Point3f& m = measured.points[i];
    const Point3f& e = exact.points[i];
    if (!m.valid() || !e.valid()) continue;
    const Vec3 we = toWorld(e);
    if (we.z() < 0.03) continue;  // table, floor: patient points only
    const Vec3 d = displacement(we, y_abdomen, far);
    const Vec3 dc = R.transpose() * d;  // the displacement in the camera frame
    max_disp = std::max(max_disp, d.norm());
    source.points[i] = m;
    source.amplitude[i] = measured.amplitude[i];
    truth.points[i] = Point3f{static_cast<float>(m.x + dc.x()), static_cast<float>(m.y + dc.y()), static_cast<float>(m.z + dc.z())};
    target_true.push_back(Vec3(e.x, e.y, e.z) + dc);
    ++patient;
  }
  // Target: the deformed surface seen by the same camera (its own pixels: nearest point per
  // pixel), with fresh noise along the ray of the same size as the source's.
  Frame target(measured.width, measured.height);
  target.intrinsics = K;
  std::vector<double> depth(target.size(), INFINITY);
  std::mt19937 rng(static_cast<unsigned>(cfg.breathing.seed * 7919 + 17));
  std::normal_distribution<double> nd(0, 1);
  for (auto& p : target_true) {
    const int u = static_cast<int>(std::lround(K.fx * p.x() / p.z() + K.cx));
    const int v = static_cast<int>(std::lround(K.fy * p.y() / p.z() + K.cy));
    if (u < 0 || v < 0 || u >= target.width || v >= target.height) continue;
    const size_t i = static_cast<size_t>(v) * target.width + u;
    if (p.z() >= depth[i]) continue;
    depth[i] = p.z();
    const double sigma_m = 1e-3 * cfg.noise_mm * p.squaredNorm();  // ~noise at 1 m, grows as r^2
    const Vec3 q = p + nd(rng) * sigma_m * p.normalized();
    target.points[i] = Point3f{static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z())};
    target.amplitude[i] = 1000.0f;
  }
  // Markers: a 3 x 3 grid over the abdomen (15 mm retro-reflective spheres, tracked at 0.3 mm).
  std::vector<Marker> ms, mt;
  std::normal_distribution<double> mn(0, 0.0003);
  int id = 1;
  for (double Y : {y_abdomen - 0.08, y_abdomen, y_abdomen + 0.08})
    for (double X : {-0.07, 0.0, 0.07}) {
      double best = INFINITY;
      size_t bi = 0;
      for (size_t i = 0; i < exact.size(); ++i) {
        if (!source.points[i].valid()) continue;
        const Vec3 w = toWorld(exact.points[i]);
        const double d = std::hypot(w.x() - X, w.y() - Y);
        if (d < best) { best = d; bi = i; }
      }
      const Point3f& e = exact.points[bi];
      const Vec3 p(e.x, e.y, e.z);
      const Vec3 dc = R.transpose() * displacement(toWorld(e), y_abdomen, far);
      ms.push_back(Marker{id, p + Vec3(mn(rng), mn(rng), mn(rng))});
      mt.push_back(Marker{id, p + dc + Vec3(mn(rng), mn(rng), mn(rng))});
      ++id;
    }
  writePcd(out + "/source.pcd", source, PcdEncoding::Binary);
  writePcd(out + "/target.pcd", target, PcdEncoding::Binary);
  writePcd(out + "/source_truth.pcd", truth, PcdEncoding::Binary);
  writeCsvOrThrow(out + "/markers_source.csv", markersCsv(ms));
  writeCsvOrThrow(out + "/markers_target.csv", markersCsv(mt));
  Json j = Json::object();
  j.set("command", "simulate-pair");
  j.set("out", out);
  j.set("width", source.width);
  j.set("height", source.height);
  j.set("source_points", static_cast<unsigned long>(patient));
  j.set("target_points", static_cast<unsigned long>(target.validCount()));
  j.set("max_displacement_mm", 1e3 * max_disp);
  j.set("noise_mm", cfg.noise_mm);
  j.set("far", far);
  j.set("markers", static_cast<unsigned long>(ms.size()));
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

int cmdRegister(int argc, char** argv) {
  Args a(argc, argv, 2,
         {"out", "source-markers", "target-markers", "correspondence", "radius-percent", "knn-percent", "report",
          "truth", "beta", "stiffness", "max-inner", "solver"},
         {"baseline-solver", "coarse-to-fine"});
  if (a.positional().size() != 2) throw UsageError("register needs SOURCE.pcd and TARGET.pcd");
  if (!a.has("out")) throw UsageError("register needs --out REGISTERED.pcd");
  NicpParams p;
  if (a.has("correspondence") && !parseCorrespondence(a.get("correspondence"), &p.correspondence))
    throw UsageError("--correspondence must be euclidean, normal-shooting, static-markers or dynamic-markers");
  if (a.has("radius-percent") && a.has("knn-percent")) throw UsageError("give --radius-percent or --knn-percent, not both");
  p.marker_radius_percent = a.getDouble("radius-percent", 0);
  p.marker_knn_percent = a.getDouble("knn-percent", 0);
  if (p.marker_radius_percent < 0 || p.marker_radius_percent > 100 || p.marker_knn_percent < 0 || p.marker_knn_percent > 100)
    throw UsageError("--radius-percent / --knn-percent must be 0..100");
  p.fixed_pattern = !a.has("baseline-solver");
  p.coarse_to_fine = a.has("coarse-to-fine");
  if (a.has("stiffness")) {
    p.stiffness.clear();
    std::string s = a.get("stiffness");
    size_t pos = 0;
    while (pos <= s.size()) {
      const size_t e = s.find(',', pos) == std::string::npos ? s.size() : s.find(',', pos);
      char* end = nullptr;
      const double v = std::strtod(s.substr(pos, e - pos).c_str(), &end);
      if (!(v > 0) || *end != '\0') throw UsageError("--stiffness needs positive numbers, e.g. 50,20,10");
      p.stiffness.push_back(v);
      pos = e + 1;
    }
  }
  p.max_inner = static_cast<int>(a.getInt("max-inner", p.max_inner));
  if (a.has("solver") && !parseNicpSolver(a.get("solver"), &p.solver))
    throw UsageError("--solver must be ldlt, cholmod or warm-cg");
  if (p.max_inner < 1) throw UsageError("--max-inner must be >= 1");
  if (a.has("source-markers") != a.has("target-markers"))
    throw UsageError("give both --source-markers and --target-markers");
  std::vector<Marker> ms, mt;
  if (a.has("source-markers")) {
    ms = readMarkersCsv(a.get("source-markers"));
    mt = readMarkersCsv(a.get("target-markers"));
  }
  p.beta = a.getDouble("beta", ms.empty() ? 0.0 : p.beta);
  const Frame src = readPcd(a.positional()[0]);
  const Frame tgt = readPcd(a.positional()[1]);
  if (src.height <= 1) throw std::runtime_error(a.positional()[0] + ": not an organized cloud (height 1)");
  std::unique_ptr<Frame> truth;
  if (a.has("truth")) {
    truth = std::make_unique<Frame>(readPcd(a.get("truth")));
    if (truth->width != src.width || truth->height != src.height)
      throw std::runtime_error(a.get("truth") + ": not the source's size");
  }
  NicpResult r = registerNonRigid(src, tgt, ms, mt, p, truth.get(), [](const NicpProgress& pr) {
    std::fprintf(stderr, "register: %3.0f %% %s\n", 100 * pr.fraction, pr.stage.c_str());
  });
  writePcd(a.get("out"), r.registered, PcdEncoding::Binary);
  Json j = Json::object();
  j.set("command", "register");
  j.set("source", a.positional()[0]);
  j.set("target", a.positional()[1]);
  j.set("out", a.get("out"));
  j.set("correspondence", toString(p.correspondence));
  j.set("solver", p.fixed_pattern ? toString(p.solver) : "baseline-fresh-ldlt");
  j.set("coarse_to_fine", p.coarse_to_fine);
  j.set("radius_percent", p.marker_radius_percent);
  j.set("knn_percent", p.marker_knn_percent);
  j.set("markers", static_cast<unsigned long>(ms.size()));
  j.set("points", static_cast<unsigned long>(r.metrics.points));
  j.set("iterations", r.iterations);
  j.set("seconds", r.seconds);
  j.set("solve_seconds", r.solve_seconds);
  j.set("distance_mean_mm", r.metrics.distance_mean_mm);
  j.set("distance_p95_mm", r.metrics.distance_p95_mm);
  j.set("marker_error_mm", r.metrics.marker_error_mm);
  j.set("marker_assignment_error_mm", r.metrics.marker_assignment_error_mm);
  j.set("truth_mean_mm", r.metrics.truth_mean_mm);
  j.set("truth_p95_mm", r.metrics.truth_p95_mm);
  j.set("before_truth_mean_mm", r.metrics.before_truth_mean_mm);
  j.set("rigid_fre_mm", r.rigid_fre_mm);
  Json ch = Json::array();
  for (unsigned c : r.metrics.correspondence_histogram) ch.push(static_cast<unsigned long>(c));
  Json dh = Json::array();
  for (unsigned c : r.metrics.distance_histogram) dh.push(static_cast<unsigned long>(c));
  if (a.has("report")) {
    Json rep = j;
    rep.set("correspondence_histogram", ch);
    rep.set("distance_histogram_0p5mm", dh);
    writeCsvOrThrow(a.get("report"), rep.dump(2) + "\n");
  }
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace tofgate::cli
