#include "tofgate/surface/plane_detection.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "../simd_points.h"
#include "plane_stages.h"

namespace tofgate {

namespace {
#ifdef __SSE2__
using simd::load4;
using simd::near4;
#endif
using plane_stages::vec;
using plane_stages::weightOf;

/// The decimation step that brings the frame to about `target` points (1: none).
int decimationStep(const Frame& f, int target) {
  int s = 1;
  while (static_cast<long>(f.width / (s + 1)) * (f.height / (s + 1)) >= target / 1.5 &&
         static_cast<long>(f.width / s) * (f.height / s) > target)
    ++s;
  return s;
}

/// Decimates the frame by s (nearest sample, no averaging across edges) into out, which keeps
/// its buffers between frames of the same size.
void decimate(const Frame& f, int s, Frame& out) {
  const int w = f.width / s, h = f.height / s;
  if (out.width != w || out.height != h) out.resize(w, h);
  out.amplitude_kind = f.amplitude_kind;
  out.intrinsics = f.intrinsics;
  for (int v = 0; v < h; ++v) {
    const size_t src = static_cast<size_t>(v * s + s / 2) * f.width + s / 2;
    Point3f* po = &out.points[static_cast<size_t>(v) * w];
    float* ao = &out.amplitude[static_cast<size_t>(v) * w];
    for (int u = 0; u < w; ++u) {
      po[u] = f.points[src + static_cast<size_t>(u) * s];
      ao[u] = f.amplitude[src + static_cast<size_t>(u) * s];
    }
  }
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
  int order[5], n_order = 0;
  for (int k : {step, step - 1, step + 1, step - 2, 1})
    if (k >= 1 && std::find(order, order + n_order, k) == order + n_order) order[n_order++] = k;
  auto pick = [&](int u, int v, int du, int dv, const Eigen::Vector3f& pc, Eigen::Vector3f* q) {
    for (int o = 0; o < n_order; ++o) {
      const int k = order[o];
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
  // One pixel (eq. 3): the four neighbours at +-step if all are valid and continuous (a NaN
  // neighbour fails the comparison), else picked one by one.
  auto normalAt = [&](int u, int v) {
    const size_t i = static_cast<size_t>(v) * W + u;
    const Point3f& c = f.points[i];
    if (!(c.z == c.z)) return;  // invalid pixels are NaN in all coordinates
    Eigen::Vector3f pl, pr, pu, pd;
    const Eigen::Vector3f pc = vec(c);
    bool fast = false;
    if (v >= step && v < H - step && u >= step && u < W - step) {
      const Point3f &a = f.points[i - step], &b = f.points[i + step], &cu = f.points[i - sW], &cd = f.points[i + sW];
      fast = (d2(a, c) <= jump2) & (d2(b, c) <= jump2) & (d2(cu, c) <= jump2) & (d2(cd, c) <= jump2);
      if (fast) {
        pl = vec(a);
        pr = vec(b);
        pu = vec(cu);
        pd = vec(cd);
      }
    }
    if (!fast && (!pick(u, v, -1, 0, pc, &pl) || !pick(u, v, 1, 0, pc, &pr) || !pick(u, v, 0, -1, pc, &pu) ||
                  !pick(u, v, 0, 1, pc, &pd)))
      return;
    const Eigen::Vector3f h = pr - pl, vv = pd - pu;  // eq. 3
    const Eigen::Vector3f n = h.cross(vv);
    const float len = n.norm();
    if (!(len > 0)) return;
    // Unit length, towards the camera (one multiply, no branch on the orientation).
    out.normals[i] = n * (n.dot(pc) > 0 ? -1.0f / len : 1.0f / len);
  };
  for (int v = 1; v < H - 1; ++v) {
    int u = 1;
#ifdef __SSE2__
    // Interior rows, four pixels at a time, the fast case in SIMD; lanes that fail it (holes,
    // depth edges) take the pixel-by-pixel path.
    if (v >= step && v < H - step) {
      for (; u < step; ++u) normalAt(u, v);
      const __m128 vj2 = _mm_set1_ps(jump2), vzero = _mm_setzero_ps();
      const __m128 vsign = _mm_castsi128_ps(_mm_set1_epi32(static_cast<int>(0x80000000u)));
      for (; u + 4 <= W - step; u += 4) {
        const Point3f* c = &f.points[static_cast<size_t>(v) * W + u];
        __m128 cx, cy, cz, lx, ly, lz, rx, ry, rz, ux, uy, uz, dx, dy, dz;
        load4(c, cx, cy, cz);
        load4(c - step, lx, ly, lz);
        load4(c + step, rx, ry, rz);
        load4(c - sW, ux, uy, uz);
        load4(c + sW, dx, dy, dz);
        __m128 ok = _mm_and_ps(_mm_and_ps(near4(lx, ly, lz, cx, cy, cz, vj2), near4(rx, ry, rz, cx, cy, cz, vj2)),
                               _mm_and_ps(near4(ux, uy, uz, cx, cy, cz, vj2), near4(dx, dy, dz, cx, cy, cz, vj2)));
        const __m128 hx = _mm_sub_ps(rx, lx), hy = _mm_sub_ps(ry, ly), hz = _mm_sub_ps(rz, lz);
        const __m128 wx = _mm_sub_ps(dx, ux), wy = _mm_sub_ps(dy, uy), wz = _mm_sub_ps(dz, uz);
        const __m128 nx = _mm_sub_ps(_mm_mul_ps(hy, wz), _mm_mul_ps(hz, wy));
        const __m128 ny = _mm_sub_ps(_mm_mul_ps(hz, wx), _mm_mul_ps(hx, wz));
        const __m128 nz = _mm_sub_ps(_mm_mul_ps(hx, wy), _mm_mul_ps(hy, wx));
        const __m128 len2 = _mm_add_ps(_mm_add_ps(_mm_mul_ps(nx, nx), _mm_mul_ps(ny, ny)), _mm_mul_ps(nz, nz));
        ok = _mm_and_ps(ok, _mm_cmpgt_ps(len2, vzero));
        const int mask = _mm_movemask_ps(ok);
        if (mask) {
          const __m128 dot = _mm_add_ps(_mm_add_ps(_mm_mul_ps(nx, cx), _mm_mul_ps(ny, cy)), _mm_mul_ps(nz, cz));
          __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), _mm_sqrt_ps(len2));
          inv = _mm_xor_ps(inv, _mm_and_ps(_mm_cmpgt_ps(dot, vzero), vsign));  // towards the camera
          alignas(16) float ox[4], oy[4], oz[4];
          _mm_store_ps(ox, _mm_mul_ps(nx, inv));
          _mm_store_ps(oy, _mm_mul_ps(ny, inv));
          _mm_store_ps(oz, _mm_mul_ps(nz, inv));
          Eigen::Vector3f* o = &out.normals[static_cast<size_t>(v) * W + u];
          if (mask == 0xF) {
            o[0] = Eigen::Vector3f(ox[0], oy[0], oz[0]);
            o[1] = Eigen::Vector3f(ox[1], oy[1], oz[1]);
            o[2] = Eigen::Vector3f(ox[2], oy[2], oz[2]);
            o[3] = Eigen::Vector3f(ox[3], oy[3], oz[3]);
          } else {
            for (int j = 0; j < 4; ++j)
              if (mask >> j & 1) o[j] = Eigen::Vector3f(ox[j], oy[j], oz[j]);
          }
        }
        if (mask != 0xF)
          for (int j = 0; j < 4; ++j)
            if (!(mask >> j & 1)) normalAt(u + j, v);
      }
    }
#endif
    for (; u < W - 1; ++u) normalAt(u, v);
  }
}

namespace {
/// Weighted least-squares plane through pixels[0..n), weight(k) for the k-th pixel. Sums about
/// a reference point (the first valid pixel) keep the second moments well conditioned: single
/// precision within blocks of 64 points, double across blocks.
template <class Weight>
bool fitPlaneImpl(const Frame& f, const std::uint32_t* pixels, size_t n, Weight&& weight, Plane* out,
                  Eigen::Vector3d* centroid_out) {
  if (n < 3) return false;
  size_t first = 0;
  while (first < n && !f.points[pixels[first]].valid()) ++first;
  if (first == n) return false;
  const Point3f& p0 = f.points[pixels[first]];
  const float ox = p0.x, oy = p0.y, oz = p0.z;
  double S[10] = {0};  // w, wx, wy, wz, wxx, wxy, wxz, wyy, wyz, wzz
  for (size_t b = 0; b < n; b += 64) {
    float s[10] = {0};
    const size_t e = std::min(n, b + 64);
    for (size_t k = b; k < e; ++k) {
      const Point3f& p = f.points[pixels[k]];
      const float w = p.valid() ? weight(k) : 0.0f;
      const float x = p.x - ox, y = p.y - oy, z = p.z - oz;
      const float wx = w * x, wy = w * y, wz = w * z;
      if (!(w > 0)) continue;  // also keeps NaN coordinates out
      s[0] += w;
      s[1] += wx;
      s[2] += wy;
      s[3] += wz;
      s[4] += wx * x;
      s[5] += wx * y;
      s[6] += wx * z;
      s[7] += wy * y;
      s[8] += wy * z;
      s[9] += wz * z;
    }
    for (int j = 0; j < 10; ++j) S[j] += s[j];
  }
  const double sw = S[0];
  if (!(sw > 0)) return false;
  const double mx = S[1] / sw, my = S[2] / sw, mz = S[3] / sw;
  Eigen::Matrix3d cov;
  cov << S[4] / sw - mx * mx, S[5] / sw - mx * my, S[6] / sw - mx * mz, S[5] / sw - mx * my, S[7] / sw - my * my,
      S[8] / sw - my * mz, S[6] / sw - mx * mz, S[8] / sw - my * mz, S[9] / sw - mz * mz;
  const Eigen::Vector3d c(mx + ox, my + oy, mz + oz);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(cov);
  if (es.info() != Eigen::Success) return false;
  Eigen::Vector3d nrm = es.eigenvectors().col(0);
  if (!(es.eigenvalues()(1) > 1e-12)) return false;  // collinear
  if (nrm.dot(c) > 0) nrm = -nrm;
  out->normal = nrm.normalized();
  out->distance_m = -out->normal.dot(c);
  if (centroid_out) *centroid_out = c;
  return true;
}

}  // namespace

namespace plane_stages {
bool fitPlaneAmplitudeWeighted(const Frame& g, const std::vector<std::uint32_t>& px, Plane* out) {
  return fitPlaneImpl(
      g, px.data(), px.size(), [&](size_t k) { return weightOf(g, px[k]); }, out, nullptr);
}
}  // namespace plane_stages

bool fitPlane(const Frame& f, const std::vector<std::uint32_t>& pixels, const std::vector<float>* weights, Plane* out,
              Eigen::Vector3d* centroid_out) {
  if (weights)
    return fitPlaneImpl(
        f, pixels.data(), pixels.size(), [&](size_t k) { return (*weights)[k]; }, out, centroid_out);
  return fitPlaneImpl(
      f, pixels.data(), pixels.size(), [](size_t) { return 1.0f; }, out, centroid_out);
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
  using namespace plane_stages;
  if (f.size() == 0) return {};
  const int s = decimationStep(f, p_.target_analysis_points);
  if (s > 1) decimate(f, s, grid_);
  const Frame& g = s > 1 ? grid_ : f;  // the analysis grid
  // The normal baseline is normal_step_px full-resolution pixels, whatever the decimation.
  const int gstep = std::max(1, static_cast<int>(std::lround(double(p_.normal_step_px) / s)));
  computeNormals(g, gstep, p_.max_depth_jump_mm * s, normals_);
  NormalBins bins;
  if (!binNormals(g, normals_, p_.bin_deg, lut_, lut_bin_deg_, bin_of_, bins)) return {};
  const std::vector<int> peaks = histogramPeaks(bins, p_.peak_fraction);
  std::vector<GridPlane> planes = growPlanes(g, s, normals_, bins, peaks, p_, label_, link_, scratch_);
  mergeCoplanar(g, p_, planes);
  return measureInliers(f, g, s, planes, p_, label_);
}

namespace plane_stages {

bool binNormals(const Frame& g, const NormalMap& normals, double bin_deg, std::vector<std::int16_t>& lut,
                double& lut_bin_deg, std::vector<int>& bin_of, NormalBins& out) {
  // --- 2-D histogram of the normal angles, weighted by amplitude (the Hough-like step) ---
  const size_t N = g.size();
  const int nb = static_cast<int>(std::ceil(180.0 / bin_deg));
  // Angle bin of a tangent t = n_x / -n_z without atan: t is compressed to q = t / (1 + |t|)
  // in (-1, 1) and looked up in a table (bin edges exact to ~0.01 degree).
  constexpr int kLut = 8192;
  if (lut_bin_deg != bin_deg) {
    lut.resize(kLut);
    for (int k = 0; k < kLut; ++k) {
      const double q = -1.0 + (k + 0.5) * 2.0 / kLut;
      const double t = q / (1.0 - std::fabs(q));
      lut[k] = static_cast<std::int16_t>(
          std::clamp(static_cast<int>((std::atan(t) * 180 / M_PI + 90.0) / bin_deg), 0, nb - 1));
    }
    lut_bin_deg = bin_deg;
  }
  // With t = n_x / -n_z the compressed tangent is q = t / (1 + |t|) = n_x / (|n_x| - n_z).
  auto lutIndex = [](float q) { return std::clamp(static_cast<int>((q + 1.0f) * (kLut / 2)), 0, kLut - 1); };
  const size_t NB = static_cast<size_t>(nb) * nb;
  // One pass: each pixel's bin, the weighted histogram and the bin counts (for the counting
  // sort below). Four interleaved single-precision histograms (summed in double) break the
  // dependency chains of neighbouring pixels in the same bin.
  std::vector<float> hist4(4 * NB, 0.0f);
  out.nb = nb;
  std::vector<std::uint32_t>& bin_start = out.bin_start;
  std::vector<std::uint32_t>& bin_px = out.bin_px;
  bin_start.assign(NB + 1, 0);
  bin_of.resize(N);
  auto addPixel = [&](size_t i, int qx_index, int qy_index) {
    const int b = lut[qy_index] * nb + lut[qx_index];
    bin_of[i] = b;
    hist4[(i & 3) * NB + static_cast<size_t>(b)] += weightOf(g, i);
    ++bin_start[b + 1];
  };
  size_t i0 = 0;
#ifdef __SSE2__
  {
    // Four normals at a time: the two compressed tangents with one division each.
    const __m128 vabs = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff)), vgraze = _mm_set1_ps(-1e-3f);
    const __m128 one = _mm_set1_ps(1.0f), half = _mm_set1_ps(kLut / 2);
    const Point3f* nrm = reinterpret_cast<const Point3f*>(normals.normals.data());
    static_assert(sizeof(Eigen::Vector3f) == sizeof(Point3f), "packed normals expected");
    alignas(16) std::int32_t ix[4], iy[4];
    for (; i0 + 4 <= N; i0 += 4) {
      __m128 X, Y, Z;
      load4(nrm + i0, X, Y, Z);
      const int ok = _mm_movemask_ps(_mm_cmplt_ps(Z, vgraze));  // no normal (NaN) or grazing: out
      if (!ok) {
        bin_of[i0] = bin_of[i0 + 1] = bin_of[i0 + 2] = bin_of[i0 + 3] = -1;
        continue;
      }
      const __m128 qx = _mm_div_ps(X, _mm_sub_ps(_mm_and_ps(X, vabs), Z));
      const __m128 qy = _mm_div_ps(Y, _mm_sub_ps(_mm_and_ps(Y, vabs), Z));
      _mm_store_si128(reinterpret_cast<__m128i*>(ix), _mm_cvttps_epi32(_mm_mul_ps(_mm_add_ps(qx, one), half)));
      _mm_store_si128(reinterpret_cast<__m128i*>(iy), _mm_cvttps_epi32(_mm_mul_ps(_mm_add_ps(qy, one), half)));
      for (int j = 0; j < 4; ++j) {
        if (ok >> j & 1) addPixel(i0 + j, std::clamp(ix[j], 0, kLut - 1), std::clamp(iy[j], 0, kLut - 1));
        else bin_of[i0 + j] = -1;
      }
    }
  }
#endif
  for (size_t i = i0; i < N; ++i) {
    const Eigen::Vector3f& n = normals.normals[i];
    if (!(n.z() < -1e-3f)) {  // no normal, or grazing
      bin_of[i] = -1;
      continue;
    }
    addPixel(i, lutIndex(n.x() / (std::fabs(n.x()) - n.z())), lutIndex(n.y() / (std::fabs(n.y()) - n.z())));
  }
  std::vector<double>& hist = out.hist;
  hist.assign(NB, 0.0);
  double& total = out.total;
  total = 0;
  for (size_t b = 0; b < NB; ++b)
    total += (hist[b] = double(hist4[b]) + hist4[NB + b] + hist4[2 * NB + b] + hist4[3 * NB + b]);
  if (!(total > 0)) return false;
  // Pixels bucketed by bin (counting sort) so that a peak's points are gathered without
  // scanning the frame.
  for (size_t b = 0; b < NB; ++b) bin_start[b + 1] += bin_start[b];
  bin_px.resize(bin_start[NB]);
  {
    std::vector<std::uint32_t> fillpos(bin_start.begin(), bin_start.end() - 1);
    for (size_t i = 0; i < N; ++i)
      if (bin_of[i] >= 0) bin_px[fillpos[bin_of[i]]++] = static_cast<std::uint32_t>(i);
  }
  return true;
}

std::vector<int> histogramPeaks(const NormalBins& bins, double peak_fraction) {
  const int nb = bins.nb;
  const std::vector<double>& hist = bins.hist;
  const double total = bins.total;
  std::vector<int> peaks;
  for (int by = 0; by < nb; ++by)
    for (int bx = 0; bx < nb; ++bx) {
      const double v = hist[by * nb + bx];
      if (v < peak_fraction * total) continue;
      bool is_max = true;
      for (int dy = -1; dy <= 1 && is_max; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          int x = bx + dx, y = by + dy;
          if ((dx || dy) && x >= 0 && y >= 0 && x < nb && y < nb) {
            double o = hist[y * nb + x];
            if (o > v || (o == v && (y * nb + x) < (by * nb + bx))) {
              is_max = false;
              break;
            }
          }
        }
      if (is_max) peaks.push_back(by * nb + bx);
    }
  std::sort(peaks.begin(), peaks.end(), [&](int a, int b) { return hist[a] > hist[b]; });
  return peaks;
}

}  // namespace plane_stages

}  // namespace tofgate
