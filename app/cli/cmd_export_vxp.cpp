// export-vxp: one signal as a Varian RPM .vxp 1.6 file (core/signal/vxp_export.h, core/vxp.h).
#include <cstdio>
#include <ctime>
#include <vector>

#include "command.h"
#include "commands.h"
#include "signals_column.h"
#include "tofgate/json.h"
#include "tofgate/signal/vxp_export.h"
#include "tofgate/signals_csv.h"
#include "tofgate/vxp.h"

namespace tofgate::cli {

namespace {

int runExportVxp(const Command& a) {
  const SignalsTable tab = readSignalsCsv(a.positional()[0]);
  const int col = signalsColumn(tab, a.get("column"));
  const int gate_col = tab.column("gate");
  std::string date = a.get("date");
  if (date.empty()) {
    std::time_t now = std::time(nullptr);
    char buf[16];
    std::strftime(buf, sizeof buf, "%m-%d-%Y", std::localtime(&now));
    date = buf;
  }
  const VxpExport x = vxpFromSignal(
      tab.t(), tab.values[col], gate_col > 0 ? tab.values[gate_col] : std::vector<double>{}, a.get("patient-id"), date);
  writeVxp(a.get("out"), x.file);
  Json j = Json::object();
  j.set("command", "export-vxp");
  j.set("column", tab.columns[col]);
  j.set("out", a.get("out"));
  j.set("samples", static_cast<unsigned long>(x.file.samples.size()));
  j.set("end_exhale_marks", x.end_exhale_marks);
  j.set("end_inhale_marks", x.end_inhale_marks);
  j.set("gate_column", gate_col > 0);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addExportVxp(Commands& cli) {
  cli.add("export-vxp",
          "One signal as a Varian RPM .vxp 1.6 file (cm, end-exhale and end-inhale marks, the gate column when "
          "present)",
          runExportVxp)
      .positional("SIGNALS.csv", "a signals CSV (gated or not)")
      .required("--column", "C", "the signal: abdomen or abdomen_mm")
      .required("--out", "FILE.vxp", "the RPM file")
      .option("--patient-id", "ID", "the Patient_ID line", "tofgate")
      .option("--date", "MM-DD-YYYY", "the Date line (default: today)");
}

}  // namespace tofgate::cli
