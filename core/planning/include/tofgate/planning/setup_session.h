#pragma once
// SetupSession: the workstation's patient setup (issue 33 §5), Qt-free so that the CLI's rules
// and the panel's are one. It holds the reference (a structure set's ROI through the plan, a
// mesh file, or a captured surface) with its distance field and display points, the room
// calibration, the frames of the last seconds (kept at <= 5 Hz for the end-exhale choice), and
// the last result. Loading and computing are static functions run on the background job; the
// session itself lives on the GUI thread.
#include <atomic>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/planning/dicom_rt.h"
#include "tofgate/setup/reference_surface.h"
#include "tofgate/setup/setup_files.h"

namespace tofgate::planning {

struct LoadedReference {
  Reference reference;                   ///< the mesh in the room (mm) and its origin
  setup::SetupReference setup;           ///< as the registration uses it (region applied)
  setup::ReferenceDistanceField field;   ///< signed distance, for the live colouring
  std::vector<Eigen::Vector3d> display;  ///< <= 20,000 of its vertices (room, mm) for the 3-D view
  std::string region;                    ///< "" = the whole reference
};
using LoadedReferencePtr = std::shared_ptr<const LoadedReference>;

class SetupSession {
 public:
  /// A structure set ("rtss.dcm[:ROI]", plan required) or a mesh file (plan ignored), with an
  /// optional region of the structure set. Worker thread. Throws PlanningError / SetupError.
  static LoadedReferencePtr load(const std::string& spec, const std::string& plan_path, const std::string& region,
                                 const std::atomic<bool>* cancel = nullptr,
                                 const std::function<void(double)>& progress = {});
  /// The live surface (one averaged frame, the patient mask if known) as the reference.
  static LoadedReferencePtr capture(const Frame& averaged, const std::vector<std::uint8_t>* mask,
                                    const setup::RoomCalibration& room);

  void setReference(LoadedReferencePtr r);
  const LoadedReference* reference() const { return ref_.get(); }
  LoadedReferencePtr referencePtr() const { return ref_; }
  void setRoom(const setup::RoomCalibration& room);
  const std::optional<setup::RoomCalibration>& room() const { return room_; }

  /// Keeps a frame (>= 0.2 s after the last kept one; the last window_s only).
  void keep(const FramePtr& f, double t_s);
  size_t keptFrames() const { return frames_.size(); }
  void clearFrames() { frames_.clear(); }
  double window_s = 8.0;

  /// Why "Compute setup" cannot start now, "" when it can.
  std::string blocker(bool job_running) const;

  struct JobInputs {
    LoadedReferencePtr reference;
    setup::RoomCalibration room;
    std::vector<FramePtr> frames;
    int frames_averaged = 10;
  };
  JobInputs jobInputs(int frames_averaged) const;
  /// The N kept frames nearest end-exhale averaged, the live surface, the registration. Worker.
  static setup::SetupResult compute(const JobInputs& in, const std::atomic<bool>* cancel = nullptr,
                                    const std::function<void(double)>& progress = {});

  void setResult(const setup::SetupResult& r) { result_ = r; }
  void clearResult() { result_.reset(); }
  const std::optional<setup::SetupResult>& result() const { return result_; }

 private:
  LoadedReferencePtr ref_;
  std::optional<setup::RoomCalibration> room_;
  std::deque<std::pair<double, FramePtr>> frames_;
  std::optional<setup::SetupResult> result_;
};

}  // namespace tofgate::planning
