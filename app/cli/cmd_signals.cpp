#include <algorithm>
#include <filesystem>
#include <memory>
#include <optional>
#include <cstdio>
#include <sstream>

#include "cli_args.h"
#include "commands.h"
#include "tofgate/engine/pipeline.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/recording.h"
#include "tofgate/stats.h"
#include "tofgate/tracker/marker_channels.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_csv.h"

namespace tofgate::cli {

int cmdSignals(int argc, char** argv) {
  Args a(argc, argv, 2, {"out", "table", "head", "rois", "fps", "calibration"}, {});
  if (a.positional().size() != 1) throw UsageError("signals needs exactly one RECORDING");
  if (!a.has("out")) throw UsageError("signals needs --out SIGNALS.csv");
  const double fps = a.getDouble("fps", 20.0);
  PipelineConfig cfg;
  if (a.has("head") && !parseHeadDirection(a.get("head"), &cfg.head))
    throw UsageError("--head must be up, down, left or right");
  if (a.has("table")) cfg.table_calibration = tableFromEmptyRecording(a.get("table"), fps, cfg, "signals");
  SignalPipeline pipe(cfg);
  std::vector<std::string> names = {"thorax", "abdomen"};
  if (a.has("rois")) {
    auto rois = loadRoisFile(a.get("rois"));
    if (rois.empty()) throw UsageError("--rois file has no ROIs");
    // The contract's first two columns are always thorax_mm and abdomen_mm (empty if absent).
    for (auto& r : rois)
      if (r.name != "thorax" && r.name != "abdomen") names.push_back(r.name);
    pipe.setRois(rois);
  }
  RecordingReader rec(a.positional()[0], fps);
  // Marker channels (issue 14 §5): when the recording has a tracker stream and a calibration
  // (--calibration, or calibration.json in the recording).
  namespace fs = std::filesystem;
  const std::string tracker_path = (fs::path(a.positional()[0]) / "tracker.csv").string();
  std::unique_ptr<TrackerRecording> tracker;
  std::unique_ptr<TrackerSync> sync;
  TrackerCalibration cal;
  std::string cal_path = a.get("calibration", "");
  if (cal_path.empty() && fs::exists(fs::path(a.positional()[0]) / "calibration.json"))
    cal_path = (fs::path(a.positional()[0]) / "calibration.json").string();
  if (fs::exists(tracker_path)) {
    if (cal_path.empty()) {
      std::fprintf(stderr, "signals: %s has a tracker stream but no calibration: no marker channels "
                   "(give --calibration calibration.json)\n", a.positional()[0].c_str());
    } else {
      cal = readTrackerCalibration(cal_path);
      tracker = std::make_unique<TrackerRecording>(readTrackerCsv(tracker_path));
      for (const std::string& w : tracker->report.warnings) std::fprintf(stderr, "signals: tracker.csv: %s\n", w.c_str());
      sync = std::make_unique<TrackerSync>(*tracker, cal.lag_s);
    }
  } else if (a.has("calibration")) {
    throw std::runtime_error(a.positional()[0] + ": --calibration given but the recording has no tracker.csv");
  }
  std::ostringstream csv;
  csv << "t";
  for (auto& n : names) csv << ',' << n << "_mm";
  std::vector<std::string> marker_cols;
  if (tracker)
    for (const std::string& tool : tracker->tools)
      for (const std::string& c : markerChannelColumns(tool)) marker_cols.push_back(c);
  for (auto& c : marker_cols) csv << ',' << c;
  csv << '\n';
  std::vector<unsigned long> marker_valid(tracker ? tracker->tools.size() : 0, 0);
  std::optional<Plane> last_table;
  std::vector<double> ms;
  size_t valid_rows = 0;
  double ratio = NAN;
  std::string last_state;
  for (size_t k = 0; k < rec.size(); ++k) {
    auto f = std::make_shared<const Frame>(rec.read(k));
    auto r = pipe.process(f);
    ms.push_back(r->timings.total_ms);
    if (r->table) last_table = r->table;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6f", r->t_s);
    csv << buf;
    bool any = false;
    for (auto& n : names) {
      const RoiSample* s = r->sample(n);
      csv << ',';
      if (s && s->m.valid) {
        std::snprintf(buf, sizeof buf, "%.4f", s->m.height_mm);
        csv << buf;
        any = true;
      }
    }
    if (tracker) {
      const std::optional<TableFrame> tf =
          r->table ? std::optional<TableFrame>(TableFrame::from(*r->table, cfg.head)) : std::nullopt;
      for (size_t ti = 0; ti < tracker->tools.size(); ++ti) {
        Eigen::Vector3d p;
        if (tf && sync->at(tracker->tools[ti], r->t_s, &p)) {
          const Eigen::Vector3d v = tf->apSiRlMm(cal.camera_from_tracker * (1e-3 * p));
          for (int k = 0; k < 3; ++k) {
            std::snprintf(buf, sizeof buf, ",%.4f", v[k]);
            csv << buf;
          }
          ++marker_valid[ti];
        } else {
          csv << ",,,";
        }
      }
    }
    csv << '\n';
    valid_rows += any;
    if (std::isfinite(r->abdominal_ratio)) ratio = r->abdominal_ratio;
    last_state = toString(r->state);
    if (k % 200 == 0) std::fprintf(stderr, "signals: frame %zu/%zu (%s)\n", k, rec.size(), last_state.c_str());
  }
  std::string err;
  if (!writeFileAtomic(a.get("out"), csv.str(), &err)) throw std::runtime_error(a.get("out") + ": " + err);
  Json j = Json::object();
  j.set("command", "signals");
  j.set("recording", a.positional()[0]);
  j.set("out", a.get("out"));
  j.set("frames", static_cast<unsigned long>(rec.size()));
  j.set("valid_frames", static_cast<unsigned long>(valid_rows));
  j.set("median_ms", percentileOf(ms, 0.5));
  j.set("p99_ms", percentileOf(ms, 0.99));
  j.set("abdominal_ratio", std::isfinite(ratio) ? Json(ratio) : Json());
  j.set("table_calibrated", a.has("table"));
  j.set("last_state", last_state);
  Json cols = Json::array();
  for (auto& n : names) cols.push(n + "_mm");
  for (auto& c : marker_cols) cols.push(c);
  if (last_table) {  // the table frame of the marker channels (camera frame, metres)
    Json t = Json::object(), nn = Json::array();
    for (int k = 0; k < 3; ++k) nn.push(last_table->normal[k]);
    t.set("normal", nn);
    t.set("distance_m", last_table->distance_m);
    j.set("table", t);
  }
  if (tracker) {
    Json mv = Json::object();
    for (size_t ti = 0; ti < tracker->tools.size(); ++ti) mv.set(tracker->tools[ti], marker_valid[ti]);
    j.set("marker_valid_frames", mv);
    j.set("calibration", cal_path);
  }
  j.set("columns", cols);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace tofgate::cli
