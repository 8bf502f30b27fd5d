// NICP (seed paper 001 §2.3; Amberg et al. 2007): registerNonRigid - coarse to fine when
// asked - and registerImpl, which runs the stiffness schedule over the stages in
// nicp_stages.h (markers, correspondences, normal equations).
#include "tofgate/registration/nicp.h"
#include "tofgate/enum_names.h"
#include "tofgate/numbers.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "nicp_geometry.h"
#include "nicp_stages.h"
#include "tofgate/registration/marker_field.h"
#include "tofgate/stats.h"
#include "tofgate/surface/mask_ops.h"
#include "tofgate/surface/plane_detection.h"

namespace tofgate {

namespace {

using Vec3 = Eigen::Vector3d;
using nicp_detail::Cloud;
using nicp_detail::Influence;
using nicp_detail::makeCloud;
using nicp_detail::markerInfluence;
using nicp_detail::medianSpacing;
using nicp_detail::PointGrid;
using nicp_detail::SolverFrame;
using Clock = std::chrono::steady_clock;
constexpr double kScaleMm = SolverFrame::kScaleMm;  // solver units: 100 mm

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

namespace {
constexpr EnumName<NicpSolver> kNicpSolvers[] = {
    {NicpSolver::SimplicialLDLT, "ldlt"}, {NicpSolver::Cholmod, "cholmod"}, {NicpSolver::WarmCG, "warm-cg"}};
constexpr EnumName<Correspondence> kCorrespondences[] = {{Correspondence::Auto, "auto"},
                                                         {Correspondence::Euclidean, "euclidean"},
                                                         {Correspondence::NormalShooting, "normal-shooting"},
                                                         {Correspondence::StaticMarkers, "static-markers"},
                                                         {Correspondence::DynamicMarkers, "dynamic-markers"}};
static_assert(std::size(kCorrespondences) == static_cast<size_t>(Correspondence::DynamicMarkers) + 1);
}  // namespace

const char* toString(NicpSolver s) { return enumName(kNicpSolvers, s); }
bool parseNicpSolver(const std::string& s, NicpSolver* out) { return parseEnumName(kNicpSolvers, s, out); }

bool cholmodAvailable() {
#ifdef TOFGATE_HAVE_CHOLMOD
  return true;
#else
  return false;
#endif
}

const char* toString(Correspondence c) { return enumName(kCorrespondences, c); }

bool parseCorrespondence(const std::string& s, Correspondence* out) { return parseEnumName(kCorrespondences, s, out); }

namespace {
NicpResult registerImpl(const Frame& source, const Frame& target, const std::vector<Marker>& source_markers,
                        const std::vector<Marker>& target_markers, const NicpParams& prm, const Frame* source_truth,
                        const std::function<void(const NicpProgress&)>& progress, const std::atomic<bool>* cancel,
                        const Frame* initial);
}  // namespace

MarkerPairs pairMarkersById(const std::vector<Marker>& source, const std::vector<Marker>& target) {
  MarkerPairs out;
  for (const Marker& a : source)
    for (const Marker& b : target)
      if (a.id == b.id) {
        out.source.push_back(a);
        out.target.push_back(b);  // (a repeated id pairs again: registerNonRigid refuses that)
      }
  return out;
}

NicpResult registerNonRigid(const Frame& source, const Frame& target, const std::vector<Marker>& source_markers,
                            const std::vector<Marker>& target_markers, const NicpParams& prm, const Frame* source_truth,
                            const std::function<void(const NicpProgress&)>& progress, const std::atomic<bool>* cancel) {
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
  NicpResult c =
      registerImpl(coarse, target, source_markers, target_markers, cp, nullptr, part(0, 0.5), cancel, nullptr);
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
  NicpResult f =
      registerImpl(source, target, source_markers, target_markers, fp, source_truth, part(0.5, 1.0), cancel, &init);
  f.iterations += c.iterations;
  f.solve_seconds += c.solve_seconds;
  f.rigid_fre_mm = c.rigid_fre_mm;
  f.seconds = secondsSince(t0);
  return f;
}

namespace {

/// Grid edges between valid 4-neighbours of the source, each once (the stiffness term).
std::vector<std::pair<int, int>> gridEdges(const Cloud& src) {
  std::vector<std::pair<int, int>> edges;
  const int n = static_cast<int>(src.p.size());
  for (int i = 0; i < n; ++i) {
    const int px = src.pixel[i], u = px % src.width;
    if (u + 1 < src.width && src.index_of_pixel[px + 1] >= 0) edges.emplace_back(i, src.index_of_pixel[px + 1]);
    if (px + src.width < static_cast<int>(src.index_of_pixel.size()) && src.index_of_pixel[px + src.width] >= 0)
      edges.emplace_back(i, src.index_of_pixel[px + src.width]);
  }
  return edges;
}

/// The per-vertex affine transforms X (4n x 3, solver coordinates) and the source points v.
struct Deformation {
  std::vector<Eigen::Vector4d> v;
  Eigen::MatrixXd X;
  /// Source point i transformed (mm).
  Vec3 at(const SolverFrame& f, int i) const {
    return f.fromSolver((v[i].transpose() * X.block<4, 3>(4 * i, 0)).transpose());
  }
};

/// Initial X: identity, or Horn's rigid alignment from the markers (normal shooting), plus
/// the coarse stage's displacement when starting from one (initial, m per pixel).
void initialise(Deformation& d, const Cloud& src, const SolverFrame& frame, const NicpParams& prm,
                const nicp_detail::RegistrationMarkers& mk, const Frame* initial, NicpResult& res) {
  const int n = static_cast<int>(src.p.size());
  d.v.resize(n);
  for (int i = 0; i < n; ++i) d.v[i] << frame.toSolver(src.p[i]), 1.0;
  d.X = Eigen::MatrixXd::Zero(4 * n, 3);
  Eigen::Matrix3d R0 = Eigen::Matrix3d::Identity();
  Vec3 t0v = Vec3::Zero();
  if (prm.correspondence == Correspondence::NormalShooting && !initial) {
    double fre = 0;
    RigidTransform T = hornRigid(mk.source_mm, mk.target_mm, &fre);
    res.rigid_fre_mm = fre;
    R0 = T.R;
    t0v = (T.apply(frame.c0) - frame.c0) / kScaleMm;  // in solver coordinates: q' = R q + (R c0 + t - c0)/S
  }
  for (int i = 0; i < n; ++i) {
    d.X.block<3, 3>(4 * i, 0) = R0.transpose();
    d.X.block<1, 3>(4 * i + 3, 0) = t0v.transpose();
    if (initial) {
      const Point3f& p = initial->points[src.pixel[i]];
      if (p.valid()) d.X.block<1, 3>(4 * i + 3, 0) += (1e3 / kScaleMm) * Eigen::RowVector3d(p.x, p.y, p.z);
    }
  }
}

/// Truth error after each stage (diagnostics, when a truth is given: the border must never
/// get worse than at the start).
class TruthStages {
 public:
  TruthStages(const Frame& source, const Frame* truth, const Cloud& src) : truth_(truth), src_(src) {
    if (truth && truth->size() == source.size()) border_ = borderMask(source, 3);
  }
  void record(const std::string& name, const Deformation& d, const SolverFrame& f, NicpResult& res) const {
    if (border_.empty()) return;
    std::vector<double> all, border;
    for (int i = 0; i < static_cast<int>(src_.p.size()); ++i) {
      const Point3f& t = truth_->points[src_.pixel[i]];
      if (!t.valid()) continue;
      const Vec3 p = d.at(f, i) + src_.raw[i] - src_.p[i];
      const double e = (p - 1e3 * Vec3(t.x, t.y, t.z)).norm();
      all.push_back(e);
      if (border_[src_.pixel[i]]) border.push_back(e);
    }
    res.stages.push_back(NicpStage{name, meanOf(all), meanOf(border)});
  }

