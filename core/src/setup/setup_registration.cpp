#include "tofgate/setup/setup_registration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "icp_core.h"
#include "tofgate/surface/plane_detection.h"

namespace tofgate::setup {

namespace {

using Vec3 = Eigen::Vector3d;
using detail::KdTree;
using detail::medianOf;
constexpr double kPi = 3.14159265358979323846;

Pose6 pose6(const Eigen::Isometry3d& T) { return toPose6(T); }

}  // namespace

size_t SetupReference::usableCount() const { return static_cast<size_t>(std::count(usable.begin(), usable.end(), 1)); }

SetupReference makeReference(const TriangleMesh& mesh, bool open_ends_y, double border_mm) {
  if (mesh.empty()) throw SetupError("the reference mesh is empty");
  SetupReference r;
  r.points = mesh.vertices;
  r.normals = mesh.vertexNormals();
  r.usable.assign(r.points.size(), 1);
  Vec3 lo, hi;
  mesh.bounds(&lo, &hi);
  for (size_t i = 0; i < r.points.size(); ++i) {
    if (r.normals[i].squaredNorm() < 0.5) r.usable[i] = 0;  // unused vertex
    if (open_ends_y && (r.points[i].y() < lo.y() + border_mm || r.points[i].y() > hi.y() - border_mm)) r.usable[i] = 0;
  }
  return r;
}

void restrictReference(SetupReference& ref, const std::vector<Vec3>& region, double radius_mm,
                       const std::string& region_name) {
  if (region.empty()) throw SetupError("the region '" + region_name + "' has no points");
  KdTree tree(region);
  for (size_t i = 0; i < ref.points.size(); ++i) {
    double d2;
    if (ref.usable[i] && tree.nearest(ref.points[i], radius_mm, &d2) < 0) ref.usable[i] = 0;
  }
  if (ref.usableCount() == 0)
    throw SetupError("no reference vertex lies within " + std::to_string(radius_mm) + " mm of the region '" +
                     region_name + "'");
}

Frame averageFrames(const std::vector<Frame>& frames) {
  if (frames.empty()) throw SetupError("no frames to average");
  const Frame& f0 = frames.front();
  for (auto& f : frames)
    if (f.width != f0.width || f.height != f0.height)
      throw SetupError("frames of different sizes cannot be averaged (" + std::to_string(f.width) + "x" +
                       std::to_string(f.height) + " after " + std::to_string(f0.width) + "x" +
                       std::to_string(f0.height) + ")");
  Frame out(f0.width, f0.height);
  out.intrinsics = f0.intrinsics;
  out.timestamp_s = f0.timestamp_s;
  out.amplitude_kind = f0.amplitude_kind;
  const size_t need = (frames.size() + 1) / 2;
  std::vector<double> z;
  z.reserve(frames.size());
  for (size_t i = 0; i < out.size(); ++i) {
    z.clear();
    for (auto& f : frames)
      if (f.points[i].valid()) z.push_back(f.points[i].z);
    if (z.size() < need) continue;
    const double med = medianOf(z);
    std::vector<double> dev(z.size());
    for (size_t k = 0; k < z.size(); ++k) dev[k] = std::fabs(z[k] - med);
    const double keep = std::max(3.0 * 1.4826 * medianOf(dev), 1e-3);  // >= 1 mm
    double sx = 0, sy = 0, sz = 0, sa = 0;
    int n = 0;
    for (auto& f : frames) {
      const Point3f& p = f.points[i];
      if (!p.valid() || std::fabs(p.z - med) > keep) continue;
      sx += p.x, sy += p.y, sz += p.z, sa += f.amplitude[i];
      ++n;
    }
    out.points[i] = Point3f{static_cast<float>(sx / n), static_cast<float>(sy / n), static_cast<float>(sz / n)};
    out.amplitude[i] = static_cast<float>(sa / n);
  }
  return out;
}

std::vector<size_t> exhaleFrames(const std::vector<Frame>& frames, const Eigen::Isometry3d& camera_from_room_m,
                                 size_t n) {
  std::vector<size_t> all(frames.size());
  std::iota(all.begin(), all.end(), 0);
  if (frames.size() <= n) return all;
  const Frame& f0 = frames.front();
  std::vector<char> common(f0.size(), 1);
  for (auto& f : frames) {
    if (f.size() != f0.size()) throw SetupError("frames of different sizes");
    for (size_t i = 0; i < f.size(); ++i)
      if (!f.points[i].valid()) common[i] = 0;
  }
  // Each pixel's room height about its median over the frames; pixels that jump by more than
  // 30 mm in any frame (flying pixels, dropouts' neighbours) are left out: the rest moves with
  // the breathing, the couch and the floor by nothing.
  const Eigen::Isometry3d room_from_camera = camera_from_room_m.inverse();
  const Eigen::RowVector3d zrow = room_from_camera.linear().row(2);
  std::vector<double> height(frames.size(), 0.0), h(frames.size());
  size_t used = 0;
  for (size_t i = 0; i < f0.size(); ++i) {
    if (!common[i]) continue;
    for (size_t k = 0; k < frames.size(); ++k) {
      const Point3f& p = frames[k].points[i];
      h[k] = 1e3 * zrow.dot(Vec3(p.x, p.y, p.z));
    }
    const double med = medianOf(h);
    bool jumps = false;
    for (double v : h) jumps |= std::fabs(v - med) > 30.0;
    if (jumps) continue;
    for (size_t k = 0; k < frames.size(); ++k) height[k] += h[k] - med;
    ++used;
  }
  if (used == 0) return std::vector<size_t>(all.begin(), all.begin() + n);
  std::sort(all.begin(), all.end(), [&](size_t a, size_t b) { return height[a] < height[b]; });
  all.resize(n);
  std::sort(all.begin(), all.end());
  return all;
}

LiveSurface liveSurface(const Frame& f, const Eigen::Isometry3d& camera_from_room_m) {
  NormalMap nm;
  computeNormals(f, 2, 30.0, nm);
  const Eigen::Isometry3d room_from_camera = camera_from_room_m.inverse();
  LiveSurface s;
  const float step = 0.020f;  // m
  for (int v = 0; v < f.height; ++v)
    for (int u = 0; u < f.width; ++u) {
      const size_t i = static_cast<size_t>(v) * f.width + u;
      const Point3f& p = f.points[i];
      const Eigen::Vector3f& n = nm.normals[i];
      if (!p.valid() || !(n.x() == n.x())) continue;
      bool edge = false;
      const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
      for (int k = 0; k < 4 && !edge; ++k) {
        const int uu = u + du[k], vv = v + dv[k];
        if (uu < 0 || vv < 0 || uu >= f.width || vv >= f.height) continue;
        const Point3f& q = f.points[static_cast<size_t>(vv) * f.width + uu];
        if (q.valid() && std::fabs(q.z - p.z) > step) edge = true;
      }
      if (edge) continue;
      const Vec3 pc(p.x, p.y, p.z);
      Vec3 nc = n.cast<double>();
      if (nc.dot(pc) > 0) nc = -nc;  // towards the camera: the visible side's outward normal
      s.points.push_back(1e3 * (room_from_camera * pc));
      s.normals.push_back(room_from_camera.linear() * nc);
    }
  return s;
}

SetupResult registerSetup(const LiveSurface& live, const SetupReference& ref, const SetupParams& prm,
                          const Eigen::Isometry3d& init, const std::atomic<bool>* cancel,
                          const std::function<void(double)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (live.points.size() < 50)
    throw SetupError("the live surface has " + std::to_string(live.points.size()) +
                     " usable points (at least 50 needed): is the patient in the camera's view?");
  if (ref.points.empty() || ref.usableCount() == 0) throw SetupError("the reference has no usable vertex");
  KdTree tree(ref.points);
  const double cos_max = std::cos(prm.max_normal_angle_deg * kPi / 180.0);
  Eigen::Isometry3d A = init.inverse();  // live -> reference
  // The candidates: live points within the first gate of a usable reference vertex at the
  // start (the couch, the floor and what lies outside a region never take part), then a
  // regular subsample of them (every k-th in image order) - a region keeps all its pixels.
  std::vector<int> cand;
  cand.reserve(live.points.size());
  for (size_t i = 0; i < live.points.size(); ++i) {
    double d2;
    const int j = tree.nearest(A * live.points[i], prm.gate_start_mm, &d2);
    if (j >= 0 && ref.usable[static_cast<size_t>(j)]) cand.push_back(static_cast<int>(i));
  }
  if (cand.size() < 50)
    throw SetupError("only " + std::to_string(cand.size()) + " live points lie within " +
                     std::to_string(static_cast<int>(prm.gate_start_mm)) +
                     " mm of the reference (at least 50 needed): is the patient on the couch and the room calibration "
                     "right?");
  const size_t stride = std::max<size_t>(1, (cand.size() + prm.max_live_points - 1) / prm.max_live_points);
  std::vector<int> sample;
  for (size_t k = 0; k < cand.size(); k += stride) sample.push_back(cand[k]);
  // The share of the whole live surface the candidates are (overlap is of the whole surface).
  const double cand_share = static_cast<double>(cand.size()) / static_cast<double>(live.points.size());
  double gate = prm.gate_start_mm;
  SetupResult res;
  res.live_points = sample.size();
  using Corr = detail::Correspondence;
  auto correspond = [&](int i, Corr* c, double* d2) {
    return detail::correspond(tree, ref, A, live.points[static_cast<size_t>(i)], live.normals[static_cast<size_t>(i)],
                              gate, cos_max, c, d2);
  };
  std::vector<Corr> corr;
  std::vector<double> absr, dist;
  double sigma = 0;
  int settled = 0;
  for (int it = 0; it < prm.max_iterations; ++it) {
    if (cancel && cancel->load()) throw SetupError("cancelled");
    corr.clear();
    absr.clear();
    dist.clear();
    for (int i : sample) {
      Corr c;
      double d2;
      if (!correspond(i, &c, &d2)) continue;
      corr.push_back(c);
      absr.push_back(std::fabs(c.r));
      dist.push_back(std::sqrt(d2));
    }
    if (corr.size() < 20)
      throw SetupError("the live surface and the reference do not overlap (" + std::to_string(corr.size()) +
                       " correspondences within " + std::to_string(static_cast<int>(gate)) +
                       " mm): is the patient within 30 mm and 5 degrees of the plan?");
    sigma = std::max(1.4826 * medianOf(absr), 0.2);
    Eigen::Matrix<double, 6, 1> x;
    const Eigen::Isometry3d dA = detail::robustStep(corr, sigma, &x);
    const Vec3 w = x.head<3>();
    A = dA * A;
    res.iterations = it + 1;
    // The next gate: 3 robust sigmas of the distances to the nearest vertex (plus the vertex
    // spacing), never wider than this one.
    const double next_gate = std::max(prm.gate_min_mm, std::min(gate, 3.0 * 1.4826 * medianOf(dist) + 2.0));
    const double step = x.tail<3>().norm() + 100.0 * w.norm();
    const bool gate_settled = next_gate >= gate - 1e-9;
    gate = next_gate;
    if (progress) progress(std::min(1.0, (it + 1.0) / prm.max_iterations));
    if (step < prm.converged_mm && gate_settled) {
      if (++settled >= 2) {
        res.converged = true;
        break;
      }
    } else {
      settled = 0;
    }
  }
  // Quality of the final pose: inliers within 3 sigmas (point-to-plane).
  double ss = 0;
  size_t inl = 0;
  for (int i : sample) {
    Corr c;
    double d2;
    if (!correspond(i, &c, &d2) || std::fabs(c.r) > 3 * sigma) continue;
    ss += c.r * c.r;
    ++inl;
  }
  res.inliers = inl;
  res.rms_mm = inl ? std::sqrt(ss / inl) : 0;
  res.overlap = cand_share * static_cast<double>(inl) / static_cast<double>(sample.size());
  res.patient_from_reference = A.inverse();
  res.translation_rotation = pose6(res.patient_from_reference);
  res.couch_correction = pose6(A);
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (progress) progress(1.0);
  return res;
}

}  // namespace tofgate::setup
