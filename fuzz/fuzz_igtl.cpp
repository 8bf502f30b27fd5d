// The OpenIGTLink stream decoder: the input fed in chunks (the first byte picks the chunk
// size, as a socket would split it); after a break, reset() and the rest again.
#include "fuzz_util.h"
#include "tofgate/devices/openigtlink.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 97;
  tofgate::IgtlDecoder d(1 << 16);
  std::vector<tofgate::IgtlDecoder::Pose> poses;
  for (std::size_t at = 1; at < size; at += chunk) {
    if (!d.feed(data + at, std::min(chunk, size - at), &poses)) {
      if (d.problem().empty()) std::abort();  // broken says why
      d.reset();
    }
  }
  for (const auto& p : poses)
    if (!std::isfinite(p.t_s)) std::abort();
  return 0;
}