 private:
  const Frame* truth_;
  const Cloud& src_;
  std::vector<std::uint8_t> border_;
};

/// Current positions and normals of the source points (the normals by the linear part only,
/// renormalised), in mm.
void currentSurface(const Deformation& d, const SolverFrame& frame, const Cloud& src, std::vector<Vec3>& cur,
                    std::vector<Vec3>& curn) {
  for (int i = 0; i < static_cast<int>(cur.size()); ++i) {
    const Eigen::Matrix<double, 4, 3> Xi = d.X.block<4, 3>(4 * i, 0);
    cur[i] = frame.fromSolver((d.v[i].transpose() * Xi).transpose());
    curn[i] = (Xi.topRows<3>().transpose() * src.n[i]).normalized();
  }
}

/// Correspondences and weights of one iteration: weight 1 where the strategy finds one within
/// max_d_mm, else 0 (corr = the point itself). The cancel flag every 2048 points (a few ms of
/// search); false when cancelled.
template <class Cancelled>
bool findCorrespondences(const nicp_detail::CorrespondenceStrategy& strategy, const std::vector<Vec3>& cur,
                         const std::vector<Vec3>& curn, double max_d_mm, std::vector<double>& w,
                         std::vector<Vec3>& corr, Cancelled&& cancelled) {
  for (int i = 0; i < static_cast<int>(cur.size()); ++i) {
    if ((i & 2047) == 0 && cancelled()) return false;
    w[i] = 0;
    corr[i] = cur[i];
    Vec3 c;
    if (strategy.find(i, cur[i], curn[i], &c) && (c - cur[i]).norm() <= max_d_mm) {
      w[i] = 1.0;
      corr[i] = c;
    }
  }
  return true;
}

/// The registered frame (m, the source's pixels): the estimated displacement of the surface at
/// each pixel applied to its measured point.
Frame registeredFrame(const Frame& source, const Cloud& src, const Deformation& d, const SolverFrame& frame) {
  Frame out(source.width, source.height);
  out.intrinsics = source.intrinsics;
  for (int i = 0; i < static_cast<int>(src.p.size()); ++i) {
    const Vec3 p = (d.at(frame, i) + src.raw[i] - src.p[i]) / 1e3;
    out.points[src.pixel[i]] = Point3f{static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())};
  }
  return out;
}

/// The landmark term's pairs: the source vertex nearest each source marker (within 200 mm;
/// -1 in *vertex if none) and where it should go (the target marker minus the vertex's offset).
std::vector<std::pair<int, Vec3>> landmarksOf(const PointGrid& sgrid, const Cloud& src, const std::vector<Vec3>& ms,
                                              const std::vector<Vec3>& mt, std::vector<int>* vertex) {
  std::vector<std::pair<int, Vec3>> landmarks;
  for (size_t m = 0; m < ms.size(); ++m) {
    vertex->push_back(sgrid.nearest(ms[m], 200.0));
    if (vertex->back() >= 0) landmarks.emplace_back(vertex->back(), mt[m] - (ms[m] - src.p[vertex->back()]));
  }
  return landmarks;
}

/// Convergence: the largest change of a transformed source point between X and Xn (mm).
double largestChangeMm(const Deformation& def, const Eigen::MatrixXd& X, const Eigen::MatrixXd& Xn) {
  double change = 0;
  const int n = static_cast<int>(def.v.size());
  for (int i = 0; i < n; ++i) {
    const Vec3 a = (def.v[i].transpose() * X.block<4, 3>(4 * i, 0)).transpose();
    const Vec3 b = (def.v[i].transpose() * Xn.block<4, 3>(4 * i, 0)).transpose();
    change = std::max(change, (a - b).norm() * kScaleMm);
  }
  return change;
}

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
  PointGrid sgrid;
  sgrid.build(src.p, 10.0);
  // Marker pairs by id, screened (markers off the surface, implausible motions); Auto resolved.
  const nicp_detail::RegistrationMarkers mk =
      nicp_detail::prepareMarkers(sgrid, source_markers, target_markers, prm, res);
  const std::vector<Vec3>&ms = mk.source_mm, &mt = mk.target_mm;
  const bool marker_strategy = prm.correspondence != Correspondence::Euclidean;
  if (prm.stiffness.empty()) throw RegistrationError("empty stiffness schedule");

