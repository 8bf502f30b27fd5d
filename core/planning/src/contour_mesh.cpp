// A structure's planar contours as a closed surface (issue 33 §1): in-plane signed distance,
// interpolated between planes (shape-based interpolation), zero level set by VTK's flying
// edges (Schroeder et al. 2015).
#include <vtkCellArray.h>
#include <vtkFloatArray.h>
#include <vtkFlyingEdges3D.h>
#include <vtkImageData.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "tofgate/planning/dicom_rt.h"
#include "vtk_mesh.h"

namespace tofgate::planning {

namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

// The signed distance (mm, negative inside) of one plane's contours on the grid, clamped to
// +-band: exact within band of an edge, the even-odd inside test elsewhere.
void planeDistance(const std::vector<const Contour*>& cs, double x0, double y0, double s, int nx, int ny, double band,
                   float* out) {
  std::vector<float> d(static_cast<size_t>(nx) * ny, static_cast<float>(band));
  for (const Contour* c : cs) {
    const size_t n = c->xy.size();
    for (size_t k = 0; k < n; ++k) {
      const Vec2 a = c->xy[k], b = c->xy[(k + 1) % n];
      const Vec2 ab = b - a;
      const double l2 = std::max(ab.squaredNorm(), 1e-12);
      const int i0 = std::max(0, static_cast<int>(std::floor((std::min(a.x(), b.x()) - band - x0) / s)));
      const int i1 = std::min(nx - 1, static_cast<int>(std::ceil((std::max(a.x(), b.x()) + band - x0) / s)));
      const int j0 = std::max(0, static_cast<int>(std::floor((std::min(a.y(), b.y()) - band - y0) / s)));
      const int j1 = std::min(ny - 1, static_cast<int>(std::ceil((std::max(a.y(), b.y()) + band - y0) / s)));
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) {
          const Vec2 p(x0 + i * s, y0 + j * s);
          const double t = std::clamp((p - a).dot(ab) / l2, 0.0, 1.0);
          const float dist = static_cast<float>((p - (a + t * ab)).norm());
          float& cell = d[static_cast<size_t>(j) * nx + i];
          if (dist < cell) cell = dist;
        }
    }
  }
  // Inside (even-odd over every contour of the plane) by rows.
  std::vector<double> xs;
  for (int j = 0; j < ny; ++j) {
    const double y = y0 + j * s;
    xs.clear();
    for (const Contour* c : cs) {
      const size_t n = c->xy.size();
      for (size_t k = 0; k < n; ++k) {
        const Vec2 a = c->xy[k], b = c->xy[(k + 1) % n];
        if ((a.y() <= y) != (b.y() <= y)) xs.push_back(a.x() + (y - a.y()) / (b.y() - a.y()) * (b.x() - a.x()));
      }
    }
    std::sort(xs.begin(), xs.end());
    float* row = out + static_cast<size_t>(j) * nx;
    const float* drow = d.data() + static_cast<size_t>(j) * nx;
    size_t q = 0;
    bool inside = false;
    for (int i = 0; i < nx; ++i) {
      const double x = x0 + i * s;
      while (q < xs.size() && xs[q] <= x) {
        inside = !inside;
        ++q;
      }
      row[i] = inside ? -drow[i] : drow[i];
    }
  }
}

}  // namespace

