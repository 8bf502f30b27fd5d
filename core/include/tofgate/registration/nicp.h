#pragma once
// Optimal-step non-rigid ICP (Amberg, Romdhani, Vetter, CVPR 2007) on organized grids, with
// the seed paper 001's correspondence strategies (§2.4: Euclidean closest point, normal
// shooting after Horn rigid alignment, static marker vectors, dynamic marker vectors) and
// its k-nearest / radius limits of the marker influence.
//
// Unknowns: one affine 3x4 transform X_i per valid source pixel (stacked 4n x 3). Cost
//   E(X) = alpha^2 ||(M (x) G) X||^2 + ||W (D X - U)||^2 + beta^2 ||D_L X - U_L||^2
// M: node-arc incidence of the 4-neighbour grid (each edge once), G = diag(1, 1, 1, gamma),
// D: the source points (x, y, z, 1), U: their correspondences, W: per-point weights (0 drops
// a correspondence: farther than max_distance_mm, normals apart by more than
// max_normal_angle_deg, on the target's boundary, or an invalid pixel), D_L / U_L: the
// source markers (nearest source vertex) and the target markers.
// Outer loop over the decreasing stiffness schedule alpha; inner loop (fixed alpha) until the
// largest change of a transformed point is below epsilon_mm (or max_inner iterations).
// Normal equations (AᵀA) X = AᵀB: a sparse SPD matrix whose pattern never changes (a zero
// weight keeps its entry), so the Cholesky's symbolic analysis is done once; each stiffness
// stage factorises the values once (CHOLMOD supernodal when built in, else Eigen
// SimplicialLDLT), and its later iterations - whose matrix differs only where correspondences
// switched on or off - are solved by conjugate gradients preconditioned with that factorisation.
// Coordinates are centred on the source and scaled by 100 mm inside the solver, so gamma and
// alpha do not depend on where the patient lies. A tiny damping term eps ||X - X_prev||^2
// (eps = 1e-3) keeps the system regular on locally flat patches, where the out-of-plane row
// of the affine part is otherwise undetermined (found by the flat synthetic test).
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/registration/horn.h"

