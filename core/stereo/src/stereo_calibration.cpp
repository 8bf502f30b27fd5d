// OpenCV (core, imgproc, imgcodecs, calib3d) is used here and nowhere else in the project.
#include "tofgate/stereo/stereo_calibration.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>

#include <Eigen/Dense>

namespace tofgate::stereo {

namespace fs = std::filesystem;

bool parseBoardSpec(const std::string& s, BoardSpec* out) {
  static const std::regex re("^([0-9]{1,2})x([0-9]{1,2})$");
  std::smatch m;
  if (!std::regex_match(s, m, re)) return false;
  const int c = std::stoi(m[1]), r = std::stoi(m[2]);
  if (c < 2 || r < 2 || c > 64 || r > 64) return false;
  out->cols = c;
  out->rows = r;
  return true;
}

GreyImage readGreyImage(const std::string& path) {
  if (!fs::exists(path)) throw StereoError(path + ": no such file");
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    throw StereoError(path + ": cannot be read as an image (" + e.what() + ")");
  }
  if (m.empty() || m.type() != CV_8UC1) throw StereoError(path + ": not a readable image (corrupt or unknown format)");
  GreyImage g(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) std::copy(m.ptr<std::uint8_t>(y), m.ptr<std::uint8_t>(y) + m.cols, &g.at(0, y));
  return g;
}

void writeGreyImagePng(const std::string& path, const GreyImage& img) {
  cv::Mat m(img.height, img.width, CV_8UC1, const_cast<std::uint8_t*>(img.pixels.data()));
  bool ok = false;
  try {
    ok = cv::imwrite(path, m);
  } catch (const cv::Exception& e) {
    throw StereoError(path + ": cannot be written (" + e.what() + ")");
  }
  if (!ok) throw StereoError(path + ": cannot be written");
}

namespace {

cv::Mat asMat(const GreyImage& img) {
  return cv::Mat(img.height, img.width, CV_8UC1, const_cast<std::uint8_t*>(img.pixels.data()));
}

// Mean grey level around the centre of the quad of corners (r, c), (r, c+1), (r+1, c), (r+1, c+1).
double quadMean(const cv::Mat& m, const std::vector<cv::Point2f>& p, int cols, int r, int c) {
  const cv::Point2f q =
      (p[r * cols + c] + p[r * cols + c + 1] + p[(r + 1) * cols + c] + p[(r + 1) * cols + c + 1]) * 0.25f;
  double s = 0;
  int n = 0;
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) {
      const int x = static_cast<int>(std::lround(q.x)) + dx, y = static_cast<int>(std::lround(q.y)) + dy;
      if (x < 0 || y < 0 || x >= m.cols || y >= m.rows) continue;
      s += m.at<std::uint8_t>(y, x);
      ++n;
    }
  return n ? s / n : 0.0;
}

// Reorders OpenCV's corners into the canonical ids of the header.
void canonicalise(const cv::Mat& m, std::vector<cv::Point2f>& p, int cols, int rows) {
  auto at = [&](int r, int c) { return p[r * cols + c]; };
  const cv::Point2f dc = at(0, 1) - at(0, 0), dr = at(1, 0) - at(0, 0);
  if (dc.x * dr.y - dc.y * dr.x < 0) {  // mirrored: flip the rows
    std::vector<cv::Point2f> q(p.size());
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) q[r * cols + c] = p[(rows - 1 - r) * cols + c];
    p.swap(q);
  }
  const bool distinguishable = ((cols + 1) % 2) != ((rows + 1) % 2);
  if (distinguishable && cols >= 3 && quadMean(m, p, cols, 0, 0) > quadMean(m, p, cols, 0, 1))
    std::reverse(p.begin(), p.end());  // 180 deg: the first square must be a dark one
}

double minSpacing(const std::vector<cv::Point2f>& p, int cols, int rows) {
  double s = 1e9;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      if (c + 1 < cols) s = std::min<double>(s, cv::norm(p[r * cols + c + 1] - p[r * cols + c]));
      if (r + 1 < rows) s = std::min<double>(s, cv::norm(p[(r + 1) * cols + c] - p[r * cols + c]));
    }
  return s;
}

