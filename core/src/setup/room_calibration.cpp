#include "tofgate/setup/room_calibration.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "tofgate/registration/horn.h"

namespace tofgate::setup {

namespace {

using Vec3 = Eigen::Vector3d;

/// Least-squares plane n.p = d through the points (n unit), 3-sigma trimmed twice.
bool fitPlane(const std::vector<Vec3>& pts, Vec3* n, double* d, double* rms, size_t* used) {
  std::vector<char> in(pts.size(), 1);
  for (int pass = 0; pass < 3; ++pass) {
    Vec3 c = Vec3::Zero();
    size_t m = 0;
    for (size_t i = 0; i < pts.size(); ++i)
      if (in[i]) {
        c += pts[i];
        ++m;
      }
    if (m < 10) return false;
    c /= static_cast<double>(m);
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < pts.size(); ++i)
      if (in[i]) C += (pts[i] - c) * (pts[i] - c).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    *n = es.eigenvectors().col(0);
    *d = n->dot(c);
    double ss = 0;
    for (size_t i = 0; i < pts.size(); ++i)
      if (in[i]) ss += std::pow(n->dot(pts[i]) - *d, 2);
    *rms = std::sqrt(ss / static_cast<double>(m));
    *used = m;
    if (pass == 2) break;
    for (size_t i = 0; i < pts.size(); ++i) in[i] = std::fabs(n->dot(pts[i]) - *d) <= 3 * *rms;
  }
  return true;
}

/// Amplitude at (u, v) (bilinear over valid pixels); NAN outside the image.
double amplitudeAt(const Frame& f, double u, double v) {
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  if (u0 < 0 || v0 < 0 || u0 + 1 >= f.width || v0 + 1 >= f.height) return NAN;
  const double a = u - u0, b = v - v0;
  auto A = [&](int x, int y) { return static_cast<double>(f.amplitude[static_cast<size_t>(y) * f.width + x]); };
  return (1 - a) * (1 - b) * A(u0, v0) + a * (1 - b) * A(u0 + 1, v0) + (1 - a) * b * A(u0, v0 + 1) +
         a * b * A(u0 + 1, v0 + 1);
}

}  // namespace

