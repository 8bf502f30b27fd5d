// PlaneDetector's step 3 (plane_stages.h): the depth links between neighbours, the flood
// fills that grow a plane from each histogram peak, and the merge of coplanar patches.
#include <algorithm>
#include <cmath>

#include "plane_stages.h"

namespace tofgate::plane_stages {

namespace {

/// Flood fill (breadth first) from seed over continuous neighbours; accept(j) decides
/// membership. The queue holds the filled pixels. Branch-free per neighbour (which neighbours
/// join is unpredictable on noisy surfaces): a neighbour without a link reads the pixel
/// itself, which is labelled already, and every candidate is written and counted only if it
/// joins.
class RegionFill {
 public:
  RegionFill(int width, std::vector<std::int32_t>& label, const std::vector<std::uint8_t>& link, std::uint32_t* queue)
      : uW_(static_cast<std::uint32_t>(width)), label_(label), link_(link), queue_(queue) {}

  template <class Accept>
  void grow(std::uint32_t seed, Accept&& accept, std::vector<std::uint32_t>& out_px, int mark) {
    std::uint32_t* const queue = queue_;
    std::vector<std::int32_t>& label = label_;
    const std::vector<std::uint8_t>& link = link_;
    const std::uint32_t uW = uW_;
    queue[0] = seed;
    label[seed] = mark;
    size_t n = 1;
    auto visit = [&](bool linked, std::uint32_t i, std::uint32_t j) {
      const std::uint32_t k = linked ? j : i;
      const bool join = (label[k] == -1) & accept(k);
      label[k] += static_cast<std::int32_t>(join) * (mark + 1);  // join implies label -1
      queue[n] = k;
      n += join;
    };
    for (size_t head = 0; head < n; ++head) {
      const std::uint32_t i = queue[head];
      const std::uint8_t l = link[i];
      visit(l & 1, i, i + 1);
      visit(l & 2, i, i + uW);
      visit(i > 0 && (link[i - (i > 0)] & 1), i, i - 1);  // the first column's left link is 0
      visit(i >= uW && (link[i >= uW ? i - uW : i] & 2), i, i - uW);
    }
    out_px.assign(queue, queue + n);
  }
  void unlabel(const std::vector<std::uint32_t>& px) {
    for (auto i : px) label_[i] = -1;
  }

