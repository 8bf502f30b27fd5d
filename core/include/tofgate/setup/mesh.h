#pragma once
// A triangle mesh in millimetres: the reference surface of patient setup (the planning CT's
// external contour, a mesh file, or a captured live surface). Triangles are counter-clockwise
// seen from outside (outward normals) once orientOutward() ran on a closed mesh.
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

namespace tofgate::setup {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;  ///< mm
  std::vector<std::array<int, 3>> triangles;

  bool empty() const { return triangles.empty(); }
  /// Edges not shared by exactly two triangles (0 for a closed manifold mesh).
  size_t openEdgeCount() const;
  /// Signed volume (mm^3): > 0 when the triangles face outward.
  double signedVolumeMm3() const;
  /// Flips every triangle when the signed volume is negative.
  void orientOutward();
  /// Area-weighted unit vertex normals (zero for unused vertices).
  std::vector<Eigen::Vector3d> vertexNormals() const;
  void transform(const Eigen::Isometry3d& T);
  /// Axis-aligned bounds (mm); lo > hi when empty.
  void bounds(Eigen::Vector3d* lo, Eigen::Vector3d* hi) const;
};

/// Distance (mm) from p to the triangle (a, b, c).
double pointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c);

}  // namespace tofgate::setup
