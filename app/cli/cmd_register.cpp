// register: Amberg NICP with the seed paper 001's correspondence strategies (core/registration).
#include <cmath>
#include <cstdio>
#include <memory>

#include "command.h"
#include "commands.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/pcd_io.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/tracker/marker_channels.h"
#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate::cli {

namespace {

/// The NICP options of `register` (Amberg et al. 2007 with the seed paper 001's strategies).
NicpParams nicpOptions(const Command& a) {
  NicpParams p;
  if (a.has("correspondence") && !parseCorrespondence(a.get("correspondence"), &p.correspondence))
    throw UsageError("--correspondence must be auto, euclidean, normal-shooting, static-markers or dynamic-markers");
  p.marker_field = !a.has("no-marker-field");
  p.marker_radius_percent = a.getDouble("radius-percent", 0);
  p.marker_knn_percent = a.getDouble("knn-percent", 0);
  if (p.marker_radius_percent < 0 || p.marker_radius_percent > 100 || p.marker_knn_percent < 0 ||
      p.marker_knn_percent > 100)
    throw UsageError("--radius-percent / --knn-percent must be 0..100");
  p.fixed_pattern = !a.has("baseline-solver");
  p.coarse_to_fine = a.has("coarse-to-fine");
  if (a.has("stiffness")) {
    p.stiffness.clear();
    std::string s = a.get("stiffness");
    size_t pos = 0;
    while (pos <= s.size()) {
      const size_t e = s.find(',', pos) == std::string::npos ? s.size() : s.find(',', pos);
      double v = NAN;
      if (!parseNumber(std::string_view(s).substr(pos, e - pos), &v) || !(v > 0))
        throw UsageError("--stiffness needs positive numbers, e.g. 50,20,10");
      p.stiffness.push_back(v);
      pos = e + 1;
    }
  }
  p.max_inner = static_cast<int>(a.getInt("max-inner"));
  if (a.has("solver") && !parseNicpSolver(a.get("solver"), &p.solver))
    throw UsageError("--solver must be ldlt, cholmod or warm-cg");
  if (p.max_inner < 1) throw UsageError("--max-inner must be >= 1");
  return p;
}

/// --report: the summary plus the correspondence and distance histograms and the per-stage
/// truth errors, as indented JSON.
void writeRegisterReport(const std::string& path, const Json& j, const NicpResult& r) {
  Json ch = Json::array();
  for (unsigned c : r.metrics.correspondence_histogram) ch.push(static_cast<unsigned long>(c));
  Json dh = Json::array();
  for (unsigned c : r.metrics.distance_histogram) dh.push(static_cast<unsigned long>(c));
  Json rep = j;
  rep.set("correspondence_histogram", ch);
  rep.set("distance_histogram_0p5mm", dh);
  Json st = Json::array();
  for (const NicpStage& sg : r.stages) {
    Json o = Json::object();
    o.set("stage", sg.name);
    o.set("truth_mean_mm", sg.truth_mean_mm);
    o.set("truth_border_mean_mm", sg.truth_border_mean_mm);
    st.push(o);
  }
  rep.set("stages", st);
  writeTextOrThrow(path, rep.dump(2) + "\n");
}

int runRegister(const Command& a) {
  NicpParams p = nicpOptions(a);
  if (a.has("source-markers") != a.has("target-markers"))
    throw UsageError("give both --source-markers and --target-markers");
  std::vector<Marker> ms, mt;
  if (a.has("source-markers")) {
    ms = readMarkersCsv(a.get("source-markers"));
    mt = readMarkersCsv(a.get("target-markers"));
  }
  if (a.has("tracker") != a.has("calibration")) throw UsageError("give both --tracker and --calibration");
  if (a.has("tracker") && a.has("source-markers"))
    throw UsageError("landmarks from --tracker or from --source-markers, not both");
  const Frame src = readPcd(a.positional()[0]);
  const Frame tgt = readPcd(a.positional()[1]);
  if (a.has("tracker")) {
    // The tracker's markers at each cloud's time (its PCD header's t, the recording's time
    // base), taken into the camera frame by the calibration (issue 14 §6).
    const TrackerRecording trk = readTrackerFile(a.get("tracker"));
    const TrackerCalibration cal = readTrackerCalibration(a.get("calibration"));
    ms = trackerLandmarks(trk, cal, src.timestamp_s);
    mt = trackerLandmarks(trk, cal, tgt.timestamp_s);
    MarkerPairs both = pairMarkersById(ms, mt);  // markers seen at both times
    ms = std::move(both.source);
    mt = std::move(both.target);
    std::fprintf(stderr, "register: %zu tracker markers at t = %.3f s and %.3f s\n", ms.size(), src.timestamp_s,
                 tgt.timestamp_s);
  }
  p.beta = a.getDouble("beta", ms.empty() ? 0.0 : p.beta);
  if (src.height <= 1) throw std::runtime_error(a.positional()[0] + ": not an organized cloud (height 1)");
  std::unique_ptr<Frame> truth;
  if (a.has("truth")) {
    truth = std::make_unique<Frame>(readPcd(a.get("truth")));
    if (truth->width != src.width || truth->height != src.height)
      throw std::runtime_error(a.get("truth") + ": not the source's size");
  }
  NicpResult r = registerNonRigid(src, tgt, ms, mt, p, truth.get(), [](const NicpProgress& pr) {
    std::fprintf(stderr, "register: %3.0f %% %s\n", 100 * pr.fraction, pr.stage.c_str());
  });
  writePcd(a.get("out"), r.registered, PcdEncoding::Binary);
  Json j = Json::object();
  j.set("command", "register");
  j.set("source", a.positional()[0]);
  j.set("target", a.positional()[1]);
  j.set("out", a.get("out"));
  j.set("correspondence", toString(r.correspondence));
  j.set("correspondence_requested", toString(p.correspondence));
  j.set("marker_field", r.marker_field);
  j.set("markers_used", static_cast<unsigned long>(r.markers_used));
  j.set("solver", p.fixed_pattern ? toString(p.solver) : "baseline-fresh-ldlt");
  j.set("coarse_to_fine", p.coarse_to_fine);
  j.set("radius_percent", p.marker_radius_percent);
  j.set("knn_percent", p.marker_knn_percent);
  j.set("markers", static_cast<unsigned long>(ms.size()));
  j.set("points", static_cast<unsigned long>(r.metrics.points));
  j.set("iterations", r.iterations);
  j.set("seconds", r.seconds);
  j.set("solve_seconds", r.solve_seconds);
  j.set("factorisations", r.factorisations);
  j.set("cg_iterations_on_reused_factorisation", r.cg_iterations);
  j.set("distance_mean_mm", r.metrics.distance_mean_mm);
  j.set("distance_p95_mm", r.metrics.distance_p95_mm);
  j.set("marker_error_mm", r.metrics.marker_error_mm);
  j.set("marker_assignment_error_mm", r.metrics.marker_assignment_error_mm);
  j.set("truth_mean_mm", r.metrics.truth_mean_mm);
  j.set("truth_p95_mm", r.metrics.truth_p95_mm);
  j.set("before_truth_mean_mm", r.metrics.before_truth_mean_mm);
  j.set("truth_border_mean_mm", r.metrics.truth_border_mean_mm);
  j.set("truth_interior_mean_mm", r.metrics.truth_interior_mean_mm);
  j.set("before_truth_border_mean_mm", r.metrics.before_truth_border_mean_mm);
  Json warn = Json::array();
  for (const std::string& w : r.warnings) {
    warn.push(w);
    std::fprintf(stderr, "register: warning: %s\n", w.c_str());
  }
  j.set("warnings", warn);
  j.set("rigid_fre_mm", r.rigid_fre_mm);
  if (a.has("report")) writeRegisterReport(a.get("report"), j, r);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addRegister(Commands& cli) {
  const NicpParams d;
  cli.add("register",
          "Non-rigid ICP of SOURCE onto TARGET (Amberg 2007 with the seed paper 001's correspondence strategies); "
          "writes the registered source (same grid, camera frame, metres)",
          runRegister)
      .positional("SOURCE.pcd", "the organized cloud to deform")
      .positional("TARGET.pcd", "the cloud to deform it onto")
      .required("--out", "REGISTERED.pcd", "the registered source")
      .option("--source-markers", "S.csv", "landmarks on the source (markers CSV: id,x,y,z, m)")
      .option("--target-markers", "T.csv", "the same landmarks on the target")
      .option("--tracker", "TRACKER.csv", "landmarks from the tracker at each cloud's time (needs --calibration)")
      .option("--calibration", "CALIBRATION.json", "camera_from_tracker of tofgate-cli calibrate")
      .option("--correspondence", "auto|euclidean|normal-shooting|static-markers|dynamic-markers",
              "closest points; auto: dynamic-markers with >= 3 shared markers, else euclidean", "auto")
      .option("--beta", "B", "landmark weight (default " + formatGeneral(d.beta, 6) + " with markers, 0 without)")
      .flag("--no-marker-field", "no displacement field interpolated from the markers")
      .option("--radius-percent", "P", "marker neighbourhood as a radius, % of the cloud's extent (0..100)")
      .option("--knn-percent", "P", "marker neighbourhood as nearest neighbours, % of the points (0..100)")
      .exclusive({"--radius-percent", "--knn-percent"})
      .option("--truth", "SOURCE_TRUTH.pcd", "the source's true positions: truth errors in the summary")
      .option("--report", "REPORT.json", "the summary with histograms and per-stage truth errors")
      .option("--stiffness", "A,B,C", "the stiffness schedule (positive, decreasing)")
      .option("--max-inner", "N", "iterations per stiffness", std::to_string(d.max_inner))
      .option("--solver", "ldlt|cholmod|warm-cg", "the normal equations' solver", toString(d.solver))
      .flag("--coarse-to-fine", "register a subsampled grid first")
      .flag("--baseline-solver", "a fresh LDLT factorisation every iteration (the benchmark's baseline)");
}

}  // namespace tofgate::cli
