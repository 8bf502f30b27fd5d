// The registration's markers CSV reader (by path).
#include "fuzz_util.h"
#include "tofgate/registration/horn.h"
#include "tofgate/registration/nicp.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = tofgate::fuzz::scratchFile(tofgate::fuzz::text(data, size), "markers.csv");
  try {
    tofgate::readMarkersCsv(path);
  } catch (const tofgate::RegistrationError&) {
  }
  return 0;
}
