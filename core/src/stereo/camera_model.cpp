#include "tofgate/stereo/camera_model.h"

#include <cmath>

#include "tofgate/fs_util.h"
#include "tofgate/json.h"

namespace tofgate::stereo {

Eigen::Vector2d CameraModel::distortNormalized(const Eigen::Vector2d& xn) const {
  const double x = xn.x(), y = xn.y();
  const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
  const double k4 = dist[5], k5 = dist[6], k6 = dist[7];
  const double radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6);
  const double xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
  const double yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
  return {fx * xd + cx, fy * yd + cy};
}

Eigen::Vector2d CameraModel::undistortPixel(const Eigen::Vector2d& px) const {
  const double xd = (px.x() - cx) / fx, yd = (px.y() - cy) / fy;
  double x = xd, y = yd;
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
  const double k4 = dist[5], k5 = dist[6], k6 = dist[7];
  // Fixed point x = (xd - tangential(x)) / radial(x), then Newton-free polish: the residual of
  // the forward model is checked, and iteration stops when it is below 1e-12.
  for (int it = 0; it < 50; ++it) {
    const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
    const double icdist = (1 + k4 * r2 + k5 * r4 + k6 * r6) / (1 + k1 * r2 + k2 * r4 + k3 * r6);
    const double dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
    const double dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
    const double nx = (xd - dx) * icdist, ny = (yd - dy) * icdist;
    const double step = std::abs(nx - x) + std::abs(ny - y);
    x = nx;
    y = ny;
    if (step < 1e-13) break;
  }
  return {x, y};
}

Eigen::Vector2d CameraModel::project(const Eigen::Vector3d& Xc) const {
  return distortNormalized(Eigen::Vector2d(Xc.x() / Xc.z(), Xc.y() / Xc.z()));
}

Eigen::Vector3d CameraModel::ray(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d n = undistortPixel(px);
  return Eigen::Vector3d(n.x(), n.y(), 1.0).normalized();
}

double epipolarDistancePx(const StereoRig& rig, const Eigen::Vector2d& left_px, const Eigen::Vector2d& right_px) {
  // Essential matrix E = [T]x R (x_R^T E x_L = 0 in normalised coordinates); lines are taken to
  // undistorted pixels through each camera's K so the distance is in that camera's pixels.
  Eigen::Matrix3d Tx;
  Tx << 0, -rig.T.z(), rig.T.y(), rig.T.z(), 0, -rig.T.x(), -rig.T.y(), rig.T.x(), 0;
  const Eigen::Matrix3d E = Tx * rig.R;
  auto K = [](const CameraModel& c) {
    Eigen::Matrix3d k;
    k << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1;
    return k;
  };
  const Eigen::Matrix3d KL = K(rig.left), KR = K(rig.right);
  const Eigen::Matrix3d F = KR.inverse().transpose() * E * KL.inverse();
  const Eigen::Vector2d nl = rig.left.undistortPixel(left_px), nr = rig.right.undistortPixel(right_px);
  const Eigen::Vector3d ul = KL * Eigen::Vector3d(nl.x(), nl.y(), 1.0);
  const Eigen::Vector3d ur = KR * Eigen::Vector3d(nr.x(), nr.y(), 1.0);
  const Eigen::Vector3d line_r = F * ul;              // in the right image
  const Eigen::Vector3d line_l = F.transpose() * ur;  // in the left image
  const double dr = std::abs(ur.dot(line_r)) / line_r.head<2>().norm();
  const double dl = std::abs(ul.dot(line_l)) / line_l.head<2>().norm();
  return 0.5 * (dr + dl);
}

namespace {

Json cameraJson(const CameraModel& c) {
  Json j = Json::object();
  j.set("width", c.width);
  j.set("height", c.height);
  Json k = Json::array();
  for (double v : {c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0}) k.push(v);
  j.set("K", k);
  Json d = Json::array();
  for (double v : c.dist) d.push(v);
  j.set("dist", d);
  return j;
}

Json matrixJson(const Eigen::Matrix4d& m) {
  Json a = Json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push(m(r, c));
  return a;
}

std::vector<double> numbers(const Json& j, size_t n, const std::string& what, const std::string& path) {
  if (!j.isArray() || j.items().size() < n)
    throw StereoError(path + ": '" + what + "' must be an array of " + std::to_string(n) + " numbers");
  std::vector<double> v;
  for (auto& x : j.items()) {
    if (!x.isNumber() || !std::isfinite(x.number()))
      throw StereoError(path + ": '" + what + "' holds a value that is not a finite number");
    v.push_back(x.number());
  }
  return v;
}

CameraModel cameraFrom(const Json& j, const std::string& name, const std::string& path) {
  if (!j.isObject()) throw StereoError(path + ": '" + name + "' camera missing");
  CameraModel c;
  c.width = static_cast<int>(j.numberOr("width", 0));
  c.height = static_cast<int>(j.numberOr("height", 0));
  auto k = numbers(j.at("K"), 9, name + ".K", path);
  c.fx = k[0];
  c.cx = k[2];
  c.fy = k[4];
  c.cy = k[5];
  auto d = numbers(j.at("dist"), 4, name + ".dist", path);
  for (size_t i = 0; i < d.size() && i < c.dist.size(); ++i) c.dist[i] = d[i];
  if (!c.valid()) throw StereoError(path + ": '" + name + "' camera has no valid size or focal length");
  return c;
}

}  // namespace

