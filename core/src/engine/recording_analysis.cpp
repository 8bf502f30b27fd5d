#include "tofgate/engine/recording_analysis.h"

#include <cmath>
#include <filesystem>
#include <memory>
#include <stdexcept>

#include "tofgate/gating/gate.h"
#include "tofgate/gating/tolerance_gate.h"
#include "tofgate/recording.h"
#include "tofgate/setup/motion_monitor.h"
#include "tofgate/signals_csv.h"
#include "tofgate/stats.h"
#include "tofgate/tracker/marker_channels.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_csv.h"

namespace tofgate {

RecordingAnalysis analyseRecording(const std::string& dir, const RecordingAnalysisOptions& opt) {
  namespace fs = std::filesystem;
  RecordingAnalysis out;
  auto log = [&](const std::string& line) {
    if (opt.log) opt.log(line);
  };
  SignalPipeline pipe(opt.pipeline);
  // The contract's first two columns are always thorax_mm and abdomen_mm (empty if absent).
  std::vector<std::string> names = {"thorax", "abdomen"};
  if (!opt.rois.empty()) {
    for (const Roi& r : opt.rois)
      if (r.name != "thorax" && r.name != "abdomen") names.push_back(r.name);
    pipe.setRois(opt.rois);
  }
  RecordingReader rec(dir, opt.fps);
  // Marker channels: a tracker stream and a calibration.
  const std::string tracker_path = (fs::path(dir) / "tracker.csv").string();
  std::unique_ptr<TrackerRecording> tracker;
  std::unique_ptr<TrackerSync> sync;
  TrackerCalibration cal;
  std::string cal_path = opt.calibration;
  if (cal_path.empty() && fs::exists(fs::path(dir) / "calibration.json"))
    cal_path = (fs::path(dir) / "calibration.json").string();
  if (fs::exists(tracker_path)) {
    if (cal_path.empty()) {
      log(dir + " has a tracker stream but no calibration: no marker channels (give --calibration calibration.json)");
    } else {
      cal = readTrackerCalibration(cal_path);
      tracker = std::make_unique<TrackerRecording>(readTrackerCsv(tracker_path));
      for (const std::string& w : tracker->report.warnings) log("tracker.csv: " + w);
      sync = std::make_unique<TrackerSync>(*tracker, cal.lag_s);
      out.calibration = cal_path;
      out.tools = tracker->tools;
    }
  } else if (!opt.calibration.empty()) {
    throw std::runtime_error(dir + ": --calibration given but the recording has no tracker.csv");
  }
  std::vector<SignalsCsvWriter::Column> cols;
  for (const std::string& n : names) cols.push_back({n + "_mm", 4});
  for (const std::string& tool : out.tools)
    for (const std::string& c : markerChannelColumns(tool)) cols.push_back({c, 4});
  const size_t dev_at = cols.size();
  const bool monitoring = static_cast<bool>(opt.pipeline.monitor);
  if (monitoring)
    for (const std::string& c : setup::deviationColumns()) cols.push_back({c, 4});
  const bool tol_gate = monitoring && opt.tolerances.enabled;
  if (tol_gate) cols.push_back({"dev_gate", 0});
  ToleranceGate tolerance(opt.tolerances);
  std::vector<double> mon_ms;
  const size_t pred_at = cols.size();
  std::vector<MotionPredictor> predictors;
  if (opt.predict_horizon_s > 0)
    for (const std::string& n : names) {
      cols.push_back({n + "_pred_mm", 4});
      predictors.emplace_back(1, gatePredictionParams(opt.predict_horizon_s));
    }
  for (const auto& c : cols) out.columns.push_back(c.name);
  SignalsCsvWriter csv(cols);
  out.marker_valid_frames.assign(out.tools.size(), 0);
  out.frames = rec.size();
  std::vector<double> ms, values(cols.size());
  for (size_t k = 0; k < rec.size(); ++k) {
    if (opt.cancel && opt.cancel->load(std::memory_order_relaxed)) {
      out.cancelled = true;
      return out;
    }
    auto r = pipe.process(std::make_shared<const Frame>(rec.read(k)));
    ms.push_back(r->timings.total_ms);
    if (r->table) out.last_table = r->table;
    std::fill(values.begin(), values.end(), NAN);
    bool any = false;
    for (size_t j = 0; j < names.size(); ++j) {
      const RoiSample* s = r->sample(names[j]);
      if (s && s->m.valid) {
        values[j] = s->m.height_mm;
        any = true;
      }
    }
    if (tracker) {
      const std::optional<TableFrame> tf =
          r->table ? std::optional<TableFrame>(TableFrame::from(*r->table, opt.pipeline.head)) : std::nullopt;
      for (size_t ti = 0; ti < tracker->tools.size(); ++ti) {
        Eigen::Vector3d p;
        if (tf && sync->at(tracker->tools[ti], r->t_s, &p)) {
          const Eigen::Vector3d v = tf->apSiRlMm(cal.camera_from_tracker * (1e-3 * p));
          for (int c = 0; c < 3; ++c) values[names.size() + 3 * ti + c] = v[c];
          ++out.marker_valid_frames[ti];
        }
      }
    }
    if (monitoring && r->deviation) {
      const setup::DeviationSample& d = *r->deviation;
      for (int c = 0; c < 7; ++c) values[dev_at + static_cast<size_t>(c)] = setup::deviationValue(d, c);
      mon_ms.push_back(d.ms);
      if (d.valid) {
        ++out.deviation_valid_frames;
        out.max_mag_mm = std::isfinite(out.max_mag_mm) ? std::max(out.max_mag_mm, d.mag_mm) : d.mag_mm;
      }
      if (!d.message.empty()) out.monitor_last_message = d.message;
      if (tol_gate) {
        const ToleranceDecision g = tolerance.update(r->t_s, &d, false, false, false);
        values[dev_at + 7] = g.open ? 1.0 : 0.0;
        ++out.tolerance_reasons[toString(g.reason)];
        out.tolerance_duty = g.duty_cycle;
        out.breath_holds = g.breath_holds;
      }
    }
    for (size_t j = 0; j < predictors.size(); ++j) {
      if (!std::isfinite(values[j])) continue;  // a gap: nothing predicted from it
      predictors[j].add(r->t_s, &values[j]);
      predictors[j].predict(&values[pred_at + j]);
    }
    csv.row(r->t_s, values);
    out.valid_frames += any;
    if (std::isfinite(r->abdominal_ratio)) out.abdominal_ratio = r->abdominal_ratio;
    out.last_state = toString(r->state);
    if (k % 200 == 0)
      log("frame " + std::to_string(k) + "/" + std::to_string(rec.size()) + " (" + out.last_state + ")");
    if (opt.progress) opt.progress(static_cast<double>(k + 1) / rec.size());
  }
  out.csv = csv.text();
  out.median_ms = percentileOf(ms, 0.5);
  if (!mon_ms.empty()) {
    out.monitor_median_ms = percentileOf(mon_ms, 0.5);
    out.monitor_p99_ms = percentileOf(mon_ms, 0.99);
  }
  out.p99_ms = percentileOf(ms, 0.99);
  return out;
}

}  // namespace tofgate
