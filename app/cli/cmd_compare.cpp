// compare: lag, Pearson r and Bland-Altman of the signals against a reference trace
// (core/signal/trace_compare.h).
#include <cstdio>
#include <vector>

#include "command.h"
#include "commands.h"
#include "signals_column.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/signal/trace_compare.h"
#include "tofgate/signals_csv.h"
#include "tofgate/vxp.h"

namespace tofgate::cli {

namespace {

int runCompare(const Command& a) {
  const SignalsTable tab = readSignalsCsv(a.positional()[0]);
  const std::string ref_path = a.positional()[1];
  std::vector<double> rt, rv;
  std::string ref_kind;
  if (ref_path.size() > 4 && ref_path.compare(ref_path.size() - 4, 4, ".vxp") == 0) {
    vxpSeries(readVxp(ref_path), &rt, &rv);  // cm -> mm, s from its first row
    if (rt.size() < 2) throw std::runtime_error(ref_path + ": fewer than 2 valid rows");
    ref_kind = "vxp";
  } else {
    readTwoColumnCsv(ref_path, &rt, &rv);
    ref_kind = "csv";
  }
  CompareOptions opt;
  opt.max_lag_s = a.getDouble("max-lag-s");
  if (opt.max_lag_s < 0) throw UsageError("--max-lag-s must be >= 0");
  opt.estimate_lag = !a.has("no-lag");
  std::vector<int> cols;
  if (a.has("column")) {
    cols.push_back(signalsColumn(tab, a.get("column")));
  } else {
    for (size_t c = 1; c < tab.columns.size(); ++c) {
      const auto& n = tab.columns[c];
      if (n.size() > 3 && n.compare(n.size() - 3, 3, "_mm") == 0) cols.push_back(static_cast<int>(c));
    }
    if (cols.empty()) throw UsageError("the signals file has no *_mm column; give --column");
  }
  Json rois = Json::object();
  for (int c : cols) {
    const TraceComparison r = compareTraces(tab.t(), tab.values[c], rt, rv, opt);
    std::fprintf(stderr, "compare: %s: lag %.3f s, r %.4f over %zu pairs\n", tab.columns[c].c_str(), r.lag_s,
                 r.pearson_r, r.pairs);
    Json o = Json::object();
    o.set("lag_s", r.lag_s);
    o.set("pearson_r", r.pearson_r);
    o.set("peak_correlation", r.peak_correlation);
    o.set("pairs", static_cast<unsigned long>(r.pairs));
    Json ba = Json::object();
    ba.set("bias_mm", r.bias);
    ba.set("sd_mm", r.sd);
    ba.set("loa_low_mm", r.loa_low);
    ba.set("loa_high_mm", r.loa_high);
    o.set("bland_altman", ba);
    rois.set(tab.columns[c], o);
  }
  Json j = Json::object();
  j.set("command", "compare");
  j.set("signals", a.positional()[0]);
  j.set("reference", ref_path);
  j.set("reference_kind", ref_kind);
  j.set("lag_convention", "reference(t) = signal(t - lag_s)");
  j.set("rois", rois);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addCompare(Commands& cli) {
  const CompareOptions d;
  cli.add("compare",
          "The signals against a reference trace: lag (reference(t) = signal(t - lag_s)), Pearson r, Bland-Altman",
          runCompare)
      .positional("SIGNALS.csv", "a signals CSV")
      .positional("REFERENCE", "a Varian RPM .vxp, or a t,value CSV (s, mm)")
      .option("--column", "C", "one signal (default: every *_mm column)")
      .option("--max-lag-s", "S", "the lag search range, +-s", formatGeneral(d.max_lag_s, 6))
      .flag("--no-lag", "compare at lag 0");
}

}  // namespace tofgate::cli
