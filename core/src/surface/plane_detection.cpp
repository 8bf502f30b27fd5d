#include "tofgate/surface/plane_detection.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "../simd_points.h"

namespace tofgate {

namespace {
#ifdef __SSE2__
using simd::load4;
using simd::near4;
#endif
inline Eigen::Vector3f vec(const Point3f& p) { return {p.x, p.y, p.z}; }
inline double deg2rad(double d) { return d * M_PI / 180.0; }

float weightOf(const Frame& f, size_t i) {
  if (f.amplitude_kind != AmplitudeKind::Tof) return 1.0f;
  float a = f.amplitude[i];
  return a > 0 ? a * a : 0.0f;
}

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

/// Per-plane sums of the full-resolution inlier pass: the plane and its in-plane axes in
/// single precision, the inlier tolerance, and the running sums (single within a row, double
/// across rows).
struct InlierAcc {
  float nx, ny, nz, d, tight;
  float axx, axy, axz, ayx, ayy, ayz;
  float lo0 = INFINITY, lo1 = INFINITY, hi0 = -INFINITY, hi1 = -INFINITY;
  float rss = 0, rcx = 0, rcy = 0, rcz = 0;  // this row
  double ss = 0, cx = 0, cy = 0, cz = 0;     // all rows
  size_t n = 0;
  void flushRow() {
    ss += rss; cx += rcx; cy += rcy; cz += rcz;
    rss = rcx = rcy = rcz = 0;
  }

