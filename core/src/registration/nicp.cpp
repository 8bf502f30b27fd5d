#include "tofgate/registration/nicp.h"

#include <Eigen/Sparse>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#ifdef TOFGATE_HAVE_CHOLMOD
#include <Eigen/CholmodSupport>
#endif
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>

#include "nicp_geometry.h"
#include "pcg_with_factor.h"
#include "tofgate/registration/marker_field.h"
#include "tofgate/stats.h"
#include "tofgate/surface/mask_ops.h"
#include "tofgate/surface/plane_detection.h"

namespace tofgate {

namespace {

using Vec3 = Eigen::Vector3d;
using nicp_detail::Cloud;
using nicp_detail::Influence;
using nicp_detail::PointGrid;
using nicp_detail::makeCloud;
using nicp_detail::markerInfluence;
using nicp_detail::medianSpacing;
using Clock = std::chrono::steady_clock;
constexpr double kScaleMm = 100.0;  // solver units: 100 mm

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Fixed-pattern assembly of (AᵀA): block offsets into the value array.
struct System {
  Eigen::SparseMatrix<double> A;
  std::vector<int> diag_off;  // per node: 4 column starts (row 4i)
  std::vector<int> e_ij, e_ji;  // per edge: 4 column starts of blocks (i,j) and (j,i)
};

int offsetOf(const Eigen::SparseMatrix<double>& A, int row, int col) {
  const int* inner = A.innerIndexPtr();
  const int b = A.outerIndexPtr()[col], e = A.outerIndexPtr()[col + 1];
  return static_cast<int>(std::lower_bound(inner + b, inner + e, row) - inner);
}

System buildPattern(int n, const std::vector<std::pair<int, int>>& edges) {
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(16 * (n + 2 * edges.size()));
  auto block = [&](int bi, int bj) {
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) t.emplace_back(4 * bi + r, 4 * bj + c, 1.0);
  };
  for (int i = 0; i < n; ++i) block(i, i);
  for (auto& e : edges) {
    block(e.first, e.second);
    block(e.second, e.first);
  }
  System s;
  s.A.resize(4 * n, 4 * n);
  s.A.setFromTriplets(t.begin(), t.end());
  s.A.makeCompressed();
  s.diag_off.resize(4 * n);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 4; ++c) s.diag_off[4 * i + c] = offsetOf(s.A, 4 * i, 4 * i + c);
  s.e_ij.resize(4 * edges.size());
  s.e_ji.resize(4 * edges.size());
  for (size_t k = 0; k < edges.size(); ++k)
    for (int c = 0; c < 4; ++c) {
      s.e_ij[4 * k + c] = offsetOf(s.A, 4 * edges[k].first, 4 * edges[k].second + c);
      s.e_ji[4 * k + c] = offsetOf(s.A, 4 * edges[k].second, 4 * edges[k].first + c);
    }
  return s;
}

}  // namespace

const char* toString(NicpSolver s) {
  switch (s) {
    case NicpSolver::SimplicialLDLT: return "ldlt";
    case NicpSolver::Cholmod: return "cholmod";
    case NicpSolver::WarmCG: return "warm-cg";
  }
  return "?";
}

bool parseNicpSolver(const std::string& s, NicpSolver* out) {
  for (auto v : {NicpSolver::SimplicialLDLT, NicpSolver::Cholmod, NicpSolver::WarmCG})
    if (s == toString(v)) {
      *out = v;
      return true;
    }
  return false;
}

bool cholmodAvailable() {
#ifdef TOFGATE_HAVE_CHOLMOD
  return true;
#else
  return false;
#endif
}

const char* toString(Correspondence c) {
  switch (c) {
    case Correspondence::Auto: return "auto";
    case Correspondence::Euclidean: return "euclidean";
    case Correspondence::NormalShooting: return "normal-shooting";
    case Correspondence::StaticMarkers: return "static-markers";
    case Correspondence::DynamicMarkers: return "dynamic-markers";
  }
  return "?";
}

bool parseCorrespondence(const std::string& s, Correspondence* out) {
  for (auto c : {Correspondence::Euclidean, Correspondence::NormalShooting, Correspondence::StaticMarkers,
                 Correspondence::DynamicMarkers})
    if (s == toString(c)) {
      *out = c;
      return true;
    }
  return false;
}

