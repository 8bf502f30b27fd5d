#include "tofgate/setup/reference_surface.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "kd_tree.h"

namespace tofgate::setup {

namespace {
using Vec3 = Eigen::Vector3d;
const double kCosGrazing = std::cos(65.0 * 3.14159265358979323846 / 180.0);
}  // namespace

TriangleMesh surfaceMesh(const Frame& f, const Eigen::Isometry3d& camera_from_room_m,
                         const std::vector<std::uint8_t>* mask) {
  const Eigen::Isometry3d room_from_camera = camera_from_room_m.inverse();
  TriangleMesh m;
  std::vector<int> vid(f.size(), -1);
  auto ok = [&](size_t i) { return f.points[i].valid() && (!mask || (i < mask->size() && (*mask)[i])); };
  auto vertex = [&](size_t i) {
    if (vid[i] < 0) {
      const Point3f& p = f.points[i];
      vid[i] = static_cast<int>(m.vertices.size());
      m.vertices.push_back(1e3 * (room_from_camera * Vec3(p.x, p.y, p.z)));
    }
    return vid[i];
  };
  const float step = 0.020f;  // m
  for (int v = 0; v + 1 < f.height; ++v)
    for (int u = 0; u + 1 < f.width; ++u) {
      const size_t a = static_cast<size_t>(v) * f.width + u, b = a + 1, c = a + f.width, d = c + 1;
      if (!ok(a) || !ok(b) || !ok(c) || !ok(d)) continue;
      const float z[4] = {f.points[a].z, f.points[b].z, f.points[c].z, f.points[d].z};
      const float lo = std::min({z[0], z[1], z[2], z[3]}), hi = std::max({z[0], z[1], z[2], z[3]});
      if (hi - lo > step) continue;
      // Seen at a grazing angle (> 65 degrees from the ray) a ToF surface is noisy and mixed with
      // what lies behind it (the body's flanks against the couch): not a reference.
      const Vec3 pa(f.points[a].x, f.points[a].y, f.points[a].z), pb(f.points[b].x, f.points[b].y, f.points[b].z),
          pc(f.points[c].x, f.points[c].y, f.points[c].z);
      const Vec3 n = (pc - pa).cross(pb - pa);
      if (!(n.norm() > 0) || std::fabs(n.normalized().dot(pa.normalized())) < kCosGrazing) continue;
      // Image x right, y down, z away: (a, c, b) is counter-clockwise seen from the camera.
      m.triangles.push_back({vertex(a), vertex(c), vertex(b)});
      m.triangles.push_back({vertex(b), vertex(c), vertex(d)});
    }
  if (m.triangles.size() < 100)
    throw SetupError("the surface to capture has only " + std::to_string(m.triangles.size()) +
                     " triangles (at least 100 needed): is the patient in the camera's view?");
  return m;
}

SetupReference capturedReference(const TriangleMesh& mesh) {
  const SetupReference v = makeReference(mesh, false);  // vertex normals
  std::map<std::pair<int, int>, int> edges;
  for (auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
  std::vector<char> border(mesh.vertices.size(), 0);
  for (auto& [e, n] : edges)
    if (n == 1) border[static_cast<size_t>(e.first)] = border[static_cast<size_t>(e.second)] = 1;
  std::vector<char> ring = border;  // and their neighbours
  for (auto& t : mesh.triangles)
    if (border[t[0]] || border[t[1]] || border[t[2]]) ring[t[0]] = ring[t[1]] = ring[t[2]] = 1;
  // A live surface has a vertex per pixel (~6 mm apart at 1.2 m); ICP's nearest-vertex
  // correspondences want them about as dense as a CT contour's mesh (1 mm): each triangle is
  // sampled on a barycentric grid of ~1.5 mm with its vertex normals interpolated. A sample is
  // usable when its triangle's three vertices are (not on or next to the border).
  SetupReference r;
  r.description = v.description;
  const double spacing = 1.5;
  for (auto& t : mesh.triangles) {
    const Vec3 &A = mesh.vertices[t[0]], &B = mesh.vertices[t[1]], &C = mesh.vertices[t[2]];
    const double longest = std::max({(B - A).norm(), (C - B).norm(), (A - C).norm()});
    const int n = std::clamp(static_cast<int>(std::ceil(longest / spacing)), 1, 16);
    const bool use = !ring[t[0]] && !ring[t[1]] && !ring[t[2]];
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        // Each edge's samples once: the grid's own edges i == 0 and j == 0 belong to this
        // triangle only for its first two edges' owners; duplicates do no harm to ICP but cost
        // time, so skip the third edge (i + j == n) except at the corners' own triangle.
        if (i + j == n && i != 0 && j != 0 && n > 1) continue;
        const double wa = static_cast<double>(n - i - j) / n, wb = static_cast<double>(i) / n,
                     wc = static_cast<double>(j) / n;
        Vec3 nn = wa * v.normals[t[0]] + wb * v.normals[t[1]] + wc * v.normals[t[2]];
        if (!(nn.norm() > 1e-9)) continue;
        r.points.push_back(wa * A + wb * B + wc * C);
        r.normals.push_back(nn.normalized());
        r.usable.push_back(use ? 1 : 0);
      }
  }
  if (r.points.empty()) throw SetupError("the captured surface has no triangles");
  if (r.usableCount() == 0) throw SetupError("the captured surface is all border");
  return r;
}

ReferenceDistanceField::ReferenceDistanceField(const SetupReference& ref, double voxel_mm, double margin_mm,
                                               const std::atomic<bool>* cancel,
                                               const std::function<void(double)>& progress) {
  if (ref.points.empty()) throw SetupError("the reference has no vertex");
  if (!(voxel_mm > 0) || !(margin_mm > 0)) throw SetupError("the distance field needs a positive voxel and margin");
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  for (auto& p : ref.points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  voxel_ = voxel_mm;
  origin_ = lo - Vec3::Constant(margin_mm);
  const Vec3 ext = hi - lo + Vec3::Constant(2 * margin_mm);
  nx_ = static_cast<int>(std::ceil(ext.x() / voxel_mm)) + 1;
  ny_ = static_cast<int>(std::ceil(ext.y() / voxel_mm)) + 1;
  nz_ = static_cast<int>(std::ceil(ext.z() / voxel_mm)) + 1;
  if (static_cast<double>(nx_) * ny_ * nz_ > 4e7) throw SetupError("the distance field would exceed 40 million voxels");
  d_.assign(static_cast<size_t>(nx_) * ny_ * nz_, NAN);
  detail::KdTree tree(ref.points);
  // A coarse lattice (every 4th voxel) of unbounded nearest distances: a voxel whose coarse
  // node is farther than margin + the node's reach has no vertex within margin (exact cull).
  const int cs = 4;
  const int cx = (nx_ + cs - 1) / cs + 1, cy = (ny_ + cs - 1) / cs + 1, cz = (nz_ + cs - 1) / cs + 1;
  std::vector<float> coarse(static_cast<size_t>(cx) * cy * cz);
  for (int z = 0; z < cz; ++z)
    for (int y = 0; y < cy; ++y)
      for (int x = 0; x < cx; ++x) {
        double d2;
        tree.nearest(origin_ + voxel_mm * cs * Vec3(x, y, z), 1e9, &d2);
        coarse[(static_cast<size_t>(z) * cy + y) * cx + x] = static_cast<float>(std::sqrt(d2));
      }
  const double reach = 0.5 * cs * voxel_mm * std::sqrt(3.0) + 1e-6;
  for (int z = 0; z < nz_; ++z) {
    if (cancel && cancel->load()) {
      d_.clear();
      throw SetupError("cancelled");
    }
    if (progress) progress(static_cast<double>(z) / nz_);
    for (int y = 0; y < ny_; ++y) {
      // Along a row the nearest vertex's distance changes by at most one voxel: the previous
      // voxel's distance + one voxel bounds the search (exact, and far fewer leaves visited).
      double prev = NAN;
      for (int x = 0; x < nx_; ++x) {
        const Vec3 c = origin_ + voxel_mm * Vec3(x, y, z);
        const int qx = (x + cs / 2) / cs, qy = (y + cs / 2) / cs, qz = (z + cs / 2) / cs;
        if (coarse[(static_cast<size_t>(qz) * cy + qy) * cx + qx] - reach > margin_mm) {
          prev = NAN;
          continue;
        }
        double d2;
        const double bound = prev == prev ? std::min(margin_mm, prev + voxel_mm * 1.0001) : margin_mm;
        const int j = tree.nearest(c, bound, &d2);
        prev = j >= 0 ? std::sqrt(d2) : NAN;
        if (j < 0) continue;
        const Vec3& n = ref.normals[static_cast<size_t>(j)];
        const double s = n.squaredNorm() > 0.5 ? (c - ref.points[static_cast<size_t>(j)]).dot(n) : std::sqrt(d2);
        d_[(static_cast<size_t>(z) * ny_ + y) * nx_ + x] = static_cast<float>(s);
      }
    }
  }
}

float ReferenceDistanceField::at(const Eigen::Vector3d& p) const {
  if (d_.empty()) return NAN;
  const Vec3 g = (p - origin_) / voxel_;
  const int x = static_cast<int>(std::floor(g.x())), y = static_cast<int>(std::floor(g.y())),
            z = static_cast<int>(std::floor(g.z()));
  if (x < 0 || y < 0 || z < 0 || x + 1 >= nx_ || y + 1 >= ny_ || z + 1 >= nz_) return NAN;
  const double fx = g.x() - x, fy = g.y() - y, fz = g.z() - z;
  double s = 0;
  for (int k = 0; k < 8; ++k) {
    const int dx = k & 1, dy = (k >> 1) & 1, dz = (k >> 2) & 1;
    const float v = d_[(static_cast<size_t>(z + dz) * ny_ + (y + dy)) * nx_ + (x + dx)];
    if (!(v == v)) return NAN;
    s += (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy) * (dz ? fz : 1 - fz) * v;
  }
  return static_cast<float>(s);
}

}  // namespace tofgate::setup
