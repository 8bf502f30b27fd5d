#include "tofgate/tracker/tracker_sample.h"
#include "tofgate/enum_names.h"

#include <cmath>

#include <Eigen/SVD>

#include "tofgate/tracker/plus_sequence.h"
#include "tofgate/tracker/tracker_csv.h"

namespace tofgate {

namespace {
// The names, then PLUS's other statuses as aliases.
constexpr EnumName<ToolStatus> kToolStatuses[] = {
    {ToolStatus::Ok, "OK"},           {ToolStatus::OutOfView, "OUT_OF_VIEW"},
    {ToolStatus::Missing, "MISSING"}, {ToolStatus::OutOfView, "OUT_OF_VOLUME"},
    {ToolStatus::Missing, "INVALID"}, {ToolStatus::Missing, "REQ_TIMEOUT"},
    {ToolStatus::Missing, "UNKNOWN"}, {ToolStatus::Missing, "DISABLED"}};
}  // namespace

const char* toString(ToolStatus s) { return enumName(kToolStatuses, s, "MISSING"); }
bool parseToolStatus(const std::string& s, ToolStatus* out) { return parseEnumName(kToolStatuses, s, out); }

Eigen::Matrix4d ToolPose::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = q.normalized().toRotationMatrix();
  m.topRightCorner<3, 1>() = p_mm;
  return m;
}

const ToolPose* TrackerSample::find(const std::string& tool) const {
  for (const ToolPose& p : tools)
    if (p.tool == tool) return &p;
  return nullptr;
}

bool poseFromMatrix(const Eigen::Matrix4d& m, Eigen::Vector3d* p_mm, Eigen::Quaterniond* q) {
  if (!m.allFinite()) return false;
  if (std::fabs(m(3, 0)) > 1e-9 || std::fabs(m(3, 1)) > 1e-9 || std::fabs(m(3, 2)) > 1e-9 ||
      std::fabs(m(3, 3) - 1.0) > 1e-9)
    return false;
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 || R.determinant() < 0)
    return false;
  *p_mm = m.topRightCorner<3, 1>();
  // The nearest rotation (polar decomposition): real trackers' matrices are orthonormal only to
  // their printed digits (the PLUS recording in ../shared: rows of norm 1 +- 1.4e-4).
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  *q = Eigen::Quaterniond(Eigen::Matrix3d(svd.matrixU() * svd.matrixV().transpose())).normalized();
  if (q->w() < 0) q->coeffs() = -q->coeffs();  // one sign per rotation: w >= 0
  return true;
}

namespace {
bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}
}  // namespace

TrackerRecording readTrackerFile(const std::string& path) {
  if (endsWith(path, ".mha") || endsWith(path, ".MHA")) return readPlusSequence(path);
  if (endsWith(path, ".csv") || endsWith(path, ".CSV")) return readTrackerCsv(path);
  throw TrackerFormatError(path + ": not a tracker recording (tracker.csv or a PLUS .igs.mha/.mha sequence)");
}

bool appendIfNew(std::vector<std::string>& names, const std::string& name) {
  for (const std::string& n : names)
    if (n == name) return false;
  names.push_back(name);
  return true;
}

}  // namespace tofgate
