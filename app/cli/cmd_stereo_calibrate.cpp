// stereo-calibrate: the stereo rig from chessboard pairs (OpenCV, core/stereo).
#include <cstdio>

#include "board_option.h"
#include "command.h"
#include "commands.h"
#include "tofgate/json.h"

namespace tofgate::cli {

namespace {

int runStereoCalibrate(const Command& a) {
  stereo::BoardSpec board = boardOption(a);
  std::string units = "squares";
  if (a.has("square-mm")) {
    board.square = a.getDouble("square-mm");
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

}  // namespace

void addStereoCalibrate(Commands& cli) {
  cli.add("stereo-calibrate", "The stereo rig (intrinsics, distortion, left-to-right pose) from chessboard pairs",
          runStereoCalibrate)
      .positional("DIR", "a directory of leftNN / rightNN image pairs")
      .option("--board", "COLSxROWS", kBoardHelp, kBoardDefault)
      .option("--square-mm", "S", "the board's square, mm (metric rig); without it the rig is in squares")
      .required("--out", "STEREO.json", "the rig");
}

}  // namespace tofgate::cli