namespace tofgate {

/// Auto: DynamicMarkers when at least 3 marker pairs are usable, else Euclidean (the result
/// says which was used).
enum class Correspondence { Auto, Euclidean, NormalShooting, StaticMarkers, DynamicMarkers };
const char* toString(Correspondence c);
bool parseCorrespondence(const std::string& s, Correspondence* out);

struct Marker {
  int id = 0;
  Eigen::Vector3d p{0, 0, 0};  ///< metres, camera frame
};

/// The markers two frames share (same id), in the first list's order: the one pairing the
/// registration, the CLI's `register --tracker` and the workstation's readiness all use.
struct MarkerPairs {
  std::vector<Marker> source, target;
  size_t size() const { return source.size(); }
};
MarkerPairs pairMarkersById(const std::vector<Marker>& source, const std::vector<Marker>& target);

/// The sparse solver of the normal equations (all with the fixed pattern).
enum class NicpSolver {
  SimplicialLDLT,  ///< Eigen, AMD ordering, symbolic analysis once (the default without CHOLMOD)
  /// SuiteSparse CHOLMOD supernodal LLᵀ, analysis once: the default when built in (with the
  /// optimised serial BLAS that scripts/deps.sh installs, libopenblas0-serial, it factorises
  /// 2.3-2.9x faster than SimplicialLDLT here; with the reference BLAS it is slower)
  Cholmod,
  WarmCG,  ///< conjugate gradients (Jacobi preconditioner) warm-started from the last X
};
const char* toString(NicpSolver s);
bool parseNicpSolver(const std::string& s, NicpSolver* out);
/// False when this build has no CHOLMOD (the Cholmod solver then throws RegistrationError).
bool cholmodAvailable();

struct NicpParams {
  std::vector<double> stiffness{50, 20, 10};  ///< alpha schedule (decreasing; measured best at sigma 3 mm)
  double gamma = 1.0;                         ///< weight of the translation in the stiffness term
  double beta = 1.0;                          ///< landmark weight (markers), 0 = no landmark term
  double epsilon_mm = 0.05;                   ///< inner loop: largest point change below this
  double damping = 1e-3;                      ///< eps ||X - X_prev||^2 (solver units): keeps flat patches regular
  int max_inner = 2;
  double max_distance_mm = 25.0;
  double max_normal_angle_deg = 45.0;
  bool exclude_target_boundary = true;
  Correspondence correspondence = Correspondence::Auto;
  /// With >= 3 usable marker pairs (not for normal shooting): start from the markers'
  /// displacement field interpolated over the surface (MarkerField), so that their tangential
  /// motion reaches the surface between them.
  bool marker_field = true;
  /// Marker influence (marker strategies): radius as % of the source width, or the k % of the
  /// source points nearest each marker. Both 0: radius 10 %.
  double marker_radius_percent = 0;
  double marker_knn_percent = 0;
  bool fixed_pattern = true;  ///< false: the baseline (fresh factorisation every iteration)
  NicpSolver solver = cholmodAvailable() ? NicpSolver::Cholmod : NicpSolver::SimplicialLDLT;
  double cg_tolerance = 1e-6;  ///< WarmCG relative residual
  /// Direct solvers: within a stiffness stage the matrix changes only where correspondences
  /// switch on or off, so the later iterations solve by conjugate gradients preconditioned
  /// with the stage's factorisation (refactorising when that needs more than reuse_max_cg
  /// iterations); false: refactorise every iteration (the previous default, the bench's
  /// baseline).
  bool reuse_factorisation = true;
  int reuse_max_cg = 40;
  double reuse_cg_tolerance = 1e-10;  ///< relative residual per column
  /// The first stiffness stages on the 2x-decimated grid, the last fine_stages at full
  /// resolution (measured: faster, less accurate at equal stages - off by default).
  bool coarse_to_fine = false;
  int fine_stages = 1;
};

struct NicpProgress {
  double fraction = 0;
  std::string stage;
};

struct NicpMetrics {
  // Distance map: each registered source point to the nearest target point (mm).
  double distance_mean_mm = NAN, distance_p95_mm = NAN;
  std::vector<unsigned> distance_histogram;  ///< 0.5 mm bins, last bin = everything beyond
  /// The distance map itself, per pixel of the registered frame (mm; NaN where not
  /// registered; 200 = no target point within 200 mm): what the workstation colours.
  std::vector<float> distance_map_mm;
  // Correspondence map: how many registered source points have each target point as their
  // nearest; histogram[k] = target points chosen k times (k = 1 is ideal).
  std::vector<unsigned> correspondence_histogram;
  double marker_error_mm = NAN;                    ///< registered position at each source marker vs its target marker
  double marker_assignment_error_mm = NAN;         ///< mean over the 9 source points nearest each marker
  double truth_mean_mm = NAN, truth_p95_mm = NAN;  ///< against source_truth, when given
  double before_truth_mean_mm = NAN;               ///< |source - truth| before registration
  /// The same within 3 pixels of the source's outline or the image edge (the border) and
  /// inside it: where the target is missing the registration must not drag the source.
  double truth_border_mean_mm = NAN, truth_interior_mean_mm = NAN, before_truth_border_mean_mm = NAN;
  size_t points = 0;
};

/// Truth error after each stage (when a truth is given): "start" (identity or Horn), "marker
/// field", then one per stiffness value.
struct NicpStage {
  std::string name;
  double truth_mean_mm = NAN, truth_border_mean_mm = NAN;
};

struct NicpResult {
  Frame registered;  ///< same size as the source; NaN where not registered
  NicpMetrics metrics;
  int iterations = 0;
  double seconds = 0;
  double solve_seconds = 0;
  int factorisations = 0;  ///< numeric factorisations (direct solvers)
  int cg_iterations = 0;   ///< conjugate-gradient steps on a reused factorisation
  bool cancelled = false;
  double rigid_fre_mm = NAN;                                  ///< normal shooting: Horn FRE of the markers
  size_t correspondences = 0;                                 ///< weighted correspondences in the last iteration
  Correspondence correspondence = Correspondence::Euclidean;  ///< the strategy used (Auto resolved)
  size_t markers_used = 0;                                    ///< marker pairs after screening
  bool marker_field = false;                                  ///< started from the markers' displacement field
  std::vector<std::string> warnings;                          ///< markers dropped by the screening, ...
  std::vector<NicpStage> stages;
};

/// Throws RegistrationError on degenerate input (empty clouds, fewer than 3 markers or
/// collinear markers for a marker strategy, mismatched marker ids, markers that cannot be a
/// breathing motion: see screenMarkerPairs).
NicpResult registerNonRigid(const Frame& source, const Frame& target, const std::vector<Marker>& source_markers,
                            const std::vector<Marker>& target_markers, const NicpParams& params,
                            const Frame* source_truth = nullptr,
                            const std::function<void(const NicpProgress&)>& progress = {},
                            const std::atomic<bool>* cancel = nullptr);

/// Evaluation of any registered cloud against the target (and the truth when given).
NicpMetrics evaluateRegistration(const Frame& registered, const Frame& target,
                                 const std::vector<Marker>& source_markers, const std::vector<Marker>& target_markers,
                                 const Frame& source, const Frame* source_truth);

/// Markers CSV "id,x,y,z" (metres, header optional). Errors name the file and line.
std::vector<Marker> readMarkersCsv(const std::string& path);
std::string markersCsv(const std::vector<Marker>& m);

}  // namespace tofgate
