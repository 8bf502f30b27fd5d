// The tracker CSV (tracker.csv of a recording) reader.
#include "fuzz_util.h"
#include "tofgate/tracker/tracker_csv.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    tofgate::parseTrackerCsv(tofgate::fuzz::text(data, size), "fuzz.csv");
  } catch (const tofgate::TrackerFormatError&) {
  }
  return 0;
}
