// The printed marker sheets in a ToF frame's amplitude image (the ToF side of the ToF-tracker
// calibration, calibrate.h): split from calibrate.cpp along its responsibilities.
#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "tofgate/tracker/calibrate.h"

namespace tofgate {

using Vec3 = Eigen::Vector3d;

// ---------------------------------------------------------------------------------------------
// The sheets in the amplitude image

namespace {

/// Local contrast's reference: per pixel the median amplitude of a 15 x 15 window (every 2nd
/// pixel) of valid points, 0 where there are fewer than 10 - the amplitude itself falls with
/// range and incidence, a sheet is ~5x its surroundings.
std::vector<float> localBackground(const Frame& f) {
  const int W = f.width, H = f.height;
  std::vector<float> bg(f.size(), 0.0f), win;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      win.clear();
      for (int dv = -7; dv <= 7; dv += 2)
        for (int du = -7; du <= 7; du += 2) {
          const int uu = u + du, vv = v + dv;
          if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
          const size_t j = static_cast<size_t>(vv) * W + uu;
          if (f.points[j].valid()) win.push_back(f.amplitude[j]);
        }
      if (win.size() < 10) continue;
      std::nth_element(win.begin(), win.begin() + win.size() / 2, win.end());
      bg[static_cast<size_t>(v) * W + u] = win[win.size() / 2];
    }
  return bg;
}

/// The sheet's pixels px (labelled `start`) and its edge pixels (labelled -2 - start here) with
/// their coverage: a pixel partly on the sheet is partly bright, w = (A / background - 1) /
/// (contrast - 1), the contrast the median over the sheet's pixels.
std::vector<std::pair<int, double>> sheetCoverage(const Frame& f, const std::vector<float>& bg, std::vector<int>& label,
                                                  const std::vector<int>& px, int start) {
  const int W = f.width, H = f.height;
  std::vector<double> ratio;
  for (int i : px) ratio.push_back(f.amplitude[i] / bg[i]);
  std::nth_element(ratio.begin(), ratio.begin() + ratio.size() / 2, ratio.end());
  const double contrast = ratio[ratio.size() / 2];
  std::vector<std::pair<int, double>> cover;
  for (int i : px) cover.emplace_back(i, 1.0);
  for (int i : px) {
    const int u = i % W, v = i / W;
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du) {
        const int uu = u + du, vv = v + dv;
        if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
        const int j = vv * W + uu;
        if (label[j] == start || label[j] == -2 - start || !f.points[j].valid() || bg[j] <= 0) continue;
        label[j] = -2 - start;  // an edge pixel of this sheet
        const double w = std::clamp((f.amplitude[j] / bg[j] - 1.0) / (contrast - 1.0), 0.0, 1.0);
        if (w > 0) cover.emplace_back(j, w);
      }
  }
  for (int i : px) {
    const double w = std::clamp((f.amplitude[i] / bg[i] - 1.0) / (contrast - 1.0), 0.0, 1.0);
    for (auto& c : cover)
      if (c.first == i) c.second = w;
  }
  return cover;
}

/// The sheet's surface: a plane through c with normal n (robust: points more than 3 mm off are
/// flying pixels at an edge), then a quadric h = coef . (1, x1, x2, x1^2, x1 x2, x2^2) over it in
/// the plane's axes e1, e2 - the sheet follows the skin's curvature, and the chord plane of a
/// 40 mm sheet on a 0.2 m radius lies a millimetre below its centre. A plane (coef 0) with
/// fewer than 12 points.
struct SheetSurface {
  Vec3 c = Vec3::Zero(), n = Vec3(0, 0, -1), e1, e2;
  Eigen::VectorXd coef = Eigen::VectorXd::Zero(6);

  /// Where the ray (from the camera centre) meets the surface: Newton on the quadric.
  bool hit(const Vec3& ray, Vec3* P) const {
    double den = n.dot(ray);
    if (std::fabs(den) < 1e-6) return false;
    double t = n.dot(c) / den;
    for (int it = 0; it < 6; ++it) {
      const Vec3 d = t * ray - c;
      const double x1 = e1.dot(d), x2 = e2.dot(d);
      const double g = n.dot(d) - (coef(0) + coef(1) * x1 + coef(2) * x2 + coef(3) * x1 * x1 + coef(4) * x1 * x2 +
                                   coef(5) * x2 * x2);
      const double dg = n.dot(ray) - ((coef(1) + 2 * coef(3) * x1 + coef(4) * x2) * e1.dot(ray) +
                                      (coef(2) + coef(4) * x1 + 2 * coef(5) * x2) * e2.dot(ray));
      if (std::fabs(dg) < 1e-9) break;
      t -= g / dg;
    }
    *P = t * ray;
    return std::isfinite(t) && t > 0;
  }
};

