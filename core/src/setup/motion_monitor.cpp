#include "tofgate/setup/motion_monitor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_set>

#include "icp_core.h"

namespace tofgate::setup {

namespace {

using Vec3 = Eigen::Vector3d;
using detail::Correspondence;
using detail::medianOf;
constexpr double kPi = 3.14159265358979323846;

/// One vertex per cube of edge mm (the first met), with its normal and usability.
SetupReference thinned(const SetupReference& ref, double mm) {
  SetupReference out;
  out.description = ref.description;
  std::unordered_set<std::uint64_t> seen;
  seen.reserve(ref.points.size());
  // The cube's three indices (within +-2^20 cubes of the isocentre) packed into one key.
  auto idx = [mm](double v) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(v / mm)) + (1 << 20)) & 0x1fffffu;
  };
  for (size_t i = 0; i < ref.points.size(); ++i) {
    const Vec3& p = ref.points[i];
    if (!seen.insert((idx(p.x()) << 42) | (idx(p.y()) << 21) | idx(p.z())).second) continue;
    out.points.push_back(p);
    out.normals.push_back(ref.normals[i]);
    out.usable.push_back(ref.usable[i]);
  }
  return out;
}

}  // namespace

struct MotionMonitor::Impl {
  explicit Impl(const MonitorSetup& s) : full(*s.reference) {}
  const SetupReference& full;  // the setup registration's (cold starts)
  SetupReference ref;          // thinned for the model map (built at the first frame)
  bool ref_built = false;
  int W = 0, H = 0;
  // Pose: live -> reference (the inverse of patient_from_reference).
  bool have_pose = false, have_good = false;
  Eigen::Isometry3d A = Eigen::Isometry3d::Identity(), last_good = Eigen::Isometry3d::Identity();
  int sub_stride = 0;  // every sub_stride-th pixel (0: fixed by the next warm frame)
  double last_cold_t = -std::numeric_limits<double>::infinity();
  std::string cold_error;
  int bad_frames = 0;
  // Learning the breathing coupling.
  bool learning = false, learned = false;
  double learn_t0 = 0;
  std::vector<double> times, rms_l, inl_l;
  double base_rms = NAN, base_inliers = NAN;
  std::vector<Pose6> raws;
  std::vector<double> surr;  // the breathing surrogate of each learning frame
  // The breathing surrogate's baseline: per pixel the live point (reference frame) and normal at
  // the learning start, for the body surface outside the reference.
  std::vector<Vec3> base_q, base_n;
  // Each raw number's breathing coupling: k1 per mm of surrogate (above end-exhale), k2 per mm^2
  // (the robust fit's response is not quite linear: Huber weights, gates).
  double k[6] = {0, 0, 0, 0, 0, 0}, k2[6] = {0, 0, 0, 0, 0, 0};
  double d_ex = 0;                                 // the surrogate at end-exhale
  std::vector<Eigen::Matrix<double, 6, 1>> rdiag;  // the learning frames' predicted variances
  double cov_scale = 1.0;
  bool have_surrogate = false;
  std::vector<int> visible;  // the thinned vertices that can be seen (fixed at each cold start)
  std::vector<int> model;    // per pixel the thinned reference vertex seen there
  std::vector<float> zbuf;
  // The filter of the deviation (Pose6 order: lat, long, vert mm, pitch, roll, yaw degrees).
  bool filter_on = false;
  int outside = 0;  // frames running beyond the innovation test
  double filter_t = 0;
  Eigen::Matrix<double, 6, 1> x = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 6> P = Eigen::Matrix<double, 6, 6>::Identity();

  double refMinZ = 0;  // the reference's lowest point (the couch top), reference frame
  // The surrogate's pixels and baseline.
  std::vector<int> base_cnt;
  int base_frames = 0;
  std::vector<size_t> spix;
  std::vector<int> spix_of;
  std::vector<std::vector<float>> emaps;  // per learning frame after the baseline, e_i per surrogate pixel
  std::vector<float> gain, emean;         // per surrogate pixel

