// The motion predictor (core/signal/prediction.h) and the gate on the predicted signal on any
// table the signals CSV reader accepts: any numbers (NaN, infinities, 1e308), any time steps
// and gaps. Findings: a crash, a sanitizer report, an output of the wrong shape, a gate open on
// an invalid sample.
#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "fuzz_util.h"
#include "tofgate/gating/gate.h"
#include "tofgate/signal/prediction.h"
#include "tofgate/signals_csv.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = tofgate::fuzz::scratchFile(tofgate::fuzz::text(data, size), "prediction.csv");
  tofgate::SignalsTable tab;
  try {
    tab = tofgate::readSignalsCsv(path);
  } catch (const tofgate::SignalsCsvError&) {
    return 0;
  }
  // Bounded work per input (the 1 s limit): 3 columns, 3000 rows.
  const std::size_t rows = std::min<std::size_t>(tab.rows(), 3000);
  const int dims = static_cast<int>(std::min<std::size_t>(tab.columns.size() - 1, 3));
  if (dims < 1) return 0;
  std::vector<double> t(tab.t().begin(), tab.t().begin() + static_cast<long>(rows));
  std::vector<std::vector<double>> x(rows, std::vector<double>(static_cast<std::size_t>(dims)));
  for (std::size_t r = 0; r < rows; ++r)
    for (int c = 0; c < dims; ++c) x[r][static_cast<std::size_t>(c)] = tab.values[static_cast<std::size_t>(c + 1)][r];
  for (tofgate::PredictionMethod m :
       {tofgate::PredictionMethod::Ensemble, tofgate::PredictionMethod::Offline, tofgate::PredictionMethod::Auto}) {
    tofgate::PredictionParams p;
    p.method = m;
    p.horizon_s = 0.15;
    p.train_s = 5;
    const auto out = tofgate::predictSeries(t, x, dims, p);
    if (out.size() != rows) std::abort();
    for (const auto& o : out)
      if (o.size() != static_cast<std::size_t>(dims)) std::abort();
  }
  tofgate::GateConfig cfg = tofgate::GateConfig::window(tofgate::GateMode::Amplitude, -1e3, 1e3);
  cfg.predict = true;
  cfg.require_settled = false;
  tofgate::GatingChannel ch(cfg, tofgate::BreathingAnalyzerParams{}, 0.15);
  for (std::size_t r = 0; r < rows; ++r) {
    tofgate::GateInput in;
    in.t_s = t[r];
    in.value_mm = x[r][0];
    const tofgate::GateDecision d = ch.update(in);
    if (d.open && !std::isfinite(in.value_mm)) std::abort();  // never open on an invalid sample
  }
  return 0;
}
