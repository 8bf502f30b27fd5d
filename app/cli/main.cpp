// tofgate-cli: headless front end of the engine (DESIGN.md "Everything the GUI shows, the CLI
// can compute headless"). Errors: one line on stderr, exit 2 for usage, 1 for bad input.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "cli_args.h"
#include "commands.h"
#include "tofgate/version.h"

namespace {
void usage(FILE* out) {
  std::fprintf(
      out,
      "usage: tofgate-cli COMMAND [ARGS]      (tofgate-cli --version: the version and git commit)\n"
      "  simulate OUT [--seconds S] [--fps F] [--seed N] [--pattern abdominal|thoracic|mixed|switch]\n"
      "           [--noise-mm SIGMA] [--tilt-deg A] [--height-m H] [--trace FILE] [--markers]\n"
      "           [--static] [--empty-table] [--breathing-scale S] [--tracker]   --tracker: tracker.csv, "
      "tracker_truth.csv, calibration_truth.json\n"
      "           [--layout pcd|depth16]   pcd (default): PCD per frame; depth16: 16-bit depth + amplitude PNGs\n"
      "  info PATH                      recording directory or one PCD\n"
      "  export-pcd REC OUT [--encoding ascii|binary|binary_compressed]   any recording -> the PCD layout\n"
      "           (pcl_viewer, CloudCompare); files beside the frames are copied\n"
      "  devices [--known]              known depth cameras on USB (libusb)\n"
      "  planes CLOUD.pcd               detected planes, the table marked\n"
      "  signals RECORDING --out SIGNALS.csv [--table EMPTY_TABLE_RECORDING]\n"
      "           [--head up|down|left|right] [--rois ROIS.json] [--fps F] [--calibration CALIBRATION.json]\n"
      "           (with REC/tracker.csv and a calibration: <tool>_ap_mm,_si_mm,_rl_mm columns, table frame)\n"
      "  gate SIGNALS.csv --column C --out GATED.csv (--amplitude LOW:HIGH | --amplitude-baseline LOW:HIGH\n"
      "           | --amplitude-percent LOW:HIGH\n"
      "           | --phase FROM:TO | --breath-hold LEVEL:TOL) [--hysteresis-mm H] [--min-dwell-s S]\n"
      "           [--max-hold-s S] [--no-settle]     mm; %% of the breathing range; rad (0 = end-exhale)\n"
      "  bin SIGNALS.csv --column C --out BINNED.csv [--bins N]   4D-CT phase/amplitude bins\n"
      "  export-vxp SIGNALS.csv --column C --out FILE.vxp [--patient-id ID] [--date MM-DD-YYYY]\n"
      "  compare SIGNALS.csv REFERENCE [--column C] [--max-lag-s S] [--no-lag]   REFERENCE: .vxp or t,value CSV\n"
      "  simulate-pair OUT [--seed N] [--noise-mm SIGMA] [--scale S | --far] [--plain]   exhale/inhale pair\n"
      "           with ground truth; scene and deformation drawn per seed (--plain: issue 5's); --far = 1.6x\n"
      "  register SOURCE.pcd TARGET.pcd --out REGISTERED.pcd [--source-markers S.csv --target-markers T.csv |\n"
      "           --tracker TRACKER.csv --calibration CALIBRATION.json (the markers at each cloud's time)]\n"
      "           [--correspondence auto|euclidean|normal-shooting|static-markers|dynamic-markers]\n"
      "           (auto: dynamic-markers with >= 3 shared markers, else euclidean) [--beta B] [--no-marker-field]\n"
      "           [--radius-percent P | --knn-percent P] [--truth SOURCE_TRUTH.pcd] [--report REPORT.json]\n"
      "           [--stiffness A,B,C] [--max-inner N] [--solver ldlt|cholmod|warm-cg] [--coarse-to-fine]\n"
      "  simulate-stereo OUT [--seed N] [--phase exhale|inhale] [--noise-px S] [--board 9x6]\n"
      "           projected chessboard on the simulated torso, two cameras, and a calibration set\n"
      "  stereo-calibrate DIR --board 9x6 [--square-mm S] --out STEREO.json   leftNN/rightNN pairs\n"
      "  triangulate STEREO.json LEFT RIGHT --board 9x6 --out CORNERS.csv [--max-ray-gap G]\n"
      "           [--pixel-sigma PX] [--truth CORNERS_TRUTH.csv]   corners: markers CSV, metres, left camera\n"
      "  align-points FROM.csv TO.csv --out TRANSFORM.json [--name camera_from_stereo]   Horn, by id\n"
      "  tracker-info FILE              tracker.csv or PLUS .igs.mha: frames, tools, rate, per-tool mean/std\n"
      "  igtl-serve FILE --port N [--speed X] [--loop] [--seconds S] [--wait-s W] [--fault KIND]   as PlusServer\n"
      "           (127.0.0.1 only: TRANSFORM per tool, STATUS every 0.25 s, TDATA after STT_TDATA)\n"
      "  igtl-record HOST:PORT --out tracker.csv [--seconds S] [--tdata] [--timeout-s T] [--until-closed]\n"
      "  monitor sim|RECORDING [--seconds S] [--gate GATE.json] [--rois ROIS.json] [--table EMPTY_TABLE_REC]\n"
      "           [--gate-port N] [--record DIR] [--head H] [--fps F --seed N --pattern P --noise-mm S (sim)]\n"
      "           engine and gating without a window: each decision a gate-stream line on stdout\n"
      "           (t_s,roi,value_mm,phase_rad,gate,reason), the JSON summary last; --record: depth16 layout\n"
      "           [--inject FAULT@T[:D]]... (FAULT: stall nan drop clock-jump burst unplug; T s from the first\n"
      "           frame; D s, frames for drop/burst, jump s): each fault's hold (reason, ms) in the summary;\n"
      "           exit 1 when one did not close the gate with its reason\n"
      "  calibrate REC --out calibration.json [--every N] [--head H]   ToF-tracker: lag from the ROI signals,\n"
      "           camera_from_tracker from the marker sheets in the amplitude images (Horn), FRE, leave-one-out TRE\n");
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  std::string cmd = argv[1];
  if (cmd == "--version" || cmd == "version") {
    std::printf("tofgate-cli %s\n", tofgate::versionString().c_str());
    return 0;
  }
  try {
    if (cmd == "simulate") return tofgate::cli::cmdSimulate(argc, argv);
    if (cmd == "info") return tofgate::cli::cmdInfo(argc, argv);
    if (cmd == "export-pcd") return tofgate::cli::cmdExportPcd(argc, argv);
    if (cmd == "planes") return tofgate::cli::cmdPlanes(argc, argv);
    if (cmd == "signals") return tofgate::cli::cmdSignals(argc, argv);
    if (cmd == "gate") return tofgate::cli::cmdGate(argc, argv);
    if (cmd == "bin") return tofgate::cli::cmdBin(argc, argv);
    if (cmd == "export-vxp") return tofgate::cli::cmdExportVxp(argc, argv);
    if (cmd == "compare") return tofgate::cli::cmdCompare(argc, argv);
    if (cmd == "simulate-pair") return tofgate::cli::cmdSimulatePair(argc, argv);
    if (cmd == "register") return tofgate::cli::cmdRegister(argc, argv);
    if (cmd == "devices") return tofgate::cli::cmdDevices(argc, argv);
    if (cmd == "simulate-stereo") return tofgate::cli::cmdSimulateStereo(argc, argv);
    if (cmd == "stereo-calibrate") return tofgate::cli::cmdStereoCalibrate(argc, argv);
    if (cmd == "triangulate") return tofgate::cli::cmdTriangulate(argc, argv);
    if (cmd == "align-points") return tofgate::cli::cmdAlignPoints(argc, argv);
    if (cmd == "tracker-info") return tofgate::cli::cmdTrackerInfo(argc, argv);
    if (cmd == "igtl-serve") return tofgate::cli::cmdIgtlServe(argc, argv);
    if (cmd == "igtl-record") return tofgate::cli::cmdIgtlRecord(argc, argv);
    if (cmd == "calibrate") return tofgate::cli::cmdCalibrate(argc, argv);
    if (cmd == "monitor") return tofgate::cli::cmdMonitor(argc, argv);
    std::fprintf(stderr, "tofgate-cli: unknown command '%s'\n", cmd.c_str());
    usage(stderr);
    return 2;
  } catch (const tofgate::cli::UsageError& e) {
    std::fprintf(stderr, "tofgate-cli %s: %s\n", cmd.c_str(), e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tofgate-cli %s: error: %s\n", cmd.c_str(), e.what());
    return 1;
  }
}