namespace {
NicpResult registerImpl(const Frame& source, const Frame& target, const std::vector<Marker>& source_markers,
                        const std::vector<Marker>& target_markers, const NicpParams& prm, const Frame* source_truth,
                        const std::function<void(const NicpProgress&)>& progress, const std::atomic<bool>* cancel,
                        const Frame* initial);
}  // namespace

NicpResult registerNonRigid(const Frame& source, const Frame& target, const std::vector<Marker>& source_markers,
                            const std::vector<Marker>& target_markers, const NicpParams& prm,
                            const Frame* source_truth, const std::function<void(const NicpProgress&)>& progress,
                            const std::atomic<bool>* cancel) {
  const size_t fine = std::clamp<size_t>(prm.fine_stages, 1, prm.stiffness.size());
  if (!prm.coarse_to_fine || prm.stiffness.size() <= fine || source.width < 40 || source.height < 40)
    return registerImpl(source, target, source_markers, target_markers, prm, source_truth, progress, cancel, nullptr);
  // Coarse to fine: the first stiffness stages on the 2x-decimated grid, the last fine_stages
  // at full resolution, started from the coarse result (each full-resolution point starts
  // translated like its coarse parent pixel).
  const auto t0 = Clock::now();
  Frame coarse((source.width + 1) / 2, (source.height + 1) / 2);
  for (int v = 0; v < coarse.height; ++v)
    for (int u = 0; u < coarse.width; ++u) coarse.at(u, v) = source.at(2 * u, 2 * v);
  NicpParams cp = prm;
  cp.coarse_to_fine = false;
  cp.stiffness.resize(prm.stiffness.size() - fine);
  auto part = [&](double lo, double hi) {
    return [&progress, lo, hi](const NicpProgress& p) {
      if (progress) progress({lo + (hi - lo) * p.fraction, p.stage});
    };
  };
  NicpResult c = registerImpl(coarse, target, source_markers, target_markers, cp, nullptr, part(0, 0.5), cancel, nullptr);
  if (c.cancelled) return c;
  Frame init(source.width, source.height);
  for (int v = 0; v < source.height; ++v)
    for (int u = 0; u < source.width; ++u) {
      const Point3f& s = coarse.at(u / 2, v / 2);
      const Point3f& r = c.registered.at(u / 2, v / 2);
      if (s.valid() && r.valid()) init.at(u, v) = Point3f{r.x - s.x, r.y - s.y, r.z - s.z};  // displacement, m
    }
  NicpParams fp = prm;
  fp.coarse_to_fine = false;
  fp.stiffness.assign(prm.stiffness.end() - fine, prm.stiffness.end());
  NicpResult f = registerImpl(source, target, source_markers, target_markers, fp, source_truth, part(0.5, 1.0), cancel, &init);
  f.iterations += c.iterations;
  f.solve_seconds += c.solve_seconds;
  f.rigid_fre_mm = c.rigid_fre_mm;
  f.seconds = secondsSince(t0);
  return f;
}

