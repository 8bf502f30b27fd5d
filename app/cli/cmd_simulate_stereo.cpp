// simulate-stereo: the projected chessboard on the simulated torso seen by two cameras, with a
// calibration set and the truth (seed paper 001, Fig. 4; devices/simulated_stereo_rig.h).
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "board_option.h"
#include "command.h"
#include "commands.h"
#include "tofgate/devices/simulated_stereo_rig.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/stereo/rigid_json.h"

namespace tofgate::cli {

namespace {

namespace fs = std::filesystem;

std::string twoDigits(int k) { return (k < 10 ? "0" : "") + std::to_string(k); }

int runSimulateStereo(const Command& a) {
  const std::string out = a.positional()[0];
  SimulatedStereoConfig cfg;
  cfg.seed = static_cast<std::uint64_t>(a.getInt("seed"));
  const std::string phase = a.get("phase");
  if (phase != "exhale" && phase != "inhale") throw UsageError("--phase must be exhale or inhale");
  cfg.inhale = phase == "inhale";
  cfg.noise_px = a.getDouble("noise-px");
  if (!(cfg.noise_px >= 0 && cfg.noise_px <= 5)) throw UsageError("--noise-px must be within 0..5");
  cfg.calib_noise_px = a.getDouble("calib-noise-px");
  if (!(cfg.calib_noise_px >= 0 && cfg.calib_noise_px <= 5)) throw UsageError("--calib-noise-px must be within 0..5");
  cfg.calib_poses = static_cast<int>(a.getInt("calib-poses"));
  if (cfg.calib_poses < 3 || cfg.calib_poses > 99) throw UsageError("--calib-poses must be within 3..99");
  cfg.calib_square_mm = a.getDouble("calib-square-mm");
  if (!(cfg.calib_square_mm >= 5 && cfg.calib_square_mm <= 100))
    throw UsageError("--calib-square-mm must be within 5..100");
  const stereo::BoardSpec board = boardOption(a);
  cfg.board_cols = board.cols;
  cfg.board_rows = board.rows;
  std::string err;
  if (!makeDirectories((fs::path(out) / "calib").string(), &err)) throw std::runtime_error(out + ": " + err);
  SimulatedStereoRig rig(cfg);
  std::fprintf(stderr, "simulate-stereo: rendering the projected chessboard (%s)\n", phase.c_str());
  stereo::writeGreyImagePng((fs::path(out) / "left.png").string(), rig.renderProjected(false));
  stereo::writeGreyImagePng((fs::path(out) / "right.png").string(), rig.renderProjected(true));
  const auto truth = rig.projectedCornersTruth();
  writeTextOrThrow((fs::path(out) / "corners_truth.csv").string(), markersCsv(truth));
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

}  // namespace

void addSimulateStereo(Commands& cli) {
  const SimulatedStereoConfig d;
  cli.add("simulate-stereo",
          "The projected chessboard on the simulated torso, two cameras (left.png, right.png), a calibration set "
          "(calib/leftNN.png, rightNN.png) and the truth (corners_truth.csv, rig_truth.json, "
          "camera_from_stereo.json)",
          runSimulateStereo)
      .positional("OUT", "the directory to write")
      .option("--seed", "N", "random seed", "1")
      .option("--phase", "exhale|inhale", "the breathing phase of the torso", "exhale")
      .option("--noise-px", "S", "RMS displacement of each projected corner, px (0..5)", formatGeneral(d.noise_px, 6))
      .option("--calib-noise-px", "S", "the same for the printed calibration board, px (0..5)",
              formatGeneral(d.calib_noise_px, 6))
      .option("--board", "COLSxROWS", kBoardHelp, kBoardDefault)
      .option("--calib-poses", "N", "calibration board poses (3..99)", std::to_string(d.calib_poses))
      .option("--calib-square-mm", "MM", "the printed board's square, mm (5..100)",
              formatGeneral(d.calib_square_mm, 6));
}

}  // namespace tofgate::cli
