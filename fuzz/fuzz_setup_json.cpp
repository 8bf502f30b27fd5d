// room.json and setup.json (issue 33, DESIGN.md "Room and plan"): their readers on one input.
// SetupError is the expected outcome of bad input.
#include "fuzz_util.h"
#include "tofgate/setup/setup_files.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = tofgate::fuzz::scratchFile(tofgate::fuzz::text(data, size), "setup.json");
  try {
    (void)tofgate::setup::readRoomJson(path);
  } catch (const tofgate::setup::SetupError&) {
  }
  try {
    (void)tofgate::setup::readSetupJson(path);
  } catch (const tofgate::setup::SetupError&) {
  }
  return 0;
}
