// gate: replays the gate over a signals CSV (core/gating/gate_replay.h) and appends the
// phase_rad, gate and reason columns; the summary counts the open rows and the reasons.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "command.h"
#include "commands.h"
#include "signals_column.h"
#include "tofgate/gating/gate.h"
#include "tofgate/gating/gate_replay.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/signals_csv.h"

namespace tofgate::cli {

namespace {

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

int runGate(const Command& a) {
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
  cfg.hysteresis_mm = a.getDouble("hysteresis-mm");
  cfg.hysteresis_percent = a.getDouble("hysteresis-percent");
  cfg.hysteresis_rad = a.getDouble("hysteresis-rad");
  cfg.min_dwell_s = a.getDouble("min-dwell-s");
  cfg.max_hold_s = a.getDouble("max-hold-s");
  cfg.max_jump_mm = a.getDouble("max-jump-mm");
  if (a.has("no-settle")) cfg.require_settled = false;
  double horizon_s = GatingChannel::kDefaultPredictionHorizonS;
  if (a.has("predict-s")) {
    horizon_s = a.getDouble("predict-s");
    if (!(horizon_s > 0 && horizon_s <= 10)) throw UsageError("--predict-s must be in (0, 10] s");
    cfg.predict = true;
    cfg.predict_max_error_mm = a.getDouble("predict-max-error-mm");
    if (!(cfg.predict_max_error_mm > 0)) throw UsageError("--predict-max-error-mm must be > 0");
  }

  const SignalsTable tab = readSignalsCsv(a.positional()[0]);
  const int col = signalsColumn(tab, a.get("column"));
  std::string header;
  // Re-gating a gated file replaces its gate columns.
  std::string base = tab.columns[col];
  if (base.size() > 3 && base.compare(base.size() - 3, 3, "_mm") == 0) base.resize(base.size() - 3);
  const std::string pred_column = base + "_pred_mm";
  const auto rows = rowsWithout(tab, {"phase_rad", "gate", "reason", pred_column}, &header);
  const GateReplay g = replayGate(cfg, tab.t(), tab.values[col], horizon_s);
  std::ostringstream out;
  out << header << (cfg.predict ? "," + pred_column : "") << ",phase_rad,gate,reason\n";
  for (size_t i = 0; i < tab.rows(); ++i) {
    out << rows[i];
    if (cfg.predict) out << ',' << signalsCell(g.predicted_mm[i], 4);
    out << ',' << signalsCell(g.phase_rad[i], 4) << ',' << (g.decisions[i].open ? 1 : 0) << ','
        << toString(g.decisions[i].reason) << '\n';
  }
  writeTextOrThrow(a.get("out"), out.str());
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
  j.set("predict", cfg.predict);
  if (cfg.predict) {
    j.set("predict_s", horizon_s);
    j.set("predicted_column", pred_column);
    j.set("on_prediction_rows", g.on_prediction_rows);
  }
  Json rj = Json::object();
  for (auto& [k, n] : g.reasons) rj.set(k, n);
  j.set("reasons", rj);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addGate(Commands& cli) {
  const GateConfig d;
  auto num = [](double v) { return formatGeneral(v, 6); };
  cli.add("gate",
          "The gate over a signals CSV, as the engine gates live: adds phase_rad, gate (0/1) and reason columns",
          runGate)
      .positional("SIGNALS.csv", "a signals CSV (tofgate-cli signals; a gated file is re-gated)")
      .required("--column", "C", "the signal to gate on: abdomen or abdomen_mm")
      .required("--out", "GATED.csv", "the gated CSV")
      .option("--amplitude", "LOW:HIGH", "gate mode: the window in mm of the signal")
      .option("--amplitude-baseline", "LOW:HIGH", "gate mode: the window in mm above the end-exhale baseline")
      .option("--amplitude-percent", "LOW:HIGH", "gate mode: the window in % of the breathing range (0 = end-exhale)")
      .option("--phase", "FROM:TO", "gate mode: the window in rad of the breathing phase (0 = end-exhale)")
      .option("--breath-hold", "LEVEL:TOL", "gate mode: open while the signal is within TOL mm of LEVEL mm")
      .option("--hysteresis-mm", "H", "amplitude modes: the band that closes the gate, mm", num(d.hysteresis_mm))
      .option("--hysteresis-percent", "H", "amplitude-percent: the band, % of the range", num(d.hysteresis_percent))
      .option("--hysteresis-rad", "H", "phase mode: the band, rad", num(d.hysteresis_rad))
      .option("--min-dwell-s", "S", "closed at least this long before re-opening, s", num(d.min_dwell_s))
      .option("--max-hold-s", "S", "breath-hold: close when the hold has lasted this long, s", num(d.max_hold_s))
      .option("--max-jump-mm", "MM", "an outlier jump closes the gate: |dv| > MM + max speed x dt", num(d.max_jump_mm))
      .flag("--no-settle", "gate before the signal has settled (the engine waits for it)")
      .option("--predict-s", "H",
              "latency compensation: test the window on the signal predicted H s ahead (the system latency); adds "
              "<column>_pred_mm")
      .option("--predict-max-error-mm", "MM",
              "with --predict-s: above this recent RMS prediction error the measured signal decides "
              "(prediction-unreliable)",
              num(d.predict_max_error_mm));
}

}  // namespace tofgate::cli
