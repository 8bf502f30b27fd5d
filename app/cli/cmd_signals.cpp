// tofgate-cli signals RECORDING --out SIGNALS.csv: the offline analysis (analyseRecording, shared
// with the workstation), the CSV written atomically, a JSON summary on stdout.
#include <cmath>
#include <cstdio>

#include "command.h"
#include "commands.h"
#include "monitor_options.h"
#include "tofgate/engine/recording_analysis.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"

namespace tofgate::cli {

namespace {

int runSignals(const Command& a) {
  RecordingAnalysisOptions opt;
  opt.fps = a.getDouble("fps");
  if (!parseHeadDirection(a.get("head"), &opt.pipeline.head))
    throw UsageError("--head must be up, down, left or right");
  if (a.has("table"))
    opt.pipeline.table_calibration = tableFromEmptyRecording(a.get("table"), opt.fps, opt.pipeline, "signals");
  if (a.has("rois")) {
    opt.rois = loadRoisFile(a.get("rois"));
    if (opt.rois.empty()) throw UsageError("--rois file has no ROIs");
  }
  opt.calibration = a.get("calibration", "");
  if (a.has("predict-s")) {
    opt.predict_horizon_s = a.getDouble("predict-s");
    if (!(opt.predict_horizon_s > 0 && opt.predict_horizon_s <= 10))
      throw UsageError("--predict-s must be in (0, 10] s");
  }
  const std::optional<MonitorOptions> mon = monitorOptions(a);
  if (mon) {
    opt.pipeline.monitor = mon->setup;
    opt.tolerances = mon->tolerances;
  }
  opt.log = [](const std::string& line) { std::fprintf(stderr, "signals: %s\n", line.c_str()); };
  const std::string dir = a.positional()[0];
  const RecordingAnalysis r = analyseRecording(dir, opt);
  writeTextOrThrow(a.get("out"), r.csv);
  Json j = Json::object();
  j.set("command", "signals");
  j.set("recording", dir);
  j.set("out", a.get("out"));
  j.set("frames", static_cast<unsigned long>(r.frames));
  j.set("valid_frames", static_cast<unsigned long>(r.valid_frames));
  j.set("median_ms", r.median_ms);
  j.set("p99_ms", r.p99_ms);
  j.set("abdominal_ratio", std::isfinite(r.abdominal_ratio) ? Json(r.abdominal_ratio) : Json());
  j.set("table_calibrated", a.has("table"));
  j.set("last_state", r.last_state);
  Json cols = Json::array();
  for (const std::string& c : r.columns) cols.push(c);
  if (r.last_table) {  // the table frame of the marker channels (camera frame, metres)
    Json t = Json::object(), nn = Json::array();
    for (int k = 0; k < 3; ++k) nn.push(r.last_table->normal[k]);
    t.set("normal", nn);
    t.set("distance_m", r.last_table->distance_m);
    j.set("table", t);
  }
  if (!r.calibration.empty()) {
    Json mv = Json::object();
    for (size_t ti = 0; ti < r.tools.size(); ++ti) mv.set(r.tools[ti], r.marker_valid_frames[ti]);
    j.set("marker_valid_frames", mv);
    j.set("calibration", r.calibration);
  }
  if (mon) {  // the motion monitor (issue 34)
    Json m = Json::object();
    m.set("reference", mon->setup->description);
    m.set("valid_frames", static_cast<unsigned long>(r.deviation_valid_frames));
    m.set("median_ms", r.monitor_median_ms);
    m.set("p99_ms", r.monitor_p99_ms);
    m.set("max_mag_mm", std::isfinite(r.max_mag_mm) ? Json(r.max_mag_mm) : Json());
    m.set("last_message", r.monitor_last_message);
    if (mon->tolerances.enabled) {
      summariseTolerances(*mon, r.tolerance_duty, r.breath_holds, m);
      Json rs = Json::object();
      for (auto& [k, n] : r.tolerance_reasons) rs.set(k, n);
      m.set("reasons", rs);
    }
    j.set("monitor", m);
  }
  j.set("columns", cols);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addSignals(Commands& cli) {
  Command& c =
      cli.add("signals",
              "The respiratory signals of a recording (the workstation's offline analysis): SIGNALS.csv with t_s and "
              "one <roi>_mm column per ROI",
              runSignals)
          .positional("RECORDING", "a recording directory")
          .required("--out", "SIGNALS.csv", "the signals CSV to write")
          .option("--table", "EMPTY_TABLE_RECORDING", "calibrate the table plane from an empty-table recording")
          .option("--head", "up|down|left|right", "where the patient's head is in the image", "up")
          .option("--rois", "ROIS.json", "the ROI set (default: thorax and abdomen found on the patient)")
          .option("--fps", "F", "the frame rate of a recording that does not state one, Hz", "20")
          .option("--calibration", "CALIBRATION.json",
                  "with REC/tracker.csv: <tool>_ap_mm, _si_mm, _rl_mm columns of the markers, table frame")
          .option(
              "--predict-s", "H",
              "also <roi>_pred_mm per ROI: its prediction for t + H s made at t (the system latency; the predictor of "
              "a gate on the predicted signal)");
  addMonitorOptions(c);
}

}  // namespace tofgate::cli
