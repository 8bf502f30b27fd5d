#include "tofgate/surface/plane_detection.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>

namespace tofgate {

namespace {
inline Eigen::Vector3f vec(const Point3f& p) { return {p.x, p.y, p.z}; }
inline double deg2rad(double d) { return d * M_PI / 180.0; }

float weightOf(const Frame& f, size_t i) {
  if (f.amplitude_kind != AmplitudeKind::Tof) return 1.0f;
  float a = f.amplitude[i];
  return a > 0 ? a * a : 0.0f;
}

/// Decimates the frame to about `target` points (nearest sample, no averaging across edges).
int decimate(const Frame& f, int target, Frame& out) {
  int s = 1;
  while (static_cast<long>(f.width / (s + 1)) * (f.height / (s + 1)) >= target / 1.5 &&
         static_cast<long>(f.width / s) * (f.height / s) > target)
    ++s;
  if (s == 1) {
    out = f;
    return 1;
  }
  const int w = f.width / s, h = f.height / s;
  out.resize(w, h);
  out.amplitude_kind = f.amplitude_kind;
  out.intrinsics = f.intrinsics;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      size_t src = static_cast<size_t>(v * s + s / 2) * f.width + (u * s + s / 2);
      out.points[static_cast<size_t>(v) * w + u] = f.points[src];
      out.amplitude[static_cast<size_t>(v) * w + u] = f.amplitude[src];
    }
  return s;
}
}  // namespace

void computeNormals(const Frame& f, int step, double max_jump_mm, NormalMap& out) {
  out.width = f.width;
  out.height = f.height;
  const Eigen::Vector3f nan3(NAN, NAN, NAN);
  out.normals.assign(f.size(), nan3);
  const float jump = static_cast<float>(max_jump_mm * 1e-3);
  const int W = f.width, H = f.height;
  // Neighbour at offset +-k (k = step first, then nearer, then one farther) along a direction:
  // holes of real sensors (dropouts) do not leave a pixel without a normal.
  auto pick = [&](int u, int v, int du, int dv, const Eigen::Vector3f& pc, Eigen::Vector3f* q) {
    const int order[] = {step, step - 1, step + 1, step - 2, 1};
    for (int k : order) {
      if (k < 1) continue;
      const int uu = u + du * k, vv = v + dv * k;
      if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
      const Point3f& p = f.points[static_cast<size_t>(vv) * W + uu];
      if (!p.valid()) continue;
      const Eigen::Vector3f e = vec(p);
      if ((e - pc).norm() > jump * k) continue;  // depth edge or flying pixel
      *q = e;
      return true;
    }
    return false;
  };
  const float jump2 = jump * jump * step * step;
  const size_t sW = static_cast<size_t>(step) * W;
  auto d2 = [](const Point3f& a, const Point3f& b) {
    const float dx = a.x - b.x, dy = a.y - b.y, dz = a.z - b.z;
    return dx * dx + dy * dy + dz * dz;  // NaN (comparison false) if either is invalid
  };
  for (int v = 1; v < H - 1; ++v) {
    const bool inner_v = v >= step && v < H - step;
    for (int u = 1; u < W - 1; ++u) {
      const size_t i = static_cast<size_t>(v) * W + u;
      const Point3f& c = f.points[i];
      if (!(c.z == c.z)) continue;  // invalid pixels are NaN in all coordinates
      Eigen::Vector3f pl, pr, pu, pd;
      const Eigen::Vector3f pc = vec(c);
      bool fast = false;
      if (inner_v && u >= step && u < W - step) {
        // Common case: all four neighbours at +-step are valid and continuous (a NaN
        // neighbour fails the comparison).
        const Point3f &a = f.points[i - step], &b = f.points[i + step], &cu = f.points[i - sW], &cd = f.points[i + sW];
        fast = d2(a, c) <= jump2 && d2(b, c) <= jump2 && d2(cu, c) <= jump2 && d2(cd, c) <= jump2;
        if (fast) {
          pl = vec(a); pr = vec(b); pu = vec(cu); pd = vec(cd);
        }
      }
      if (!fast && (!pick(u, v, -1, 0, pc, &pl) || !pick(u, v, 1, 0, pc, &pr) ||
                    !pick(u, v, 0, -1, pc, &pu) || !pick(u, v, 0, 1, pc, &pd)))
        continue;
      Eigen::Vector3f h = pr - pl, vv = pd - pu;  // eq. 3
      Eigen::Vector3f n = h.cross(vv);
      const float len = n.norm();
      if (!(len > 0)) continue;
      n /= len;
      if (n.dot(pc) > 0) n = -n;  // towards the camera
      out.normals[i] = n;
    }
  }
}

