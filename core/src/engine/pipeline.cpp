#include "tofgate/engine/pipeline.h"
#include "tofgate/enum_names.h"

#include <stdexcept>

namespace tofgate {

namespace {
double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

namespace {
constexpr EnumName<PipelineState> kPipelineStates[] = {{PipelineState::NoData, "no data"},
                                                       {PipelineState::Settling, "settling"},
                                                       {PipelineState::NoTable, "no table"},
                                                       {PipelineState::NoPatient, "no patient"},
                                                       {PipelineState::Tracking, "tracking"}};
static_assert(std::size(kPipelineStates) == static_cast<size_t>(PipelineState::Tracking) + 1);
}  // namespace

const char* toString(PipelineState s) { return enumName(kPipelineStates, s); }

SignalPipeline::SignalPipeline(PipelineConfig cfg)
    : cfg_(std::move(cfg)), detector_(cfg_.planes), ratio_(cfg_.ratio_window_s) {
  if (cfg_.table_calibration) locked_table_ = cfg_.table_calibration;
  if (cfg_.monitor) monitor_ = std::make_unique<setup::MotionMonitor>(*cfg_.monitor);
}

SignalPipeline::~SignalPipeline() = default;

void SignalPipeline::setMonitor(std::shared_ptr<const setup::MonitorSetup> monitor) {
  cfg_.monitor = std::move(monitor);
  monitor_ = cfg_.monitor ? std::make_unique<setup::MotionMonitor>(*cfg_.monitor) : nullptr;
}

void SignalPipeline::reset() {
  table_est_.reset();
  locked_table_ = cfg_.table_calibration;
  if (auto_rois_) rois_.clear();
  roi_masks_.clear();
  signals_.clear();
  reference_.reset();
  ratio_.reset();
  last_planes_.clear();
  frames_since_planes_ = 0;
  if (monitor_) monitor_->reset();
}

namespace {
/// The same ROI: name, kind and outline (to 1e-6 px: a set that went through the settings' JSON).
bool sameRoi(const Roi& a, const Roi& b) {
  if (a.name != b.name || a.is_rect != b.is_rect || a.polygon.size() != b.polygon.size()) return false;
  for (size_t i = 0; i < a.polygon.size(); ++i)
    if ((a.polygon[i] - b.polygon[i]).cwiseAbs().maxCoeff() > 1e-6) return false;
  return true;
}
}  // namespace

void SignalPipeline::setRois(std::vector<Roi> rois) {
  auto_rois_ = rois.empty();
  // Unchanged ROIs keep their mask and signal; the others start afresh (the masks are drawn at
  // the next frame's size if none were made yet).
  const bool have_masks = !rois_.empty() && roi_masks_.size() == rois_.size() && signals_.size() == rois_.size();
  std::vector<std::vector<std::uint8_t>> masks;
  std::vector<RoiSignal> sigs;
  bool ratio_inputs_changed = !have_masks;
  auto ratioInput = [](const Roi& r) { return r.name == "thorax" || r.name == "abdomen"; };
  if (have_masks) {
    std::vector<bool> kept(rois_.size(), false);  // (two equal ROIs in the new set: the second starts afresh)
    for (const Roi& roi : rois) {
      size_t j = 0;
      while (j < rois_.size() && (kept[j] || !sameRoi(rois_[j], roi))) ++j;
      if (j < rois_.size()) {
        masks.push_back(std::move(roi_masks_[j]));
        sigs.push_back(std::move(signals_[j]));
        kept[j] = true;
      } else {
        masks.push_back(roi.rasterize(mask_w_, mask_h_));
        sigs.emplace_back(cfg_.roi_signal);
        ratio_inputs_changed |= ratioInput(roi);
      }
    }
    for (size_t j = 0; j < rois_.size(); ++j)  // a thorax or abdomen that went: the ratio's inputs changed
      ratio_inputs_changed |= !kept[j] && ratioInput(rois_[j]);
  }
  rois_ = std::move(rois);
  roi_masks_ = std::move(masks);
  signals_ = std::move(sigs);
  if (ratio_inputs_changed) ratio_.reset();
  ++roi_version_;
}

void SignalPipeline::setTableCalibration(std::optional<Plane> table) {
  cfg_.table_calibration = table;
  table_est_.reset();
  locked_table_ = table;
  signals_.clear();
  reference_.reset();
  roi_masks_.clear();
}

std::optional<Plane> SignalPipeline::table() const { return locked_table_; }

std::shared_ptr<EngineResult> SignalPipeline::process(const FramePtr& frame) {
  auto r = processSignals(frame);
  if (monitor_) {
    // The 6-DoF deviation against the planning reference (issue 34 §1), whatever the ROI
    // signals' state: it needs neither the table nor the ROIs.
    r->deviation = monitor_->process(*frame);
    r->timings.monitor_ms = r->deviation->ms;
    r->timings.total_ms += r->deviation->ms;
  }
  return r;
}

std::shared_ptr<EngineResult> SignalPipeline::processSignals(const FramePtr& frame) {
  using clock = std::chrono::steady_clock;
  const auto t_start = clock::now();
  auto r = std::make_shared<EngineResult>();
  r->frame = frame;
  r->frame_index = frame->index;
  r->t_s = frame->timestamp_s;
  const size_t valid = frame->validCount();
  r->valid_fraction = frame->size() ? double(valid) / frame->size() : 0.0;
  r->rois = rois_;
  r->roi_version = roi_version_;
  auto invalidSamples = [&] {
    r->samples.clear();
    for (auto& roi : rois_) r->samples.push_back(RoiSample{roi.name, roi.color_rgb, {}});
  };
  if (valid < 100) {
    r->state = PipelineState::NoData;
    r->state_message = "frame has " + std::to_string(valid) + " valid pixels";
    invalidSamples();
    r->timings.total_ms = msSince(t_start);
    return r;
  }
  // Planes (eq. 3-5 + flood fill + fit).
  auto t0 = clock::now();
  const bool detect =
      !locked_table_ || (cfg_.plane_detect_interval > 0 && ++frames_since_planes_ >= cfg_.plane_detect_interval);
  if (detect) {
    r->planes = detector_.detect(*frame);
    frames_since_planes_ = 0;
  }
  r->timings.planes_ms = msSince(t0);
  const bool reuse = !detect;
  // Table.
  t0 = clock::now();
  const int ti = r->planes.empty() ? -1 : chooseTable(r->planes, valid, cfg_.table);
  if (!locked_table_) {
    if (ti >= 0) table_est_.add(r->planes[ti].plane);
    if (static_cast<int>(table_est_.count()) >= cfg_.table_settle_frames) locked_table_ = table_est_.mean();
  } else if (reuse) {
    r->planes = last_planes_;
  } else if (!r->planes.empty()) {
    // Mark the plane that is the locked table (display), whichever the detector ranked first.
    for (auto& p : r->planes) p.is_table = false;
    for (auto& p : r->planes)
      if (p.plane.normal.dot(locked_table_->normal) > std::cos(5 * M_PI / 180) &&
          std::fabs(p.plane.distance_m - locked_table_->distance_m) < 0.03) {
        p.is_table = true;
        break;
      }
  }
  for (auto& p : r->planes) {
    p.pixels.clear();
    p.pixels.shrink_to_fit();
  }
  if (detect) last_planes_ = r->planes;
  r->table = locked_table_;
  r->timings.table_ms = msSince(t0);
  if (!locked_table_) {
    r->state = table_est_.count() > 0 ? PipelineState::Settling : PipelineState::NoTable;
    r->state_message = table_est_.count() > 0 ? "locking the table plane (" + std::to_string(table_est_.count()) + "/" +
                                                    std::to_string(cfg_.table_settle_frames) + " frames)"
                                              : "no table plane found";
    invalidSamples();
    r->timings.total_ms = msSince(t_start);
    return r;
  }
  // Patient.
  t0 = clock::now();
  PatientMask pm = segmentPatient(*frame, *locked_table_, cfg_.patient);
  r->patient_points = pm.count;
  r->timings.patient_ms = msSince(t0);
  if (auto_rois_ && rois_.empty() && !pm.empty()) {
    rois_ = initialRois(pm, cfg_.head);
    ++roi_version_;
    r->rois = rois_;
    r->roi_version = roi_version_;
  }
  // ROI signals.
  t0 = clock::now();
  if (roi_masks_.size() != rois_.size() || mask_w_ != frame->width || mask_h_ != frame->height) {
    roi_masks_.clear();
    for (auto& roi : rois_) roi_masks_.push_back(roi.rasterize(frame->width, frame->height));
    mask_w_ = frame->width;
    mask_h_ = frame->height;
    signals_.assign(rois_.size(), RoiSignal(cfg_.roi_signal));
  }
  reference_.update(*frame, pm.mask, *locked_table_, frame->timestamp_s);
  for (size_t k = 0; k < rois_.size(); ++k) {
    RoiSample s{rois_[k].name, rois_[k].color_rgb, {}};
    s.m = signals_[k].update(*frame, *locked_table_, roi_masks_[k], reference_.interior(), frame->timestamp_s,
                             reference_.kappa().empty() ? nullptr : &reference_.kappa());
    r->samples.push_back(s);
  }
  const RoiSample* th = r->sample("thorax");
  const RoiSample* ab = r->sample("abdomen");
  if (th && ab && th->m.valid && ab->m.valid) ratio_.add(frame->timestamp_s, th->m.height_mm, ab->m.height_mm);
  r->abdominal_ratio = ratio_.ratio();
  r->timings.signals_ms = msSince(t0);
  r->patient_mask = std::make_shared<const std::vector<std::uint8_t>>(std::move(pm.mask));
  if (pm.count == 0) {
    r->state = PipelineState::NoPatient;
    r->state_message = "no patient above the table";
  } else {
    r->state = PipelineState::Tracking;
    std::string learning;
    for (const RoiSample& s : r->samples)
      if (s.m.settling) learning += (learning.empty() ? "" : ", ") + s.name;
    if (!learning.empty()) {  // the ROIs' references are being learnt: no valid signal yet
      r->state = PipelineState::Settling;
      r->state_message = "learning the ROI surfaces (" + learning + ")";
    }
  }
  r->timings.total_ms = msSince(t_start);
  return r;
}

Plane calibrateTable(const std::vector<FramePtr>& frames, const PipelineConfig& cfg) {
  PlaneDetector det(cfg.planes);
  TableEstimator est;
  for (auto& f : frames) {
    auto planes = det.detect(*f);
    int ti = chooseTable(planes, f->validCount(), cfg.table);
    if (ti >= 0) est.add(planes[ti].plane);
  }
  auto m = est.mean();
  if (!m) throw std::runtime_error("no table plane found in the empty-table capture");
  return *m;
}

}  // namespace tofgate