  /// Adds the inliers (|height| <= tight; invalid pixels are NaN and never inliers) among
  /// count consecutive points. Branch-free: inliers and outliers interleave on noisy surfaces.
  void addRun(const Point3f* p, int count) {
    int u = 0;
#ifdef __SSE2__
    const __m128 vnx = _mm_set1_ps(nx), vny = _mm_set1_ps(ny), vnz = _mm_set1_ps(nz), vd = _mm_set1_ps(d);
    const __m128 vaxx = _mm_set1_ps(axx), vaxy = _mm_set1_ps(axy), vaxz = _mm_set1_ps(axz);
    const __m128 vayx = _mm_set1_ps(ayx), vayy = _mm_set1_ps(ayy), vayz = _mm_set1_ps(ayz);
    const __m128 vtight = _mm_set1_ps(tight), vabs = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    const __m128 vinf = _mm_set1_ps(INFINITY), vninf = _mm_set1_ps(-INFINITY);
    __m128 sh = _mm_setzero_ps(), sx = _mm_setzero_ps(), sy = _mm_setzero_ps(), sz = _mm_setzero_ps();
    __m128 l0 = vinf, l1 = vinf, h0 = vninf, h1 = vninf;
    for (; u + 4 <= count; u += 4) {
      __m128 X, Y, Z;
      load4(p + u, X, Y, Z);
      const __m128 h = _mm_add_ps(_mm_add_ps(_mm_mul_ps(vnx, X), _mm_mul_ps(vny, Y)), _mm_add_ps(_mm_mul_ps(vnz, Z), vd));
      const __m128 in = _mm_cmple_ps(_mm_and_ps(h, vabs), vtight);  // false for NaN
      static constexpr std::uint8_t kBits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
      n += kBits[_mm_movemask_ps(in)];
      sh = _mm_add_ps(sh, _mm_and_ps(in, _mm_mul_ps(h, h)));
      sx = _mm_add_ps(sx, _mm_and_ps(in, X));
      sy = _mm_add_ps(sy, _mm_and_ps(in, Y));
      sz = _mm_add_ps(sz, _mm_and_ps(in, Z));
      const __m128 px = _mm_add_ps(_mm_add_ps(_mm_mul_ps(vaxx, X), _mm_mul_ps(vaxy, Y)), _mm_mul_ps(vaxz, Z));
      const __m128 py = _mm_add_ps(_mm_add_ps(_mm_mul_ps(vayx, X), _mm_mul_ps(vayy, Y)), _mm_mul_ps(vayz, Z));
      l0 = _mm_min_ps(l0, _mm_or_ps(_mm_and_ps(in, px), _mm_andnot_ps(in, vinf)));
      h0 = _mm_max_ps(h0, _mm_or_ps(_mm_and_ps(in, px), _mm_andnot_ps(in, vninf)));
      l1 = _mm_min_ps(l1, _mm_or_ps(_mm_and_ps(in, py), _mm_andnot_ps(in, vinf)));
      h1 = _mm_max_ps(h1, _mm_or_ps(_mm_and_ps(in, py), _mm_andnot_ps(in, vninf)));
    }
    alignas(16) float b[4][4], mm[4][4];
    _mm_store_ps(b[0], sh); _mm_store_ps(b[1], sx); _mm_store_ps(b[2], sy); _mm_store_ps(b[3], sz);
    _mm_store_ps(mm[0], l0); _mm_store_ps(mm[1], h0); _mm_store_ps(mm[2], l1); _mm_store_ps(mm[3], h1);
    for (int j = 0; j < 4; ++j) {
      rss += b[0][j]; rcx += b[1][j]; rcy += b[2][j]; rcz += b[3][j];
      lo0 = std::min(lo0, mm[0][j]); hi0 = std::max(hi0, mm[1][j]);
      lo1 = std::min(lo1, mm[2][j]); hi1 = std::max(hi1, mm[3][j]);
    }
#endif
    for (; u < count; ++u) {
      const Point3f& q = p[u];
      const float h = nx * q.x + ny * q.y + nz * q.z + d;
      const bool in = std::fabs(h) <= tight;
      n += in;
      const float x = axx * q.x + axy * q.y + axz * q.z, y = ayx * q.x + ayy * q.y + ayz * q.z;
      rss += in ? h * h : 0.0f;
      rcx += in ? q.x : 0.0f;
      rcy += in ? q.y : 0.0f;
      rcz += in ? q.z : 0.0f;
      lo0 = std::min(lo0, in ? x : INFINITY); hi0 = std::max(hi0, in ? x : -INFINITY);
      lo1 = std::min(lo1, in ? y : INFINITY); hi1 = std::max(hi1, in ? y : -INFINITY);
    }
  }
  bool isInlier(const Point3f& q) const { return std::fabs(nx * q.x + ny * q.y + nz * q.z + d) <= tight; }
};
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
        pl = vec(a); pr = vec(b); pu = vec(cu); pd = vec(cd);
      }
    }
    if (!fast && (!pick(u, v, -1, 0, pc, &pl) || !pick(u, v, 1, 0, pc, &pr) ||
                  !pick(u, v, 0, -1, pc, &pu) || !pick(u, v, 0, 1, pc, &pd)))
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
      s[0] += w; s[1] += wx; s[2] += wy; s[3] += wz;
      s[4] += wx * x; s[5] += wx * y; s[6] += wx * z; s[7] += wy * y; s[8] += wy * z; s[9] += wz * z;
    }
    for (int j = 0; j < 10; ++j) S[j] += s[j];
  }
  const double sw = S[0];
  if (!(sw > 0)) return false;
  const double mx = S[1] / sw, my = S[2] / sw, mz = S[3] / sw;
  Eigen::Matrix3d cov;
  cov << S[4] / sw - mx * mx, S[5] / sw - mx * my, S[6] / sw - mx * mz,
         S[5] / sw - mx * my, S[7] / sw - my * my, S[8] / sw - my * mz,
         S[6] / sw - mx * mz, S[8] / sw - my * mz, S[9] / sw - mz * mz;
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

/// The detector's fit: weights = squared ToF amplitude (1 without a ToF amplitude).
bool fitPlaneAmplitudeWeighted(const Frame& g, const std::vector<std::uint32_t>& px, Plane* out) {
  return fitPlaneImpl(g, px.data(), px.size(), [&](size_t k) { return weightOf(g, px[k]); }, out, nullptr);
}
}  // namespace

