// tofgate-cli: headless front end of the engine (DESIGN.md "Everything the GUI shows, the CLI
// can compute headless"). Errors: one line on stderr, exit 2 for usage, 1 for bad input.
// The help is generated from each command's declarations (command.h, CLI11).
#include <cstdio>
#include <cstring>

#include "command.h"
#include "commands.h"
#include "tofgate/version.h"

int main(int argc, char** argv) {
  if (argc >= 2 && (!std::strcmp(argv[1], "--version") || !std::strcmp(argv[1], "version"))) {
    std::printf("tofgate-cli %s\n", tofgate::versionString().c_str());
    return 0;
  }
  using namespace tofgate::cli;
  Commands cli(
      "tofgate-cli: the engine without a window - simulated and recorded depth streams, respiratory\n"
      "signals, gating, 4D-CT binning, RPM export, non-rigid registration, the stereo chessboard,\n"
      "the optical tracker and patient setup against the planning CT (DICOM RT, IEC 61217).\n"
      "Units: m in clouds and calibrations, mm in signals and setup, degrees in setup, s, rad in phase.\n"
      "tofgate-cli --version: the version and the git commit.");
  // Recordings and clouds
  addSimulate(cli);
  addInfo(cli);
  addExportPcd(cli);
  addDevices(cli);
  addPlanes(cli);
  // Signals and gating
  addSignals(cli);
  addGate(cli);
  addBin(cli);
  addExportVxp(cli);
  addCompare(cli);
  addPredict(cli);
  addMonitor(cli);
  // Registration
  addSimulatePair(cli);
  addRegister(cli);
  // Stereo chessboard
  addSimulateStereo(cli);
  addStereoCalibrate(cli);
  addTriangulate(cli);
  addAlignPoints(cli);
  // Optical tracker
  addTrackerInfo(cli);
  addIgtlServe(cli);
  addIgtlRecord(cli);
  addCalibrate(cli);
  // Patient setup against the planning CT
  addRoomCalibrate(cli);
  addSetup(cli);
  return cli.main(argc, argv);
}