  const int n = static_cast<int>(src.p.size());
  // Normalised coordinates: centred on the source centroid, 100 mm units.
  SolverFrame frame;
  for (auto& p : src.p) frame.c0 += p;
  frame.c0 /= n;
  const std::vector<std::pair<int, int>> edges = gridEdges(src);
  // Landmarks: the source vertex nearest each source marker, and where it should go.
  std::vector<int> lm_vertex;
  const std::vector<std::pair<int, Vec3>> landmarks = landmarksOf(sgrid, src, ms, mt, &lm_vertex);
  PointGrid tgrid;
  const double spacing = medianSpacing(tgt);
  tgrid.build(tgt.p, std::max(2.0, 1.5 * spacing));

  Deformation def;
  initialise(def, src, frame, prm, mk, initial, res);
  const TruthStages truth(source, source_truth, src);
  truth.record("start", def, frame, res);
  if (prm.marker_field && !initial && ms.size() >= 3 && prm.correspondence != Correspondence::NormalShooting) {
    // The source is warped by the field before the stiffness schedule starts: the stiffness
    // term then measures the deformation relative to the markers' field (starting from X =
    // identity on the warped points), so the first, stiff stages keep the field instead of
    // flattening it back towards a rigid motion.
    MarkerField field;
    field.fit(ms, mt);
    for (int i = 0; i < n; ++i) def.v[i].head<3>() = frame.toSolver(src.p[i] + field.at(src.p[i]));
    res.marker_field = true;
    truth.record("marker field", def, frame, res);
  }
  const Influence inf = marker_strategy && prm.correspondence != Correspondence::NormalShooting
                            ? markerInfluence(src, ms, prm)
                            : Influence{};
  const std::unique_ptr<nicp_detail::CorrespondenceStrategy> strategy =
      nicp_detail::makeCorrespondence(prm, src, {tgt, tgrid, spacing}, inf, mk, lm_vertex);
  nicp_detail::System sys;
  if (prm.fixed_pattern) sys = nicp_detail::buildPattern(n, edges);
  nicp_detail::NormalEquationSolver solver(prm);
  Eigen::MatrixXd& X = def.X;
  Eigen::MatrixXd Xn;
  std::vector<Vec3> cur(n), curn(n), corr(n);
  std::vector<double> w(n);
  Eigen::MatrixXd B(4 * n, 3);
  const nicp_detail::DataTerms terms{def.v, w, corr, landmarks, frame};
  const int total_steps = static_cast<int>(prm.stiffness.size()) * prm.max_inner;
  int step = 0;
  for (size_t si = 0; si < prm.stiffness.size(); ++si) {
    const double alpha = prm.stiffness[si];
    for (int it = 0; it < prm.max_inner; ++it, ++step) {
      if (cancelRequested()) break;
      currentSurface(def, frame, src, cur, curn);
      strategy->beginIteration(cur);
      if (!findCorrespondences(*strategy, cur, curn, prm.max_distance_mm, w, corr, cancelRequested)) break;
      res.correspondences = 0;
      for (int i = 0; i < n; ++i) res.correspondences += w[i] > 0;
      if (res.correspondences < std::max<size_t>(10, n / 100))
        throw RegistrationError("only " + std::to_string(res.correspondences) + " of " + std::to_string(n) +
                                " source points found a correspondence (clouds too far apart, or not overlapping)");
      // Normal equations.
      const auto ts = Clock::now();
      if (prm.fixed_pattern) {
        nicp_detail::assembleFixed(sys, edges, alpha, prm, terms, X, B);
        if (cancelRequested()) break;  // before the factorisation (the one step that cannot stop)
        solver.solveFixed(sys.A, B, X, alpha, Xn, res);
      } else {
        // Baseline: assemble from triplets and factorise from scratch every iteration.
        solver.solveFresh(nicp_detail::assembleTriplets(n, edges, alpha, prm, terms, X, B), B, Xn, res);
      }
      res.solve_seconds += secondsSince(ts);
      if (cancelRequested()) break;
      ++res.iterations;
      const double change = largestChangeMm(def, X, Xn);
      X.swap(Xn);
      if (progress)
        progress({static_cast<double>(step + 1) / total_steps, "alpha " + formatGeneral(alpha, 3) + ", iteration " +
                                                                   std::to_string(it + 1) + ", change " +
                                                                   formatFixed(change, 3) + " mm"});
      if (change < prm.epsilon_mm) {
        step += prm.max_inner - it - 1;
        break;
      }
    }
    if (res.cancelled) break;
    truth.record("alpha " + formatGeneral(alpha, 6), def, frame, res);
  }
  if (res.cancelled) {
    res.seconds = secondsSince(t0);
    return res;  // nothing more to compute: the caller throws it away
  }
  if (progress) progress({1.0, "done"});
  res.registered = registeredFrame(source, src, def, frame);
  res.seconds = secondsSince(t0);
  res.metrics = evaluateRegistration(res.registered, target, source_markers, target_markers, source, source_truth);
  return res;
}

}  // namespace

}  // namespace tofgate