bool fitPlane(const Frame& f, const std::vector<std::uint32_t>& pixels,
              const std::vector<float>* weights, Plane* out, Eigen::Vector3d* centroid_out) {
  if (weights) return fitPlaneImpl(f, pixels.data(), pixels.size(), [&](size_t k) { return (*weights)[k]; }, out, centroid_out);
  return fitPlaneImpl(f, pixels.data(), pixels.size(), [](size_t) { return 1.0f; }, out, centroid_out);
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
  const int s = decimationStep(f, p_.target_analysis_points);
  if (s > 1) decimate(f, s, grid_);
  const Frame& g = s > 1 ? grid_ : f;  // the analysis grid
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
  // With t = n_x / -n_z the compressed tangent is q = t / (1 + |t|) = n_x / (|n_x| - n_z).
  auto lutIndex = [](float q) { return std::clamp(static_cast<int>((q + 1.0f) * (kLut / 2)), 0, kLut - 1); };
  const size_t NB = static_cast<size_t>(nb) * nb;
  // One pass: each pixel's bin, the weighted histogram and the bin counts (for the counting
  // sort below). Four interleaved single-precision histograms (summed in double) break the
  // dependency chains of neighbouring pixels in the same bin.
  std::vector<float> hist4(4 * NB, 0.0f);
  std::vector<std::uint32_t> bin_start(NB + 1, 0), bin_px;
  bin_of_.resize(N);
  auto addPixel = [&](size_t i, int qx_index, int qy_index) {
    const int b = lut_[qy_index] * nb + lut_[qx_index];
    bin_of_[i] = b;
    hist4[(i & 3) * NB + static_cast<size_t>(b)] += weightOf(g, i);
    ++bin_start[b + 1];
  };
  size_t i0 = 0;
#ifdef __SSE2__
  {
    // Four normals at a time: the two compressed tangents with one division each.
    const __m128 vabs = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff)), vgraze = _mm_set1_ps(-1e-3f);
    const __m128 one = _mm_set1_ps(1.0f), half = _mm_set1_ps(kLut / 2);
    const Point3f* nrm = reinterpret_cast<const Point3f*>(normals_.normals.data());
    static_assert(sizeof(Eigen::Vector3f) == sizeof(Point3f), "packed normals expected");
    alignas(16) std::int32_t ix[4], iy[4];
    for (; i0 + 4 <= N; i0 += 4) {
      __m128 X, Y, Z;
      load4(nrm + i0, X, Y, Z);
      const int ok = _mm_movemask_ps(_mm_cmplt_ps(Z, vgraze));  // no normal (NaN) or grazing: out
      if (!ok) {
        bin_of_[i0] = bin_of_[i0 + 1] = bin_of_[i0 + 2] = bin_of_[i0 + 3] = -1;
        continue;
      }
      const __m128 qx = _mm_div_ps(X, _mm_sub_ps(_mm_and_ps(X, vabs), Z));
      const __m128 qy = _mm_div_ps(Y, _mm_sub_ps(_mm_and_ps(Y, vabs), Z));
      _mm_store_si128(reinterpret_cast<__m128i*>(ix), _mm_cvttps_epi32(_mm_mul_ps(_mm_add_ps(qx, one), half)));
      _mm_store_si128(reinterpret_cast<__m128i*>(iy), _mm_cvttps_epi32(_mm_mul_ps(_mm_add_ps(qy, one), half)));
      for (int j = 0; j < 4; ++j) {
        if (ok >> j & 1)
          addPixel(i0 + j, std::clamp(ix[j], 0, kLut - 1), std::clamp(iy[j], 0, kLut - 1));
        else
          bin_of_[i0 + j] = -1;
      }
    }
  }