  double matched(const std::vector<float>& ev) const {
    double num = 0, den = 0, all = 0;
    for (size_t q = 0; q < ev.size(); ++q) {
      if (!std::isfinite(gain[q])) continue;
      all += gain[q] * gain[q];
      if (!std::isfinite(ev[q])) continue;
      num += gain[q] * (ev[q] - emean[q]);
      den += gain[q] * gain[q];
    }
    return den > 0.3 * all && den > 0 ? num / den : NAN;
  }
  void learnGains() {
    // The learning frames that have a surrogate are the last emaps.size() ones.
    const size_t F = emaps.size(), off = surr.size() - F, Q = spix.size();
    gain.assign(Q, NAN);
    emean.assign(Q, NAN);
    if (F < 20 || Q == 0) {
      gain.clear();
      return;
    }
    double dm = 0;
    size_t nd = 0;
    for (size_t f = 0; f < F; ++f)
      if (std::isfinite(surr[off + f])) dm += surr[off + f], ++nd;
    if (nd < 20) {
      gain.clear();
      return;
    }
    dm /= static_cast<double>(nd);
    size_t good = 0;
    for (size_t q = 0; q < Q; ++q) {
      double se = 0, n = 0;
      for (size_t f = 0; f < F; ++f)
        if (std::isfinite(emaps[f][q]) && std::isfinite(surr[off + f])) se += emaps[f][q], n += 1;
      if (n < 0.7 * F) continue;
      const double em = se / n;
      double sxy = 0, sxx = 0;
      for (size_t f = 0; f < F; ++f)
        if (std::isfinite(emaps[f][q]) && std::isfinite(surr[off + f])) {
          const double x = surr[off + f] - dm;
          sxy += x * (emaps[f][q] - em);
          sxx += x * x;
        }
      if (!(sxx > 0)) continue;
      gain[q] = static_cast<float>(sxy / sxx);
      emean[q] = static_cast<float>(em);
      ++good;
    }
    if (good < 50) {
      gain.clear();
      return;
    }
    for (size_t f = 0; f < F; ++f) surr[off + f] = matched(emaps[f]);
    for (size_t f = 0; f < off; ++f) surr[f] = NAN;
    emaps.clear();
  }
};

MotionMonitor::MotionMonitor(MonitorSetup setup) : setup_(std::move(setup)) {
  if (!setup_.reference || setup_.reference->usableCount() == 0)
    throw SetupError("the motion monitor needs a reference with usable vertices");
  impl_ = std::make_unique<Impl>(setup_);
}

MotionMonitor::~MotionMonitor() = default;

void MotionMonitor::reset() { impl_ = std::make_unique<Impl>(setup_); }

