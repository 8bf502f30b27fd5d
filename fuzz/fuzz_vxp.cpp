// Varian RPM .vxp export reader.
#include "fuzz_util.h"
#include "tofgate/vxp.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    tofgate::parseVxp(tofgate::fuzz::text(data, size), "fuzz.vxp");
  } catch (const tofgate::VxpError&) {
  }
  return 0;
}
