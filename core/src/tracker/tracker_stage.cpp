#include "tofgate/tracker/tracker_stage.h"

#include <algorithm>
#include <cmath>

#include "tofgate/frame.h"
#include "tofgate/tracker/marker_channels.h"

namespace tofgate {

void TrackerStage::setCalibration(std::optional<TrackerCalibration> c) {
  std::lock_guard<std::mutex> lk(mu_);
  cal_ = std::move(c);
}

void TrackerStage::setTable(std::optional<Plane> table, HeadDirection head) {
  std::lock_guard<std::mutex> lk(mu_);
  table_.reset();
  if (table) table_ = TableFrame::from(*table, head);
}

bool TrackerStage::calibrated() const {
  std::lock_guard<std::mutex> lk(mu_);
  return cal_.has_value();
}

std::optional<TrackerCalibration> TrackerStage::calibration() const {
  std::lock_guard<std::mutex> lk(mu_);
  return cal_;
}

void TrackerStage::channels(MarkerValue& v) const {
  if (!v.valid || !cal_ || !table_) return;
  const Eigen::Vector3d c = cal_->camera_from_tracker * (1e-3 * v.p_tracker_mm);
  const Eigen::Vector3d a = table_->apSiRlMm(c);
  v.has_channels = true;
  v.ap_mm = a[0];
  v.si_mm = a[1];
  v.rl_mm = a[2];
}

void TrackerStage::onSample(const TrackerSamplePtr& s, double delivered_steady_s) {
  auto r = std::make_shared<TrackerResult>();
  std::lock_guard<std::mutex> lk(mu_);
  history_.push_back(s);
  while (history_.size() > 1 && history_.back()->t_s - history_.front()->t_s > history_s) history_.pop_front();
  for (const ToolPose& p : s->tools) {
    appendIfNew(tools_, p.tool);
  }
  r->t_tracker_s = s->t_s;
  if (cal_) r->t_camera_s = s->t_s + cal_->lag_s;
  for (const ToolPose& p : s->tools) {
    MarkerValue v;
    v.tool = p.tool;
    v.valid = p.ok();
    if (v.valid) v.p_tracker_mm = p.p_mm;
    else v.reason = p.status == ToolStatus::OutOfView ? p.tool + " out of view" : p.tool + " missing";
    channels(v);
    r->markers.push_back(std::move(v));
  }
  r->latency_ms = (steadyNowS() - delivered_steady_s) * 1e3;
  latest_ = std::move(r);
  recent_.push_back(latest_);
  ++published_;
  while (recent_.size() > 256) recent_.pop_front();
}

std::vector<TrackerResultPtr> TrackerStage::resultsSince(std::uint64_t after, std::uint64_t* newest) const {
  std::lock_guard<std::mutex> lk(mu_);
  if (newest) *newest = published_;
  std::vector<TrackerResultPtr> out;
  if (after >= published_) return out;
  const std::uint64_t n = std::min<std::uint64_t>(published_ - after, recent_.size());
  out.assign(recent_.end() - static_cast<std::ptrdiff_t>(n), recent_.end());
  return out;
}

TrackerResultPtr TrackerStage::latest() const {
  std::lock_guard<std::mutex> lk(mu_);
  return latest_;
}

std::vector<MarkerValue> TrackerStage::at(double t_camera) const {
  std::lock_guard<std::mutex> lk(mu_);
  std::vector<MarkerValue> out;
  const double lag = cal_ ? cal_->lag_s : 0.0;
  for (const std::string& tool : tools_) {
    MarkerValue v;
    v.tool = tool;
    if (!cal_) {
      v.reason = "tracker not calibrated";
      out.push_back(v);
      continue;
    }
    // The OK samples of this tool just before and after t (camera time).
    const TrackerSample *before = nullptr, *after = nullptr;
    const ToolPose *pb = nullptr, *pa = nullptr;
    ToolStatus newest = ToolStatus::Missing;
    bool seen = false;
    for (auto it = history_.rbegin(); it != history_.rend(); ++it) {
      const double t = (*it)->t_s + lag;
      const ToolPose* p = (*it)->find(tool);
      if (p && !seen && t <= t_camera) newest = p->status, seen = true;
      if (!p || !p->ok()) continue;
      if (t > t_camera) after = it->get(), pa = p;
      else {
        before = it->get(), pb = p;
        break;
      }
    }
    if (before && after && after->t_s - before->t_s <= max_gap_s) {
      const double w = (t_camera - (before->t_s + lag)) / (after->t_s - before->t_s);
      v.valid = true;
      v.p_tracker_mm = (1 - w) * pb->p_mm + w * pa->p_mm;
    } else if (before && !after && t_camera - (before->t_s + lag) <= max_gap_s) {
      v.valid = true;  // live: nothing newer yet
      v.p_tracker_mm = pb->p_mm;
    } else if (history_.empty() || t_camera - (history_.back()->t_s + lag) > max_gap_s) {
      v.reason = "tracker stale: no sample within " + std::to_string(static_cast<int>(max_gap_s * 1000)) + " ms";
    } else {
      v.reason = tool + (seen && newest == ToolStatus::OutOfView ? " out of view" : " missing");
    }
    channels(v);
    out.push_back(std::move(v));
  }
  return out;
}

}  // namespace tofgate
