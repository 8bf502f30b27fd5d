#pragma once
// A stereo marker tracker's output (issue 14 §1, DESIGN.md "Tracker recording"): per sample a
// time on the tracker's own clock and, per tool (a marker or a rigid body of markers), a pose in
// the tracker frame - position in millimetres, orientation as a unit quaternion (tracker from
// tool) - and a status. Tool names are PlusServer's without the "ToTracker" suffix
// ("Marker3ToTracker" -> "Marker3").
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace tofgate {

class TrackerFormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// OK: the pose is valid. OUT_OF_VIEW: the tracker sees the tool's area but not the tool (left
/// the field of view, tilted past its facets' angle, occluded, or not updated for 0.5 s).
/// MISSING: no information at all (not seen since start, or the source said invalid).
enum class ToolStatus { Ok, OutOfView, Missing };
const char* toString(ToolStatus s);  ///< "OK", "OUT_OF_VIEW", "MISSING"
/// Also PLUS's statuses: OUT_OF_VOLUME -> OutOfView; INVALID, REQ_TIMEOUT, UNKNOWN, DISABLED ->
/// Missing. False for anything else.
bool parseToolStatus(const std::string& s, ToolStatus* out);

struct ToolPose {
  std::string tool;
  ToolStatus status = ToolStatus::Missing;
  Eigen::Vector3d p_mm = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  bool ok() const { return status == ToolStatus::Ok; }
  /// 4x4 tracker-from-tool, mm.
  Eigen::Matrix4d matrix() const;
};

struct TrackerSample {
  double t_s = 0;  ///< tracker clock, seconds
  std::vector<ToolPose> tools;
  double delivered_steady_s = NAN;  ///< when the source had it (steady clock; not in files)
  const ToolPose* find(const std::string& tool) const;
};

/// What a reader left out and why (bad input is reported, never silently used).
struct TrackerReadReport {
  size_t truncated_lines = 0;  ///< an incomplete last line (the writer was killed mid-line)
  size_t time_reversals = 0;   ///< samples whose time went back: dropped
  size_t invalid_poses = 0;    ///< OK with a NaN, non-unit or non-rotation pose: read as MISSING
  std::vector<std::string> warnings;
};

/// Appends name to names unless it is there (tool lists keep the order tools were first seen).
/// True when it was new.
bool appendIfNew(std::vector<std::string>& names, const std::string& name);

struct TrackerRecording {
  std::vector<std::string> tools;  ///< every tool seen, in first-seen order
  std::vector<TrackerSample> samples;
  TrackerReadReport report;
  double durationS() const { return samples.size() < 2 ? 0.0 : samples.back().t_s - samples.front().t_s; }
};

/// A 4x4 tracker-from-tool matrix (mm) as a pose. False when it is not a rigid transform (NaN,
/// a rotation part further than 1e-3 from orthonormal, a reflection, a bottom row other than
/// 0 0 0 1); PLUS sends identity matrices for invalid tools - the status says that, not this.
bool poseFromMatrix(const Eigen::Matrix4d& m, Eigen::Vector3d* p_mm, Eigen::Quaterniond* q);

/// Reads tracker.csv or a PLUS sequence metafile (.mha / .igs.mha), by its name.
TrackerRecording readTrackerFile(const std::string& path);

}  // namespace tofgate
