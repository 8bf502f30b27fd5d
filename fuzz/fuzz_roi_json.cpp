// ROI sets and gating settings: our JSON parser, then the two readers on its result.
#include "fuzz_util.h"
#include "tofgate/gating/gate_json.h"
#include "tofgate/json.h"
#include "tofgate/signal/roi.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const tofgate::Json j = tofgate::Json::parse(tofgate::fuzz::text(data, size));
    (void)j.dump(2);
    try {
      tofgate::roisFromJson(j);
    } catch (const tofgate::JsonError&) {
    }
    try {
      tofgate::gateSettingsFromJson(j);
    } catch (const tofgate::JsonError&) {
    }
  } catch (const tofgate::JsonError&) {
  }
  return 0;
}
