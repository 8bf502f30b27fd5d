// Gating and breathing-analysis commands on a signals CSV (DESIGN.md contract):
//   gate        adds phase_rad, gate, reason columns (core/gating/gate.h)
//   bin         4D-CT retrospective phase / amplitude bins (core/signal/binning.h)
//   export-vxp  Varian RPM .vxp 1.6 from one column (core/vxp.h)
//   compare     lag, Pearson r and Bland-Altman against a reference (core/signal/trace_compare.h)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <sstream>

#include "cli_args.h"
#include "commands.h"
#include "tofgate/fs_util.h"
#include "tofgate/gating/gate.h"
#include "tofgate/gating/gate_replay.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/signal/binning.h"
#include "tofgate/signal/trace_compare.h"
#include "tofgate/signal/vxp_export.h"
#include "tofgate/signals_csv.h"
#include "tofgate/stats.h"
#include "tofgate/vxp.h"

namespace tofgate::cli {

namespace {

/// "abdomen" or "abdomen_mm" -> the column index; usage error naming the columns otherwise.
int resolveColumn(const SignalsTable& tab, const std::string& name) {
  int c = tab.column(name);
  if (c < 0) c = tab.column(name + "_mm");
  if (c <= 0) {
    std::string have;
    for (size_t i = 1; i < tab.columns.size(); ++i) have += (i > 1 ? ", " : "") + tab.columns[i];
    throw UsageError("no column '" + name + "' (the file has: " + have + ")");
  }
  return c;
}

void parseRange(const std::string& opt, const std::string& s, double* a, double* b) {
  const auto colon = s.find(':');
  if (colon != std::string::npos) {
    const std::string_view all(s);
    if (parseNumber(all.substr(0, colon), a) && parseNumber(all.substr(colon + 1), b) && std::isfinite(*a) &&
        std::isfinite(*b))
      return;
  }
  throw UsageError("--" + opt + " needs LOW:HIGH (two numbers), got '" + s + "'");
}

/// The table's header and rows without the given columns (e.g. a previous gate's output).
std::vector<std::string> rowsWithout(const SignalsTable& tab, const std::vector<std::string>& names,
                                     std::string* header) {
  std::vector<bool> drop(tab.columns.size(), false);
  for (size_t c = 0; c < tab.columns.size(); ++c)
    drop[c] = std::find(names.begin(), names.end(), tab.columns[c]) != names.end();
  auto cut = [&drop](const std::string& line) {
    std::string out;
    size_t col = 0, start = 0;
    for (size_t i = 0; i <= line.size(); ++i) {
      if (i < line.size() && line[i] != ',') continue;
      if (col >= drop.size() || !drop[col]) {
        if (col > 0) out += ',';
        out += line.substr(start, i - start);
      }
      ++col;
      start = i + 1;
    }
    return out;
  };
  *header = cut(tab.header_line);
  std::vector<std::string> rows;
  rows.reserve(tab.rows());
  for (auto& r : tab.raw_rows) rows.push_back(cut(r));
  return rows;
}

// A CSV cell: the number with `decimals` places, empty when missing (never the locale).
std::string cell(double v, int decimals) { return std::isfinite(v) ? formatFixed(v, decimals) : ""; }

}  // namespace

int cmdGate(int argc, char** argv) {
  Args a(argc, argv, 2,
         {"column", "amplitude", "amplitude-baseline", "amplitude-percent", "phase", "breath-hold", "out",
          "hysteresis-mm", "hysteresis-percent", "hysteresis-rad", "min-dwell-s", "max-hold-s", "max-jump-mm"},
         {"no-settle"});
  if (a.positional().size() != 1) throw UsageError("gate needs exactly one SIGNALS.csv");
  if (!a.has("out")) throw UsageError("gate needs --out GATED.csv");
  if (!a.has("column")) throw UsageError("gate needs --column C");
  GateConfig cfg;
  int modes = 0;
  for (auto [opt, mode] : {std::pair<const char*, GateMode>{"amplitude", GateMode::Amplitude},
                           {"amplitude-percent", GateMode::AmplitudePercent},
                           {"amplitude-baseline", GateMode::AmplitudeBaseline},
                           {"phase", GateMode::Phase},
                           {"breath-hold", GateMode::BreathHold}})
    if (a.has(opt)) {
      ++modes;
      cfg.mode = mode;
      parseRange(opt, a.get(opt), &cfg.low, &cfg.high);
    }
  if (modes != 1)
    throw UsageError(
        "gate needs exactly one of --amplitude LOW:HIGH, --amplitude-baseline LOW:HIGH, --amplitude-percent LOW:HIGH, "
        "--phase FROM:TO (rad), --breath-hold LEVEL:TOL");
  if (cfg.mode == GateMode::BreathHold && cfg.high <= 0) throw UsageError("--breath-hold tolerance must be > 0");
  cfg.hysteresis_mm = a.getDouble("hysteresis-mm", cfg.hysteresis_mm);
  cfg.hysteresis_percent = a.getDouble("hysteresis-percent", cfg.hysteresis_percent);
  cfg.hysteresis_rad = a.getDouble("hysteresis-rad", cfg.hysteresis_rad);
  cfg.min_dwell_s = a.getDouble("min-dwell-s", cfg.min_dwell_s);
  cfg.max_hold_s = a.getDouble("max-hold-s", cfg.max_hold_s);
  cfg.max_jump_mm = a.getDouble("max-jump-mm", cfg.max_jump_mm);
  if (a.has("no-settle")) cfg.require_settled = false;

  const SignalsTable tab = readSignalsCsv(a.positional()[0]);
  const int col = resolveColumn(tab, a.get("column"));
  std::string header;
  // Re-gating a gated file replaces its gate columns.
  const auto rows = rowsWithout(tab, {"phase_rad", "gate", "reason"}, &header);
  const GateReplay g = replayGate(cfg, tab.t(), tab.values[col]);
  std::ostringstream out;
  out << header << ",phase_rad,gate,reason\n";
  for (size_t i = 0; i < tab.rows(); ++i)
    out << rows[i] << ',' << cell(g.phase_rad[i], 4) << ',' << (g.decisions[i].open ? 1 : 0) << ','
        << toString(g.decisions[i].reason) << '\n';
  std::string err;
  if (!writeFileAtomic(a.get("out"), out.str(), &err)) throw std::runtime_error(a.get("out") + ": " + err);
  Json j = Json::object();
  j.set("command", "gate");
  j.set("signals", a.positional()[0]);
  j.set("column", tab.columns[col]);
  j.set("mode", toString(cfg.mode));
  j.set("low", cfg.low);
  j.set("high", cfg.high);
  j.set("out", a.get("out"));
  j.set("rows", static_cast<unsigned long>(tab.rows()));
  j.set("open_rows", g.open_rows);
  j.set("duty_cycle", g.duty_cycle);
  j.set("transitions", g.transitions);
  j.set("first_open_s", g.first_open_s);
  Json rj = Json::object();
  for (auto& [k, n] : g.reasons) rj.set(k, n);
  j.set("reasons", rj);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

int cmdBin(int argc, char** argv) {
  Args a(argc, argv, 2, {"column", "bins", "out"}, {});
  if (a.positional().size() != 1) throw UsageError("bin needs exactly one SIGNALS.csv");
  if (!a.has("out") || !a.has("column")) throw UsageError("bin needs --column C and --out BINNED.csv");
  const long long bins = a.getInt("bins", 10);
  if (bins < 1 || bins > 100) throw UsageError("--bins must be 1..100");
  const SignalsTable tab = readSignalsCsv(a.positional()[0]);
  const int col = resolveColumn(tab, a.get("column"));
  const BinnedTrace b = binTrace(tab.t(), tab.values[col], static_cast<int>(bins));
  std::ostringstream out;
  out << tab.header_line << ",phase_rad,phase_bin,amplitude_bin,inhale\n";
  std::vector<unsigned long> per_bin(bins, 0);
  unsigned long unbinned = 0;
  for (size_t i = 0; i < tab.rows(); ++i) {
    out << tab.raw_rows[i] << ',' << cell(b.phase_rad[i], 4) << ',' << b.phase_bin[i] << ',' << b.amplitude_bin[i]
        << ',' << b.inhale[i] << '\n';
    if (b.phase_bin[i] >= 0) ++per_bin[b.phase_bin[i]];
    else ++unbinned;
  }
  std::string err;
  if (!writeFileAtomic(a.get("out"), out.str(), &err)) throw std::runtime_error(a.get("out") + ": " + err);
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

int cmdExportVxp(int argc, char** argv) {
  Args a(argc, argv, 2, {"column", "out", "patient-id", "date"}, {});
  if (a.positional().size() != 1) throw UsageError("export-vxp needs exactly one SIGNALS.csv");
  if (!a.has("out") || !a.has("column")) throw UsageError("export-vxp needs --column C and --out FILE.vxp");
  const SignalsTable tab = readSignalsCsv(a.positional()[0]);
  const int col = resolveColumn(tab, a.get("column"));
  const int gate_col = tab.column("gate");
  std::string date = a.get("date");
  if (date.empty()) {
    std::time_t now = std::time(nullptr);
    char buf[16];
    std::strftime(buf, sizeof buf, "%m-%d-%Y", std::localtime(&now));
    date = buf;
  }
  const VxpExport x =
      vxpFromSignal(tab.t(), tab.values[col], gate_col > 0 ? tab.values[gate_col] : std::vector<double>{},
                    a.get("patient-id", "tofgate"), date);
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

int cmdCompare(int argc, char** argv) {
  Args a(argc, argv, 2, {"column", "max-lag-s"}, {"no-lag"});
  if (a.positional().size() != 2) throw UsageError("compare needs SIGNALS.csv and REFERENCE (.vxp or t,value CSV)");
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
  opt.max_lag_s = a.getDouble("max-lag-s", opt.max_lag_s);
  if (opt.max_lag_s < 0) throw UsageError("--max-lag-s must be >= 0");
  opt.estimate_lag = !a.has("no-lag");
  std::vector<int> cols;
  if (a.has("column")) {
    cols.push_back(resolveColumn(tab, a.get("column")));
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

}  // namespace tofgate::cli
