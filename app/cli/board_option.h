#pragma once
// --board COLSxROWS of the stereo commands (simulate-stereo, stereo-calibrate, triangulate).
#include "command.h"
#include "tofgate/stereo/stereo_calibration.h"

namespace tofgate::cli {

inline const char* kBoardHelp = "the chessboard's inner corners, COLSxROWS";
inline const char* kBoardDefault = "9x6";

inline stereo::BoardSpec boardOption(const Command& a) {
  stereo::BoardSpec b;
  if (!stereo::parseBoardSpec(a.get("board"), &b))
    throw UsageError("--board must be COLSxROWS inner corners, e.g. 9x6");
  return b;
}

}  // namespace tofgate::cli
