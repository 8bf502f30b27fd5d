#pragma once
// tofgate-cli's commands, one file each (cmd_<command>.cpp). Each add function declares its
// command - positionals, options, help - on the program's Commands; main.cpp adds them all.
namespace tofgate::cli {
class Commands;
void addSimulate(Commands& cli);
void addInfo(Commands& cli);
void addExportPcd(Commands& cli);
void addDevices(Commands& cli);
void addPlanes(Commands& cli);
void addSignals(Commands& cli);
void addGate(Commands& cli);
void addBin(Commands& cli);
void addExportVxp(Commands& cli);
void addCompare(Commands& cli);
void addPredict(Commands& cli);
void addSimulatePair(Commands& cli);
void addRegister(Commands& cli);
void addSimulateStereo(Commands& cli);
void addStereoCalibrate(Commands& cli);
void addTriangulate(Commands& cli);
void addAlignPoints(Commands& cli);
void addTrackerInfo(Commands& cli);
void addIgtlServe(Commands& cli);
void addIgtlRecord(Commands& cli);
void addMonitor(Commands& cli);
void addCalibrate(Commands& cli);
void addSetup(Commands& cli);
class Command;
/// simulate --structure (cmd_simulate_setup.cpp): the patient of patient setup.
int runSimulateSetup(const Command& a);
void addRoomCalibrate(Commands& cli);
}  // namespace tofgate::cli
