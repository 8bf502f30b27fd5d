// tofgate-cli predict end to end: the file contract (same header and times, a prediction for
// t + H in the row of t, empty while not trained), causality through the file, the summary's
// errors against the last value held, and bad input.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli_test_util.h"
#include "test_util.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/respiratory_trace.h"
#include "tofgate/signals_csv.h"

namespace tofgate {
namespace {

using namespace clitest;

/// One ExtMarker sequence as a CSV: t (10 Hz by index), 9 marker columns and a 0/1 gate column;
/// the first `rows` rows (all when 0). Empty when the data is not there.
std::string writeSequenceCsv(const std::string& path, int seq, size_t rows = 0) {
  std::vector<std::vector<std::vector<double>>> seqs;
  try {
    seqs = extmarkerProtocolSequences(test::dataDir() + "/extmarker");
  } catch (const TraceError&) {
    return "";
  }
  const auto& x = seqs[static_cast<size_t>(seq)];
  std::string text = "t";
  for (int m = 1; m <= 3; ++m)
    for (const char* a : {"x", "y", "z"}) text += ",m" + std::to_string(m) + "_" + a + "_mm";
  text += ",gate\n";
  const size_t n = rows ? std::min(rows, x.size()) : x.size();
  for (size_t i = 0; i < n; ++i) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6f", 0.1 * static_cast<double>(i));
    text += buf;
    for (double v : x[i]) text += "," + signalsCell(v, 4);
    text += i % 2 ? ",1\n" : ",0\n";
  }
  std::string err;
  if (!writeFileAtomic(path, text, &err)) return "";
  return path;
}

TEST(Cli, PredictWritesTheInputsLayoutWithPredictionsAhead) {
  const std::string dir = test::freshDir("predict");
  const std::string in = writeSequenceCsv(dir + "/in.csv", 6);  // 72 s
  if (in.empty()) GTEST_SKIP() << "ExtMarker data not found";
  const Result r = cli("predict " + in + " --horizon-s 0.5 --out " + dir + "/out.csv");
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = r.last();
  EXPECT_EQ(j.at("command").string(), "predict");
  EXPECT_EQ(j.at("method_requested").string(), "auto");
  const std::string chosen = j.at("method").string();
  EXPECT_TRUE(chosen == "lms" || chosen == "rls" || chosen == "knn" || chosen == "ensemble") << chosen;
  EXPECT_EQ(j.at("horizon_s").number(), 0.5);

  const auto input = readCsv(in), out = readCsv(dir + "/out.csv");
  ASSERT_EQ(out.size(), input.size());
  EXPECT_EQ(out[0], input[0]) << "the same header";
  size_t empty_rows = 0, predicted_rows = 0;
  double sse = 0, sse_hold = 0;
  size_t checked = 0;
  for (size_t i = 1; i < out.size(); ++i) {
    ASSERT_EQ(out[i].size(), input[i].size()) << "row " << i;
    EXPECT_EQ(out[i][0], input[i][0]) << "the same t, as written";
    EXPECT_EQ(out[i].back(), "") << "the gate column is not predicted";
    const double t = std::stod(out[i][0]);
    if (out[i][1].empty()) {
      ++empty_rows;
      EXPECT_LT(t, 60.0 - 0.5 + 1e-6) << "auto predicts from train_s - horizon on";
      continue;
    }
    ++predicted_rows;
    const size_t target = i + 5;  // 0.5 s at 10 Hz
    if (target >= input.size()) continue;
    for (size_t c = 1; c <= 9; ++c) {
      const double truth = std::stod(input[target][c]);
      sse += std::pow(std::stod(out[i][c]) - truth, 2);
      sse_hold += std::pow(std::stod(input[i][c]) - truth, 2);
      ++checked;
    }
  }
  EXPECT_GT(empty_rows, 500u);
  EXPECT_GT(predicted_rows, 100u);
  ASSERT_GT(checked, 0u);
  const double rms = std::sqrt(sse / checked), rms_hold = std::sqrt(sse_hold / checked);
  EXPECT_LT(rms, 0.8 * rms_hold);
  EXPECT_NEAR(j.at("rms_error").number(), rms, 0.02 * rms) << "the summary checks what the file holds";
  EXPECT_GE(j.at("max_error").number(), rms);
  EXPECT_NEAR(j.at("hold_rms_error").number(), rms_hold, 0.02 * rms_hold);
  EXPECT_EQ(j.at("columns").at("m1_x_mm").at("checked").number() + 5,
            j.at("columns").at("m1_x_mm").at("predictions").number());

  // Causal through the file: the same input cut at 70 s gives the same text in every row.
  const std::string cut = writeSequenceCsv(dir + "/cut.csv", 6, 700);
  ASSERT_EQ(cli("predict " + cut + " --horizon-s 0.5 --out " + dir + "/cut_out.csv").code, 0);
  const auto cut_out = readCsv(dir + "/cut_out.csv");
  ASSERT_EQ(cut_out.size(), 701u);
  for (size_t i = 0; i < cut_out.size(); ++i) ASSERT_EQ(cut_out[i], out[i]) << "row " << i;
}

TEST(Cli, PredictEachColumnAloneWithAFixedMethod) {
  const std::string dir = test::freshDir("predict1");
  const std::string in = writeSequenceCsv(dir + "/in.csv", 6);
  if (in.empty()) GTEST_SKIP() << "ExtMarker data not found";
  const Result r =
      cli("predict " + in + " --horizon-s 0.2 --method rls --independent --columns m1_z_mm,m2_z_mm --out " + dir +
          "/out.csv");
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = r.last();
  ASSERT_EQ(j.at("method").items().size(), 2u);
  EXPECT_EQ(j.at("method").items()[0].string(), "rls");
  EXPECT_FALSE(j.at("joint").boolean());
  const auto out = readCsv(dir + "/out.csv");
  // rls predicts once its regressor has history (4 s) and some updates, long before 60 s.
  EXPECT_FALSE(out[120][3].empty());
  EXPECT_TRUE(out[120][1].empty()) << "columns not asked for stay empty";
}

TEST(Cli, PredictRejectsBadInput) {
  const std::string dir = test::freshDir("predictbad");
  std::string err;
  ASSERT_TRUE(writeFileAtomic(dir + "/ok.csv", "t,a_mm\n0,1\n0.1,2\n0.2,3\n", &err));
  ASSERT_TRUE(writeFileAtomic(dir + "/text.csv", "t,a_mm\n0,1\n0.1,abc\n", &err));
  ASSERT_TRUE(writeFileAtomic(dir + "/nott.csv", "x,a_mm\n0,1\n", &err));
  ASSERT_TRUE(writeFileAtomic(dir + "/gateonly.csv", "t,gate\n0,1\n0.1,0\n", &err));
  const std::string ok = dir + "/ok.csv", o = " --out " + dir + "/o.csv";
  const ErrorCase cases[] = {
      {"predict " + ok + o, 2, "--horizon-s"},
      {"predict " + ok + " --horizon-s 0" + o, 2, "horizon_s"},
      {"predict " + ok + " --horizon-s 11" + o, 2, "horizon_s"},
      {"predict " + ok + " --horizon-s 0.1 --method rnn" + o, 2, "--method"},
      {"predict " + ok + " --horizon-s 0.1 --columns b_mm" + o, 2, "b_mm"},
      {"predict " + ok + " --horizon-s 0.1 --grid-s 0" + o, 2, "grid_s"},
      {"predict " + dir + "/text.csv --horizon-s 0.1" + o, 1, "text.csv:3"},
      {"predict " + dir + "/nott.csv --horizon-s 0.1" + o, 1, "first column"},
      {"predict " + dir + "/gateonly.csv --horizon-s 0.1" + o, 2, "no numeric column"},
      {"predict " + dir + "/missing.csv --horizon-s 0.1" + o, 1, "missing.csv"},
  };
  expectErrors(cases);
  EXPECT_FALSE(std::ifstream(dir + "/o.csv").good());  // nothing half-written
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

using namespace clitest;

/// A regular breathing signal (4 s, 10 mm, end-exhale dwell) at 25 Hz: a signals CSV.
std::string writeBreathing(const std::string& path, double seconds) {
  std::string text = "t,thorax_mm,abdomen_mm\n";
  for (int i = 0; i < static_cast<int>(seconds * 25); ++i) {
    const double t = i / 25.0;
    const double s = std::pow(std::sin(M_PI * t / 4.0), 2);
    char buf[96];
    std::snprintf(buf, sizeof buf, "%.6f,%.4f,%.4f\n", t, 150 + 3 * s * s, 170 + 10 * s * s);
    text += buf;
  }
  std::string err;
  return writeFileAtomic(path, text, &err) ? path : "";
}

TEST(Cli, GateOnThePredictedSignalAddsItsColumn) {
  const std::string dir = test::freshDir("gatepredict");
  const std::string sig = writeBreathing(dir + "/s.csv", 60);
  ASSERT_FALSE(sig.empty());
  const Result r =
      cli("gate " + sig + " --column abdomen --amplitude 160:172 --predict-s 0.15 --out " + dir + "/g.csv");
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = r.last();
  EXPECT_TRUE(j.at("predict").boolean());
  EXPECT_EQ(j.at("predicted_column").string(), "abdomen_pred_mm");
  EXPECT_GT(j.at("on_prediction_rows").number(), 1000);
  const auto rows = readCsv(dir + "/g.csv");
  ASSERT_EQ(rows[0], (std::vector<std::string>{"t", "thorax_mm", "abdomen_mm", "abdomen_pred_mm", "phase_rad", "gate",
                                               "reason"}));
  // Late in the file the prediction for t + 0.15 s is close to the value 0.15 s later, and
  // closer than the value now.
  double sse = 0, sse_hold = 0;
  int n = 0;
  for (size_t i = 1000; i + 4 < rows.size(); ++i) {
    ASSERT_FALSE(rows[i][3].empty()) << "row " << i;
    const double later = std::stod(rows[i + 4][2]) * 0.25 + std::stod(rows[i + 3][2]) * 0.75;  // t + 0.15 s
    sse += std::pow(std::stod(rows[i][3]) - later, 2);
    sse_hold += std::pow(std::stod(rows[i][2]) - later, 2);
    ++n;
  }
  EXPECT_LT(std::sqrt(sse / n), 0.3 * std::sqrt(sse_hold / n));
  // Re-gating the gated file replaces the columns, the prediction's too.
  const Result again =
      cli("gate " + dir + "/g.csv --column abdomen --amplitude 160:172 --predict-s 0.15 --out " + dir + "/g2.csv");
  ASSERT_EQ(again.code, 0) << again.err;
  EXPECT_EQ(readCsv(dir + "/g2.csv")[0], rows[0]);
  // Without --predict-s the file is as before.
  ASSERT_EQ(cli("gate " + sig + " --column abdomen --amplitude 160:172 --out " + dir + "/g3.csv").code, 0);
  EXPECT_EQ(readCsv(dir + "/g3.csv")[0],
            (std::vector<std::string>{"t", "thorax_mm", "abdomen_mm", "phase_rad", "gate", "reason"}));
  const ErrorCase cases[] = {
      {"gate " + sig + " --column abdomen --amplitude 160:172 --predict-s 0 --out " + dir + "/o.csv", 2, "--predict-s"},
      {"gate " + sig + " --column abdomen --amplitude 160:172 --predict-s 0.1 --predict-max-error-mm 0 --out " + dir +
           "/o.csv",
       2, "--predict-max-error-mm"},
  };
  expectErrors(cases);
}

TEST(Cli, MonitorGatesOnThePredictedSignal) {
  const std::string dir = test::freshDir("monitorpredict");
  {
    std::ofstream g(dir + "/gate.json");
    g << R"({"abdomen": {"mode": "amplitude-percent", "low": 0, "high": 30, "predict": true,
            "predict_max_error_mm": 5}})";
  }
  const Result m = cli("monitor sim --seconds 20 --beam-latency-ms 150 --gate " + dir + "/gate.json");
  ASSERT_EQ(m.code, 0) << m.err;
  std::istringstream is(m.out);
  std::string line;
  std::getline(is, line);
  EXPECT_EQ(line, "# t_s,roi,value_mm,phase_rad,gate,reason,pred_mm");
  size_t lines = 0, predicted = 0;
  while (std::getline(is, line)) {
    if (line.empty() || line[0] == '{') continue;
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
    if (!line.empty() && line.back() == ',') f.push_back("");
    ASSERT_EQ(f.size(), 7u) << line;
    ++lines;
    predicted += !f[6].empty();
  }
  EXPECT_GT(lines, 200u);
  EXPECT_GT(predicted, lines / 2) << "the abdomen's prediction is in the stream once it has history";
  const Json j = m.last();
  EXPECT_TRUE(j.at("prediction").boolean());
  EXPECT_EQ(j.at("beam_latency_ms").number(), 150);
  // 150 ms + the measured frame-to-gate latency, to 10 ms.
  EXPECT_GE(j.at("prediction_horizon_ms").number(), 149.0);
  EXPECT_LE(j.at("prediction_horizon_ms").number(), 250.0);
  EXPECT_EQ(cli("monitor sim --seconds 1 --beam-latency-ms -5").code, 2);
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