bool fitPlane(const Frame& f, const std::vector<std::uint32_t>& pixels,
              const std::vector<float>* weights, Plane* out, Eigen::Vector3d* centroid_out) {
  if (pixels.size() < 3) return false;
  // One pass: weighted sums about a reference point (the first point) keep the second moments
  // well conditioned in double precision.
  const Point3f& p0 = f.points[pixels[0]];
  const double ox = p0.x, oy = p0.y, oz = p0.z;
  double sw = 0, sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;
  for (size_t k = 0; k < pixels.size(); ++k) {
    const Point3f& p = f.points[pixels[k]];
    if (!p.valid()) continue;
    const double w = weights ? (*weights)[k] : 1.0;
    const double x = p.x - ox, y = p.y - oy, z = p.z - oz;
    sw += w;
    sx += w * x; sy += w * y; sz += w * z;
    sxx += w * x * x; sxy += w * x * y; sxz += w * x * z;
    syy += w * y * y; syz += w * y * z; szz += w * z * z;
  }
  if (!(sw > 0)) return false;
  const double mx = sx / sw, my = sy / sw, mz = sz / sw;
  Eigen::Matrix3d cov;
  cov << sxx / sw - mx * mx, sxy / sw - mx * my, sxz / sw - mx * mz,
         sxy / sw - mx * my, syy / sw - my * my, syz / sw - my * mz,
         sxz / sw - mx * mz, syz / sw - my * mz, szz / sw - mz * mz;
  const Eigen::Vector3d c(mx + ox, my + oy, mz + oz);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(cov);
  if (es.info() != Eigen::Success) return false;
  Eigen::Vector3d n = es.eigenvectors().col(0);
  if (!(es.eigenvalues()(1) > 1e-12)) return false;  // collinear
  if (n.dot(c) > 0) n = -n;
  out->normal = n.normalized();
  out->distance_m = -out->normal.dot(c);
  if (centroid_out) *centroid_out = c;
  return true;
}

PlaneAxes::PlaneAxes(const Eigen::Vector3d& n) {
  ax = Eigen::Vector3d::UnitX() - n.x() * n;
  if (ax.norm() < 1e-6) ax = Eigen::Vector3d::UnitY() - n.y() * n;
  ax.normalize();
  ay = n.cross(ax);
}

void PlaneAxes::boxCorners(const Plane& plane, const double lo[2], const double hi[2], Eigen::Vector3d out[4]) const {
  const Eigen::Vector3d o = -plane.distance_m * plane.normal;  // plane point nearest the origin
  out[0] = o + lo[0] * ax + lo[1] * ay;
  out[1] = o + hi[0] * ax + lo[1] * ay;
  out[2] = o + hi[0] * ax + hi[1] * ay;
  out[3] = o + lo[0] * ax + hi[1] * ay;
}