// Sub-pixel saddle point (Lucchese & Mancera 2002): on the image smoothed with a Gaussian of
// sigma, a quadratic z = a x^2 + b xy + c y^2 + d x + e y + f is fitted by least squares over a
// (2 half + 1)^2 window and the corner is its saddle, where the gradient vanishes. A smoothed
// chessboard corner is point-symmetric about the true corner, so the saddle is unbiased;
// cornerSubPix's gradient-orthogonality estimate left 0.05 px RMS on ideal, exactly
// anti-aliased synthetic boards (its step is limited by the window's gradient sampling).
bool refineSaddle(const cv::Mat& smooth, cv::Point2f& p, int half) {
  // The window is centred on the current estimate (bilinear samples of the smooth image), so
  // that at the fixed point the samples are symmetric about it: a grid fixed to the pixels
  // would make the fit's bias depend on the corner's sub-pixel phase (pixel locking).
  auto sample = [&](double x, double y) {
    const int xi = static_cast<int>(std::floor(x)), yi = static_cast<int>(std::floor(y));
    const double fx = x - xi, fy = y - yi;
    const float* r0 = smooth.ptr<float>(yi);
    const float* r1 = smooth.ptr<float>(yi + 1);
    return (1 - fy) * ((1 - fx) * r0[xi] + fx * r0[xi + 1]) + fy * ((1 - fx) * r1[xi] + fx * r1[xi + 1]);
  };
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
  for (int dy = -half; dy <= half; ++dy)
    for (int dx = -half; dx <= half; ++dx) {
      Eigen::Matrix<double, 6, 1> phi;
      phi << dx * dx, dx * dy, dy * dy, dx, dy, 1.0;
      A += phi * phi.transpose();
    }
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> solver(A);
  double x = p.x, y = p.y;
  for (int it = 0; it < 30; ++it) {
    if (x - half < 1 || y - half < 1 || x + half >= smooth.cols - 2 || y + half >= smooth.rows - 2) return false;
    Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
    for (int dy = -half; dy <= half; ++dy)
      for (int dx = -half; dx <= half; ++dx) {
        Eigen::Matrix<double, 6, 1> phi;
        phi << dx * dx, dx * dy, dy * dy, dx, dy, 1.0;
        rhs += phi * sample(x + dx, y + dy);
      }
    const Eigen::Matrix<double, 6, 1> q = solver.solve(rhs);
    Eigen::Matrix2d H;
    H << 2 * q(0), q(1), q(1), 2 * q(2);
    if (H.determinant() >= 0) return false;  // not a saddle
    const Eigen::Vector2d s = H.fullPivLu().solve(-Eigen::Vector2d(q(3), q(4)));
    if (!s.allFinite() || s.norm() > half) return false;
    x += s.x();
    y += s.y();
    if (s.norm() < 1e-4) break;
  }
  p = cv::Point2f(static_cast<float>(x), static_cast<float>(y));
  return true;
}

}  // namespace

BoardDetection detectBoard(const GreyImage& img, const BoardSpec& board) {
  BoardDetection d;
  if (img.width < 8 || img.height < 8) return d;
  const cv::Mat m = asMat(img);
  const cv::Size size(board.cols, board.rows);
  std::vector<cv::Point2f> p;
  bool found = cv::findChessboardCorners(m, size, p, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  if (found) {
    // Search window about a third of the smallest corner spacing: large enough to average the
    // edge gradients, small enough not to reach the neighbouring corners.
    const int half = std::clamp(static_cast<int>(minSpacing(p, board.cols, board.rows) * 0.35), 2, 11);
    cv::cornerSubPix(m, p, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 500, 1e-10));
    d.method = "classic";
    // Final refinement: the saddle of the smoothed image, window and blur scaled to the board.
    const double spacing = minSpacing(p, board.cols, board.rows);
    const double sigma = std::clamp(0.1 * spacing, 1.2, 4.0);
    const int win = std::clamp(static_cast<int>(std::lround(1.5 * sigma)), 2, 8);
    cv::Mat f, smooth;
    m.convertTo(f, CV_32F);
    cv::GaussianBlur(f, smooth, cv::Size(0, 0), sigma);
    for (auto& q : p) {
      cv::Point2f r = q;
      if (refineSaddle(smooth, r, win) && cv::norm(r - q) < 1.0) q = r;
    }
  } else {
    found = cv::findChessboardCornersSB(m, size, p,
                                        cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY);
    d.method = "sector";
  }
  if (!found || static_cast<int>(p.size()) != board.corners()) return d;
  canonicalise(m, p, board.cols, board.rows);
  d.found = true;
  d.corners.reserve(p.size());
  for (auto& q : p) d.corners.emplace_back(q.x, q.y);
  return d;
}