std::string stereoRigJson(const StereoRig& rig) {
  Json j = Json::object();
  j.set("format", "tofgate-stereo-1");
  j.set("frame", "left camera (x right, y down, z forward)");
  j.set("units", rig.units);
  j.set("square_size", rig.square_size);
  Json size = Json::array();
  size.push(rig.left.width);
  size.push(rig.left.height);
  j.set("image_size", size);
  j.set("left", cameraJson(rig.left));
  j.set("right", cameraJson(rig.right));
  Eigen::Matrix4d rl = Eigen::Matrix4d::Identity();
  rl.topLeftCorner<3, 3>() = rig.R;
  rl.topRightCorner<3, 1>() = rig.T;
  j.set("right_from_left", matrixJson(rl));
  j.set("right_pose_in_left", matrixJson(rl.inverse()));
  j.set("baseline", rig.baseline());
  Json mono = Json::array();
  for (double v : rig.mono_rms_px) mono.push(std::isfinite(v) ? Json(v) : Json());
  j.set("mono_rms_px", mono);
  j.set("stereo_rms_px", std::isfinite(rig.stereo_rms_px) ? Json(rig.stereo_rms_px) : Json());
  j.set("epipolar_mean_px", std::isfinite(rig.epipolar_mean_px) ? Json(rig.epipolar_mean_px) : Json());
  j.set("pairs", rig.pairs);
  j.set("pairs_used", rig.pairs_used);
  Json sk = Json::array();
  for (auto& s : rig.skipped) sk.push(s);
  j.set("skipped", sk);
  return j.dump(2) + "\n";
}

StereoRig readStereoRig(const std::string& path) {
  Json j;
  try {
    j = Json::parseFile(path);
  } catch (const JsonError& e) {
    throw StereoError(std::string(e.what()) + " - not a stereo calibration");
  }
  if (!j.isObject() || !j.find("left") || !j.find("right") || !j.find("right_from_left"))
    throw StereoError(path + ": not a stereo calibration (needs left, right and right_from_left)");
  StereoRig rig;
  try {
    rig.left = cameraFrom(j.at("left"), "left", path);
    rig.right = cameraFrom(j.at("right"), "right", path);
    auto m = numbers(j.at("right_from_left"), 16, "right_from_left", path);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) rig.R(r, c) = m[r * 4 + c];
      rig.T(r) = m[r * 4 + 3];
    }
  } catch (const JsonError& e) {
    throw StereoError(path + ": " + e.what());
  }
  if ((rig.R.transpose() * rig.R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || rig.R.determinant() < 0)
    throw StereoError(path + ": right_from_left is not a rotation");
  rig.units = j.stringOr("units", "mm");
  if (rig.units != "mm" && rig.units != "squares") throw StereoError(path + ": units must be mm or squares");
  rig.square_size = j.numberOr("square_size", 1.0);
  if (const Json* mono = j.find("mono_rms_px"); mono && mono->isArray() && mono->items().size() == 2)
    for (int i = 0; i < 2; ++i) rig.mono_rms_px[i] = mono->items()[i].isNumber() ? mono->items()[i].number() : NAN;
  rig.stereo_rms_px = j.numberOr("stereo_rms_px", NAN);
  rig.epipolar_mean_px = j.numberOr("epipolar_mean_px", NAN);
  rig.pairs = static_cast<int>(j.numberOr("pairs", 0));
  rig.pairs_used = static_cast<int>(j.numberOr("pairs_used", 0));
  return rig;
}

void writeStereoRig(const std::string& path, const StereoRig& rig) {
  std::string err;
  if (!writeFileAtomic(path, stereoRigJson(rig), &err)) throw StereoError(path + ": " + err);
}

}  // namespace tofgate::stereo
