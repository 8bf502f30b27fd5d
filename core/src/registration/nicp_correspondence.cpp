// NICP's markers and correspondences (nicp_stages.h; seed paper 001 §2.3): the marker pairs a
// registration uses, and the three correspondence strategies - Euclidean, normal shooting,
// static / dynamic marker vectors.
#include <cmath>
#include <string>

#include "nicp_stages.h"
#include "tofgate/registration/horn.h"
#include "tofgate/registration/marker_field.h"

namespace tofgate::nicp_detail {

RegistrationMarkers prepareMarkers(const PointGrid& sgrid, const std::vector<Marker>& source_markers,
                                   const std::vector<Marker>& target_markers, NicpParams& prm, NicpResult& res) {
  std::vector<int> ids;
  RegistrationMarkers out;
  std::vector<Vec3>& ms = out.source_mm;
  std::vector<Vec3>& mt = out.target_mm;
  const MarkerPairs pairs = pairMarkersById(source_markers, target_markers);
  for (size_t m = 0; m < pairs.size(); ++m) {
    ids.push_back(pairs.source[m].id);
    ms.push_back(1e3 * pairs.source[m].p);
    mt.push_back(1e3 * pairs.target[m].p);
  }
  if (!source_markers.empty() && ms.size() != source_markers.size())
    throw RegistrationError("source and target markers do not have the same ids");
  if (prm.correspondence != Correspondence::Auto && prm.correspondence != Correspondence::Euclidean && ms.size() < 3)
    throw RegistrationError(std::string(toString(prm.correspondence)) + " needs at least 3 marker pairs, got " +
                            std::to_string(ms.size()));
  if (ms.size() >= 3 && (prm.correspondence != Correspondence::Euclidean || prm.beta > 0)) {
    std::vector<Vec3> a(ms.begin(), ms.end()), b(mt.begin(), mt.end());
    hornRigid(a, b);  // throws for collinear markers
  }
  if (!ms.empty()) {
    std::vector<double> dist(ms.size());
    for (size_t m = 0; m < ms.size(); ++m) {
      double d = INFINITY;
      if (sgrid.nearest(ms[m], 200.0, &d) < 0) d = INFINITY;
      dist[m] = d;
    }
    const std::vector<bool> use = screenMarkerPairs(ids, ms, mt, dist, &res.warnings);
    size_t k = 0;
    for (size_t m = 0; m < ms.size(); ++m)
      if (use[m]) {
        ms[k] = ms[m];
        mt[k] = mt[m];
        ++k;
      }
    ms.resize(k);
    mt.resize(k);
  }
  res.markers_used = ms.size();
  if (prm.correspondence == Correspondence::Auto)
    prm.correspondence = ms.size() >= 3 ? Correspondence::DynamicMarkers : Correspondence::Euclidean;
  res.correspondence = prm.correspondence;
  const bool marker_strategy = prm.correspondence != Correspondence::Euclidean;
  if (marker_strategy && ms.size() < 3)
    throw RegistrationError(std::string(toString(prm.correspondence)) + " needs at least 3 marker pairs, got " +
                            std::to_string(ms.size()) + " after screening (" + std::to_string(ids.size()) + " given)");
  if (ms.size() >= 3 && ms.size() < ids.size()) {
    std::vector<Vec3> a(ms.begin(), ms.end()), b(mt.begin(), mt.end());
    hornRigid(a, b);  // the remaining ones may be collinear
  }
  return out;
}

namespace {

/// The limits every strategy applies.
struct Limits {
  double max_d;    ///< mm
  double cos_max;  ///< cos(max_normal_angle_deg)
  bool exclude_boundary;
  explicit Limits(const NicpParams& prm)
      : max_d(prm.max_distance_mm),
        cos_max(std::cos(prm.max_normal_angle_deg * M_PI / 180.0)),
        exclude_boundary(prm.exclude_target_boundary) {}
};

/// Euclidean: the nearest target vertex, then the closest point on its tangent plane.
class EuclideanCorrespondence : public CorrespondenceStrategy {
 public:
  EuclideanCorrespondence(const TargetSurface& t, const Limits& l) : t_(t), l_(l) {}
  bool find(int, const Vec3& cur, const Vec3& curn, Vec3* c) const override {
    double dist;
    const int q = t_.grid.nearest(cur, l_.max_d, &dist);
    if (q < 0 || (l_.exclude_boundary && t_.cloud.boundary[q])) return false;
    *c = cur - (cur - t_.cloud.p[q]).dot(t_.cloud.n[q]) * t_.cloud.n[q];
    // Farther than a grid spacing along the plane from the nearest target point: the point
    // lies beyond the target's extent (a hole, the image edge, a lost flank), and pulling it
    // to that point would drag the source - no correspondence.
    return curn.dot(t_.cloud.n[q]) >= l_.cos_max && (*c - t_.cloud.p[q]).norm() <= t_.spacing_mm;
  }