std::vector<DetectedPlane> PlaneDetector::detect(const Frame& f) {
  std::vector<DetectedPlane> result;
  if (f.size() == 0) return result;
  const int s = decimate(f, p_.target_analysis_points, grid_);
  const Frame& g = grid_;
  const int W = g.width, H = g.height;
  const size_t N = g.size();
  // The normal baseline is normal_step_px full-resolution pixels, whatever the decimation.
  const int gstep = std::max(1, static_cast<int>(std::lround(double(p_.normal_step_px) / s)));
  computeNormals(g, gstep, p_.max_depth_jump_mm * s, normals_);

  // --- 2-D histogram of the normal angles, weighted by amplitude (the Hough-like step) ---
  const int nb = static_cast<int>(std::ceil(180.0 / p_.bin_deg));
  // Angle bin of a tangent t = n_x / -n_z without atan: t is compressed to q = t / (1 + |t|)
  // in (-1, 1) and looked up in a table (bin edges exact to ~0.01 degree).
  constexpr int kLut = 8192;
  if (lut_bin_deg_ != p_.bin_deg) {
    lut_.resize(kLut);
    for (int k = 0; k < kLut; ++k) {
      const double q = -1.0 + (k + 0.5) * 2.0 / kLut;
      const double t = q / (1.0 - std::fabs(q));
      lut_[k] = static_cast<std::int16_t>(std::clamp(static_cast<int>((std::atan(t) * 180 / M_PI + 90.0) / p_.bin_deg), 0, nb - 1));
    }
    lut_bin_deg_ = p_.bin_deg;
  }
  auto binOf = [&](float t) {
    const float q = t / (1.0f + std::fabs(t));
    return static_cast<int>(lut_[std::min(kLut - 1, static_cast<int>((q + 1.0f) * (kLut / 2)))]);
  };
  const size_t NB = static_cast<size_t>(nb) * nb;
  std::vector<double> hist(NB, 0.0);
  bin_of_.assign(N, -1);
  double total = 0;
  for (size_t i = 0; i < N; ++i) {
    const Eigen::Vector3f& n = normals_.normals[i];
    if (!(n.z() < -1e-3f)) continue;  // no normal, or grazing
    const float inv = -1.0f / n.z();
    const int bx = binOf(n.x() * inv), by = binOf(n.y() * inv);
    const int b = by * nb + bx;
    bin_of_[i] = b;
    const double w = weightOf(g, i);
    hist[b] += w;
    total += w;
  }
  if (!(total > 0)) return result;
  // Pixels bucketed by bin (counting sort) so that a peak's points are gathered without
  // scanning the frame.
  std::vector<std::uint32_t> bin_start(NB + 1, 0), bin_px;
  for (size_t i = 0; i < N; ++i)
    if (bin_of_[i] >= 0) ++bin_start[bin_of_[i] + 1];
  for (size_t b = 0; b < NB; ++b) bin_start[b + 1] += bin_start[b];
  bin_px.resize(bin_start[NB]);
  {
    std::vector<std::uint32_t> fillpos(bin_start.begin(), bin_start.end() - 1);
    for (size_t i = 0; i < N; ++i)
      if (bin_of_[i] >= 0) bin_px[fillpos[bin_of_[i]]++] = static_cast<std::uint32_t>(i);
  }

  // --- peaks above delta_H ---
  std::vector<int> peaks;
  for (int by = 0; by < nb; ++by)
    for (int bx = 0; bx < nb; ++bx) {
      const double v = hist[by * nb + bx];
      if (v < p_.peak_fraction * total) continue;
      bool is_max = true;
      for (int dy = -1; dy <= 1 && is_max; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          int x = bx + dx, y = by + dy;
          if ((dx || dy) && x >= 0 && y >= 0 && x < nb && y < nb) {
            double o = hist[y * nb + x];
            if (o > v || (o == v && (y * nb + x) < (by * nb + bx))) { is_max = false; break; }
          }
        }
      if (is_max) peaks.push_back(by * nb + bx);
    }
  std::sort(peaks.begin(), peaks.end(), [&](int a, int b) { return hist[a] > hist[b]; });

  label_.assign(N, -1);  // plane id on the analysis grid
  const float jump2 = static_cast<float>(std::pow(p_.max_depth_jump_mm * 1e-3 * s, 2));
  const float cos_fill = static_cast<float>(std::cos(deg2rad(p_.fill_normal_deg)));
  struct GridPlane {
    Plane plane;
    std::vector<std::uint32_t> px;
    double rms = 0;
  };
  std::vector<GridPlane> gplanes;
  std::vector<std::uint8_t> tried(N, 0);

  // Flood fill from seed; accept(i, from) decides membership.
  auto fill = [&](std::uint32_t seed, auto&& accept, std::vector<std::uint32_t>& out_px, int mark) {
    out_px.clear();
    queue_.clear();
    queue_.push_back(seed);
    label_[seed] = mark;
    size_t head = 0;
    while (head < queue_.size()) {
      const std::uint32_t i = queue_[head++];
      out_px.push_back(i);
      const int u = static_cast<int>(i % W), v = static_cast<int>(i / W);
      const std::uint32_t nbrs[4] = {i - 1, i + 1, i - static_cast<std::uint32_t>(W), i + static_cast<std::uint32_t>(W)};
      const bool ok[4] = {u > 0, u + 1 < W, v > 0, v + 1 < H};
      for (int k = 0; k < 4; ++k) {
        if (!ok[k]) continue;
        const std::uint32_t j = nbrs[k];
        if (label_[j] != -1 || !g.points[j].valid()) continue;
        if ((vec(g.points[j]) - vec(g.points[i])).squaredNorm() > jump2) continue;
        if (!accept(j)) continue;
        label_[j] = mark;
        queue_.push_back(j);
      }
    }
  };
  auto unlabel = [&](const std::vector<std::uint32_t>& px) {
    for (auto i : px) label_[i] = -1;
  };

  std::vector<std::uint32_t> members, filled;
  std::vector<float> wts;
  int attempts = 0;
  const int max_attempts = 2 * p_.max_planes;
  for (int peak : peaks) {
    if (static_cast<int>(gplanes.size()) >= p_.max_planes || attempts >= max_attempts) break;
    const int px0 = peak % nb, py0 = peak / nb;
    while (static_cast<int>(gplanes.size()) < p_.max_planes && attempts < max_attempts) {
      members.clear();
      for (int by = std::max(0, py0 - 1); by <= std::min(nb - 1, py0 + 1); ++by)
        for (int bx = std::max(0, px0 - 1); bx <= std::min(nb - 1, px0 + 1); ++bx) {
          const size_t b = static_cast<size_t>(by) * nb + bx;
          for (std::uint32_t k = bin_start[b]; k < bin_start[b + 1]; ++k) {
            const std::uint32_t i = bin_px[k];
            if (label_[i] == -1 && !tried[i]) members.push_back(i);
          }
        }
      if (static_cast<int>(members.size()) < p_.min_points) break;
      ++attempts;
      // eq. 5: the mean point of the peak; seed = the peak point nearest to it.
      Eigen::Vector3f mean = Eigen::Vector3f::Zero(), nref = Eigen::Vector3f::Zero();
      for (auto i : members) {
        mean += vec(g.points[i]);
        nref += normals_.normals[i];
      }
      mean /= static_cast<float>(members.size());
      nref.normalize();
      std::uint32_t seed = members[0];
      float best = INFINITY;
      for (auto i : members) {
        float d = (vec(g.points[i]) - mean).squaredNorm();
        if (d < best) { best = d; seed = i; }
      }
      const Eigen::Vector3f ps = vec(g.points[seed]);
      const int mark = static_cast<int>(gplanes.size());
      // Fill 1: similar normals, near the seed plane.
      const float loose = static_cast<float>(p_.fill_loose_mm * 1e-3);
      // Pixels without a normal (next to holes) may join if close to the seed plane.
      const float no_normal_tol = static_cast<float>(p_.fill_tight_min_mm * 1e-3);
      fill(seed, [&](std::uint32_t j) {
        const Eigen::Vector3f& n = normals_.normals[j];
        const float dist = std::fabs(nref.dot(vec(g.points[j]) - ps));
        if (!n.allFinite()) return dist <= no_normal_tol;
        return n.dot(nref) >= cos_fill && dist <= loose;
      }, filled, mark);
      if (static_cast<int>(filled.size()) < p_.min_points) {
        unlabel(filled);
        for (auto i : filled) tried[i] = 1;
        tried[seed] = 1;
        continue;
      }
      Plane pl;
      wts.resize(filled.size());
      for (size_t k = 0; k < filled.size(); ++k) wts[k] = weightOf(g, filled[k]);
      if (!fitPlane(g, filled, &wts, &pl)) {
        unlabel(filled);
        for (auto i : filled) tried[i] = 1;
        continue;
      }
      double ss = 0;
      for (auto i : filled) {
        const Point3f& p = g.points[i];
        ss += std::pow(pl.heightOf(Eigen::Vector3d(p.x, p.y, p.z)), 2);
      }
      double rms = std::sqrt(ss / filled.size());
      unlabel(filled);
      // Fill 2, refined against the fitted plane; pixels without a normal join if on the plane.
      const double tight = std::max(p_.fill_tight_sigma * rms, p_.fill_tight_min_mm * 1e-3);
      const Eigen::Vector3f nf = pl.normal.cast<float>();
      const float cos_loose = static_cast<float>(std::cos(deg2rad(std::min(60.0, 1.5 * p_.fill_normal_deg))));
      fill(seed, [&](std::uint32_t j) {
        const Point3f& p = g.points[j];
        if (std::fabs(pl.heightOf(Eigen::Vector3d(p.x, p.y, p.z))) > tight) return false;
        const Eigen::Vector3f& n = normals_.normals[j];
        return !n.allFinite() || n.dot(nf) >= cos_loose;
      }, filled, mark);
      if (static_cast<int>(filled.size()) < p_.min_points) {
        unlabel(filled);
        for (auto i : filled) tried[i] = 1;
        tried[seed] = 1;
        continue;
      }
      wts.resize(filled.size());
      for (size_t k = 0; k < filled.size(); ++k) wts[k] = weightOf(g, filled[k]);
      fitPlane(g, filled, &wts, &pl);
      gplanes.push_back(GridPlane{pl, filled, rms});
    }
  }

  // --- merge coplanar patches (the table strips left and right of a patient) ---
  // Narrow noisy strips have poorly determined normals, so the test is on the points: two
  // patches merge when a single plane fits their union about as well as each fits alone.
  const double cos_merge = std::cos(deg2rad(p_.merge_deg));
  auto rmsOf = [&](const std::vector<std::uint32_t>& px, const Plane& pl) {
    double ss = 0;
    for (auto i : px) {
      const Point3f& q = g.points[i];
      ss += std::pow(pl.heightOf(Eigen::Vector3d(q.x, q.y, q.z)), 2);
    }
    return std::sqrt(ss / std::max<size_t>(1, px.size()));
  };
  for (size_t a = 0; a < gplanes.size(); ++a) {
    for (size_t b = a + 1; b < gplanes.size();) {
      const Plane &pa = gplanes[a].plane, &pb = gplanes[b].plane;
      bool merge = false;
      std::vector<std::uint32_t> uni;
      Plane pu;
      if (pa.normal.dot(pb.normal) >= cos_merge &&
          std::fabs(pa.distance_m - pb.distance_m) <= 2 * p_.merge_mm * 1e-3) {
        uni = gplanes[a].px;
        uni.insert(uni.end(), gplanes[b].px.begin(), gplanes[b].px.end());
        wts.resize(uni.size());
        for (size_t k = 0; k < wts.size(); ++k) wts[k] = weightOf(g, uni[k]);
        if (fitPlane(g, uni, &wts, &pu)) {
          const double ra = rmsOf(gplanes[a].px, pa), rb = rmsOf(gplanes[b].px, pb);
          merge = rmsOf(uni, pu) <= 1.2 * std::max(ra, rb) + 1e-3;
        }
      }
      if (merge) {
        gplanes[a].px = std::move(uni);
        gplanes[a].plane = pu;
        gplanes[a].rms = std::max(gplanes[a].rms, gplanes[b].rms);
        gplanes.erase(gplanes.begin() + static_cast<long>(b));
        b = a + 1;  // the merged plane may now absorb an earlier-rejected patch
      } else {
        ++b;
      }
    }
  }

  // --- full resolution: one fused pass counts each plane's inliers, their RMS and the
  // bounding box of their projections (the planes themselves are fitted on the analysis grid,
  // which at <= 7000 points is accurate to a small fraction of a degree) ---
  const size_t P = gplanes.size();
  std::vector<DetectedPlane> dps(P);
  struct Acc {
    double tight, ss = 0, lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    PlaneAxes axes;
    size_t n = 0;
  };
  std::vector<Acc> acc;
  acc.reserve(P);
  for (size_t k = 0; k < P; ++k) {
    dps[k].plane = gplanes[k].plane;
    acc.push_back(Acc{std::max(p_.fill_tight_sigma * gplanes[k].rms, p_.fill_tight_min_mm * 1e-3), 0,
                      {INFINITY, INFINITY}, {-INFINITY, -INFINITY}, Eigen::Vector3d::Zero(),
                      PlaneAxes(dps[k].plane.normal), 0});
  }
  label_.assign(N, -1);
  for (size_t k = 0; k < P; ++k)
    for (auto i : gplanes[k].px) label_[i] = static_cast<int>(k);
  for (int v = 0; v < f.height; ++v) {
    const int gv = std::min(v / s, H - 1);
    const int* lrow = &label_[static_cast<size_t>(gv) * W];
    for (int u = 0; u < f.width; ++u) {
      const int k = lrow[std::min(u / s, W - 1)];
      if (k < 0) continue;
      const size_t i = static_cast<size_t>(v) * f.width + u;
      const Point3f& p = f.points[i];
      if (!p.valid()) continue;
      const Eigen::Vector3d q(p.x, p.y, p.z);
      const double h = dps[k].plane.heightOf(q);
      Acc& a = acc[k];
      if (std::fabs(h) > a.tight) continue;
      ++a.n;
      a.ss += h * h;
      a.c += q;
      const double x = q.dot(a.axes.ax), y = q.dot(a.axes.ay);  // projection onto the plane keeps these
      a.lo[0] = std::min(a.lo[0], x); a.hi[0] = std::max(a.hi[0], x);
      a.lo[1] = std::min(a.lo[1], y); a.hi[1] = std::max(a.hi[1], y);
      if (p_.keep_pixels) dps[k].pixels.push_back(static_cast<std::uint32_t>(i));
    }
  }
  for (size_t k = 0; k < P; ++k) {
    Acc& a = acc[k];
    DetectedPlane& dp = dps[k];
    if (a.n < 3) continue;
    dp.inliers = a.n;
    dp.rms_mm = 1e3 * std::sqrt(a.ss / a.n);
    dp.centroid = a.c / static_cast<double>(a.n);
    a.axes.boxCorners(dp.plane, a.lo, a.hi, dp.bbox_corners);
    dp.bbox_size_m[0] = a.hi[0] - a.lo[0];
    dp.bbox_size_m[1] = a.hi[1] - a.lo[1];
    result.push_back(std::move(dp));
  }
  std::sort(result.begin(), result.end(),
            [](const DetectedPlane& a, const DetectedPlane& b) { return a.inliers > b.inliers; });
  return result;
}

}  // namespace tofgate
