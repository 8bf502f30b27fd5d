// Projected-chessboard surface reconstruction (seed paper 001, Fig. 4): simulate-stereo,
// stereo-calibrate, triangulate, align-points. Methods in core (camera model, triangulation)
// and core/stereo (OpenCV detection and calibration); this file only wires files to them.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "cli_args.h"
#include "commands.h"
#include "tofgate/devices/simulated_stereo_rig.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/registration/horn.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/stereo/rigid_json.h"
#include "tofgate/stereo/stereo_calibration.h"
#include "tofgate/stereo/triangulation.h"

namespace tofgate::cli {

namespace fs = std::filesystem;

namespace {

stereo::BoardSpec boardFrom(const Args& a) {
  stereo::BoardSpec b;
  if (a.has("board") && !stereo::parseBoardSpec(a.get("board"), &b))
    throw UsageError("--board must be COLSxROWS inner corners, e.g. 9x6");
  return b;
}

void writeText(const std::string& path, const std::string& text) {
  std::string err;
  if (!writeFileAtomic(path, text, &err)) throw std::runtime_error(path + ": " + err);
}

std::string twoDigits(int k) { return (k < 10 ? "0" : "") + std::to_string(k); }

}  // namespace

int cmdSimulateStereo(int argc, char** argv) {
  Args a(argc, argv, 2, {"seed", "phase", "noise-px", "calib-noise-px", "board", "calib-poses", "calib-square-mm"}, {});
  if (a.positional().size() != 1) throw UsageError("simulate-stereo needs exactly one OUT directory");
  const std::string out = a.positional()[0];
  SimulatedStereoConfig cfg;
  cfg.seed = static_cast<std::uint64_t>(a.getInt("seed", 1));
  const std::string phase = a.get("phase", "exhale");
  if (phase != "exhale" && phase != "inhale") throw UsageError("--phase must be exhale or inhale");
  cfg.inhale = phase == "inhale";
  cfg.noise_px = a.getDouble("noise-px", 0.1);
  if (!(cfg.noise_px >= 0 && cfg.noise_px <= 5)) throw UsageError("--noise-px must be within 0..5");
  cfg.calib_noise_px = a.getDouble("calib-noise-px", cfg.calib_noise_px);
  if (!(cfg.calib_noise_px >= 0 && cfg.calib_noise_px <= 5)) throw UsageError("--calib-noise-px must be within 0..5");
  cfg.calib_poses = static_cast<int>(a.getInt("calib-poses", cfg.calib_poses));
  if (cfg.calib_poses < 3 || cfg.calib_poses > 99) throw UsageError("--calib-poses must be within 3..99");
  cfg.calib_square_mm = a.getDouble("calib-square-mm", cfg.calib_square_mm);
  if (!(cfg.calib_square_mm >= 5 && cfg.calib_square_mm <= 100))
    throw UsageError("--calib-square-mm must be within 5..100");
  const stereo::BoardSpec board = boardFrom(a);
  cfg.board_cols = board.cols;
  cfg.board_rows = board.rows;
  std::string err;
  if (!makeDirectories((fs::path(out) / "calib").string(), &err)) throw std::runtime_error(out + ": " + err);
  SimulatedStereoRig rig(cfg);
  std::fprintf(stderr, "simulate-stereo: rendering the projected chessboard (%s)\n", phase.c_str());
  stereo::writeGreyImagePng((fs::path(out) / "left.png").string(), rig.renderProjected(false));
  stereo::writeGreyImagePng((fs::path(out) / "right.png").string(), rig.renderProjected(true));
  const auto truth = rig.projectedCornersTruth();
  writeText((fs::path(out) / "corners_truth.csv").string(), markersCsv(truth));
  for (int k = 0; k < cfg.calib_poses; ++k) {
    std::fprintf(stderr, "simulate-stereo: calibration pose %d/%d\n", k + 1, cfg.calib_poses);
    const std::string n = twoDigits(k + 1);
    stereo::writeGreyImagePng((fs::path(out) / "calib" / ("left" + n + ".png")).string(),
                              rig.renderCalibration(k, false));
    stereo::writeGreyImagePng((fs::path(out) / "calib" / ("right" + n + ".png")).string(),
                              rig.renderCalibration(k, true));
  }
  const stereo::StereoRig truth_rig = rig.trueRig();
  stereo::writeStereoRig((fs::path(out) / "rig_truth.json").string(), truth_rig);
  stereo::writeRigidJson((fs::path(out) / "camera_from_stereo.json").string(), "camera_from_stereo",
                         rig.tofCameraFromLeft(),
                         "simulate-stereo: true pose of the left stereo camera in the "
                         "ToF simulator's camera frame (default simulated patient)");
  Json j = Json::object();
  j.set("command", "simulate-stereo");
  j.set("out", out);
  j.set("seed", static_cast<long long>(cfg.seed));
  j.set("phase", phase);
  j.set("noise_px", cfg.noise_px);
  j.set("calib_noise_px", cfg.calib_noise_px);
  j.set("width", cfg.width);
  j.set("height", cfg.height);
  j.set("board", std::to_string(board.cols) + "x" + std::to_string(board.rows));
  j.set("corners_visible", static_cast<long long>(truth.size()));
  j.set("calib_poses", cfg.calib_poses);
  j.set("calib_square_mm", cfg.calib_square_mm);
  j.set("baseline_mm", truth_rig.baseline());
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

int cmdStereoCalibrate(int argc, char** argv) {
  Args a(argc, argv, 2, {"board", "square-mm", "out"}, {});
  if (a.positional().size() != 1) throw UsageError("stereo-calibrate needs exactly one image DIR");
  if (!a.has("out")) throw UsageError("stereo-calibrate needs --out stereo.json");
  stereo::BoardSpec board = boardFrom(a);
  std::string units = "squares";
  if (a.has("square-mm")) {
    board.square = a.getDouble("square-mm", 0);
    if (!(board.square > 0 && board.square < 1000)) throw UsageError("--square-mm must be within (0, 1000)");
    units = "mm";
  }
  const auto pairs = stereo::findStereoPairs(a.positional()[0]);
  std::fprintf(stderr, "stereo-calibrate: %zu pairs in %s\n", pairs.size(), a.positional()[0].c_str());
  const stereo::StereoRig rig = stereo::calibrateStereo(pairs, board, units);
  for (auto& s : rig.skipped) std::fprintf(stderr, "stereo-calibrate: skipped %s\n", s.c_str());
  stereo::writeStereoRig(a.get("out"), rig);
  // The summary: stereo.json's figures (one writer of them), without the camera matrices.
  const Json full = Json::parse(stereo::stereoRigJson(rig));
  Json j = Json::object();
  j.set("command", "stereo-calibrate");
  j.set("out", a.get("out"));
  for (const char* k :
       {"pairs", "pairs_used", "skipped", "mono_rms_px", "stereo_rms_px", "epipolar_mean_px", "baseline", "units"})
    j.set(k, full.at(k));
  j.set("image_size", std::to_string(rig.left.width) + "x" + std::to_string(rig.left.height));
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

int cmdTriangulate(int argc, char** argv) {
  Args a(argc, argv, 2, {"board", "out", "max-ray-gap", "pixel-sigma", "truth"}, {});
  if (a.positional().size() != 3) throw UsageError("triangulate needs STEREO.json LEFT RIGHT");
  if (!a.has("out")) throw UsageError("triangulate needs --out corners.csv");
  const stereo::BoardSpec board = boardFrom(a);
  const stereo::StereoRig rig = stereo::readStereoRig(a.positional()[0]);
  const auto det = stereo::detectBoardPair(rig, a.positional()[1], a.positional()[2], board);
  stereo::TriangulationOptions opt;
  // Default gap: 2 mm, or a tenth of a square when the rig is in squares.
  opt.max_ray_gap = a.getDouble("max-ray-gap", rig.units == "mm" ? 2.0 : 0.1);
  opt.pixel_sigma = a.getDouble("pixel-sigma", 0.1);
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
  writeText(a.get("out"), markersCsv(corners));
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
    std::map<int, Eigen::Vector3d> got;
    for (auto& c : corners) got[c.id] = c.p;
    double s2 = 0, worst = 0;
    int matched = 0;
    for (auto& t : truth) {
      auto it = got.find(t.id);
      if (it == got.end()) continue;
      const double e = rig.units == "mm" ? (it->second - t.p).norm() * 1e3 : NAN;  // mm
      s2 += e * e;
      worst = std::max(worst, e);
      ++matched;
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

int cmdAlignPoints(int argc, char** argv) {
  Args a(argc, argv, 2, {"out", "name"}, {});
  if (a.positional().size() != 2) throw UsageError("align-points needs FROM.csv TO.csv (markers CSVs, metres)");
  if (!a.has("out")) throw UsageError("align-points needs --out TRANSFORM.json");
  const auto from = readMarkersCsv(a.positional()[0]), to = readMarkersCsv(a.positional()[1]);
  std::map<int, Eigen::Vector3d> to_by_id;
  for (auto& m : to) to_by_id[m.id] = m.p;
  std::vector<Eigen::Vector3d> src, dst;
  for (auto& m : from)
    if (auto it = to_by_id.find(m.id); it != to_by_id.end()) {
      src.push_back(m.p);
      dst.push_back(it->second);
    }
  if (src.size() < 3)
    throw std::runtime_error("only " + std::to_string(src.size()) + " ids are in both " + a.positional()[0] + " and " +
                             a.positional()[1] + " (need >= 3)");
  double fre = NAN;
  const RigidTransform T = hornRigid(src, dst, &fre);
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  iso.linear() = T.R;
  iso.translation() = T.t;
  const std::string key = a.get("name", "camera_from_stereo");
  stereo::writeRigidJson(a.get("out"), key, iso,
                         "align-points: Horn from " + std::to_string(src.size()) + " shared ids");
  Json j = Json::object();
  j.set("command", "align-points");
  j.set("out", a.get("out"));
  j.set("pairs", static_cast<long long>(src.size()));
  j.set("fre_mm", fre * 1e3);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace tofgate::cli
