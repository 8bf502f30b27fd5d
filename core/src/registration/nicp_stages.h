#pragma once
// Internal to core/src/registration: the stages of one NICP registration (registerImpl in
// nicp.cpp; seed paper 001 §2.3, after Amberg et al. 2007) - the markers it uses, the
// correspondence strategies behind one interface, the normal equations (assembly and solver)
// and the registered frame. Millimetres in the camera frame, except in the solver's
// normalised coordinates (SolverFrame).
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <memory>
#include <utility>
#include <vector>

#include "nicp_geometry.h"
#include "tofgate/registration/nicp.h"

namespace tofgate::nicp_detail {

/// The solver's coordinates: centred on the source centroid c0, in units of 100 mm (keeps
/// the normal equations well scaled whatever the scene's distance).
struct SolverFrame {
  static constexpr double kScaleMm = 100.0;
  Vec3 c0 = Vec3::Zero();
  Vec3 toSolver(const Vec3& p_mm) const { return (p_mm - c0) / kScaleMm; }
  Vec3 fromSolver(const Vec3& q) const { return q * kScaleMm + c0; }
};

/// The marker pairs a registration uses (mm): paired by id, refused when not at least 3 for a
/// marker strategy or collinear, screened (markers off the source surface, implausible
/// motions: screenMarkerPairs, warnings into res). Resolves Correspondence::Auto in prm and
/// sets res.markers_used and res.correspondence.
struct RegistrationMarkers {
  std::vector<Vec3> source_mm, target_mm;
};
RegistrationMarkers prepareMarkers(const PointGrid& sgrid, const std::vector<Marker>& source_markers,
                                   const std::vector<Marker>& target_markers, NicpParams& prm, NicpResult& res);

/// Where a source point at its current position `cur` with normal `curn` (mm, unit) meets the
/// target. Every strategy drops a correspondence whose target normal is more than
/// max_normal_angle_deg from curn, and (exclude_target_boundary) one on the target's border.
class CorrespondenceStrategy {
 public:
  virtual ~CorrespondenceStrategy() = default;
  /// Once per iteration, before find(): every source point's current position.
  virtual void beginIteration(const std::vector<Vec3>& cur) { (void)cur; }
  /// The correspondence of source point i, or false when it has none.
  virtual bool find(int i, const Vec3& cur, const Vec3& curn, Vec3* c) const = 0;
};

/// The strategy prm.correspondence names (not Auto): Euclidean (closest point on the nearest
/// target vertex's tangent plane), normal shooting (along the current normal), static or
/// dynamic marker vectors (the markers' displacement, snapped onto the target; points no
/// marker drives fall back to Euclidean). lm_vertex: the source vertex nearest each marker.
struct TargetSurface {
  const Cloud& cloud;
  const PointGrid& grid;
  double spacing_mm;  ///< median grid spacing of the target
};
std::unique_ptr<CorrespondenceStrategy> makeCorrespondence(const NicpParams& prm, const Cloud& src,
                                                           const TargetSurface& target, const Influence& influence,
                                                           const RegistrationMarkers& markers,
                                                           const std::vector<int>& lm_vertex);

/// The normal equations (AᵀA) X = B of one iteration: stiffness (alpha, gamma) over the grid
/// edges, the data term (weights w, correspondences corr in mm), the landmark term (beta), and
/// a small damping towards the current X.
struct DataTerms {
  const std::vector<Eigen::Vector4d>& v;  ///< source points (solver coordinates, homogeneous)
  const std::vector<double>& w;
  const std::vector<Vec3>& corr;                       ///< mm
  const std::vector<std::pair<int, Vec3>>& landmarks;  ///< (vertex, its target in mm)
  const SolverFrame& frame;
};

/// The fixed sparsity pattern of AᵀA (symbolic analysis once) and the value offsets of its
/// blocks, so that each iteration only rewrites the values.
struct System {
  Eigen::SparseMatrix<double> A;
  std::vector<int> diag_off;    ///< per node: 4 column starts (row 4i)
  std::vector<int> e_ij, e_ji;  ///< per edge: 4 column starts of blocks (i,j) and (j,i)
};
System buildPattern(int n, const std::vector<std::pair<int, int>>& edges);
/// Rewrites sys.A's values and B (4n x 3) for this iteration.
void assembleFixed(System& sys, const std::vector<std::pair<int, int>>& edges, double alpha, const NicpParams& prm,
                   const DataTerms& d, const Eigen::MatrixXd& X, Eigen::MatrixXd& B);
/// The baseline: A from triplets (and B), a fresh matrix every iteration.
Eigen::SparseMatrix<double> assembleTriplets(int n, const std::vector<std::pair<int, int>>& edges, double alpha,
                                             const NicpParams& prm, const DataTerms& d, const Eigen::MatrixXd& X,
                                             Eigen::MatrixXd& B);

/// Solves the normal equations with the solver prm names, keeping its symbolic analysis and
/// (reuse_factorisation) the last factorisation between iterations; counts factorisations and
/// CG steps into res. Throws RegistrationError when the system cannot be solved.
class NormalEquationSolver {
 public:
  explicit NormalEquationSolver(const NicpParams& prm);
  ~NormalEquationSolver();
  /// The fixed pattern's matrix: X the current solution (a start for CG), Xn the new one.
  void solveFixed(const Eigen::SparseMatrix<double>& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& X,
                  double alpha, Eigen::MatrixXd& Xn, NicpResult& res);
  /// The baseline: a fresh factorisation of A.
  void solveFresh(const Eigen::SparseMatrix<double>& A, const Eigen::MatrixXd& B, Eigen::MatrixXd& Xn, NicpResult& res);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tofgate::nicp_detail