#endif
  for (size_t i = i0; i < N; ++i) {
    const Eigen::Vector3f& n = normals_.normals[i];
    if (!(n.z() < -1e-3f)) {  // no normal, or grazing
      bin_of_[i] = -1;
      continue;
    }
    addPixel(i, lutIndex(n.x() / (std::fabs(n.x()) - n.z())), lutIndex(n.y() / (std::fabs(n.y()) - n.z())));
  }
  std::vector<double> hist(NB);
  double total = 0;
  for (size_t b = 0; b < NB; ++b)
    total += (hist[b] = double(hist4[b]) + hist4[NB + b] + hist4[2 * NB + b] + hist4[3 * NB + b]);
  if (!(total > 0)) return result;
  // Pixels bucketed by bin (counting sort) so that a peak's points are gathered without
  // scanning the frame.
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

  // Depth continuity between 4-neighbours, once per frame: bit 0 = continuous with the right
  // neighbour, bit 1 = with the one below (both valid and within the depth jump; 0 at the
  // last column / row, so the fill needs no bounds checks except above the first row).
  link_.assign(N, 0);
  {
    auto near = [&](const Point3f& a, const Point3f& b) {
      const float dx = a.x - b.x, dy = a.y - b.y, dz = a.z - b.z;
      return dx * dx + dy * dy + dz * dz <= jump2;  // false if either is invalid (NaN)
    };
    for (int v = 0; v < H; ++v) {
      const Point3f* row = &g.points[static_cast<size_t>(v) * W];
      std::uint8_t* lrow = &link_[static_cast<size_t>(v) * W];
      for (int u = 0; u < W; ++u) {
        const bool r = u + 1 < W && near(row[u], row[u + 1]);
        const bool d = v + 1 < H && near(row[u], row[u + W]);
        lrow[u] = static_cast<std::uint8_t>(r | (d << 1));
      }
    }
  }
  // Flood fill (breadth first) from seed over continuous neighbours; accept(j) decides
  // membership. out_px is the queue. Branch-free per neighbour (which neighbours join is
  // unpredictable on noisy surfaces): a neighbour without a link reads the pixel itself,
  // which is labelled already, and every candidate is written and counted only if it joins.
  scratch_.resize(N + 4);  // the fill's queue and the peak's members (grows only)
  std::uint32_t* const queue = scratch_.data();
  auto fill = [&](std::uint32_t seed, auto&& accept, std::vector<std::uint32_t>& out_px, int mark) {
    queue[0] = seed;
    label_[seed] = mark;
    size_t n = 1;
    const std::uint32_t uW = static_cast<std::uint32_t>(W);
    auto visit = [&](bool linked, std::uint32_t i, std::uint32_t j) {
      const std::uint32_t k = linked ? j : i;
      const bool join = (label_[k] == -1) & accept(k);
      label_[k] += static_cast<std::int32_t>(join) * (mark + 1);  // join implies label -1
      queue[n] = k;
      n += join;
    };
    for (size_t head = 0; head < n; ++head) {
      const std::uint32_t i = queue[head];
      const std::uint8_t l = link_[i];
      visit(l & 1, i, i + 1);
      visit(l & 2, i, i + uW);
      visit(i > 0 && (link_[i - (i > 0)] & 1), i, i - 1);  // the first column's left link is 0
      visit(i >= uW && (link_[i >= uW ? i - uW : i] & 2), i, i - uW);
    }
    out_px.assign(queue, queue + n);
  };
  auto unlabel = [&](const std::vector<std::uint32_t>& px) {
    for (auto i : px) label_[i] = -1;
  };

  std::vector<std::uint32_t> members, filled;
  int attempts = 0;
  const int max_attempts = 2 * p_.max_planes;
  for (int peak : peaks) {
    if (static_cast<int>(gplanes.size()) >= p_.max_planes || attempts >= max_attempts) break;
    const int px0 = peak % nb, py0 = peak / nb;
    while (static_cast<int>(gplanes.size()) < p_.max_planes && attempts < max_attempts) {
      // The peak's free points (its 3x3 bins), gathered branch-free.
      size_t nm = 0;
      for (int by = std::max(0, py0 - 1); by <= std::min(nb - 1, py0 + 1); ++by)
        for (int bx = std::max(0, px0 - 1); bx <= std::min(nb - 1, px0 + 1); ++bx) {
          const size_t b = static_cast<size_t>(by) * nb + bx;
          for (std::uint32_t k = bin_start[b]; k < bin_start[b + 1]; ++k) {
            const std::uint32_t i = bin_px[k];
            queue[nm] = i;
            nm += (label_[i] == -1) & !tried[i];
          }
        }
      members.assign(queue, queue + nm);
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
        const bool no_normal = !(n.z() == n.z());  // missing normals are NaN in all components
        return ((n.dot(nref) >= cos_fill) & (dist <= loose)) | (no_normal & (dist <= no_normal_tol));
      }, filled, mark);
      if (static_cast<int>(filled.size()) < p_.min_points) {
        unlabel(filled);
        for (auto i : filled) tried[i] = 1;
        tried[seed] = 1;
        continue;
      }
      Plane pl;
      if (!fitPlaneAmplitudeWeighted(g, filled, &pl)) {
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
      const float tightf = static_cast<float>(tight), df = static_cast<float>(pl.distance_m);
      fill(seed, [&](std::uint32_t j) {
        const Point3f& p = g.points[j];
        const Eigen::Vector3f& n = normals_.normals[j];
        const bool no_normal = !(n.z() == n.z());
        return (std::fabs(nf.x() * p.x + nf.y() * p.y + nf.z() * p.z + df) <= tightf) & (no_normal | (n.dot(nf) >= cos_loose));
      }, filled, mark);
      if (static_cast<int>(filled.size()) < p_.min_points) {
        unlabel(filled);
        for (auto i : filled) tried[i] = 1;
        tried[seed] = 1;
        continue;
      }
      fitPlaneAmplitudeWeighted(g, filled, &pl);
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
        if (fitPlaneAmplitudeWeighted(g, uni, &pu)) {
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
  // which at <= 7000 points is accurate to a small fraction of a degree). Each full-resolution
  // pixel takes the label of the grid cell it was decimated into; cells without a plane are
  // skipped whole. Per pixel in single precision (heights of ~1 m to 0.1 um), sums per row
  // in single and across rows in double. ---
  const size_t P = gplanes.size();
  std::vector<DetectedPlane> dps(P);
  std::vector<InlierAcc> acc(P);
  std::vector<PlaneAxes> axes;
  axes.reserve(P);
  for (size_t k = 0; k < P; ++k) {
    dps[k].plane = gplanes[k].plane;
    axes.emplace_back(dps[k].plane.normal);
    InlierAcc& a = acc[k];
    const Eigen::Vector3d& n = dps[k].plane.normal;
    a.nx = float(n.x()); a.ny = float(n.y()); a.nz = float(n.z());
    a.d = float(dps[k].plane.distance_m);
    a.tight = float(std::max(p_.fill_tight_sigma * gplanes[k].rms, p_.fill_tight_min_mm * 1e-3));
    a.axx = float(axes[k].ax.x()); a.axy = float(axes[k].ax.y()); a.axz = float(axes[k].ax.z());
    a.ayx = float(axes[k].ay.x()); a.ayy = float(axes[k].ay.y()); a.ayz = float(axes[k].ay.z());
  }
  label_.assign(N, -1);
  for (size_t k = 0; k < P; ++k)
    for (auto i : gplanes[k].px) label_[i] = static_cast<int>(k);
  const int FW = f.width, FH = f.height;
  for (int v = 0; v < FH; ++v) {
    const int gv = std::min(v / s, H - 1);
    const int* lrow = &label_[static_cast<size_t>(gv) * W];
    const Point3f* prow = &f.points[static_cast<size_t>(v) * FW];
    for (int gu = 0; gu < W;) {
      const int k = lrow[gu];
      if (k < 0) {
        ++gu;
        continue;
      }
      // A run of cells of the same plane.
      int gu1 = gu + 1;
      while (gu1 < W && lrow[gu1] == k) ++gu1;
      InlierAcc& a = acc[static_cast<size_t>(k)];
      const int u0 = gu * s, u1 = gu1 < W ? gu1 * s : FW;
      a.addRun(prow + u0, u1 - u0);
      if (p_.keep_pixels)
        for (int u = u0; u < u1; ++u)
          if (a.isInlier(prow[u])) dps[k].pixels.push_back(static_cast<std::uint32_t>(static_cast<size_t>(v) * FW + u));
      gu = gu1;
    }
    for (InlierAcc& a : acc) a.flushRow();
  }
  for (size_t k = 0; k < P; ++k) {
    const InlierAcc& a = acc[k];
    DetectedPlane& dp = dps[k];
    if (a.n < 3) continue;
    dp.inliers = a.n;
    dp.rms_mm = 1e3 * std::sqrt(a.ss / a.n);
    dp.centroid = Eigen::Vector3d(a.cx, a.cy, a.cz) / static_cast<double>(a.n);
    const double lo[2] = {a.lo0, a.lo1}, hi[2] = {a.hi0, a.hi1};
    axes[k].boxCorners(dp.plane, lo, hi, dp.bbox_corners);
    dp.bbox_size_m[0] = hi[0] - lo[0];
    dp.bbox_size_m[1] = hi[1] - lo[1];
    result.push_back(std::move(dp));
  }
  std::sort(result.begin(), result.end(),
            [](const DetectedPlane& a, const DetectedPlane& b) { return a.inliers > b.inliers; });
  return result;
}

}  // namespace tofgate
