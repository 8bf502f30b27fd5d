#include "tofgate/planning/setup_session.h"

#include <cmath>

namespace tofgate::planning {

namespace {

std::vector<Eigen::Vector3d> displayPoints(const setup::SetupReference& r) {
  const size_t stride = std::max<size_t>(1, r.points.size() / 20000);
  std::vector<Eigen::Vector3d> d;
  for (size_t i = 0; i < r.points.size(); i += stride) d.push_back(r.points[i]);
  return d;
}

}  // namespace

LoadedReferencePtr SetupSession::load(const std::string& spec, const std::string& plan_path, const std::string& region,
                                      const std::atomic<bool>* cancel, const std::function<void(double)>& progress) {
  auto out = std::make_shared<LoadedReference>();
  Plan plan;
  const bool have_plan = !plan_path.empty();
  if (have_plan) plan = readPlan(plan_path);
  if (progress) progress(0.05);
  out->reference = loadReference(spec, have_plan ? &plan : nullptr);
  if (cancel && cancel->load()) throw setup::SetupError("cancelled");
  if (progress) progress(0.5);
  out->setup = setupReference(out->reference, region);
  out->region = region;
  out->field = setup::ReferenceDistanceField(out->setup, 4.0, 40.0, cancel, [&](double f) {
    if (progress) progress(0.5 + 0.5 * f);
  });
  out->display = displayPoints(out->setup);
  return out;
}

LoadedReferencePtr SetupSession::capture(const Frame& averaged, const std::vector<std::uint8_t>* mask,
                                         const setup::RoomCalibration& room) {
  auto out = std::make_shared<LoadedReference>();
  out->reference.mesh = setup::surfaceMesh(averaged, room.camera_from_room_m, mask);
  out->reference.captured = true;
  out->reference.description =
      "captured live surface, " + std::to_string(out->reference.mesh.vertices.size()) + " vertices (room, mm)";
  out->setup = setup::capturedReference(out->reference.mesh);
  out->setup.description = out->reference.description;
  out->field = setup::ReferenceDistanceField(out->setup);
  out->display = displayPoints(out->setup);
  return out;
}

void SetupSession::setReference(LoadedReferencePtr r) {
  ref_ = std::move(r);
  result_.reset();
}

void SetupSession::setRoom(const setup::RoomCalibration& room) {
  room_ = room;
  result_.reset();
}

void SetupSession::keep(const FramePtr& f, double t_s) {
  if (!f || !std::isfinite(t_s)) return;
  if (!frames_.empty() && t_s < frames_.back().first) frames_.clear();  // a new source or a seek back
  if (!frames_.empty() && t_s - frames_.back().first < 0.2) return;
  if (!frames_.empty() && (f->width != frames_.back().second->width || f->height != frames_.back().second->height))
    frames_.clear();
  frames_.emplace_back(t_s, f);
  while (!frames_.empty() && t_s - frames_.front().first > window_s) frames_.pop_front();
}

std::string SetupSession::blocker(bool job_running) const {
  if (job_running) return "another job runs (its progress and Cancel are under the beam indicator)";
  if (!ref_) return "no reference: open a structure set and its plan, or a mesh, or capture the live surface";
  if (!room_) return "no room calibration: open room.json or calibrate from the board at the isocentre";
  if (frames_.size() < 3)
    return "only " + std::to_string(frames_.size()) + " frames of the last " +
           std::to_string(static_cast<int>(window_s)) + " s kept (3 needed): wait for the camera";
  return "";
}

SetupSession::JobInputs SetupSession::jobInputs(int frames_averaged) const {
  JobInputs in;
  in.reference = ref_;
  if (room_) in.room = *room_;
  for (auto& [t, f] : frames_) in.frames.push_back(f);
  in.frames_averaged = frames_averaged;
  return in;
}

setup::SetupResult SetupSession::compute(const JobInputs& in, const std::atomic<bool>* cancel,
                                         const std::function<void(double)>& progress) {
  if (!in.reference) throw setup::SetupError("no reference");
  std::vector<Frame> frames;
  for (auto& f : in.frames) frames.push_back(*f);
  std::vector<Frame> chosen;
  for (size_t k : setup::exhaleFrames(frames, in.room.camera_from_room_m, static_cast<size_t>(in.frames_averaged)))
    chosen.push_back(frames[k]);
  if (progress) progress(0.1);
  const setup::LiveSurface live = setup::liveSurface(setup::averageFrames(chosen), in.room.camera_from_room_m);
  return setup::registerSetup(live, in.reference->setup, {}, Eigen::Isometry3d::Identity(), cancel, [&](double f) {
    if (progress) progress(0.1 + 0.9 * f);
  });
}

}  // namespace tofgate::planning