BoardRoomFit roomFromBoard(const Frame& f, const std::vector<Eigen::Vector2d>& corners_px, const BoardPlacement& b) {
  const size_t n = static_cast<size_t>(b.cols) * static_cast<size_t>(b.rows);
  if (b.cols < 2 || b.rows < 2 || !(b.square_mm > 0))
    throw SetupError("room calibration: the board needs at least 2x2 inner corners and a positive square size");
  if ((b.cols + b.rows) % 2 == 0)
    throw SetupError("room calibration: a board of " + std::to_string(b.cols) + "x" + std::to_string(b.rows) +
                     " inner corners looks the same turned by 180 degrees; use one with cols + rows odd (e.g. 8x5)");
  if (corners_px.size() != n)
    throw SetupError("room calibration: " + std::to_string(corners_px.size()) + " corners for a board of " +
                     std::to_string(n));
  if (!f.intrinsics.valid()) throw SetupError("room calibration: the frame has no camera intrinsics");
  // The board's pixels: inside the corner grid's bounding box shrunk by nothing (the grid is
  // a convex quadrilateral in the image; its box errs towards the margin, still board).
  double u_lo = 1e9, u_hi = -1e9, v_lo = 1e9, v_hi = -1e9;
  for (auto& c : corners_px) {
    u_lo = std::min(u_lo, c.x());
    u_hi = std::max(u_hi, c.x());
    v_lo = std::min(v_lo, c.y());
    v_hi = std::max(v_hi, c.y());
  }
  // Only pixels inside the quadrilateral of the four outer corners.
  const Eigen::Vector2d Q[4] = {corners_px[0], corners_px[static_cast<size_t>(b.cols - 1)], corners_px[n - 1],
                                corners_px[n - static_cast<size_t>(b.cols)]};
  auto inside = [&](double u, double v) {
    int sign = 0;
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d& p = Q[k];
      const Eigen::Vector2d& q = Q[(k + 1) % 4];
      const double c = (q.x() - p.x()) * (v - p.y()) - (q.y() - p.y()) * (u - p.x());
      const int s = c > 0 ? 1 : -1;
      if (sign == 0) sign = s;
      if (s != sign) return false;
    }
    return true;
  };
  std::vector<Vec3> pts;
  for (int v = std::max(0, static_cast<int>(v_lo)); v <= std::min(f.height - 1, static_cast<int>(v_hi) + 1); ++v)
    for (int u = std::max(0, static_cast<int>(u_lo)); u <= std::min(f.width - 1, static_cast<int>(u_hi) + 1); ++u) {
      const Point3f& p = f.points[static_cast<size_t>(v) * f.width + u];
      if (p.valid() && inside(u, v)) pts.push_back(1e3 * Vec3(p.x, p.y, p.z));
    }
  BoardRoomFit out;
  Vec3 nrm;
  double dpl = 0;
  if (!fitPlane(pts, &nrm, &dpl, &out.plane_rms_mm, &out.plane_pixels))
    throw SetupError("room calibration: only " + std::to_string(pts.size()) +
                     " valid depth pixels inside the board's corners (at least 10 needed)");
  // Corners: pixel rays onto the plane (camera, mm).
  std::vector<Vec3> cam(n);
  for (size_t i = 0; i < n; ++i) {
    const Vec3 r((corners_px[i].x() - f.intrinsics.cx) / f.intrinsics.fx,
                 (corners_px[i].y() - f.intrinsics.cy) / f.intrinsics.fy, 1.0);
    const double den = nrm.dot(r);
    if (std::fabs(den) < 1e-9) throw SetupError("room calibration: the board is seen edge-on");
    cam[i] = r * (dpl / den);
  }
  // The four orders: (col, row) as reported, reversed along cols, along rows, or both.
  double best = 1e300;
  bool any_above = false;
  for (int flip = 0; flip < 4; ++flip) {
    std::vector<Vec3> room(n);
    for (int r = 0; r < b.rows; ++r)
      for (int c = 0; c < b.cols; ++c) {
        const int cc = (flip & 1) ? b.cols - 1 - c : c, rr = (flip & 2) ? b.rows - 1 - r : r;
        room[static_cast<size_t>(r) * b.cols + c] = b.origin_room_mm + b.square_mm * Vec3(cc, rr, 0);
      }
    double fre_m = 0;
    RigidTransform T;
    try {
      T = hornRigid(room, cam, &fre_m);  // mm in, mm out (hornRigid is unit-free)
    } catch (const RegistrationError& e) {
      throw SetupError(std::string("room calibration: ") + e.what());
    }
    // The camera in the room must be above the board (room Z up).
    const Vec3 camera_in_room = -T.R.transpose() * T.t;
    if (camera_in_room.z() <= b.origin_room_mm.z()) continue;
    any_above = true;
    // The square outside the first corner (room (-1/2, -1/2) squares from the origin) is black,
    // its opposite outer square (beyond the last corner) white.
    auto pix = [&](const Vec3& room_p) {
      const Vec3 p = T.R * room_p + T.t;
      return Eigen::Vector2d(f.intrinsics.fx * p.x() / p.z() + f.intrinsics.cx,
                             f.intrinsics.fy * p.y() / p.z() + f.intrinsics.cy);
    };
    const Eigen::Vector2d dark = pix(b.origin_room_mm + b.square_mm * Vec3(-0.5, -0.5, 0));
    const Eigen::Vector2d light = pix(b.origin_room_mm + b.square_mm * Vec3(b.cols - 0.5, b.rows - 0.5, 0));
    const double ad = amplitudeAt(f, dark.x(), dark.y()), al = amplitudeAt(f, light.x(), light.y());
    if (!(ad < al)) continue;
    double sum = 0, worst = 0;
    for (size_t i = 0; i < n; ++i) {
      const double e = (T.apply(room[i]) - cam[i]).norm();
      sum += e * e;
      worst = std::max(worst, e);
    }
    const double rms = std::sqrt(sum / static_cast<double>(n));
    if (rms >= best) continue;
    best = rms;
    out.room.camera_from_room_m = Eigen::Isometry3d::Identity();
    out.room.camera_from_room_m.linear() = T.R;
    out.room.camera_from_room_m.translation() = 1e-3 * T.t;
    out.room.residual_mm = rms;
    out.max_corner_residual_mm = worst;
  }
  if (!any_above) throw SetupError("room calibration: no order of the corners puts the camera above the board");
  if (best == 1e300)
    throw SetupError(
        "room calibration: the board's first corner cannot be told from its last (the square outside "
        "the first corner must be black and the one outside the last white; amplitude too flat?)");
  out.room.method = "chessboard " + std::to_string(b.cols) + "x" + std::to_string(b.rows) + " inner corners, " +
                    std::to_string(b.square_mm) + " mm squares, in the ToF amplitude; board plane from the depth";
  return out;
}

RoomCalibration roomFromTrackedTool(const Eigen::Isometry3d& camera_from_tracker_m,
                                    const std::vector<Eigen::Isometry3d>& tracker_from_tool_m,
                                    const Eigen::Vector3d& tool_origin_room_mm) {
  if (tracker_from_tool_m.empty()) throw SetupError("room calibration: no sample of the tool at the isocentre");
  // The mean pose: origins averaged, rotations by the (re-orthonormalised) mean matrix.
  Vec3 t = Vec3::Zero();
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (auto& T : tracker_from_tool_m) {
    t += T.translation();
    M += T.linear();
  }
  t /= static_cast<double>(tracker_from_tool_m.size());
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
  if (R.determinant() < 0) {
    Eigen::Matrix3d U = svd.matrixU();
    U.col(2) *= -1;
    R = U * svd.matrixV().transpose();
  }
  double ss = 0;
  for (auto& T : tracker_from_tool_m) ss += (T.translation() - t).squaredNorm();
  Eigen::Isometry3d tracker_from_tool = Eigen::Isometry3d::Identity();
  tracker_from_tool.linear() = R;
  tracker_from_tool.translation() = t;
  // room = tool shifted by the tool origin's room position: tool_from_room maps room p to p - o.
  Eigen::Isometry3d tool_from_room = Eigen::Isometry3d::Identity();
  tool_from_room.translation() = -1e-3 * tool_origin_room_mm;
  RoomCalibration r;
  r.camera_from_room_m = camera_from_tracker_m * tracker_from_tool * tool_from_room;
  r.residual_mm = 1e3 * std::sqrt(ss / static_cast<double>(tracker_from_tool_m.size()));
  r.method = "tracked tool at the isocentre (" + std::to_string(tracker_from_tool_m.size()) +
             " samples) through the ToF-tracker calibration";
  return r;
}

}  // namespace tofgate::setup
