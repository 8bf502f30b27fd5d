// predict: each column's value H seconds ahead, online and causal (core/signal/prediction.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

#include "command.h"
#include "commands.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/signal/prediction.h"
#include "tofgate/signal/trace_compare.h"
#include "tofgate/signals_csv.h"

namespace tofgate::cli {

namespace {

std::vector<int> predictedColumns(const SignalsTable& tab, const Command& a) {
  std::vector<int> cols;
  if (a.has("columns")) {
    std::stringstream ss(a.get("columns"));
    std::string name;
    while (std::getline(ss, name, ',')) {
      const int c = tab.column(name);
      if (c <= 0) throw UsageError("--columns: no column '" + name + "' (other than t) in " + a.positional()[0]);
      cols.push_back(c);
    }
  } else {
    for (size_t c = 1; c < tab.columns.size(); ++c)
      if (tab.columns[c] != "reason" && tab.columns[c] != "gate") cols.push_back(static_cast<int>(c));
  }
  if (cols.empty()) throw UsageError("no numeric column to predict in " + a.positional()[0]);
  return cols;
}

int runPredict(const Command& a) {
  const SignalsTable tab = readSignalsCsv(a.positional()[0]);
  PredictionParams p;
  p.horizon_s = a.getDouble("horizon-s");
  p.train_s = a.getDouble("train-s");
  p.grid_s = a.getDouble("grid-s");
  if (!parsePredictionMethod(a.get("method"), &p.method))
    throw UsageError("--method must be one of hold, lms, rls, knn, ensemble, offline, auto");
  try {
    validate(p);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  const std::vector<int> cols = predictedColumns(tab, a);
  const bool independent = a.has("independent");
  const size_t n = tab.rows();
  // pred[k][row] for cols[k]
  std::vector<std::vector<double>> pred(cols.size(), std::vector<double>(n, NAN));
  std::vector<std::string> methods;
  const auto t_start = std::chrono::steady_clock::now();
  const int groups = independent ? static_cast<int>(cols.size()) : 1;
  for (int gi = 0; gi < groups; ++gi) {
    const std::vector<int> group = independent ? std::vector<int>{cols[gi]} : cols;
    std::vector<std::vector<double>> rows(n, std::vector<double>(group.size()));
    for (size_t r = 0; r < n; ++r)
      for (size_t k = 0; k < group.size(); ++k) rows[r][k] = tab.values[group[k]][r];
    PredictionMethod chosen;
    const auto out = predictSeries(tab.t(), rows, static_cast<int>(group.size()), p, &chosen);
    for (size_t r = 0; r < n; ++r)
      for (size_t k = 0; k < group.size(); ++k) pred[independent ? gi : k][r] = out[r][k];
    methods.push_back(toString(chosen));
  }
  const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

  // The file: the input's header and times, each predicted column's prediction for t + H.
  std::string text = tab.header_line + "\n";
  for (size_t r = 0; r < n; ++r) {
    const std::string& raw = tab.raw_rows[r];
    text += raw.substr(0, raw.find(','));
    for (size_t c = 1; c < tab.columns.size(); ++c) {
      text += ',';
      const auto it = std::find(cols.begin(), cols.end(), static_cast<int>(c));
      if (it != cols.end()) text += signalsCell(pred[static_cast<size_t>(it - cols.begin())][r], 4);
    }
    text += '\n';
  }
  writeTextOrThrow(a.get("out"), text);

  // What can be checked inside the file: predictions whose target time lies within it.
  Json per = Json::object();
  double sse_all = 0, max_all = 0, sse_hold_all = 0;
  unsigned long n_all = 0;
  for (size_t k = 0; k < cols.size(); ++k) {
    const std::vector<double>& v = tab.values[cols[k]];
    double sse = 0, mx = 0, sse_hold = 0;
    unsigned long cnt = 0, made = 0;
    for (size_t r = 0; r < n; ++r) {
      if (!std::isfinite(pred[k][r])) continue;
      ++made;
      const double truth = interpolateAt(tab.t(), v, tab.t()[r] + p.horizon_s);
      if (!std::isfinite(truth)) continue;
      const double e = pred[k][r] - truth;
      sse += e * e;
      sse_hold += (v[r] - truth) * (v[r] - truth);  // the same rows without prediction
      mx = std::max(mx, std::fabs(e));
      ++cnt;
    }
    Json o = Json::object();
    o.set("predictions", made);
    o.set("checked", cnt);
    o.set("rms_error", cnt ? std::sqrt(sse / cnt) : NAN);
    o.set("max_error", cnt ? mx : NAN);
    o.set("hold_rms_error", cnt ? std::sqrt(sse_hold / cnt) : NAN);
    per.set(tab.columns[cols[k]], o);
    sse_all += sse;
    sse_hold_all += sse_hold;
    max_all = std::max(max_all, mx);
    n_all += cnt;
  }
  Json j = Json::object();
  j.set("command", "predict");
  j.set("input", a.positional()[0]);
  j.set("out", a.get("out"));
  j.set("horizon_s", p.horizon_s);
  j.set("train_s", p.train_s);
  j.set("grid_s", p.grid_s);
  j.set("method_requested", toString(p.method));
  Json ms = Json::array();
  for (const auto& m : methods) ms.push(m);
  j.set("method", independent ? ms : Json(methods.front().c_str()));
  j.set("joint", !independent);
  j.set("rows", static_cast<unsigned long>(n));
  j.set("error_units", "the columns' own (mm for *_mm)");
  j.set("rms_error", n_all ? std::sqrt(sse_all / n_all) : NAN);
  j.set("max_error", n_all ? max_all : NAN);
  j.set("hold_rms_error", n_all ? std::sqrt(sse_hold_all / n_all) : NAN);  // the last value held, same rows
  j.set("columns", per);
  j.set("time_per_row_ms", n ? 1e3 * elapsed_s / n : NAN);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addPredict(Commands& cli) {
  const PredictionParams d;
  cli.add("predict",
          "Each column's value H s ahead, online and causal: OUT's row at t holds the prediction for t + H made from "
          "the rows up to t",
          runPredict)
      .positional("IN.csv", "a CSV with a first column t (s) and numeric columns (a signals CSV, a trace)")
      .required("--horizon-s", "H", "how far ahead, s (0 < H <= 10)")
      .required("--out", "OUT.csv", "the predictions: the same header and times, empty while not trained")
      .option("--method", "M", "hold, lms, rls, knn, ensemble, offline or auto (the best on the training part)",
              toString(d.method))
      .option("--train-s", "S", "the training part from the first row, s (auto's choice, offline's fit)",
              formatGeneral(d.train_s, 6))
      .option("--grid-s", "S", "the predictor's internal sample period, s", formatGeneral(d.grid_s, 6))
      .option("--columns", "A,B", "the columns to predict (default: every one but gate and reason)")
      .flag("--independent", "predict each column alone (default: all columns jointly, one predictor)");
}

}  // namespace tofgate::cli
