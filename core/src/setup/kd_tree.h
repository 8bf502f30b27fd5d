#pragma once
// core/src/setup's private k-d tree (setup registration, the reference distance field).
#include <Eigen/Core>
#include <algorithm>
#include <numeric>
#include <vector>

namespace tofgate::setup::detail {

using Vec3 = Eigen::Vector3d;

// A static 3-d tree over the reference vertices (median splits, leaves of up to 8 points):
// the nearest vertex within a gate in O(log n), whatever the gate (a uniform grid scans every
// cell of a 60 mm gate for a point far from the body).
/// Queries are not thread-safe (one search state per tree).
class KdTree {
 public:
  explicit KdTree(const std::vector<Vec3>& pts) : pts_(pts), idx_(pts.size()) {
    std::iota(idx_.begin(), idx_.end(), 0);
    nodes_.reserve(2 * pts.size() / kLeaf + 2);
    if (!pts.empty()) build(0, static_cast<int>(pts.size()));
  }
  /// Index of the nearest point within max_dist, or -1; *d2 its squared distance.
  int nearest(const Vec3& q, double max_dist, double* d2) const {
    best_ = max_dist * max_dist;
    bi_ = -1;
    if (!nodes_.empty()) search(0, q);
    *d2 = best_;
    return bi_;
  }

 private:
  static constexpr int kLeaf = 8;
  struct Node {
    int lo, hi;     // idx_ range
    int axis = -1;  // -1: leaf
    double split = 0;
    int left = -1, right = -1;
  };
  int build(int lo, int hi) {
    const int id = static_cast<int>(nodes_.size());
    nodes_.push_back(Node{lo, hi});
    if (hi - lo <= kLeaf) return id;
    Vec3 mn = Vec3::Constant(1e300), mx = Vec3::Constant(-1e300);
    for (int i = lo; i < hi; ++i) {
      mn = mn.cwiseMin(pts_[idx_[i]]);
      mx = mx.cwiseMax(pts_[idx_[i]]);
    }
    int axis = 0;
    (mx - mn).maxCoeff(&axis);
    const int mid = (lo + hi) / 2;
    std::nth_element(idx_.begin() + lo, idx_.begin() + mid, idx_.begin() + hi,
                     [&](int a, int b) { return pts_[a][axis] < pts_[b][axis]; });
    const double split = pts_[idx_[mid]][axis];
    const int l = build(lo, mid);
    const int r = build(mid, hi);
    nodes_[id].axis = axis;
    nodes_[id].split = split;
    nodes_[id].left = l;
    nodes_[id].right = r;
    return id;
  }
  void search(int id, const Vec3& q) const {
    const Node& n = nodes_[id];
    if (n.axis < 0) {
      for (int i = n.lo; i < n.hi; ++i) {
        const double d = (pts_[idx_[i]] - q).squaredNorm();
        if (d < best_) {
          best_ = d;
          bi_ = idx_[i];
        }
      }
      return;
    }
    const double diff = q[n.axis] - n.split;
    const int first = diff < 0 ? n.left : n.right, second = diff < 0 ? n.right : n.left;
    search(first, q);
    if (diff * diff < best_) search(second, q);
  }
  const std::vector<Vec3>& pts_;
  std::vector<int> idx_;
  std::vector<Node> nodes_;
  mutable double best_ = 0;
  mutable int bi_ = -1;
};

}  // namespace tofgate::setup::detail
