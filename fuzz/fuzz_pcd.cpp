// PCD reader, all three encodings (ascii, binary, binary_compressed: the LZF decoder too).
#include "fuzz_util.h"
#include "tofgate/pcd_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    tofgate::Frame f = tofgate::parsePcd(tofgate::fuzz::text(data, size), "fuzz.pcd");
    // A frame that parsed is consistent: every point indexable, invalid ones NaN in all three.
    if (f.points.size() != static_cast<std::size_t>(f.width) * f.height) std::abort();
    if (!f.amplitude.empty() && f.amplitude.size() != f.points.size()) std::abort();
    for (const auto& p : f.points)
      if (!p.valid() && !(std::isnan(p.x) && std::isnan(p.y) && std::isnan(p.z))) std::abort();
  } catch (const tofgate::PcdError&) {
  }
  return 0;
}
