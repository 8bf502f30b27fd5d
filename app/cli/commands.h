#pragma once
// tofgate-cli commands. Each prints progress on stderr and, as its last stdout line, one JSON
// object summarising the run; returns the process exit code.
namespace tofgate::cli {
int cmdSimulate(int argc, char** argv);
int cmdInfo(int argc, char** argv);
int cmdExportPcd(int argc, char** argv);
int cmdPlanes(int argc, char** argv);
int cmdSignals(int argc, char** argv);
int cmdGate(int argc, char** argv);
int cmdBin(int argc, char** argv);
int cmdExportVxp(int argc, char** argv);
int cmdCompare(int argc, char** argv);
int cmdSimulatePair(int argc, char** argv);
int cmdRegister(int argc, char** argv);
int cmdDevices(int argc, char** argv);
int cmdSimulateStereo(int argc, char** argv);
int cmdStereoCalibrate(int argc, char** argv);
int cmdTriangulate(int argc, char** argv);
int cmdAlignPoints(int argc, char** argv);
int cmdTrackerInfo(int argc, char** argv);
int cmdIgtlServe(int argc, char** argv);
int cmdIgtlRecord(int argc, char** argv);
int cmdCalibrate(int argc, char** argv);
int cmdMonitor(int argc, char** argv);
}  // namespace tofgate::cli