 private:
  TargetSurface t_;
  Limits l_;
};

/// Normal shooting: along the current normal; the target point nearest the ray.
class NormalShootingCorrespondence : public CorrespondenceStrategy {
 public:
  NormalShootingCorrespondence(const TargetSurface& t, const Limits& l) : t_(t), l_(l) {}
  bool find(int, const Vec3& cur, const Vec3& curn, Vec3* c) const override {
    const double spacing = t_.spacing_mm;
    double best = INFINITY;
    int bq = -1;
    for (double s = -l_.max_d; s <= l_.max_d; s += spacing) {
      const int q = t_.grid.nearest(cur + s * curn, 1.5 * spacing);
      if (q < 0) continue;
      const Vec3 r = t_.cloud.p[q] - cur;
      const double perp = (r - r.dot(curn) * curn).norm();
      if (perp < best) {
        best = perp;
        bq = q;
      }
    }
    if (bq < 0 || !(best < 1.5 * spacing) || (l_.exclude_boundary && t_.cloud.boundary[bq])) return false;
    const Vec3 r = t_.cloud.p[bq] - cur;
    *c = cur + r.dot(curn) * curn;  // the ray's foot nearest that point
    return curn.dot(t_.cloud.n[bq]) >= l_.cos_max;
  }

 private:
  TargetSurface t_;
  Limits l_;
};

/// Marker vectors: the (inverse-distance weighted) displacement of the markers driving a
/// point, from its original (static) or current (dynamic) position, snapped onto the target
/// surface; points no marker drives: Euclidean.
class MarkerVectorCorrespondence : public CorrespondenceStrategy {
 public:
  MarkerVectorCorrespondence(bool dynamic, const Cloud& src, const TargetSurface& t, const Limits& l,
                             const Influence& inf, const RegistrationMarkers& m, const std::vector<int>& lm_vertex)
      : dynamic_(dynamic), src_(src), t_(t), l_(l), inf_(inf), m_(m), lm_vertex_(lm_vertex), rest_(t, l) {}

  void beginIteration(const std::vector<Vec3>& cur) override {
    // Dynamic: target marker - current position of the source marker; static: its motion.
    const auto& ms = m_.source_mm;
    const auto& mt = m_.target_mm;
    mvec_.resize(ms.size());
    for (size_t k = 0; k < ms.size(); ++k)
      mvec_[k] = dynamic_ ? Vec3(mt[k] - (cur[lm_vertex_[k]] + (ms[k] - src_.p[lm_vertex_[k]]))) : Vec3(mt[k] - ms[k]);
  }

  bool find(int i, const Vec3& cur, const Vec3& curn, Vec3* c) const override {
    if (inf_.by_point.empty() || inf_.by_point[i].empty()) return rest_.find(i, cur, curn, c);
    Vec3 d = Vec3::Zero();
    double ws = 0;
    for (auto& [m, wm] : inf_.by_point[i]) {
      d += wm * mvec_[m];
      ws += wm;
    }
    *c = (dynamic_ ? cur : src_.p[i]) + d / ws;
    // Snap onto the target surface near the marker-predicted point.
    double dist;
    const int q = t_.grid.nearest(*c, l_.max_d, &dist);
    if (q < 0 || (l_.exclude_boundary && t_.cloud.boundary[q])) return false;
    *c = *c - (*c - t_.cloud.p[q]).dot(t_.cloud.n[q]) * t_.cloud.n[q];
    // Farther than a grid spacing along the plane: beyond the target's extent.
    return curn.dot(t_.cloud.n[q]) >= l_.cos_max && (*c - t_.cloud.p[q]).norm() <= t_.spacing_mm;
  }

 private:
  bool dynamic_;
  const Cloud& src_;
  TargetSurface t_;
  Limits l_;
  const Influence& inf_;
  const RegistrationMarkers& m_;
  const std::vector<int>& lm_vertex_;
  EuclideanCorrespondence rest_;
  std::vector<Vec3> mvec_;
};

}  // namespace

std::unique_ptr<CorrespondenceStrategy> makeCorrespondence(const NicpParams& prm, const Cloud& src,
                                                           const TargetSurface& target, const Influence& influence,
                                                           const RegistrationMarkers& markers,
                                                           const std::vector<int>& lm_vertex) {
  const Limits l(prm);
  switch (prm.correspondence) {
    case Correspondence::NormalShooting: return std::make_unique<NormalShootingCorrespondence>(target, l);
    case Correspondence::StaticMarkers:
    case Correspondence::DynamicMarkers:
      return std::make_unique<MarkerVectorCorrespondence>(prm.correspondence == Correspondence::DynamicMarkers, src,
                                                          target, l, influence, markers, lm_vertex);
    case Correspondence::Auto:  // (resolved by prepareMarkers)
    case Correspondence::Euclidean: break;
  }
  return std::make_unique<EuclideanCorrespondence>(target, l);
}

}  // namespace tofgate::nicp_detail
