#include "tofgate/setup/mesh.h"

#include <algorithm>
#include <unordered_map>

namespace tofgate::setup {

size_t TriangleMesh::openEdgeCount() const {
  std::unordered_map<std::uint64_t, int> uses;
  uses.reserve(triangles.size() * 2);
  for (auto& t : triangles)
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::uint64_t>(std::min(t[k], t[(k + 1) % 3]));
      const auto b = static_cast<std::uint64_t>(std::max(t[k], t[(k + 1) % 3]));
      ++uses[(a << 32) | b];
    }
  size_t open = 0;
  for (auto& [e, n] : uses)
    if (n != 2) ++open;
  return open;
}

double TriangleMesh::signedVolumeMm3() const {
  double v = 0;
  for (auto& t : triangles) v += vertices[t[0]].dot(vertices[t[1]].cross(vertices[t[2]]));
  return v / 6.0;
}

void TriangleMesh::orientOutward() {
  if (signedVolumeMm3() >= 0) return;
  for (auto& t : triangles) std::swap(t[1], t[2]);
}

std::vector<Eigen::Vector3d> TriangleMesh::vertexNormals() const {
  std::vector<Eigen::Vector3d> n(vertices.size(), Eigen::Vector3d::Zero());
  for (auto& t : triangles) {
    const Eigen::Vector3d a = (vertices[t[1]] - vertices[t[0]]).cross(vertices[t[2]] - vertices[t[0]]);
    for (int k = 0; k < 3; ++k) n[t[k]] += a;  // area-weighted (|a| = twice the area)
  }
  for (auto& v : n) {
    const double l = v.norm();
    if (l > 0) v /= l;
  }
  return n;
}

void TriangleMesh::transform(const Eigen::Isometry3d& T) {
  for (auto& v : vertices) v = T * v;
}

void TriangleMesh::bounds(Eigen::Vector3d* lo, Eigen::Vector3d* hi) const {
  *lo = Eigen::Vector3d::Constant(1e300);
  *hi = Eigen::Vector3d::Constant(-1e300);
  for (auto& v : vertices) {
    *lo = lo->cwiseMin(v);
    *hi = hi->cwiseMax(v);
  }
}

double pointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c) {
  // Closest point on a triangle by its Voronoi regions (Ericson, Real-Time Collision
  // Detection, 5.1.5).
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return ap.norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return bp.norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + ab * (d1 / (d1 - d3)))).norm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return cp.norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + ac * (d2 / (d2 - d6)))).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return (p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))))).norm();
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

}  // namespace tofgate::setup