/// The surface of the sheet's points; false with fewer than 6 points on the plane.
bool fitSheetSurface(const Frame& f, const std::vector<int>& px, SheetSurface* out) {
  std::vector<Vec3> pts;
  for (int i : px) pts.emplace_back(f.points[i].x, f.points[i].y, f.points[i].z);
  Vec3 c = Vec3::Zero(), n(0, 0, -1);
  std::vector<char> use(pts.size(), 1);
  for (int pass = 0; pass < 3; ++pass) {
    c.setZero();
    size_t k = 0;
    for (size_t q = 0; q < pts.size(); ++q)
      if (use[q]) c += pts[q], ++k;
    if (k < 6) break;
    c /= static_cast<double>(k);
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (size_t q = 0; q < pts.size(); ++q)
      if (use[q]) C += (pts[q] - c) * (pts[q] - c).transpose();
    n = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(C).eigenvectors().col(0);
    for (size_t q = 0; q < pts.size(); ++q) use[q] = std::fabs(n.dot(pts[q] - c)) < 0.003;
  }
  const Vec3 e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  Eigen::MatrixXd A(pts.size(), 6);
  Eigen::VectorXd hv(pts.size());
  int rows = 0;
  for (size_t q = 0; q < pts.size(); ++q) {
    if (!use[q]) continue;
    const Vec3 d = pts[q] - c;
    const double x1 = e1.dot(d), x2 = e2.dot(d);
    A.row(rows) << 1, x1, x2, x1 * x1, x1 * x2, x2 * x2;
    hv(rows++) = n.dot(d);
  }
  Eigen::VectorXd coef = Eigen::VectorXd::Zero(6);
  if (rows >= 12) coef = A.topRows(rows).colPivHouseholderQr().solve(hv.head(rows));
  else if (rows < 6) return false;
  out->c = c;
  out->n = n;
  out->e1 = e1;
  out->e2 = e2;
  out->coef = coef;
  return true;
}

/// The sheet's centre in 3-D: every covered pixel back-projected onto the surface, weighted by
/// its coverage and its footprint's area there (range^2 / cos incidence) - perspective shrinks
/// the far side of a sheet on a sloping flank, so the image centroid is biased. False if no
/// pixel meets the surface.
bool sheetCentre(const Frame& f, const std::vector<std::pair<int, double>>& cover, const SheetSurface& surf,
                 Vec3* centre) {
  const int W = f.width;
  const CameraIntrinsics& K = f.intrinsics;
  auto rayOf = [&](double u, double v) { return Vec3((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0); };
  Vec3 acc = Vec3::Zero();
  double wsum = 0;
  for (auto& [i, w] : cover) {
    const Vec3 r = rayOf(i % W, i / W);
    Vec3 P;
    if (!surf.hit(r, &P)) continue;
    const double cosi = std::max(0.2, std::fabs(surf.n.dot(r.normalized())));
    const double area = P.squaredNorm() / cosi;
    acc += w * area * P;
    wsum += w * area;
  }
  if (!(wsum > 0)) return false;
  *centre = acc / wsum;
  return true;
}

}  // namespace

std::vector<SheetDetection> detectMarkerSheets(const Frame& f) {
  std::vector<SheetDetection> out;
  const int W = f.width, H = f.height;
  if (f.amplitude.size() != f.size() || f.size() == 0) return out;
  const std::vector<float> bg = localBackground(f);
  auto bright = [&](int i) { return f.points[i].valid() && bg[i] > 0 && f.amplitude[i] > 2.5f * bg[i]; };
  std::vector<int> label(f.size(), -1);
  std::vector<int> stack;
  for (int start = 0; start < W * H; ++start) {
    if (label[start] >= 0 || !bright(start)) continue;
    std::vector<int> px;
    stack.assign(1, start);
    label[start] = start;
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      px.push_back(i);
      const int u = i % W, v = i / W;
      const int nb[4] = {u > 0 ? i - 1 : -1, u + 1 < W ? i + 1 : -1, v > 0 ? i - W : -1, v + 1 < H ? i + W : -1};
      for (int j : nb)
        if (j >= 0 && label[j] < 0 && bright(j)) {
          label[j] = start;
          stack.push_back(j);
        }
    }
    if (px.size() < 6 || px.size() > 300) continue;
    const std::vector<std::pair<int, double>> cover = sheetCoverage(f, bg, label, px, start);
    // The centroid of the sheet's coverage in the image (by coverage, not amplitude: the
    // amplitude across a sheet on curved skin varies with the incidence and would pull it).
    double sw = 0, su = 0, sv = 0;
    for (auto& [i, w] : cover) {
      sw += w;
      su += w * (i % W);
      sv += w * (i / W);
    }
    SheetSurface surf;
    Vec3 centre;
    if (!fitSheetSurface(f, px, &surf) || !sheetCentre(f, cover, surf, &centre)) continue;
    SheetDetection s;
    s.u = su / sw;
    s.v = sv / sw;
    s.pixels = static_cast<int>(px.size());
    if (!surf.hit(centre, &s.p_m)) continue;  // onto the surface along the centre's ray
    out.push_back(s);
  }
  return out;
}

}  // namespace tofgate