namespace {
NicpResult registerImpl(const Frame& source, const Frame& target, const std::vector<Marker>& source_markers,
                        const std::vector<Marker>& target_markers, const NicpParams& params, const Frame* source_truth,
                        const std::function<void(const NicpProgress&)>& progress, const std::atomic<bool>* cancel,
                        const Frame* initial) {
  const auto t0 = Clock::now();
  NicpParams prm = params;
  NicpResult res;
  // Cancel: checked between the stages of an iteration and every 2048 points of the
  // correspondence search (a few ms each). The one step that cannot stop is a sparse numeric
  // factorisation (CHOLMOD's has no interrupt): 0.3-0.4 s on the 8.5 k-point bench pair, up to
  // 3 per registration; make bench measures cancel -> return.
  auto cancelRequested = [&] {
    if (cancel && cancel->load(std::memory_order_relaxed)) res.cancelled = true;
    return res.cancelled;
  };
  const Cloud src = makeCloud(source), tgt = makeCloud(target);
  if (src.p.size() < 10) throw RegistrationError("the source cloud has fewer than 10 valid points");
  if (tgt.p.size() < 10) throw RegistrationError("the target cloud has fewer than 10 valid points");
  // Marker pairs by id, screened (markers off the surface, implausible motions); Auto resolved.
  std::vector<int> ids;
  std::vector<Vec3> ms, mt;  // mm
  for (auto& a : source_markers)
    for (auto& b : target_markers)
      if (a.id == b.id) {
        ids.push_back(a.id);
        ms.push_back(1e3 * a.p);
        mt.push_back(1e3 * b.p);
      }
  if (!source_markers.empty() && ms.size() != source_markers.size())
    throw RegistrationError("source and target markers do not have the same ids");
  if (prm.correspondence != Correspondence::Auto && prm.correspondence != Correspondence::Euclidean && ms.size() < 3)
    throw RegistrationError(std::string(toString(prm.correspondence)) + " needs at least 3 marker pairs, got " +
                            std::to_string(ms.size()));
  if (ms.size() >= 3 && (prm.correspondence != Correspondence::Euclidean || prm.beta > 0)) {
    std::vector<Vec3> a(ms.begin(), ms.end()), b(mt.begin(), mt.end());
    hornRigid(a, b);  // throws for collinear markers
  }
  PointGrid sgrid;
  sgrid.build(src.p, 10.0);
  if (!ms.empty()) {
    std::vector<double> dist(ms.size());
    for (size_t m = 0; m < ms.size(); ++m) {
      double d = INFINITY;
      if (sgrid.nearest(ms[m], 200.0, &d) < 0) d = INFINITY;
      dist[m] = d;
    }
    const std::vector<bool> use = screenMarkerPairs(ids, ms, mt, dist, &res.warnings);
    size_t k = 0;
    for (size_t m = 0; m < ms.size(); ++m)
      if (use[m]) {
        ms[k] = ms[m];
        mt[k] = mt[m];
        ++k;
      }
    ms.resize(k);
    mt.resize(k);
  }
  res.markers_used = ms.size();
  if (prm.correspondence == Correspondence::Auto)
    prm.correspondence = ms.size() >= 3 ? Correspondence::DynamicMarkers : Correspondence::Euclidean;
  res.correspondence = prm.correspondence;
  const bool marker_strategy = prm.correspondence != Correspondence::Euclidean;
  if (marker_strategy && ms.size() < 3)
    throw RegistrationError(std::string(toString(prm.correspondence)) + " needs at least 3 marker pairs, got " +
                            std::to_string(ms.size()) + " after screening (" + std::to_string(ids.size()) + " given)");
  if (ms.size() >= 3 && ms.size() < ids.size()) {
    std::vector<Vec3> a(ms.begin(), ms.end()), b(mt.begin(), mt.end());
    hornRigid(a, b);  // the remaining ones may be collinear
  }
  if (prm.stiffness.empty()) throw RegistrationError("empty stiffness schedule");

  const int n = static_cast<int>(src.p.size());
  // Normalised coordinates: centred on the source centroid, 100 mm units.
  Vec3 c0 = Vec3::Zero();
  for (auto& p : src.p) c0 += p;
  c0 /= n;
  auto toSolver = [&](const Vec3& p) { return Vec3((p - c0) / kScaleMm); };
  auto fromSolver = [&](const Vec3& q) { return Vec3(q * kScaleMm + c0); };
  std::vector<Eigen::Vector4d> v(n);
  for (int i = 0; i < n; ++i) v[i] << toSolver(src.p[i]), 1.0;
  // Grid edges between valid 4-neighbours, each once.
  std::vector<std::pair<int, int>> edges;
  for (int i = 0; i < n; ++i) {
    const int px = src.pixel[i], u = px % src.width;
    if (u + 1 < src.width && src.index_of_pixel[px + 1] >= 0) edges.emplace_back(i, src.index_of_pixel[px + 1]);
    if (px + src.width < static_cast<int>(src.index_of_pixel.size()) && src.index_of_pixel[px + src.width] >= 0)
      edges.emplace_back(i, src.index_of_pixel[px + src.width]);
  }
  // Landmarks: the source vertex nearest each source marker.
  std::vector<int> lm_vertex;
  for (auto& m : ms) lm_vertex.push_back(sgrid.nearest(m, 200.0));
  PointGrid tgrid;
  const double spacing = medianSpacing(tgt);
  tgrid.build(tgt.p, std::max(2.0, 1.5 * spacing));

  // Initial X: identity, or Horn's rigid alignment from the markers (normal shooting); then,
  // with markers, their displacement field over the whole surface (MarkerField).
  Eigen::MatrixXd X = Eigen::MatrixXd::Zero(4 * n, 3);
  Eigen::Matrix3d R0 = Eigen::Matrix3d::Identity();
  Vec3 t0v = Vec3::Zero();
  if (prm.correspondence == Correspondence::NormalShooting && !initial) {
    double fre = 0;
    RigidTransform T = hornRigid(ms, mt, &fre);
    res.rigid_fre_mm = fre;
    R0 = T.R;
    t0v = (T.apply(c0) - c0) / kScaleMm;  // in solver coordinates: q' = R q + (R c0 + t - c0)/S
  }
  for (int i = 0; i < n; ++i) {
    X.block<3, 3>(4 * i, 0) = R0.transpose();
    X.block<1, 3>(4 * i + 3, 0) = t0v.transpose();
    if (initial) {
      const Point3f& d = initial->points[src.pixel[i]];
      if (d.valid()) X.block<1, 3>(4 * i + 3, 0) += (1e3 / kScaleMm) * Eigen::RowVector3d(d.x, d.y, d.z);
    }
  }
  // Truth error per stage (diagnostics: the border must never get worse than at the start).
  std::vector<std::uint8_t> src_border;
  if (source_truth && source_truth->size() == source.size()) src_border = borderMask(source, 3);
  auto recordStage = [&](const std::string& name) {
    if (src_border.empty()) return;
    std::vector<double> all, border;
    for (int i = 0; i < n; ++i) {
      const Point3f& t = source_truth->points[src.pixel[i]];
      if (!t.valid()) continue;
      const Vec3 p = fromSolver((v[i].transpose() * X.block<4, 3>(4 * i, 0)).transpose()) + src.raw[i] - src.p[i];
      const double e = (p - 1e3 * Vec3(t.x, t.y, t.z)).norm();
      all.push_back(e);
      if (src_border[src.pixel[i]]) border.push_back(e);
    }
    res.stages.push_back(NicpStage{name, meanOf(all), meanOf(border)});
  };
  recordStage("start");
  if (prm.marker_field && !initial && ms.size() >= 3 && prm.correspondence != Correspondence::NormalShooting) {
    // The source is warped by the field before the stiffness schedule starts: the stiffness
    // term then measures the deformation relative to the markers' field (starting from X =
    // identity on the warped points), so the first, stiff stages keep the field instead of
    // flattening it back towards a rigid motion.
    MarkerField field;
    field.fit(ms, mt);
    for (int i = 0; i < n; ++i) v[i].head<3>() = toSolver(src.p[i] + field.at(src.p[i]));
    res.marker_field = true;
    recordStage("marker field");
  }
  const Influence inf = marker_strategy && prm.correspondence != Correspondence::NormalShooting
                            ? markerInfluence(src, ms, prm)
                            : Influence{};
  System sys;
  if (prm.fixed_pattern) sys = buildPattern(n, edges);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
#ifdef TOFGATE_HAVE_CHOLMOD
  Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>> cholmod;
#endif
  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg;
  if (prm.solver == NicpSolver::Cholmod && !cholmodAvailable())
    throw RegistrationError("this build has no CHOLMOD (SuiteSparse); use the ldlt solver");
  bool analysed = false, factor_valid = false;
  double factor_alpha = NAN;  // the stiffness of the last factorisation
  Eigen::MatrixXd Xn;
  const double max_d = prm.max_distance_mm, cos_max = std::cos(prm.max_normal_angle_deg * M_PI / 180.0);
  std::vector<Vec3> cur(n), curn(n), corr(n);
  std::vector<double> w(n);
  Eigen::MatrixXd B(4 * n, 3);
  const int total_steps = static_cast<int>(prm.stiffness.size()) * prm.max_inner;
  int step = 0;
  for (size_t si = 0; si < prm.stiffness.size(); ++si) {
    const double alpha = prm.stiffness[si];
    for (int it = 0; it < prm.max_inner; ++it, ++step) {
      if (cancelRequested()) break;
      // Current positions and normals (linear part only, renormalised), in mm.
      for (int i = 0; i < n; ++i) {
        const Eigen::Matrix<double, 4, 3> Xi = X.block<4, 3>(4 * i, 0);
        cur[i] = fromSolver((v[i].transpose() * Xi).transpose());
        curn[i] = (Xi.topRows<3>().transpose() * src.n[i]).normalized();
      }
      // Dynamic marker vectors: target marker - current position of the source marker.
      std::vector<Vec3> mvec(ms.size());
      for (size_t m = 0; m < ms.size(); ++m)
        mvec[m] = prm.correspondence == Correspondence::DynamicMarkers
                      ? Vec3(mt[m] - (cur[lm_vertex[m]] + (ms[m] - src.p[lm_vertex[m]])))
                      : Vec3(mt[m] - ms[m]);
      // Correspondences and weights (the cancel flag every 2048 points: a few ms of search).
      for (int i = 0; i < n; ++i) {
        if ((i & 2047) == 0 && cancelRequested()) break;
        w[i] = 0;
        corr[i] = cur[i];
        Vec3 c;
        bool have = false;
        if (!inf.by_point.empty() && !inf.by_point[i].empty()) {
          // Marker vectors: the (inverse-distance weighted) displacement of the markers
          // driving this point, from its original (static) or current (dynamic) position.
          Vec3 d = Vec3::Zero();
          double ws = 0;
          for (auto& [m, wm] : inf.by_point[i]) {
            d += wm * mvec[m];
            ws += wm;
          }
          c = (prm.correspondence == Correspondence::StaticMarkers ? src.p[i] : cur[i]) + d / ws;
          // Snap onto the target surface near the marker-predicted point.
          double dist;
          const int q = tgrid.nearest(c, max_d, &dist);
          if (q >= 0 && !(prm.exclude_target_boundary && tgt.boundary[q])) {
            c = c - (c - tgt.p[q]).dot(tgt.n[q]) * tgt.n[q];
            // Farther than a grid spacing along the plane: beyond the target's extent.
            have = curn[i].dot(tgt.n[q]) >= cos_max && (c - tgt.p[q]).norm() <= spacing;
          }
        } else if (prm.correspondence == Correspondence::NormalShooting) {
          // Shoot along the current normal; keep the target point nearest the ray.
          double best = INFINITY;
          int bq = -1;
          for (double s = -max_d; s <= max_d; s += spacing) {
            const int q = tgrid.nearest(cur[i] + s * curn[i], 1.5 * spacing);
            if (q < 0) continue;
            const Vec3 r = tgt.p[q] - cur[i];
            const double perp = (r - r.dot(curn[i]) * curn[i]).norm();
            if (perp < best) {
              best = perp;
              bq = q;
            }
          }
          if (bq >= 0 && best < 1.5 * spacing && !(prm.exclude_target_boundary && tgt.boundary[bq])) {
            const Vec3 r = tgt.p[bq] - cur[i];
            c = cur[i] + r.dot(curn[i]) * curn[i];  // the ray's foot nearest that point
            have = curn[i].dot(tgt.n[bq]) >= cos_max;
          }
        } else {
          // Euclidean: nearest target vertex, then the closest point on its tangent plane.
          // (Every strategy drops a correspondence whose target normal is more than
          // max_normal_angle_deg from the current source normal.)
          double dist;
          const int q = tgrid.nearest(cur[i], max_d, &dist);
          if (q >= 0 && !(prm.exclude_target_boundary && tgt.boundary[q])) {
            c = cur[i] - (cur[i] - tgt.p[q]).dot(tgt.n[q]) * tgt.n[q];
            // Farther than a grid spacing along the plane from the nearest target point: the
            // point lies beyond the target's extent (a hole, the image edge, a lost flank), and
            // pulling it to that point would drag the source - no correspondence.
            have = curn[i].dot(tgt.n[q]) >= cos_max && (c - tgt.p[q]).norm() <= spacing;
          }
        }
        if (have && (c - cur[i]).norm() <= max_d) {
          w[i] = 1.0;
          corr[i] = c;
        }
      }
      if (res.cancelled) break;
      res.correspondences = 0;
      for (int i = 0; i < n; ++i) res.correspondences += w[i] > 0;
      if (res.correspondences < std::max<size_t>(10, n / 100))
        throw RegistrationError("only " + std::to_string(res.correspondences) + " of " + std::to_string(n) +
                                " source points found a correspondence (clouds too far apart, or not overlapping)");
      // Normal equations.
      const auto ts = Clock::now();
      const double a2 = alpha * alpha, g2 = prm.gamma * prm.gamma, b2 = prm.beta * prm.beta;
      B.setZero();
      auto addData = [&](int i, double ww, const Vec3& u_mm, auto&& addBlock) {
        const Vec3 u = toSolver(u_mm);
        addBlock(i, ww * v[i] * v[i].transpose());
        B.block<4, 3>(4 * i, 0) += ww * v[i] * u.transpose();
      };
      if (prm.fixed_pattern) {
        double* val = sys.A.valuePtr();
        std::fill(val, val + sys.A.nonZeros(), 0.0);
        auto addDiag = [&](int i, const Eigen::Matrix4d& M) {
          for (int c = 0; c < 4; ++c)
            for (int r = 0; r < 4; ++r) val[sys.diag_off[4 * i + c] + r] += M(r, c);
        };
        for (size_t k = 0; k < edges.size(); ++k) {
          for (int c = 0; c < 4; ++c) {
            const double g = a2 * (c == 3 ? g2 : 1.0);
            val[sys.diag_off[4 * edges[k].first + c] + c] += g;
            val[sys.diag_off[4 * edges[k].second + c] + c] += g;
            val[sys.e_ij[4 * k + c] + c] -= g;
            val[sys.e_ji[4 * k + c] + c] -= g;
          }
        }
        for (int i = 0; i < n; ++i)
          if (w[i] > 0) addData(i, w[i] * w[i], corr[i], addDiag);
        // Damping towards the current X: a locally flat patch leaves the linear part's
        // out-of-plane row in the stiffness term's null space (singular system, collapsing
        // normals); a tiny eps ||X - X_prev||^2 fixes it without biasing the step.
        for (int i = 0; i < 4 * n; ++i) val[sys.diag_off[i] + (i % 4)] += prm.damping;
        B += prm.damping * X;
        for (size_t m = 0; m < ms.size() && b2 > 0; ++m)
          if (lm_vertex[m] >= 0) addData(lm_vertex[m], b2, mt[m] - (ms[m] - src.p[lm_vertex[m]]), addDiag);
        if (cancelRequested()) break;  // before the factorisation (the one step that cannot stop)
        bool ok = true;
        // Direct solvers: the symbolic analysis of the fixed pattern once, then refactorise -
        // or, with reuse_factorisation, solve by conjugate gradients preconditioned with the
        // last factorisation when the matrix has changed little since (the same stiffness:
        // only the switched correspondences differ; an identical matrix takes one solve), and
        // refactorise only when that does not converge within reuse_max_cg iterations.
        auto factorAndSolve = [&](auto& solver) {
          if (!analysed) {
            solver.analyzePattern(sys.A);
            analysed = true;
          }
          if (prm.reuse_factorisation && factor_valid && factor_alpha == alpha) {
            Xn = X;
            const int k = nicp_detail::pcgWithFactor(sys.A, solver, B, Xn, prm.reuse_cg_tolerance, prm.reuse_max_cg);
            if (k >= 0) {
              res.cg_iterations += k;
              return;
            }
          }
          solver.factorize(sys.A);
          ok = solver.info() == Eigen::Success;
          factor_valid = ok;
          factor_alpha = alpha;
          ++res.factorisations;
          if (ok) Xn = solver.solve(B);
        };
        if (prm.solver == NicpSolver::WarmCG) {
          cg.setTolerance(prm.cg_tolerance);
          cg.compute(sys.A);
          Xn = cg.solveWithGuess(B, X);
          ok = cg.info() == Eigen::Success;
#ifdef TOFGATE_HAVE_CHOLMOD
        } else if (prm.solver == NicpSolver::Cholmod) {
          factorAndSolve(cholmod);
#endif
        } else {
          factorAndSolve(ldlt);
        }
        if (!ok) throw RegistrationError("the normal equations could not be solved (too few correspondences?)");
      } else {
        // Baseline: assemble from triplets and factorise from scratch every iteration.
        std::vector<Eigen::Triplet<double>> t;
        t.reserve(16 * n + 8 * edges.size());
        auto addTrip = [&](int i, const Eigen::Matrix4d& M) {
          for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) t.emplace_back(4 * i + r, 4 * i + c, M(r, c));
        };
        for (auto& e : edges)
          for (int c = 0; c < 4; ++c) {
            const double g = a2 * (c == 3 ? g2 : 1.0);
            t.emplace_back(4 * e.first + c, 4 * e.first + c, g);
            t.emplace_back(4 * e.second + c, 4 * e.second + c, g);
            t.emplace_back(4 * e.first + c, 4 * e.second + c, -g);
            t.emplace_back(4 * e.second + c, 4 * e.first + c, -g);
          }
        for (int i = 0; i < n; ++i)
          if (w[i] > 0) addData(i, w[i] * w[i], corr[i], addTrip);
        for (int i = 0; i < 4 * n; ++i) t.emplace_back(i, i, prm.damping);
        B += prm.damping * X;
        for (size_t m = 0; m < ms.size() && b2 > 0; ++m)
          if (lm_vertex[m] >= 0) addData(lm_vertex[m], b2, mt[m] - (ms[m] - src.p[lm_vertex[m]]), addTrip);
        Eigen::SparseMatrix<double> A(4 * n, 4 * n);
        A.setFromTriplets(t.begin(), t.end());
        ldlt.compute(A);
        ++res.factorisations;
        if (ldlt.info() != Eigen::Success) throw RegistrationError("the normal equations are singular (too few correspondences?)");
        Xn = ldlt.solve(B);
      }
      res.solve_seconds += secondsSince(ts);
      if (cancelRequested()) break;
      ++res.iterations;
      // Convergence: largest change of a transformed point (mm).
      double change = 0;
      for (int i = 0; i < n; ++i) {
        const Vec3 a = (v[i].transpose() * X.block<4, 3>(4 * i, 0)).transpose();
        const Vec3 b = (v[i].transpose() * Xn.block<4, 3>(4 * i, 0)).transpose();
        change = std::max(change, (a - b).norm() * kScaleMm);
      }
      X.swap(Xn);
      if (progress) {
        char buf[96];
        std::snprintf(buf, sizeof buf, "alpha %.3g, iteration %d, change %.3f mm", alpha, it + 1, change);
        progress({static_cast<double>(step + 1) / total_steps, buf});
      }
      if (change < prm.epsilon_mm) {
        step += prm.max_inner - it - 1;
        break;
      }
    }
    if (res.cancelled) break;
    char name[32];
    std::snprintf(name, sizeof name, "alpha %g", alpha);
    recordStage(name);
  }
  if (res.cancelled) {
    res.seconds = secondsSince(t0);
    return res;  // nothing more to compute: the caller throws it away
  }
  if (progress) progress({1.0, "done"});
  res.registered = Frame(source.width, source.height);
  res.registered.intrinsics = source.intrinsics;
  for (int i = 0; i < n; ++i) {
    // The estimated displacement of the surface at this pixel, applied to the measured point.
    const Vec3 p = (fromSolver((v[i].transpose() * X.block<4, 3>(4 * i, 0)).transpose()) + src.raw[i] - src.p[i]) / 1e3;
    res.registered.points[src.pixel[i]] = Point3f{static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())};
  }
  res.seconds = secondsSince(t0);
  res.metrics = evaluateRegistration(res.registered, target, source_markers, target_markers, source, source_truth);
  return res;
}

}  // namespace

}  // namespace tofgate
