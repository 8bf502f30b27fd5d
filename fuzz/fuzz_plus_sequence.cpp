// PLUS sequence metafiles (.igs.mha / .mha tracker recordings).
#include "fuzz_util.h"
#include "tofgate/tracker/plus_sequence.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    tofgate::parsePlusSequence(tofgate::fuzz::text(data, size), "fuzz.igs.mha");
  } catch (const tofgate::TrackerFormatError&) {
  }
  return 0;
}
