#include "tofgate/engine/calibrate_recording.h"

#include <filesystem>
#include <memory>
#include <stdexcept>

#include "tofgate/engine/pipeline.h"
#include "tofgate/recording.h"
#include "tofgate/tracker/tracker_sample.h"

namespace tofgate {

CalibrateResult calibrateRecording(const std::string& dir, const CalibrateOptions& opt, const std::atomic<bool>* cancel,
                                   const std::function<void(double)>& progress) {
  if (opt.every < 1) throw std::invalid_argument("every must be >= 1");
  const std::string tpath = (std::filesystem::path(dir) / "tracker.csv").string();
  if (!std::filesystem::exists(tpath)) throw std::runtime_error(dir + ": no tracker.csv (nothing to calibrate)");
  const TrackerRecording trk = readTrackerFile(tpath);
  PipelineConfig cfg;
  cfg.head = opt.head;
  cfg.table_calibration = opt.table;
  SignalPipeline pipe(cfg);
  if (!opt.rois.empty()) pipe.setRois(opt.rois);
  RecordingReader rec(dir, opt.fps);
  CalibrateResult out;
  out.frames = rec.size();
  std::vector<double> tc, tf;
  std::vector<std::vector<double>> signals;
  std::vector<Roi> rois;
  std::vector<std::unique_ptr<Frame>> kept;
  CameraIntrinsics K;
  for (size_t k = 0; k < rec.size(); ++k) {
    if (cancel && cancel->load()) throw std::runtime_error("calibration cancelled");
    auto f = std::make_shared<const Frame>(rec.read(k));
    auto r = pipe.process(f);
    K = f->intrinsics;
    tc.push_back(r->t_s);
    if (!r->rois.empty()) rois = r->rois;
    signals.resize(std::max(signals.size(), r->samples.size()));
    for (size_t i = 0; i < signals.size(); ++i) {
      signals[i].resize(tc.size() - 1, NAN);
      const RoiSample* s = i < r->samples.size() ? &r->samples[i] : nullptr;
      signals[i].push_back(s && s->m.valid ? s->m.height_mm : NAN);
    }
    if (static_cast<int>(k) % opt.every == 0) {
      kept.push_back(std::make_unique<Frame>(*f));
      tf.push_back(r->t_s);
    }
    if (progress && k % 25 == 0) progress(0.8 * static_cast<double>(k) / static_cast<double>(rec.size()));
  }
  if (signals.empty()) throw std::runtime_error("no ROI signal in " + dir + " (no patient found?)");
  const std::vector<ToolTrace> traces = toolTraces(trk);
  // 1. The lag, each marker against the signal it follows best; 2. camera_from_tracker with it;
  // 3. the lag again, each marker against the ROI beneath it; 4. camera_from_tracker again.
  LagEstimate lag = estimateLag(traces, tc, signals);
  if (!lag.ok) throw std::runtime_error("temporal calibration failed: " + lag.why);
  std::vector<const Frame*> fp;
  for (auto& f : kept) fp.push_back(f.get());
  SpatialEstimate sp = estimateCameraFromTracker(fp, tf, trk, lag.lag_s);
  if (!sp.ok) throw std::runtime_error("spatial calibration failed: " + sp.why);
  if (progress) progress(0.9);
  const std::vector<int> beneath = roisBeneath(traces, sp.camera_from_tracker, K, rois);
  const LagEstimate refined = estimateLag(traces, tc, signals, &beneath);
  if (refined.ok) {
    lag = refined;
    sp = estimateCameraFromTracker(fp, tf, trk, lag.lag_s);
    if (!sp.ok) throw std::runtime_error("spatial calibration failed: " + sp.why);
    out.lag_refined_by_roi = true;
  } else {
    out.lag_note = "no marker well inside an ROI (" + refined.why + "): the lag is the first estimate";
  }
  out.lag = lag;
  out.spatial = sp;
  out.frames_used = kept.size();
  out.calibration.camera_from_tracker = sp.camera_from_tracker;
  out.calibration.lag_s = lag.lag_s;
  out.calibration.fre_mm = sp.fre_mm;
  out.calibration.tre_mm = sp.tre_mm;
  out.calibration.markers_used = sp.markers_used;
  if (progress) progress(1.0);
  return out;
}

}  // namespace tofgate