using namespace clitest;

// signals --predict-s: a <roi>_pred_mm column per ROI, by the predictor a gate on the
// predicted signal uses - the same values `gate --predict-s` gives for the column.
TEST(Cli, SignalsAddTheGatesPredictionPerRoi) {
  const std::string dir = test::freshDir("signalspredict");
  ASSERT_EQ(cli("simulate " + dir + "/rec --seconds 20 --seed 4").code, 0);
  const Result s = cli("signals " + dir + "/rec --predict-s 0.15 --out " + dir + "/s.csv");
  ASSERT_EQ(s.code, 0) << s.err;
  const SignalsTable tab = readSignalsCsv(dir + "/s.csv");
  const int ab = tab.column("abdomen_mm"), abp = tab.column("abdomen_pred_mm"), thp = tab.column("thorax_pred_mm");
  ASSERT_GT(ab, 0);
  ASSERT_GT(abp, ab);
  ASSERT_GT(thp, 0);
  size_t predicted = 0;
  double sse = 0, sse_hold = 0;
  for (size_t i = 0; i + 4 < tab.rows(); ++i) {  // 25 fps: t + 0.15 s between rows i+3 and i+4
    if (!std::isfinite(tab.values[abp][i])) continue;
    ++predicted;
    const double later = 0.25 * tab.values[ab][i + 3] + 0.75 * tab.values[ab][i + 4];
    if (!std::isfinite(later)) continue;
    sse += std::pow(tab.values[abp][i] - later, 2);
    sse_hold += std::pow(tab.values[ab][i] - later, 2);
  }
  EXPECT_GT(predicted, tab.rows() / 2);
  EXPECT_LT(sse, 0.5 * sse_hold) << "the prediction is nearer the value 0.15 s later than the value now";
  // The gate's own prediction of the same column agrees (the CSV's 4 decimals apart).
  const Result g =
      cli("gate " + dir + "/s.csv --column abdomen --amplitude-percent 0:30 --predict-s 0.15 --out " + dir + "/g.csv");
  ASSERT_EQ(g.code, 0) << g.err;
  const SignalsTable gt = readSignalsCsv(dir + "/g.csv");
  const int gp = gt.column("abdomen_pred_mm");
  ASSERT_GT(gp, 0);
  size_t compared = 0;
  for (size_t i = 0; i < tab.rows(); ++i) {
    if (!std::isfinite(tab.values[abp][i]) || !std::isfinite(gt.values[gp][i])) continue;
    EXPECT_NEAR(gt.values[gp][i], tab.values[abp][i], 0.01) << "row " << i;
    ++compared;
  }
  EXPECT_GT(compared, predicted / 2);
  EXPECT_EQ(cli("signals " + dir + "/rec --predict-s 0 --out " + dir + "/x.csv").code, 2);
}

}  // namespace
}  // namespace tofgate
