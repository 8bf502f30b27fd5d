// bin: 4D-CT retrospective phase and amplitude bins of one signal (core/signal/binning.h).
#include <cstdio>
#include <sstream>
#include <vector>

#include "command.h"
#include "commands.h"
#include "signals_column.h"
#include "tofgate/json.h"
#include "tofgate/signal/binning.h"
#include "tofgate/signals_csv.h"

namespace tofgate::cli {

namespace {

int runBin(const Command& a) {
  const long long bins = a.getInt("bins");
  if (bins < 1 || bins > 100) throw UsageError("--bins must be 1..100");
  const SignalsTable tab = readSignalsCsv(a.positional()[0]);
  const int col = signalsColumn(tab, a.get("column"));
  const BinnedTrace b = binTrace(tab.t(), tab.values[col], static_cast<int>(bins));
  std::ostringstream out;
  out << tab.header_line << ",phase_rad,phase_bin,amplitude_bin,inhale\n";
  std::vector<unsigned long> per_bin(bins, 0);
  unsigned long unbinned = 0;
  for (size_t i = 0; i < tab.rows(); ++i) {
    out << tab.raw_rows[i] << ',' << signalsCell(b.phase_rad[i], 4) << ',' << b.phase_bin[i] << ','
        << b.amplitude_bin[i] << ',' << b.inhale[i] << '\n';
    if (b.phase_bin[i] >= 0) ++per_bin[b.phase_bin[i]];
    else ++unbinned;
  }
  writeTextOrThrow(a.get("out"), out.str());
  Json j = Json::object();
  j.set("command", "bin");
  j.set("column", tab.columns[col]);
  j.set("bins", bins);
  j.set("rows", static_cast<unsigned long>(tab.rows()));
  j.set("unbinned_rows", unbinned);
  j.set("end_exhales", static_cast<unsigned long>(b.end_exhale_t_s.size()));
  j.set("end_inhales", static_cast<unsigned long>(b.end_inhale_t_s.size()));
  Json pb = Json::array();
  for (auto n : per_bin) pb.push(n);
  j.set("rows_per_phase_bin", pb);
  j.set("out", a.get("out"));
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addBin(Commands& cli) {
  cli.add("bin",
          "4D-CT retrospective binning of one signal: adds phase_rad, phase_bin, amplitude_bin and inhale columns",
          runBin)
      .positional("SIGNALS.csv", "a signals CSV")
      .required("--column", "C", "the signal to bin: abdomen or abdomen_mm")
      .required("--out", "BINNED.csv", "the binned CSV")
      .option("--bins", "N", "bins per cycle (1..100)", "10");
}

}  // namespace tofgate::cli
