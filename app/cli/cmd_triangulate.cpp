// triangulate: the projected chessboard's corners in 3-D from one stereo pair (seed paper 001,
// Fig. 4; core/stereo/triangulation.h): a markers CSV in metres, left camera frame.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "board_option.h"
#include "command.h"
#include "commands.h"
#include "tofgate/json.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/stereo/triangulation.h"

namespace tofgate::cli {

namespace {

int runTriangulate(const Command& a) {
  const stereo::BoardSpec board = boardOption(a);
  const stereo::StereoRig rig = stereo::readStereoRig(a.positional()[0]);
  const auto det = stereo::detectBoardPair(rig, a.positional()[1], a.positional()[2], board);
  stereo::TriangulationOptions opt;
  // Default gap: 2 mm, or a tenth of a square when the rig is in squares.
  opt.max_ray_gap = a.getDouble("max-ray-gap", rig.units == "mm" ? 2.0 : 0.1);
  opt.pixel_sigma = a.getDouble("pixel-sigma");
  if (!(opt.max_ray_gap > 0) || !(opt.pixel_sigma > 0)) throw UsageError("--max-ray-gap and --pixel-sigma must be > 0");
  const auto pts = stereo::triangulate(rig, det.ids, det.left, det.right, opt);
  const double to_file = rig.units == "mm" ? 1e-3 : 1.0;  // corners.csv in metres (or squares)
  std::vector<Marker> corners;
  double sq = 0, sigma = 0;
  int rejected = 0;
  for (auto& p : pts) {
    if (!p.accepted) {
      ++rejected;
      continue;
    }
    corners.push_back(Marker{p.id, p.X * to_file});
    sq += p.reprojection_rms_px * p.reprojection_rms_px;
    sigma += p.sigma;
  }
  if (rig.units != "mm")
    std::fprintf(stderr,
                 "triangulate: the calibration is in board squares: %s holds squares, not metres "
                 "(calibrate with --square-mm for metric corners)\n",
                 a.get("out").c_str());
  if (det.ids.empty())
    std::fprintf(stderr, "triangulate: the %dx%d board was not found in %s (left: %s, right: %s); no corners\n",
                 board.cols, board.rows,
                 det.left_method == "not found" ? a.positional()[1].c_str() : a.positional()[2].c_str(),
                 det.left_method.c_str(), det.right_method.c_str());
  writeTextOrThrow(a.get("out"), markersCsv(corners));
  const auto g = stereo::gridFigures(pts, board.cols, board.rows);
  Json j = Json::object();
  j.set("command", "triangulate");
  j.set("out", a.get("out"));
  j.set("units", rig.units == "mm" ? "m" : "squares");
  j.set("board_found", !det.ids.empty());
  j.set("corners", static_cast<long long>(corners.size()));
  j.set("corners_expected", board.corners());
  Json missing = Json::array();
  if (det.ids.empty())
    for (int i = 0; i < board.corners(); ++i) missing.push(i);
  j.set("corners_not_found", missing);
  j.set("corners_rejected", rejected);
  j.set("reprojection_rms_px", corners.empty() ? Json() : Json(std::sqrt(sq / corners.size())));
  j.set("sigma_mean", corners.empty() ? Json() : Json(sigma / corners.size()));
  j.set("spacing_mean", std::isfinite(g.spacing_mean) ? Json(g.spacing_mean) : Json());
  j.set("spacing_std", std::isfinite(g.spacing_std) ? Json(g.spacing_std) : Json());
  j.set("planarity_rms", std::isfinite(g.planarity_rms) ? Json(g.planarity_rms) : Json());
  j.set("spacing_units", rig.units);
  if (a.has("truth")) {
    // Accuracy against simulator ground truth (corners_truth.csv, metres, left camera frame).
    const auto truth = readMarkersCsv(a.get("truth"));
    const MarkerPairs pairs = pairMarkersById(corners, truth);
    double s2 = 0, worst = 0;
    const int matched = static_cast<int>(pairs.size());
    for (size_t i = 0; i < pairs.size(); ++i) {
      const double e = rig.units == "mm" ? (pairs.source[i].p - pairs.target[i].p).norm() * 1e3 : NAN;  // mm
      s2 += e * e;
      worst = std::max(worst, e);
    }
    j.set("truth_visible", static_cast<long long>(truth.size()));
    j.set("truth_matched", matched);
    j.set("found_fraction", truth.empty() ? 0.0 : static_cast<double>(matched) / truth.size());
    j.set("truth_rms_mm", matched ? Json(std::sqrt(s2 / matched)) : Json());
    j.set("truth_max_mm", matched ? Json(worst) : Json());
  }
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addTriangulate(Commands& cli) {
  cli.add("triangulate",
          "The projected chessboard's corners in 3-D from one stereo pair: a markers CSV (id,x,y,z; metres, left "
          "camera frame)",
          runTriangulate)
      .positional("STEREO.json", "the rig of stereo-calibrate")
      .positional("LEFT", "the left image")
      .positional("RIGHT", "the right image")
      .option("--board", "COLSxROWS", kBoardHelp, kBoardDefault)
      .required("--out", "CORNERS.csv", "the corners")
      .option("--max-ray-gap", "G",
              "reject a corner whose rays pass further apart (rig units; default 2 mm, 0.1 square)")
      .option("--pixel-sigma", "PX", "corner detection noise for the per-corner sigma, px", "0.1")
      .option("--truth", "CORNERS_TRUTH.csv", "true corners (simulate-stereo): errors in the summary");
}

}  // namespace tofgate::cli