setup::TriangleMesh meshFromContours(const Structure& s, const ContourMeshOptions& opt) {
  if (s.contours.empty()) throw PlanningError("ROI '" + s.name + "' has no contours");
  const double sp = opt.spacing_mm;
  if (!(sp >= 0.2 && sp <= 5)) throw PlanningError("contour mesh spacing must be within 0.2..5 mm");
  // Planes: contours grouped by z (within 0.01 mm).
  std::map<long long, std::vector<const Contour*>> planes;
  Vec2 lo(1e300, 1e300), hi(-1e300, -1e300);
  for (auto& c : s.contours) {
    planes[std::llround(c.z_mm * 100)].push_back(&c);
    for (auto& p : c.xy) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  }
  std::vector<double> zs;
  for (auto& [k, v] : planes) zs.push_back(v.front()->z_mm);
  // The z grid: the planes' smallest spacing (>= 0.5 mm), one padding plane beyond each end.
  double dz = 3.0;
  if (zs.size() > 1) {
    dz = 1e300;
    for (size_t i = 1; i < zs.size(); ++i) dz = std::min(dz, zs[i] - zs[i - 1]);
    dz = std::max(dz, 0.5);
  }
  const double band = 15.0;
  const double pad = band + 2 * sp;
  const double x0 = std::floor((lo.x() - pad) / sp) * sp + opt.origin_shift_mm;
  const double y0 = std::floor((lo.y() - pad) / sp) * sp + opt.origin_shift_mm;
  const int nx = static_cast<int>(std::ceil((hi.x() + pad - x0) / sp)) + 1;
  const int ny = static_cast<int>(std::ceil((hi.y() + pad - y0) / sp)) + 1;
  const int nplanes_grid = static_cast<int>(std::floor((zs.back() - zs.front()) / dz + 1e-6)) + 1;
  const int nz = nplanes_grid + 2;
  const size_t slice = static_cast<size_t>(nx) * ny;
  if (slice * nz > 400u * 1000 * 1000)
    throw PlanningError("ROI '" + s.name + "' is too large for a " + std::to_string(sp) + " mm grid");
  // Each contour plane's distance, then the grid's planes by linear interpolation.
  std::vector<std::vector<float>> dist(zs.size());
  {
    size_t k = 0;
    for (auto& [key, cs] : planes) {
      dist[k].resize(slice);
      planeDistance(cs, x0, y0, sp, nx, ny, band, dist[k].data());
      ++k;
    }
  }
  auto vol = vtkSmartPointer<vtkImageData>::New();
  vol->SetDimensions(nx, ny, nz);
  vol->SetSpacing(sp, sp, dz);
  vol->SetOrigin(x0, y0, zs.front() - dz);
  auto scalars = vtkSmartPointer<vtkFloatArray>::New();
  scalars->SetNumberOfTuples(static_cast<vtkIdType>(slice * nz));
  float* v = scalars->GetPointer(0);
  std::fill(v, v + slice, static_cast<float>(band));                          // outside, before the first plane
  std::fill(v + slice * (nz - 1), v + slice * nz, static_cast<float>(band));  // and after the last
  for (int g = 0; g < nplanes_grid; ++g) {
    const double z = zs.front() + g * dz;
    size_t k = static_cast<size_t>(std::upper_bound(zs.begin(), zs.end(), z + 1e-6) - zs.begin());
    k = std::clamp<size_t>(k, 1, zs.size()) - 1;  // zs[k] <= z
    float* dst = v + slice * (g + 1);
    if (k + 1 >= zs.size() || std::fabs(z - zs[k]) < 1e-6) {
      std::copy(dist[k].begin(), dist[k].end(), dst);
    } else {
      const float t = static_cast<float>((z - zs[k]) / (zs[k + 1] - zs[k]));
      for (size_t i = 0; i < slice; ++i) dst[i] = (1 - t) * dist[k][i] + t * dist[k + 1][i];
    }
  }
  vol->GetPointData()->SetScalars(scalars);
  auto fe = vtkSmartPointer<vtkFlyingEdges3D>::New();
  fe->SetInputData(vol);
  fe->SetValue(0, 0.0);
  fe->ComputeNormalsOff();
  fe->ComputeGradientsOff();
  fe->ComputeScalarsOff();
  fe->Update();
  setup::TriangleMesh m = detail::meshOf(fe->GetOutput(), "ROI '" + s.name + "'");
  if (m.empty()) throw PlanningError("ROI '" + s.name + "' gives no surface");
  m.orientOutward();
  return m;
}

SurfaceFit contourFit(const setup::TriangleMesh& mesh, const Structure& s) {
  // Triangles binned on a 4 mm grid by their bounding boxes; each point checks its cell and
  // the 26 around it (contour points lie within a grid cell of the surface).
  const double cell = 4.0;
  Vec3 lo, hi;
  mesh.bounds(&lo, &hi);
  lo -= Vec3::Constant(cell);
  int dims[3];
  for (int k = 0; k < 3; ++k) dims[k] = static_cast<int>(std::ceil((hi[k] - lo[k]) / cell)) + 2;
  auto cid = [&](int x, int y, int z) { return (static_cast<size_t>(z) * dims[1] + y) * dims[0] + x; };
  std::vector<std::vector<int>> bins(static_cast<size_t>(dims[0]) * dims[1] * dims[2]);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    Vec3 a = mesh.vertices[mesh.triangles[t][0]], b = a;
    for (int k = 1; k < 3; ++k) {
      a = a.cwiseMin(mesh.vertices[mesh.triangles[t][k]]);
      b = b.cwiseMax(mesh.vertices[mesh.triangles[t][k]]);
    }
    int c0[3], c1[3];
    for (int k = 0; k < 3; ++k) {
      c0[k] = static_cast<int>((a[k] - lo[k]) / cell);
      c1[k] = static_cast<int>((b[k] - lo[k]) / cell);
    }
    for (int z = c0[2]; z <= c1[2]; ++z)
      for (int y = c0[1]; y <= c1[1]; ++y)
        for (int x = c0[0]; x <= c1[0]; ++x) bins[cid(x, y, z)].push_back(static_cast<int>(t));
  }
  SurfaceFit fit;
  double ss = 0;
  for (auto& c : s.contours)
    for (auto& q : c.xy) {
      const Vec3 p(q.x(), q.y(), c.z_mm);
      int cc[3];
      for (int k = 0; k < 3; ++k) cc[k] = static_cast<int>((p[k] - lo[k]) / cell);
      double best = 1e300;
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int x = cc[0] + dx, y = cc[1] + dy, z = cc[2] + dz;
            if (x < 0 || y < 0 || z < 0 || x >= dims[0] || y >= dims[1] || z >= dims[2]) continue;
            for (int t : bins[cid(x, y, z)]) {
              const auto& tr = mesh.triangles[t];
              best = std::min(best, setup::pointTriangleDistance(p, mesh.vertices[tr[0]], mesh.vertices[tr[1]],
                                                                 mesh.vertices[tr[2]]));
            }
          }
      if (best > 1e299) best = cell;  // farther than the search: counted at its bound
      ss += best * best;
      fit.max_mm = std::max(fit.max_mm, best);
      ++fit.points;
    }
  fit.rms_mm = fit.points ? std::sqrt(ss / fit.points) : 0;
  return fit;
}

}  // namespace tofgate::planning
