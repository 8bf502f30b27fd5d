// DICOM RT import (issue 33 §1): the RT Structure Set and RT Plan readers (ours, on DCMTK's
// dcmdata) and the ROI choice, on one input written to a scratch file (DCMTK reads files).
// PlanningError is the expected outcome of bad input.
#include "fuzz_util.h"
#include "tofgate/planning/dicom_rt.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = tofgate::fuzz::scratchFile(tofgate::fuzz::text(data, size), "rt.dcm");
  try {
    const tofgate::planning::StructureSet ss = tofgate::planning::readStructureSet(path);
    (void)ss.names();
    for (auto& s : ss.structures) (void)s.points();
    (void)tofgate::planning::chooseStructure(ss, "");
  } catch (const tofgate::planning::PlanningError&) {
  }
  try {
    (void)tofgate::planning::readPlan(path);
  } catch (const tofgate::planning::PlanningError&) {
  }
  return 0;
}