DeviationSample MotionMonitor::process(const Frame& f) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  const MonitorParams& prm = setup_.params;
  DeviationSample out;
  out.t_s = f.timestamp_s;
  out.camera_from_room_m = setup_.camera_from_room_m;
  auto finish = [&](DeviationSample& o) -> DeviationSample& {
    o.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return o;
  };
  auto notMatched = [&](const std::string& why) -> DeviationSample& {
    out.state = MonitorState::NotMatched;
    out.valid = false;
    out.message = why;
    if (m.have_good) m.A = m.last_good;            // the pose from before (staff or a hand may have pulled it)
    if (++m.bad_frames > 10) m.have_pose = false;  // 10 frames lost: start cold again
    return finish(out);
  };
  if (m.W == 0) {
    m.W = f.width;
    m.H = f.height;
  }
  if (f.width != m.W || f.height != m.H)
    return notMatched("the frame size changed (" + std::to_string(f.width) + "x" + std::to_string(f.height) + ")");
  // The live points: valid, no depth step > 20 mm to a 4-neighbour (flying pixels sit there),
  // a normal from the +-2 pixel neighbours (towards the camera), in the room (mm).
  const Eigen::Isometry3d room_from_camera = setup_.camera_from_room_m.inverse();
  const int st = std::max(1, prm.stride_px);
  std::vector<int> pix;
  LiveSurface live;
  std::vector<double> zs;
  auto at = [&](int u, int v) -> const Point3f* {
    if (u < 0 || v < 0 || u >= f.width || v >= f.height) return nullptr;
    const Point3f& p = f.points[static_cast<size_t>(v) * f.width + u];
    return p.valid() ? &p : nullptr;
  };
  for (int v = 0; v < f.height; v += st)
    for (int u = 0; u < f.width; u += st) {
      const Point3f* p = at(u, v);
      if (!p) continue;
      bool edge = false;
      const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
      for (int kk = 0; kk < 4 && !edge; ++kk) {
        const Point3f* q = at(u + du[kk], v + dv[kk]);
        if (q && std::fabs(q->z - p->z) > 0.020f) edge = true;
      }
      const Point3f *l = at(u - 2, v), *r = at(u + 2, v), *t = at(u, v - 2), *b = at(u, v + 2);
      if (edge || !l || !r || !t || !b) continue;
      if (std::fabs(l->z - r->z) > 0.06f || std::fabs(t->z - b->z) > 0.06f) continue;
      Vec3 n = Vec3(r->x - l->x, r->y - l->y, r->z - l->z).cross(Vec3(b->x - t->x, b->y - t->y, b->z - t->z));
      if (n.norm() == 0) continue;
      n.normalize();
      const Vec3 pc(p->x, p->y, p->z);
      if (n.dot(pc) > 0) n = -n;
      live.points.push_back(1e3 * (room_from_camera * pc));
      live.normals.push_back(room_from_camera.linear() * n);
      pix.push_back(v * f.width + u);
      if (!m.ref_built && (pix.size() % 16) == 0) zs.push_back(1e3 * pc.z());
    }
  if (live.points.size() < 50)
    return notMatched("no surface in the camera's view (" + std::to_string(live.points.size()) + " points)");
  const CameraIntrinsics& K = f.intrinsics;
  if (!m.ref_built) {
    // The model map's reference: one vertex per cube of half a pixel's footprint at the scene's
    // median range (1-4 mm), so that every pixel the body covers gets one.
    const double footprint_mm = (zs.empty() ? 1300.0 : medianOf(zs)) / std::max(1.0, K.fx);
    m.ref = thinned(m.full, std::clamp(0.5 * footprint_mm, 1.0, 4.0));
    m.ref_built = true;
    m.refMinZ = std::numeric_limits<double>::infinity();
    for (const Vec3& p : m.full.points) m.refMinZ = std::min(m.refMinZ, p.z());
  }
  // A cold start: the setup registration from the last good pose (or the start).
  if (!m.have_pose) {
    if (f.timestamp_s - m.last_cold_t < prm.cold_retry_s)
      return notMatched(m.cold_error.empty() ? "surface not matched" : m.cold_error);
    m.last_cold_t = f.timestamp_s;
    try {
      SetupParams sp;
      sp.max_live_points = 3000;
      const SetupResult res = registerSetup(live, m.full, sp, m.have_good ? m.last_good.inverse() : setup_.start);
      if (res.inliers < static_cast<size_t>(prm.min_inliers))
        throw SetupError("only " + std::to_string(res.inliers) + " points of the live surface match the reference");
      m.A = res.patient_from_reference.inverse();
      m.have_pose = true;
      m.cold_error.clear();
      out.cold = true;
      m.sub_stride = 0;
      // The vertices that can be seen from the camera near this pose: in the image (with a 10
      // pixel margin) and not facing away by more than 10 degrees beyond the horizon.
      Eigen::Isometry3d cam0 = setup_.camera_from_room_m;
      cam0.translation() *= 1e3;
      const Eigen::Isometry3d r0 = cam0 * m.A.inverse();
      m.visible.clear();
      for (size_t j = 0; j < m.ref.points.size(); ++j) {
        const Vec3 pc = r0 * m.ref.points[j];
        if (pc.z() < 50) continue;
        const double u = K.fx * pc.x() / pc.z() + K.cx, v = K.fy * pc.y() / pc.z() + K.cy;
        if (u < -10 || v < -10 || u > f.width + 10 || v > f.height + 10) continue;
        if ((r0.linear() * m.ref.normals[j]).dot(pc.normalized()) > 0.17) continue;
        m.visible.push_back(static_cast<int>(j));
      }
    } catch (const SetupError& e) {
      m.cold_error = std::string("surface not matched: ") + e.what();
      return notMatched(m.cold_error);
    }
  }
  // Warm iterations, projective association (Blais & Levine 1995; Newcombe et al. 2011): the
  // thinned reference rendered into the camera at the frame's start pose (the front-most vertex
  // per pixel, back faces left out); a live point's correspondence is the vertex where its
  // reference-frame position projects, kept under the setup registration's rules (the point-to-
  // plane residual within the gate, normals within 50 degrees, no vertex of the reference's
  // border). With a learned breathing pattern the step has a 7th parameter, the breathing
  // amplitude a (residual model: rigid + a B at the live pixel).
  const bool fix_stride = m.sub_stride == 0;
  if (fix_stride) m.sub_stride = 1;
  std::vector<size_t> use;
  for (size_t i = 0; i < live.points.size(); ++i)
    if (pix[i] % m.sub_stride == 0) use.push_back(i);
  Eigen::Isometry3d cam_mm = setup_.camera_from_room_m;
  cam_mm.translation() *= 1e3;
  const Eigen::Isometry3d render = cam_mm * m.A.inverse();  // reference -> camera, mm
  m.model.assign(f.size(), -1);
  m.zbuf.assign(f.size(), std::numeric_limits<float>::infinity());
  for (const int jv : m.visible) {
    const size_t j = static_cast<size_t>(jv);
    const Vec3 pc = render * m.ref.points[j];
    if (pc.z() < 50) continue;
    const double u = K.fx * pc.x() / pc.z() + K.cx, v = K.fy * pc.y() / pc.z() + K.cy;
    if (!(u > -0.5 && v > -0.5 && u < f.width - 0.5 && v < f.height - 0.5)) continue;
    if ((render.linear() * m.ref.normals[j]).dot(pc) >= 0) continue;  // faces away
    const size_t p = static_cast<size_t>(std::lround(v)) * f.width + static_cast<size_t>(std::lround(u));
    if (pc.z() < m.zbuf[p]) {
      m.zbuf[p] = static_cast<float>(pc.z());
      m.model[p] = static_cast<int>(j);
    }
  }
  const double cos_max = std::cos(50.0 * kPi / 180.0);
  double gate = prm.gate_max_mm, sigma = 0;
  std::vector<Correspondence> corr;
  std::vector<double> absr;
  Eigen::Matrix<double, 6, 6> H6 = Eigen::Matrix<double, 6, 6>::Identity();
  auto lookup = [&](const Vec3& q_ref) -> int {
    const Vec3 pc = render * q_ref;
    if (pc.z() < 50) return -1;
    const long u = std::lround(K.fx * pc.x() / pc.z() + K.cx), v = std::lround(K.fy * pc.y() / pc.z() + K.cy);
    if (u < 0 || v < 0 || u >= f.width || v >= f.height) return -1;
    return m.model[static_cast<size_t>(v) * f.width + static_cast<size_t>(u)];
  };
  std::vector<Eigen::Matrix<double, 6, 1>> J6;
  std::vector<double> rr;
  for (int it = 0; it < prm.max_iterations; ++it) {
    corr.clear();
    absr.clear();
    for (size_t i : use) {
      Correspondence c;
      c.q = m.A * live.points[i];
      const int j = lookup(c.q);
      if (j < 0 || !m.ref.usable[static_cast<size_t>(j)]) continue;
      c.n = m.ref.normals[static_cast<size_t>(j)];
      const Vec3 d = c.q - m.ref.points[static_cast<size_t>(j)];
      c.r = d.dot(c.n);
      if (std::fabs(c.r) > gate || d.squaredNorm() > (gate + 8) * (gate + 8)) continue;
      if ((m.A.linear() * live.normals[i]).dot(c.n) < cos_max) continue;
      corr.push_back(c);
      absr.push_back(std::fabs(c.r));
    }
    if (static_cast<int>(corr.size()) < prm.min_inliers)
      return notMatched("surface not matched: " + std::to_string(corr.size()) + " of " + std::to_string(use.size()) +
                        " points within " + std::to_string(static_cast<int>(gate)) + " mm of the reference");
    sigma = std::max(1.4826 * medianOf(absr), 0.2);
    J6.resize(corr.size());
    rr.resize(corr.size());
    for (size_t c = 0; c < corr.size(); ++c) {
      J6[c].head<3>() = corr[c].q.cross(corr[c].n);
      J6[c].tail<3>() = corr[c].n;
      rr[c] = corr[c].r;
    }
    const Eigen::Matrix<double, 6, 1> x = detail::huberStep<6>(J6, rr, sigma, &H6);
    m.A = detail::rigidIncrement(x) * m.A;
    out.iterations = it + 1;
    gate = std::max(prm.gate_min_mm, std::min(gate, 3.0 * sigma + 1.0));
    if (x.tail<3>().norm() + 100.0 * x.head<3>().norm() < prm.converged_mm) break;
  }
  // The subsample that keeps at most max_points correspondences, fixed until the next cold start
  // (the breathing model needs the same pixels in every frame).
  if (fix_stride)
    m.sub_stride = std::max<int>(1, static_cast<int>((corr.size() + prm.max_points - 1) / prm.max_points));
  // Quality from the last correspondences (the last step is below converged_mm at convergence).
  double ss = 0;
  size_t inl = 0;
  for (auto& c : corr)
    if (std::fabs(c.r) <= 3 * sigma) ss += c.r * c.r, ++inl;
  out.points = use.size();
  out.inliers = inl;
  out.rms_mm = inl ? std::sqrt(ss / inl) : NAN;
  out.raw = toPose6(m.A.inverse());
  if (static_cast<int>(inl) < prm.min_inliers)
    return notMatched("surface not matched: " + std::to_string(inl) + " inliers");
  if (std::isfinite(m.base_inliers)) {
    out.overlap = inl / m.base_inliers;
    char buf[160];
    if (out.overlap < prm.min_overlap) {
      std::snprintf(buf, sizeof buf, "surface not matched: overlap %.2f of the start's (< %.2f)", out.overlap,
                    prm.min_overlap);
      return notMatched(buf);
    }
    if (out.rms_mm > prm.max_rms_factor * m.base_rms + prm.rms_margin_mm) {
      std::snprintf(buf, sizeof buf, "surface not matched: residual %.2f mm RMS (start %.2f mm)", out.rms_mm,
                    m.base_rms);
      return notMatched(buf);
    }
  }
  m.bad_frames = 0;
  m.last_good = m.A;
  m.have_good = true;
  // The breathing surrogate: the body surface outside the reference (the abdomen beyond a thorax
  // CT, the neck) - live points above the couch top, facing up, that the rigid fit does not use -
  // against where it was at the learning start (the mean of its first baseline_s), after this
  // frame's rigid motion is taken out: e_i = (A p_i - q0_i) . n0_i per pixel. A rigid motion
  // leaves it at 0, breathing does not. While learning: the trimmed mean of the e_i; after it
  // the matched filter sum b_i (e_i - mean_i) / sum b_i^2 with each pixel's breathing gain b_i
  // (its regression on the learning frames' trimmed mean): the pixels that breathe most weigh
  // most.
  double surrogate = NAN;
  if (prm.remove_breathing) {
    const double since = m.learning ? f.timestamp_s - m.learn_t0 : 0.0;
    const bool baseline = !m.learned && since < prm.baseline_s;
    if (!m.learning && !m.learned) {
      m.base_q.assign(f.size(), Vec3::Zero());
      m.base_n.assign(f.size(), Vec3::Zero());
      m.base_cnt.assign(f.size(), 0);
      m.base_frames = 0;
      m.spix.clear();
    }
    if (baseline) {
      ++m.base_frames;
      for (size_t i = 0; i < live.points.size(); ++i) {
        const Vec3 q = m.A * live.points[i], n = m.A.linear() * live.normals[i];
        const int j = lookup(q);
        if (q.z() < m.refMinZ + 30 || n.z() < 0.5 || (j >= 0 && m.ref.usable[static_cast<size_t>(j)])) continue;
        const size_t px = static_cast<size_t>(pix[i]);
        m.base_q[px] += q;
        m.base_n[px] += n;
        ++m.base_cnt[px];
      }
    } else {
      if (m.spix.empty() && m.base_frames > 0) {  // the baseline is complete
        m.spix_of.assign(f.size(), -1);
        for (size_t px = 0; px < m.base_cnt.size(); ++px)
          if (m.base_cnt[px] >= std::max(1, m.base_frames / 2)) {
            m.base_q[px] /= m.base_cnt[px];
            m.base_n[px].normalize();
            m.spix_of[px] = static_cast<int>(m.spix.size());
            m.spix.push_back(px);
          }
        m.base_frames = 0;
      }
      std::vector<float> ev(m.spix.size(), NAN);
      std::vector<double> e;
      for (size_t i = 0; i < live.points.size() && !m.spix.empty(); ++i) {
        const int si = m.spix_of[static_cast<size_t>(pix[i])];
        if (si < 0) continue;
        const size_t px = static_cast<size_t>(pix[i]);
        const double d = (m.A * live.points[i] - m.base_q[px]).dot(m.base_n[px]);
        if (std::fabs(d) >= 30.0) continue;
        ev[static_cast<size_t>(si)] = static_cast<float>(d);
        e.push_back(d);
      }
      if (e.size() >= 100 && e.size() >= m.spix.size() / 3) {
        if (m.gain.empty()) {
          // A trimmed mean: within 3 robust sigmas of the median (a hand over the abdomen,
          // flying pixels at its edge left out).
          const double med = medianOf(e);
          std::vector<double> dev(e.size());
          for (size_t q = 0; q < e.size(); ++q) dev[q] = std::fabs(e[q] - med);
          const double lim = 3 * 1.4826 * std::max(medianOf(dev), 0.1);
          double sum = 0;
          size_t n = 0;
          for (double v : e)
            if (std::fabs(v - med) <= lim) sum += v, ++n;
          surrogate = sum / static_cast<double>(n);
        } else {
          surrogate = m.matched(ev);
        }
      }
      if (!m.learned) m.emaps.push_back(std::move(ev));
    }
  }
  // The measurement's covariance: sigma^2 H^-1 of the last step (rotation vector, translation
  // about the isocentre) in Pose6 order and degrees, times the scale learned below.
  const Eigen::Matrix<double, 6, 6> cov_x = sigma * sigma * H6.ldlt().solve(Eigen::Matrix<double, 6, 6>::Identity());
  Eigen::Matrix<double, 6, 6> S = Eigen::Matrix<double, 6, 6>::Zero();
  for (int ax = 0; ax < 3; ++ax) {
    S(ax, 3 + ax) = 1.0;          // translations
    S(3 + ax, ax) = 180.0 / kPi;  // rotations, degrees
  }
  const Eigen::Matrix<double, 6, 6> Rm0 = S * cov_x * S.transpose();
  if (!m.learned) {
    m.rdiag.push_back(Rm0.diagonal());
    if (!m.learning) {
      m.learning = true;
      m.learn_t0 = f.timestamp_s;
    }
    m.raws.push_back(out.raw);
    m.surr.push_back(surrogate);
    m.times.push_back(f.timestamp_s);
    m.rms_l.push_back(out.rms_mm);
    m.inl_l.push_back(static_cast<double>(inl));
    if (m.raws.size() >= 10) {
      m.base_rms = medianOf(m.rms_l);
      m.base_inliers = medianOf(m.inl_l);
      out.overlap = inl / m.base_inliers;
    }
    if (f.timestamp_s - m.learn_t0 >= prm.learn_s && m.raws.size() >= 20) {
      // Each pixel's breathing gain, then the matched-filter surrogate of every learning frame.
      m.learnGains();
      // Each raw number regressed on [1, t, s, s^2]: its breathing coupling.
      std::vector<size_t> ok;
      for (size_t r = 0; r < m.surr.size(); ++r)
        if (std::isfinite(m.surr[r])) ok.push_back(r);
      m.have_surrogate = prm.remove_breathing && ok.size() >= 20;
      if (m.have_surrogate) {
        // End-exhale: the 5th percentile of the surrogate averaged over +-0.25 s (the frame noise
        // would put a plain percentile below the true exhale level).
        std::vector<double> ds0;
        for (size_t r = 0; r < ok.size(); ++r) {
          double sum = 0;
          int n = 0;
          for (size_t q = 0; q < ok.size(); ++q)
            if (std::fabs(m.times[ok[q]] - m.times[ok[r]]) <= 0.25) sum += m.surr[ok[q]], ++n;
          ds0.push_back(sum / n);
        }
        std::sort(ds0.begin(), ds0.end());
        m.d_ex = ds0[static_cast<size_t>(0.05 * (ds0.size() - 1))];
        Eigen::MatrixXd X(static_cast<Eigen::Index>(ok.size()), 4), Y(static_cast<Eigen::Index>(ok.size()), 6);
        for (size_t r = 0; r < ok.size(); ++r) {
          const auto row = static_cast<Eigen::Index>(r);
          X(row, 0) = 1;
          X(row, 1) = m.times[ok[r]] - m.times.front();
          X(row, 2) = m.surr[ok[r]] - m.d_ex;
          X(row, 3) = X(row, 2) * X(row, 2);
          for (int ch = 0; ch < 6; ++ch) Y(row, ch) = poseValue(m.raws[ok[r]], ch);
        }
        const Eigen::MatrixXd Bc = X.colPivHouseholderQr().solve(Y);
        for (int ch = 0; ch < 6; ++ch) m.k[ch] = Bc(2, ch), m.k2[ch] = Bc(3, ch);
      }
      // The covariance scale: the six numbers' scatter about their drift and breathing model
      // over the learning frames against sigma^2 H^-1 (neighbouring pixels' residuals are not
      // independent: the normals and the mesh share them), the median over the six, >= 1.
      {
        const size_t F = m.raws.size();
        Eigen::MatrixXd X(static_cast<Eigen::Index>(F), 3), Y(static_cast<Eigen::Index>(F), 6);
        for (size_t r = 0; r < F; ++r) {
          const auto row = static_cast<Eigen::Index>(r);
          const double b = m.have_surrogate && std::isfinite(m.surr[r]) ? m.surr[r] - m.d_ex : 0.0;
          X(row, 0) = 1;
          X(row, 1) = m.times[r] - m.times.front();
          X(row, 2) = (m.times[r] - m.times.front()) * (m.times[r] - m.times.front());
          for (int ch = 0; ch < 6; ++ch) Y(row, ch) = poseValue(m.raws[r], ch) - m.k[ch] * b - m.k2[ch] * b * b;
        }
        const Eigen::MatrixXd E = Y - X * X.colPivHouseholderQr().solve(Y);
        std::vector<double> ratio;
        for (int ch = 0; ch < 6; ++ch) {
          double pred = 0;
          for (auto& d : m.rdiag) pred += d[ch];
          pred /= static_cast<double>(m.rdiag.size());
          if (pred > 0) ratio.push_back(E.col(ch).squaredNorm() / std::max<double>(1.0, F - 3.0) / pred);
        }
        m.cov_scale = ratio.empty() ? 1.0 : std::clamp(medianOf(ratio), 1.0, 25.0);
      }
      m.learned = true;
      m.raws.clear();
      m.surr.clear();
      m.times.clear();
      m.rdiag.clear();
    } else {
      out.state = MonitorState::Learning;
      out.deviation = out.raw;
      char buf[128];
      std::snprintf(buf, sizeof buf, "learning the breathing: %.1f of %.0f s", f.timestamp_s - m.learn_t0, prm.learn_s);
      out.message = buf;
      return finish(out);
    }
  }
  // The measurement: the rigid part's six numbers less their breathing coupling.
  Eigen::Matrix<double, 6, 1> z;
  const double breathing = m.have_surrogate && std::isfinite(surrogate) ? surrogate - m.d_ex : 0.0;
  for (int ch = 0; ch < 6; ++ch)
    z[ch] = poseValue(out.raw, ch) - m.k[ch] * breathing - m.k2[ch] * breathing * breathing;
  const Eigen::Matrix<double, 6, 6> Rm = m.cov_scale * Rm0;
  // A random walk (process noise q per s) with an innovation test: a measurement beyond the
  // test (chi-square, 6 degrees of freedom) restarts the filter at it, so a shift passes at once;
  // otherwise the Kalman update averages the camera noise over frames.
  if (m.filter_on) {
    const double dt = std::clamp(f.timestamp_s - m.filter_t, 0.0, 1.0);
    for (int ax = 0; ax < 3; ++ax) {
      m.P(ax, ax) += prm.q_mm2_per_s * dt;
      m.P(3 + ax, 3 + ax) += prm.q_deg2_per_s * dt;
    }
    const auto ldlt = (m.P + Rm).ldlt();
    const Eigen::Matrix<double, 6, 1> y = z - m.x;
    const double d2 = y.dot(ldlt.solve(y));
    if (!(d2 <= prm.innovation_chi2) && ++m.outside >= 2) {  // two frames running: the patient moved
      m.x = z;
      m.P = Rm;
      m.outside = 0;
    } else if (m.outside == 1 && !(d2 <= prm.innovation_chi2)) {
      // One frame beyond the test: an outlier or the first frame of a movement - the prediction
      // stands for this frame (flagged: a tolerance test looks at the measurement too); the next
      // one decides.
      out.jump = true;
    } else {
      m.outside = 0;
      const Eigen::Matrix<double, 6, 6> Kg = ldlt.solve(m.P).transpose();  // P (P + R)^-1
      m.x += Kg * y;
      m.P = (Eigen::Matrix<double, 6, 6>::Identity() - Kg) * m.P;
    }
  } else {
    m.x = z;
    m.P = Rm;
    m.filter_on = true;
  }
  m.filter_t = f.timestamp_s;
  for (int ch = 0; ch < 6; ++ch) {
    setPoseValue(out.deviation, ch, m.x[ch]);
    setPoseValue(out.measured, ch, z[ch]);
  }
  out.breathing_score = m.have_surrogate ? breathing : NAN;
  out.mag_mm = std::sqrt(out.deviation.lat_mm * out.deviation.lat_mm + out.deviation.long_mm * out.deviation.long_mm +
                         out.deviation.vert_mm * out.deviation.vert_mm);
  out.patient_from_reference = fromPose6(out.deviation);
  out.state = MonitorState::Tracking;
  out.valid = true;
  return finish(out);
}

}  // namespace tofgate::setup
