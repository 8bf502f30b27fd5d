#include "tofgate/setup/room_frame.h"

#include <cmath>
#include <cstdio>
#include <sstream>

namespace tofgate::setup {

namespace {

struct PositionName {
  PatientPosition p;
  const char* code;
  const char* text;
};
constexpr PositionName kPositions[] = {
    {PatientPosition::HFS, "HFS", "head first supine"},
    {PatientPosition::HFP, "HFP", "head first prone"},
    {PatientPosition::FFS, "FFS", "feet first supine"},
    {PatientPosition::FFP, "FFP", "feet first prone"},
    {PatientPosition::HFDL, "HFDL", "head first decubitus left"},
    {PatientPosition::HFDR, "HFDR", "head first decubitus right"},
    {PatientPosition::FFDL, "FFDL", "feet first decubitus left"},
    {PatientPosition::FFDR, "FFDR", "feet first decubitus right"},
};

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180.0 / kPi;

}  // namespace

std::optional<PatientPosition> parsePatientPosition(const std::string& s) {
  for (auto& n : kPositions)
    if (s == n.code) return n.p;
  return std::nullopt;
}

const char* toString(PatientPosition p) {
  for (auto& n : kPositions)
    if (n.p == p) return n.code;
  return "?";
}

const char* describe(PatientPosition p) {
  for (auto& n : kPositions)
    if (n.p == p) return n.text;
  return "?";
}

Eigen::Isometry3d roomFromPatient(PatientPosition p, const Eigen::Vector3d& iso) {
  // Rows: the room's X, Y, Z axes in LPS. Y points to the gantry: superior (+z) head first,
  // inferior feet first. Z points up: anterior (-y) supine, posterior (+y) prone, the
  // patient's right (-x) lying on the left side, the left (+x) lying on the right side.
  // X = Y x Z keeps every mapping a proper rotation.
  const Eigen::Vector3d ex(1, 0, 0), ey(0, 1, 0), ez(0, 0, 1);
  Eigen::Vector3d Y = ez, Z = -ey;
  switch (p) {
    case PatientPosition::HFS: Y = ez, Z = -ey; break;
    case PatientPosition::HFP: Y = ez, Z = ey; break;
    case PatientPosition::FFS: Y = -ez, Z = -ey; break;
    case PatientPosition::FFP: Y = -ez, Z = ey; break;
    case PatientPosition::HFDL: Y = ez, Z = -ex; break;
    case PatientPosition::HFDR: Y = ez, Z = ex; break;
    case PatientPosition::FFDL: Y = -ez, Z = -ex; break;
    case PatientPosition::FFDR: Y = -ez, Z = ex; break;
  }
  const Eigen::Vector3d X = Y.cross(Z);
  Eigen::Matrix3d R;
  R.row(0) = X.transpose();
  R.row(1) = Y.transpose();
  R.row(2) = Z.transpose();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = -R * iso;
  return T;
}

Pose6 toPose6(const Eigen::Isometry3d& T) {
  Pose6 o;
  o.lat_mm = T.translation().x();
  o.long_mm = T.translation().y();
  o.vert_mm = T.translation().z();
  // R = Rz(yaw) Ry(roll) Rx(pitch): R(2,0) = -sin(roll), R(2,1) = cos(roll) sin(pitch),
  // R(2,2) = cos(roll) cos(pitch), R(1,0) = sin(yaw) cos(roll), R(0,0) = cos(yaw) cos(roll).
  const Eigen::Matrix3d& R = T.linear();
  const double sr = std::clamp(-R(2, 0), -1.0, 1.0);
  o.roll_deg = std::asin(sr) * kDeg;
  o.pitch_deg = std::atan2(R(2, 1), R(2, 2)) * kDeg;
  o.yaw_deg = std::atan2(R(1, 0), R(0, 0)) * kDeg;
  return o;
}

Eigen::Isometry3d fromPose6(const Pose6& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(p.yaw_deg / kDeg, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(p.roll_deg / kDeg, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(p.pitch_deg / kDeg, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(p.lat_mm, p.long_mm, p.vert_mm);
  return T;
}

double rotationAngleDeg(const Eigen::Isometry3d& T) {
  return Eigen::AngleAxisd(Eigen::Matrix3d(T.linear())).angle() * kDeg;
}

std::string couchCorrectionText(const Pose6& c) {
  auto fmt = [](double v, int decimals) {
    char b[32];
    std::snprintf(b, sizeof b, "%+.*f", decimals, v);
    std::string s(b);
    if (s == "-0.0" || s == "+0.0") s = "0.0";
    return s;
  };
  auto line = [&](const char* axis, double v, const char* unit, const char* pos, const char* neg) {
    const std::string n = fmt(v, 1);
    std::string s = std::string(axis) + " " + n + " " + unit;
    if (n != "0.0") s += std::string(": ") + (v > 0 ? pos : neg);
    return s + "\n";
  };
  std::string s;
  s += line("lat  ", c.lat_mm, "mm", "couch towards +X (observer's right facing the gantry)",
            "couch towards -X (observer's left facing the gantry)");
  s += line("long ", c.long_mm, "mm", "couch towards the gantry (+Y)", "couch away from the gantry (-Y)");
  s += line("vert ", c.vert_mm, "mm", "couch up (+Z)", "couch down (-Z)");
  s += line("pitch", c.pitch_deg, "deg", "about X, the gantry end up", "about X, the gantry end down");
  s += line("roll ", c.roll_deg, "deg", "about Y, the +X side down", "about Y, the +X side up");
  s += line("yaw  ", c.yaw_deg, "deg", "about Z, counter-clockwise seen from above",
            "about Z, clockwise seen from above");
  return s;
}

}  // namespace tofgate::setup
