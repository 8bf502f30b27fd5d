// NICP's normal equations (nicp_stages.h; seed paper 001 §2.3, Amberg et al. 2007 eq. 12):
// the fixed sparsity pattern, the assembly of one iteration (stiffness, data, landmarks,
// damping) and the solvers - SimplicialLDLT or CHOLMOD with the symbolic analysis once and
// the last factorisation reused as a CG preconditioner, or warm-started CG.
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#ifdef TOFGATE_HAVE_CHOLMOD
#include <Eigen/CholmodSupport>
#endif
#include <algorithm>
#include <cmath>

#include "nicp_stages.h"
#include "pcg_with_factor.h"

namespace tofgate::nicp_detail {

namespace {

int offsetOf(const Eigen::SparseMatrix<double>& A, int row, int col) {
  const int* inner = A.innerIndexPtr();
  const int b = A.outerIndexPtr()[col], e = A.outerIndexPtr()[col + 1];
  return static_cast<int>(std::lower_bound(inner + b, inner + e, row) - inner);
}

/// The data term of point i (weight ww, correspondence u_mm) into its diagonal block and B.
template <class AddBlock>
void addData(const DataTerms& d, int i, double ww, const Vec3& u_mm, Eigen::MatrixXd& B, AddBlock&& addBlock) {
  const Vec3 u = d.frame.toSolver(u_mm);
  addBlock(i, ww * d.v[i] * d.v[i].transpose());
  B.block<4, 3>(4 * i, 0) += ww * d.v[i] * u.transpose();
}

}  // namespace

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

void assembleFixed(System& sys, const std::vector<std::pair<int, int>>& edges, double alpha, const NicpParams& prm,
                   const DataTerms& d, const Eigen::MatrixXd& X, Eigen::MatrixXd& B) {
  const int n = static_cast<int>(d.v.size());
  const double a2 = alpha * alpha, g2 = prm.gamma * prm.gamma, b2 = prm.beta * prm.beta;
  B.setZero();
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
    if (d.w[i] > 0) addData(d, i, d.w[i] * d.w[i], d.corr[i], B, addDiag);
  // Damping towards the current X: a locally flat patch leaves the linear part's out-of-plane
  // row in the stiffness term's null space (singular system, collapsing normals); a tiny
  // eps ||X - X_prev||^2 fixes it without biasing the step.
  for (int i = 0; i < 4 * n; ++i) val[sys.diag_off[i] + (i % 4)] += prm.damping;
  B += prm.damping * X;
  if (b2 > 0)
    for (const auto& [vertex, target_mm] : d.landmarks) addData(d, vertex, b2, target_mm, B, addDiag);
}

Eigen::SparseMatrix<double> assembleTriplets(int n, const std::vector<std::pair<int, int>>& edges, double alpha,
                                             const NicpParams& prm, const DataTerms& d, const Eigen::MatrixXd& X,
                                             Eigen::MatrixXd& B) {
  const double a2 = alpha * alpha, g2 = prm.gamma * prm.gamma, b2 = prm.beta * prm.beta;
  B.setZero();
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
    if (d.w[i] > 0) addData(d, i, d.w[i] * d.w[i], d.corr[i], B, addTrip);
  for (int i = 0; i < 4 * n; ++i) t.emplace_back(i, i, prm.damping);
  B += prm.damping * X;
  if (b2 > 0)
    for (const auto& [vertex, target_mm] : d.landmarks) addData(d, vertex, b2, target_mm, B, addTrip);
  Eigen::SparseMatrix<double> A(4 * n, 4 * n);
  A.setFromTriplets(t.begin(), t.end());
  return A;
}

struct NormalEquationSolver::Impl {
  const NicpParams prm;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
#ifdef TOFGATE_HAVE_CHOLMOD
  Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>> cholmod;
#endif
  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg;
  bool analysed = false, factor_valid = false;
  double factor_alpha = NAN;  // the stiffness of the last factorisation

  explicit Impl(const NicpParams& p) : prm(p) {}

  // Direct solvers: the symbolic analysis of the fixed pattern once, then refactorise - or,
  // with reuse_factorisation, solve by conjugate gradients preconditioned with the last
  // factorisation when the matrix has changed little since (the same stiffness: only the
  // switched correspondences differ; an identical matrix takes one solve), and refactorise
  // only when that does not converge within reuse_max_cg iterations. False: not solvable.
  template <class Solver>
  bool factorAndSolve(Solver& solver, const Eigen::SparseMatrix<double>& A, const Eigen::MatrixXd& B,
                      const Eigen::MatrixXd& X, double alpha, Eigen::MatrixXd& Xn, NicpResult& res) {
    if (!analysed) {
      solver.analyzePattern(A);
      analysed = true;
    }
    if (prm.reuse_factorisation && factor_valid && factor_alpha == alpha) {
      Xn = X;
      const int k = pcgWithFactor(A, solver, B, Xn, prm.reuse_cg_tolerance, prm.reuse_max_cg);
      if (k >= 0) {
        res.cg_iterations += k;
        return true;
      }
    }
    solver.factorize(A);
    const bool ok = solver.info() == Eigen::Success;
    factor_valid = ok;
    factor_alpha = alpha;
    ++res.factorisations;
    if (ok) Xn = solver.solve(B);
    return ok;
  }
};

NormalEquationSolver::NormalEquationSolver(const NicpParams& prm) : impl_(std::make_unique<Impl>(prm)) {
  if (prm.solver == NicpSolver::Cholmod && !cholmodAvailable())
    throw RegistrationError("this build has no CHOLMOD (SuiteSparse); use the ldlt solver");
}

NormalEquationSolver::~NormalEquationSolver() = default;

void NormalEquationSolver::solveFixed(const Eigen::SparseMatrix<double>& A, const Eigen::MatrixXd& B,
                                      const Eigen::MatrixXd& X, double alpha, Eigen::MatrixXd& Xn, NicpResult& res) {
  Impl& s = *impl_;
  bool ok = true;
  if (s.prm.solver == NicpSolver::WarmCG) {
    s.cg.setTolerance(s.prm.cg_tolerance);
    s.cg.compute(A);
    Xn = s.cg.solveWithGuess(B, X);
    ok = s.cg.info() == Eigen::Success;
#ifdef TOFGATE_HAVE_CHOLMOD
  } else if (s.prm.solver == NicpSolver::Cholmod) {
    ok = s.factorAndSolve(s.cholmod, A, B, X, alpha, Xn, res);
#endif
  } else {
    ok = s.factorAndSolve(s.ldlt, A, B, X, alpha, Xn, res);
  }
  if (!ok) throw RegistrationError("the normal equations could not be solved (too few correspondences?)");
}

void NormalEquationSolver::solveFresh(const Eigen::SparseMatrix<double>& A, const Eigen::MatrixXd& B,
                                      Eigen::MatrixXd& Xn, NicpResult& res) {
  Impl& s = *impl_;
  s.ldlt.compute(A);
  ++res.factorisations;
  if (s.ldlt.info() != Eigen::Success)
    throw RegistrationError("the normal equations are singular (too few correspondences?)");
  Xn = s.ldlt.solve(B);
}

}  // namespace tofgate::nicp_detail