std::vector<StereoPairFiles> findStereoPairs(const std::string& dir) {
  if (!fs::is_directory(dir)) throw StereoError(dir + ": not a directory");
  static const std::regex re("^(left|right)([0-9A-Za-z_-]*)\\.(png|jpg|jpeg|pgm|bmp|tif|tiff)$", std::regex::icase);
  std::map<std::string, StereoPairFiles> by_key;
  for (auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    std::smatch m;
    if (!std::regex_match(name, m, re)) continue;
    std::string side = m[1];
    std::transform(side.begin(), side.end(), side.begin(), ::tolower);
    auto& pf = by_key[m[2]];
    (side == "left" ? pf.left : pf.right) = e.path().string();
  }
  std::vector<StereoPairFiles> out;
  for (auto& [key, pf] : by_key) {
    if (pf.right.empty()) throw StereoError(pf.left + ": no right image for it (right" + key + ".*)");
    if (pf.left.empty()) throw StereoError(pf.right + ": no left image for it (left" + key + ".*)");
    out.push_back(pf);
  }
  if (out.empty()) throw StereoError(dir + ": no leftNN / rightNN image pairs");
  return out;
}

namespace {

CameraModel modelFrom(const cv::Mat& K, const cv::Mat& D, cv::Size size) {
  CameraModel c;
  c.width = size.width;
  c.height = size.height;
  c.fx = K.at<double>(0, 0);
  c.fy = K.at<double>(1, 1);
  c.cx = K.at<double>(0, 2);
  c.cy = K.at<double>(1, 2);
  for (int i = 0; i < std::min<int>(8, static_cast<int>(D.total())); ++i) c.dist[i] = D.at<double>(i);
  return c;
}

}  // namespace

