// The signals CSV contract reader and the two-column reference CSV reader (both by path).
#include "fuzz_util.h"
#include "tofgate/respiratory_trace.h"
#include "tofgate/signals_csv.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = tofgate::fuzz::scratchFile(tofgate::fuzz::text(data, size), "signals.csv");
  try {
    tofgate::SignalsTable t = tofgate::readSignalsCsv(path);
    for (std::size_t c = 0; c < t.values.size(); ++c)
      if (t.values[c].size() != t.rows()) std::abort();  // every column as long as the table
  } catch (const tofgate::SignalsCsvError&) {
  }
  try {
    std::vector<double> t, v;
    tofgate::readTwoColumnCsv(path, &t, &v);
    if (t.size() != v.size()) std::abort();
  } catch (const tofgate::SignalsCsvError&) {
  } catch (const tofgate::TraceError&) {
  }
  return 0;
}