 private:
  const std::uint32_t uW_;
  std::vector<std::int32_t>& label_;
  const std::vector<std::uint8_t>& link_;
  std::uint32_t* const queue_;
};

/// The peak's free points (its 3x3 bins: not in a plane, not tried), gathered branch-free into
/// out; returns their number.
size_t freePeakPoints(const NormalBins& bins, int peak, const std::vector<std::int32_t>& label,
                      const std::vector<std::uint8_t>& tried, std::uint32_t* out) {
  const int nb = bins.nb, px0 = peak % nb, py0 = peak / nb;
  size_t nm = 0;
  for (int by = std::max(0, py0 - 1); by <= std::min(nb - 1, py0 + 1); ++by)
    for (int bx = std::max(0, px0 - 1); bx <= std::min(nb - 1, px0 + 1); ++bx) {
      const size_t b = static_cast<size_t>(by) * nb + bx;
      for (std::uint32_t k = bins.bin_start[b]; k < bins.bin_start[b + 1]; ++k) {
        const std::uint32_t i = bins.bin_px[k];
        out[nm] = i;
        nm += (label[i] == -1) & !tried[i];
      }
    }
  return nm;
}

}  // namespace

void linkNeighbours(const Frame& g, float jump2, std::vector<std::uint8_t>& link) {
  const int W = g.width, H = g.height;
  link.assign(g.size(), 0);
  auto near = [&](const Point3f& a, const Point3f& b) {
    const float dx = a.x - b.x, dy = a.y - b.y, dz = a.z - b.z;
    return dx * dx + dy * dy + dz * dz <= jump2;  // false if either is invalid (NaN)
  };
  for (int v = 0; v < H; ++v) {
    const Point3f* row = &g.points[static_cast<size_t>(v) * W];
    std::uint8_t* lrow = &link[static_cast<size_t>(v) * W];
    for (int u = 0; u < W; ++u) {
      const bool r = u + 1 < W && near(row[u], row[u + 1]);
      const bool d = v + 1 < H && near(row[u], row[u + W]);
      lrow[u] = static_cast<std::uint8_t>(r | (d << 1));
    }
  }
}

std::vector<GridPlane> growPlanes(const Frame& g, int s, const NormalMap& normals, const NormalBins& bins,
                                  const std::vector<int>& peaks, const PlaneDetectionParams& prm,
                                  std::vector<std::int32_t>& label, std::vector<std::uint8_t>& link,
                                  std::vector<std::uint32_t>& scratch) {
  const size_t N = g.size();
  label.assign(N, -1);  // plane id on the analysis grid
  const float jump2 = static_cast<float>(std::pow(prm.max_depth_jump_mm * 1e-3 * s, 2));
  const float cos_fill = static_cast<float>(std::cos(deg2rad(prm.fill_normal_deg)));
  std::vector<GridPlane> gplanes;
  std::vector<std::uint8_t> tried(N, 0);
  linkNeighbours(g, jump2, link);
  scratch.resize(N + 4);  // the fill's queue and the peak's members (grows only)
  std::uint32_t* const queue = scratch.data();
  RegionFill fill(g.width, label, link, queue);
  // A fill that gave no plane: its pixels are free again but not tried again (nor the seed).
  auto reject = [&](const std::vector<std::uint32_t>& px, std::int64_t seed) {
    fill.unlabel(px);
    for (auto i : px) tried[i] = 1;
    if (seed >= 0) tried[static_cast<size_t>(seed)] = 1;
  };

  std::vector<std::uint32_t> members, filled;
  int attempts = 0;
  const int max_attempts = 2 * prm.max_planes;
  for (int peak : peaks) {
    if (static_cast<int>(gplanes.size()) >= prm.max_planes || attempts >= max_attempts) break;
    while (static_cast<int>(gplanes.size()) < prm.max_planes && attempts < max_attempts) {
      members.assign(queue, queue + freePeakPoints(bins, peak, label, tried, queue));
      if (static_cast<int>(members.size()) < prm.min_points) break;
      ++attempts;
      // eq. 5: the mean point of the peak; seed = the peak point nearest to it.
      Eigen::Vector3f mean = Eigen::Vector3f::Zero(), nref = Eigen::Vector3f::Zero();
      for (auto i : members) {
        mean += vec(g.points[i]);
        nref += normals.normals[i];
      }
      mean /= static_cast<float>(members.size());
      nref.normalize();
      std::uint32_t seed = members[0];
      float best = INFINITY;
      for (auto i : members) {
        float d = (vec(g.points[i]) - mean).squaredNorm();
        if (d < best) {
          best = d;
          seed = i;
        }
      }
      const Eigen::Vector3f ps = vec(g.points[seed]);
      const int mark = static_cast<int>(gplanes.size());
      // Fill 1: similar normals, near the seed plane.
      const float loose = static_cast<float>(prm.fill_loose_mm * 1e-3);
      // Pixels without a normal (next to holes) may join if close to the seed plane.
      const float no_normal_tol = static_cast<float>(prm.fill_tight_min_mm * 1e-3);
      fill.grow(
          seed,
          [&](std::uint32_t j) {
            const Eigen::Vector3f& n = normals.normals[j];
            const float dist = std::fabs(nref.dot(vec(g.points[j]) - ps));
            const bool no_normal = !(n.z() == n.z());  // missing normals are NaN in all components
            return ((n.dot(nref) >= cos_fill) & (dist <= loose)) | (no_normal & (dist <= no_normal_tol));
          },
          filled, mark);
      if (static_cast<int>(filled.size()) < prm.min_points) {
        reject(filled, seed);
        continue;
      }
      Plane pl;
      if (!fitPlaneAmplitudeWeighted(g, filled, &pl)) {
        reject(filled, -1);
        continue;
      }
      double ss = 0;
      for (auto i : filled) {
        const Point3f& q = g.points[i];
        ss += std::pow(pl.heightOf(Eigen::Vector3d(q.x, q.y, q.z)), 2);
      }
      double rms = std::sqrt(ss / filled.size());
      fill.unlabel(filled);
      // Fill 2, refined against the fitted plane; pixels without a normal join if on the plane.
      const double tight = std::max(prm.fill_tight_sigma * rms, prm.fill_tight_min_mm * 1e-3);
      const Eigen::Vector3f nf = pl.normal.cast<float>();
      const float cos_loose = static_cast<float>(std::cos(deg2rad(std::min(60.0, 1.5 * prm.fill_normal_deg))));
      const float tightf = static_cast<float>(tight), df = static_cast<float>(pl.distance_m);
      fill.grow(
          seed,
          [&](std::uint32_t j) {
            const Point3f& q = g.points[j];
            const Eigen::Vector3f& n = normals.normals[j];
            const bool no_normal = !(n.z() == n.z());
            return (std::fabs(nf.x() * q.x + nf.y() * q.y + nf.z() * q.z + df) <= tightf) &
                   (no_normal | (n.dot(nf) >= cos_loose));
          },
          filled, mark);
      if (static_cast<int>(filled.size()) < prm.min_points) {
        reject(filled, seed);
        continue;
      }
      fitPlaneAmplitudeWeighted(g, filled, &pl);
      gplanes.push_back(GridPlane{pl, filled, rms});
    }
  }
  return gplanes;
}

void mergeCoplanar(const Frame& g, const PlaneDetectionParams& prm, std::vector<GridPlane>& planes) {
  // Narrow noisy strips have poorly determined normals, so the test is on the points: two
  // patches merge when a single plane fits their union about as well as each fits alone.
  const double cos_merge = std::cos(deg2rad(prm.merge_deg));
  auto rmsOf = [&](const std::vector<std::uint32_t>& px, const Plane& pl) {
    double ss = 0;
    for (auto i : px) {
      const Point3f& q = g.points[i];
      ss += std::pow(pl.heightOf(Eigen::Vector3d(q.x, q.y, q.z)), 2);
    }
    return std::sqrt(ss / std::max<size_t>(1, px.size()));
  };
  for (size_t a = 0; a < planes.size(); ++a) {
    for (size_t b = a + 1; b < planes.size();) {
      const Plane &pa = planes[a].plane, &pb = planes[b].plane;
      bool merge = false;
      std::vector<std::uint32_t> uni;
      Plane pu;
      if (pa.normal.dot(pb.normal) >= cos_merge &&
          std::fabs(pa.distance_m - pb.distance_m) <= 2 * prm.merge_mm * 1e-3) {
        uni = planes[a].px;
        uni.insert(uni.end(), planes[b].px.begin(), planes[b].px.end());
        if (fitPlaneAmplitudeWeighted(g, uni, &pu)) {
          const double ra = rmsOf(planes[a].px, pa), rb = rmsOf(planes[b].px, pb);
          merge = rmsOf(uni, pu) <= 1.2 * std::max(ra, rb) + 1e-3;
        }
      }
      if (merge) {
        planes[a].px = std::move(uni);
        planes[a].plane = pu;
        planes[a].rms = std::max(planes[a].rms, planes[b].rms);
        planes.erase(planes.begin() + static_cast<long>(b));
        b = a + 1;  // the merged plane may now absorb an earlier-rejected patch
      } else {
        ++b;
      }
    }
  }
}

}  // namespace tofgate::plane_stages