StereoRig calibrateStereo(const std::vector<StereoPairFiles>& pairs, const BoardSpec& board, const std::string& units) {
  if (pairs.empty()) throw StereoError("stereo calibration: no image pairs");
  StereoRig rig;
  rig.units = units;
  rig.square_size = board.square;
  rig.pairs = static_cast<int>(pairs.size());
  std::vector<cv::Point3f> object;
  for (int r = 0; r < board.rows; ++r)
    for (int c = 0; c < board.cols; ++c)
      object.emplace_back(static_cast<float>(c * board.square), static_cast<float>(r * board.square), 0.f);
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> pl, pr;
  cv::Size size;
  std::string size_file;
  for (auto& pf : pairs) {
    const GreyImage L = readGreyImage(pf.left), R = readGreyImage(pf.right);
    if (L.width != R.width || L.height != R.height)
      throw StereoError(pf.right + ": image size " + std::to_string(R.width) + "x" + std::to_string(R.height) +
                        " differs from " + pf.left + " (" + std::to_string(L.width) + "x" + std::to_string(L.height) +
                        ")");
    if (size.width == 0) {
      size = cv::Size(L.width, L.height);
      size_file = pf.left;
    } else if (size != cv::Size(L.width, L.height)) {
      throw StereoError(pf.left + ": image size " + std::to_string(L.width) + "x" + std::to_string(L.height) +
                        " differs from " + size_file + " (" + std::to_string(size.width) + "x" +
                        std::to_string(size.height) + ")");
    }
    const BoardDetection dl = detectBoard(L, board), dr = detectBoard(R, board);
    if (!dl.found || !dr.found) {
      const std::string which =
          !dl.found && !dr.found ? pf.left + " and " + pf.right : (!dl.found ? pf.left : pf.right);
      rig.skipped.push_back(fs::path(pf.left).filename().string() + ": board " + std::to_string(board.cols) + "x" +
                            std::to_string(board.rows) + " not found in " + which);
      continue;
    }
    obj.push_back(object);
    pl.emplace_back();
    pr.emplace_back();
    for (auto& q : dl.corners) pl.back().emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()));
    for (auto& q : dr.corners) pr.back().emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()));
  }
  rig.pairs_used = static_cast<int>(obj.size());
  if (rig.pairs_used < 3)
    throw StereoError("stereo calibration: the " + std::to_string(board.cols) + "x" + std::to_string(board.rows) +
                      " board was found in both images of only " + std::to_string(rig.pairs_used) + " of " +
                      std::to_string(pairs.size()) + " pairs (need >= 3; is --board right?)");
  // Each camera alone first, then everything jointly from that start. Radial k1, k2 only: k3
  // and the tangential terms fixed at 0. With the narrow fields of view of tracking cameras
  // they are not determined by a board and trade off against k1, k2 and the principal point -
  // measured on the simulated rig (26 deg, 20 poses, 0.05 px): k3 free -> k3 = 7.7, cx off by
  // 3 px; tangential free -> projected corners 0.56-0.63 mm RMS instead of 0.19-0.29 mm. The
  // real pairs fit as well without them (stereo RMS 0.195 -> 0.189 px).
  cv::Mat KL, DL, KR, DR, R, T, E, F;
  std::vector<cv::Mat> rv, tv;
  const cv::TermCriteria crit(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-10);
  const int flags = cv::CALIB_FIX_K3 | cv::CALIB_ZERO_TANGENT_DIST;
  rig.mono_rms_px[0] = cv::calibrateCamera(obj, pl, size, KL, DL, rv, tv, flags, crit);
  rig.mono_rms_px[1] = cv::calibrateCamera(obj, pr, size, KR, DR, rv, tv, flags, crit);
  rig.stereo_rms_px =
      cv::stereoCalibrate(obj, pl, pr, KL, DL, KR, DR, size, R, T, E, F, cv::CALIB_USE_INTRINSIC_GUESS | flags, crit);
  rig.left = modelFrom(KL, DL, size);
  rig.right = modelFrom(KR, DR, size);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rig.R(r, c) = R.at<double>(r, c);
    rig.T(r) = T.at<double>(r);
  }
  double sum = 0;
  size_t n = 0;
  for (size_t v = 0; v < pl.size(); ++v)
    for (size_t i = 0; i < pl[v].size(); ++i) {
      sum += epipolarDistancePx(rig, Eigen::Vector2d(pl[v][i].x, pl[v][i].y), Eigen::Vector2d(pr[v][i].x, pr[v][i].y));
      ++n;
    }
  rig.epipolar_mean_px = n ? sum / n : NAN;
  return rig;
}

BoardPairCorners detectBoardPair(const StereoRig& rig, const std::string& left_path, const std::string& right_path,
                                 const BoardSpec& board) {
  const GreyImage L = readGreyImage(left_path), R = readGreyImage(right_path);
  auto check = [](const GreyImage& g, const CameraModel& c, const std::string& path, const char* side) {
    if (g.width != c.width || g.height != c.height)
      throw StereoError(path + ": image size " + std::to_string(g.width) + "x" + std::to_string(g.height) +
                        " is not the " + side + " camera's calibrated size " + std::to_string(c.width) + "x" +
                        std::to_string(c.height) + " (a calibration of another rig?)");
  };
  check(L, rig.left, left_path, "left");
  check(R, rig.right, right_path, "right");
  const BoardDetection dl = detectBoard(L, board), dr = detectBoard(R, board);
  BoardPairCorners out;
  out.left_method = dl.found ? dl.method : "not found";
  out.right_method = dr.found ? dr.method : "not found";
  if (!dl.found || !dr.found) return out;
  for (int i = 0; i < board.corners(); ++i) {
    out.ids.push_back(i);
    out.left.push_back(dl.corners[i]);
    out.right.push_back(dr.corners[i]);
  }
  return out;
}

}  // namespace tofgate::stereo
