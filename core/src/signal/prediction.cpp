// Online motion prediction (prediction.h): a uniform grid fed by the input samples, and the
// methods as components that learn from each grid point's target and predict the displacement
// over the horizon from the newest grid point.
#include "tofgate/signal/prediction.h"

#include <Eigen/Dense>
#include <algorithm>
#include <limits>
#include <stdexcept>

#include "tofgate/enum_names.h"

namespace tofgate {

namespace {

constexpr EnumName<PredictionMethod> kMethodNames[] = {
    {PredictionMethod::Hold, "hold"}, {PredictionMethod::Lms, "lms"},           {PredictionMethod::Rls, "rls"},
    {PredictionMethod::Knn, "knn"},   {PredictionMethod::Ensemble, "ensemble"}, {PredictionMethod::Offline, "offline"},
    {PredictionMethod::Auto, "auto"},
};
static_assert(std::size(kMethodNames) == static_cast<size_t>(PredictionMethod::Auto) + 1, "every method named");

constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::min();

/// The uniform-grid history: values and their slow level, in a ring.
struct Grid {
  int d = 1;
  double dt = 0.1;
  std::int64_t cap = 0;
  std::vector<double> x, lvl;
  std::int64_t n = 0;      ///< grid points so far (indices 0 .. n-1)
  std::int64_t start = 0;  ///< first index of the current continuous segment
  const double* at(std::int64_t j) const { return &x[static_cast<size_t>(j % cap) * d]; }
  const double* levelAt(std::int64_t j) const { return &lvl[static_cast<size_t>(j % cap) * d]; }
  std::int64_t last() const { return n - 1; }
};

/// Horizon on the grid: H = (K + f) dt; the target of origin o is known at grid index o + Kt.
struct Horizon {
  int K = 1;
  double f = 0;
  int Kt = 1;
  explicit Horizon(double h_steps) {
    K = static_cast<int>(std::floor(h_steps + 1e-9));
    f = h_steps - K;
    if (f < 1e-9) f = 0;
    Kt = K + (f > 0 ? 1 : 0);
  }
  double target(const Grid& g, std::int64_t o, int c) const {
    const double a = g.at(o + K)[c];
    return f > 0 ? (1 - f) * a + f * g.at(o + K + 1)[c] : a;
  }
};

class Component {
 public:
  virtual ~Component() = default;
  /// Grid point g.last() was appended: learn from the target that became known, then predict
  /// the displacement over the horizon from g.last() into delta[d]. false: not ready.
  virtual bool step(const Grid& g, const Horizon& h, double* delta) = 0;
};

class HoldComponent : public Component {
 public:
  bool step(const Grid& g, const Horizon&, double* delta) override {
    std::fill(delta, delta + g.d, 0.0);
    return true;
  }
};

/// The linear regressor of one channel at origin o: lags first differences, the level, 1.
/// The differences are taken kLagStride grid steps apart (0.2 s at the default grid: the
/// accuracy of 1-step differences at half the regressor size, measured on ExtMarker).
constexpr int kLagStride = 2;
int regressorSize(int lags) { return lags + 2; }
int regressorSpan(int lags) { return lags * kLagStride; }
void regressor(const Grid& g, std::int64_t o, int c, int lags, double* phi) {
  for (int i = 0; i < lags; ++i) phi[i] = g.at(o - kLagStride * i)[c] - g.at(o - kLagStride * (i + 1))[c];
  phi[lags] = g.at(o)[c] - g.levelAt(o)[c];
  phi[lags + 1] = 1.0;
}

/// RLS (exponential forgetting), LMS (normalised) or offline least squares, one model a channel.
class LinearComponent : public Component {
 public:
  enum Kind { Rls, Lms, Offline };
  LinearComponent(Kind kind, int d, int lags, const PredictionParams& p, std::int64_t fit_at)
      : kind_(kind), lags_(lags), lambda_(p.rls_lambda), mu_(p.lms_mu), fit_at_(fit_at) {
    const int n = regressorSize(lags);
    for (int c = 0; c < d; ++c) {
      models_.push_back({Eigen::MatrixXd::Identity(n, n) * 100.0, Eigen::VectorXd::Zero(n), 0, Eigen::VectorXd()});
      if (kind == Offline) models_.back().P.setZero();  // the normal matrix
    }
    phi_.resize(n);
    pphi_.resize(n);
  }
  bool step(const Grid& g, const Horizon& h, double* delta) override {
    const std::int64_t o = g.last() - h.Kt;  // the origin whose target arrived
    const bool can_learn = o - regressorSpan(lags_) >= g.start && !fitted_;
    bool ready = g.last() - regressorSpan(lags_) >= g.start;
    for (int c = 0; c < g.d; ++c) {
      Model& m = models_[c];
      if (can_learn) learn(g, h, o, c, &m);
      if (kind_ != Offline && m.updates < regressorSize(lags_)) ready = false;
    }
    if (kind_ == Offline && !fitted_ && g.last() >= fit_at_ && models_[0].updates > 0) {
      for (Model& m : models_) fit(&m);
      fitted_ = true;
    }
    if (kind_ == Offline && !fitted_) ready = false;
    if (!ready) return false;
    for (int c = 0; c < g.d; ++c) {
      regressor(g, g.last(), c, lags_, phi_.data());
      delta[c] = models_[c].w.dot(phi_);
    }
    return true;
  }

 private:
  struct Model {
    Eigen::MatrixXd P;  ///< RLS: inverse correlation; offline: normal matrix
    Eigen::VectorXd w;
    int updates;
    Eigen::VectorXd b;  ///< offline: right-hand side
  };
  void learn(const Grid& g, const Horizon& h, std::int64_t o, int c, Model* m) {
    regressor(g, o, c, lags_, phi_.data());
    const double y = h.target(g, o, c) - g.at(o)[c];
    ++m->updates;
    if (kind_ == Offline) {
      if (m->b.size() == 0) m->b = Eigen::VectorXd::Zero(phi_.size());
      m->P.noalias() += phi_ * phi_.transpose();
      m->b += y * phi_;
      return;
    }
    const double err = y - m->w.dot(phi_);
    if (kind_ == Lms) {
      m->w += (mu_ * err / (1e-6 + phi_.squaredNorm())) * phi_;
      return;
    }
    pphi_.noalias() = m->P * phi_;
    const double den = lambda_ + phi_.dot(pphi_);
    if (!(den > 0) || !std::isfinite(den)) return;
    m->w += (err / den) * pphi_;
    m->P = (m->P - (pphi_ * pphi_.transpose()) / den) / lambda_;
    // Wind-up guard: with no excitation (a breath hold) forgetting inflates P without bound.
    if (m->P.trace() > 1e8 || !std::isfinite(m->P(0, 0)))
      m->P = Eigen::MatrixXd::Identity(phi_.size(), phi_.size()) * 100.0;
  }
  void fit(Model* m) {
    const int n = static_cast<int>(m->P.rows());
    const double ridge = 1e-6 * std::max(1.0, m->P.trace() / n);
    m->w = (m->P + ridge * Eigen::MatrixXd::Identity(n, n)).ldlt().solve(m->b);
    if (!m->w.allFinite()) m->w.setZero();
  }
  Kind kind_;
  int lags_;
  double lambda_, mu_;
  std::int64_t fit_at_;  ///< offline: the grid index of the fit
  bool fitted_ = false;
  std::vector<Model> models_;
  Eigen::VectorXd phi_, pphi_;
};

/// Analogue forecasting over the recent past (k nearest windows, all channels at once).
class KnnComponent : public Component {
 public:
  KnnComponent(int d, const PredictionParams& p, std::int64_t memory)
      : d_(d), W_(p.knn_window), S_(p.knn_stride), k_(p.knn_k), memory_(memory) {
    F_ = W_ * d_ + d_;
    cap_ = memory_ + 8;
    feat_.assign(static_cast<size_t>(cap_ * F_), 0.f);
    origin_.assign(static_cast<size_t>(cap_), kNone);
    acc_.resize(d_);
  }
  int span() const { return W_ * S_; }
  bool step(const Grid& g, const Horizon& h, double* delta) override {
    const std::int64_t o = g.last();
    if (o - span() < g.start) return false;
    float* f = &feat_[static_cast<size_t>((o % cap_) * F_)];
    features(g, o, f);
    origin_[static_cast<size_t>(o % cap_)] = o;
    // Candidates: windows of this segment whose displacement over H is known.
    cand_.clear();
    const std::int64_t lo = std::max(g.start + span(), o - memory_);
    // Every other window: neighbouring windows are near-duplicates (half the search, the same
    // accuracy on ExtMarker).
    for (std::int64_t s = o - h.Kt; s >= lo; s -= 2) {
      const size_t slot = static_cast<size_t>(s % cap_);
      if (origin_[slot] != s) continue;
      const float* fs = &feat_[slot * F_];
      float dist = 0;
      for (int i = 0; i < F_; ++i) {
        const float e = f[i] - fs[i];
        dist += e * e;
      }
      cand_.emplace_back(dist, s);
    }
    if (static_cast<int>(cand_.size()) < k_) return false;
    std::nth_element(cand_.begin(), cand_.begin() + (k_ - 1), cand_.end());
    std::fill(acc_.begin(), acc_.end(), 0.0);
    double wsum = 0;
    for (int i = 0; i < k_; ++i) {
      const double w = 1.0 / (cand_[i].first + 1e-3);
      const std::int64_t s = cand_[i].second;
      for (int c = 0; c < d_; ++c) acc_[c] += w * (h.target(g, s, c) - g.at(s)[c]);
      wsum += w;
    }
    for (int c = 0; c < d_; ++c) delta[c] = acc_[c] / wsum;
    return true;
  }

 private:
  void features(const Grid& g, std::int64_t o, float* f) const {
    const double* xo = g.at(o);
    for (int j = 1; j <= W_; ++j) {
      const double* xj = g.at(o - static_cast<std::int64_t>(j) * S_);
      for (int c = 0; c < d_; ++c) f[(j - 1) * d_ + c] = static_cast<float>(xj[c] - xo[c]);
    }
    const double* lo = g.levelAt(o);
    const double wl = std::sqrt(static_cast<double>(W_));
    for (int c = 0; c < d_; ++c) f[W_ * d_ + c] = static_cast<float>(wl * (xo[c] - lo[c]));
  }
  int d_, W_, S_, k_, F_;
  std::int64_t memory_, cap_;
  std::vector<float> feat_;
  std::vector<std::int64_t> origin_;
  std::vector<std::pair<float, std::int64_t>> cand_;
  std::vector<double> acc_;
};

/// Past predictions of one method by origin, to score them when their targets arrive.
class ErrorTracker {
 public:
  ErrorTracker(int d, int Kt, double alpha) : d_(d), cap_(Kt + 2), alpha_(alpha) {
    pred_.assign(static_cast<size_t>(cap_ * d), 0.0);
    origin_.assign(static_cast<size_t>(cap_), kNone);
  }
  /// The target of origin g.last() - Kt arrived: score its prediction; returns its squared
  /// error summed over channels (NaN if none was made).
  double score(const Grid& g, const Horizon& h) {
    const std::int64_t o = g.last() - h.Kt;
    if (o < g.start) return NAN;
    const size_t slot = static_cast<size_t>(o % cap_);
    if (origin_[slot] != o) return NAN;
    double e2 = 0;
    for (int c = 0; c < d_; ++c) {
      const double e = pred_[slot * d_ + c] - h.target(g, o, c);
      e2 += e * e;
    }
    mse_ = std::isnan(mse_) ? e2 / d_ : (1 - alpha_) * mse_ + alpha_ * e2 / d_;
    return e2;
  }
  /// The method's step at g.last(): its prediction (the newest value + delta) kept to be
  /// scored, or - when it made none (ok false) - nothing kept for that origin.
  void record(const Grid& g, bool ok, const double* delta) {
    const std::int64_t o = g.last();
    const size_t slot = static_cast<size_t>(o % cap_);
    origin_[slot] = ok ? o : kNone;
    if (ok)
      for (int c = 0; c < d_; ++c) pred_[slot * d_ + c] = g.at(o)[c] + delta[c];
  }
  double mse() const { return mse_; }

 private:
  int d_;
  std::int64_t cap_;
  double alpha_;
  double mse_ = NAN;
  std::vector<double> pred_;
  std::vector<std::int64_t> origin_;
};

/// rls and knn weighted by the inverse of their recent mean squared error.
class EnsembleComponent : public Component {
 public:
  EnsembleComponent(std::vector<std::unique_ptr<Component>> parts, int d, int Kt, double alpha)
      : parts_(std::move(parts)) {
    for (size_t i = 0; i < parts_.size(); ++i) {
      errors_.emplace_back(d, Kt, alpha);
      deltas_.emplace_back(d, 0.0);
    }
  }
  bool step(const Grid& g, const Horizon& h, double* delta) override {
    double wsum = 0;
    std::fill(delta, delta + g.d, 0.0);
    bool any = false;
    for (size_t i = 0; i < parts_.size(); ++i) {
      errors_[i].score(g, h);
      const bool ok = parts_[i]->step(g, h, deltas_[i].data());
      errors_[i].record(g, ok, deltas_[i].data());
      if (!ok) continue;
      const double mse = errors_[i].mse();
      if (std::isnan(mse)) continue;  // not scored yet: no vote
      const double w = 1.0 / (mse + 1e-6);
      for (int c = 0; c < g.d; ++c) delta[c] += w * deltas_[i][c];
      wsum += w;
      any = true;
    }
    if (!any) return false;
    for (int c = 0; c < g.d; ++c) delta[c] /= wsum;
    return true;
  }

 private:
  std::vector<std::unique_ptr<Component>> parts_;
  std::vector<ErrorTracker> errors_;
  std::vector<std::vector<double>> deltas_;
};

}  // namespace

const char* toString(PredictionMethod m) { return enumName(kMethodNames, m); }
bool parsePredictionMethod(const std::string& s, PredictionMethod* out) { return parseEnumName(kMethodNames, s, out); }

void validate(const PredictionParams& p) {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("prediction: ") + what);
  };
  need(std::isfinite(p.horizon_s) && p.horizon_s > 0 && p.horizon_s <= 10, "horizon_s must be in (0, 10] s");
  need(std::isfinite(p.grid_s) && p.grid_s >= 0.005 && p.grid_s <= 1, "grid_s must be in [0.005, 1] s");
  need(std::isfinite(p.train_s) && p.train_s >= 0, "train_s must be >= 0 s");
  need(std::isfinite(p.history_s) && p.history_s >= p.grid_s && p.history_s <= 30,
       "history_s must be in [grid_s, 30] s");
  need(p.rls_lambda > 0.9 && p.rls_lambda <= 1, "rls_lambda must be in (0.9, 1]");
  need(p.lms_mu > 0 && p.lms_mu < 2, "lms_mu must be in (0, 2)");
  need(p.knn_window >= 1 && p.knn_stride >= 1 && p.knn_k >= 1, "knn_window, knn_stride and knn_k must be >= 1");
  need(std::isfinite(p.knn_memory_s) && p.knn_memory_s > 0 && p.knn_memory_s <= 600,
       "knn_memory_s must be in (0, 600] s");
  need(p.level_tau_s > 0 && p.error_tau_s > 0, "level_tau_s and error_tau_s must be > 0 s");
  need(p.max_gap_s > 0, "max_gap_s must be > 0 s");
}

/// One method and its error, or auto's candidates until it has chosen.
struct MotionPredictor::Impl {
  Grid grid;
  Horizon horizon;
  PredictionParams p;
  double first_t = NAN;   ///< the first sample (the training period runs from it)
  double origin_t = NAN;  ///< the time of grid index 0 (re-anchored at each new segment)
  double last_t = NAN;
  std::vector<double> last_v, point;
  struct Candidate {
    PredictionMethod method;
    std::unique_ptr<Component> comp;
    ErrorTracker errors;
    double sse = 0;
    std::int64_t count = 0;
    std::vector<double> delta;
    bool ok = false;
  };
  std::vector<Candidate> cands;
  PredictionMethod chosen = PredictionMethod::Auto;

  Impl(int d, const PredictionParams& params) : horizon(params.horizon_s / params.grid_s), p(params) {
    grid.d = d;
    grid.dt = p.grid_s;
    const int lags = std::max(1, static_cast<int>(std::lround(p.history_s / p.grid_s)) / kLagStride);
    const std::int64_t memory = static_cast<std::int64_t>(std::ceil(p.knn_memory_s / p.grid_s));
    grid.cap = std::max<std::int64_t>(memory + static_cast<std::int64_t>(p.knn_window) * p.knn_stride,
                                      regressorSpan(lags) + 1) +
               horizon.Kt + 4;
    grid.x.assign(static_cast<size_t>(grid.cap * d), 0.0);
    grid.lvl = grid.x;
    last_v.assign(d, NAN);
    point.assign(d, 0.0);
    // Offline and auto decide once the targets of the training part are in and the first
    // prediction whose target lies past it is due: at train_s - horizon_s.
    const std::int64_t fit_at = static_cast<std::int64_t>(std::floor(p.train_s / p.grid_s + 1e-9)) - horizon.Kt;
    auto make = [&](PredictionMethod m) -> std::unique_ptr<Component> {
      switch (m) {
        case PredictionMethod::Hold: return std::make_unique<HoldComponent>();
        case PredictionMethod::Lms: return std::make_unique<LinearComponent>(LinearComponent::Lms, d, lags, p, 0);
        case PredictionMethod::Rls: return std::make_unique<LinearComponent>(LinearComponent::Rls, d, lags, p, 0);
        case PredictionMethod::Offline:
          return std::make_unique<LinearComponent>(LinearComponent::Offline, d, lags, p, fit_at);
        case PredictionMethod::Knn: return std::make_unique<KnnComponent>(d, p, memory);
        case PredictionMethod::Ensemble: {
          std::vector<std::unique_ptr<Component>> parts;
          parts.push_back(std::make_unique<LinearComponent>(LinearComponent::Rls, d, lags, p, 0));
          parts.push_back(std::make_unique<KnnComponent>(d, p, memory));
          return std::make_unique<EnsembleComponent>(std::move(parts), d, horizon.Kt, alpha());
        }
        case PredictionMethod::Auto: break;
      }
      return nullptr;
    };
    std::vector<PredictionMethod> methods;
    if (p.method == PredictionMethod::Auto)
      methods = {PredictionMethod::Hold, PredictionMethod::Lms, PredictionMethod::Rls, PredictionMethod::Knn,
                 PredictionMethod::Ensemble};
    else methods = {p.method};
    for (PredictionMethod m : methods)
      cands.push_back({m, make(m), ErrorTracker(d, horizon.Kt, alpha()), 0, 0, std::vector<double>(d, 0.0), false});
    if (p.method != PredictionMethod::Auto) chosen = p.method;
  }
  double alpha() const { return std::min(1.0, p.grid_s / p.error_tau_s); }

  void appendGridPoint(const double* v, bool restart) {
    Grid& g = grid;
    const std::int64_t j = g.n;
    double* x = &g.x[static_cast<size_t>(j % g.cap) * g.d];
    double* l = &g.lvl[static_cast<size_t>(j % g.cap) * g.d];
    const double a = std::min(1.0, p.grid_s / p.level_tau_s);
    for (int c = 0; c < g.d; ++c) {
      x[c] = v[c];
      l[c] = (restart || j == 0) ? v[c] : g.levelAt(j - 1)[c] + a * (v[c] - g.levelAt(j - 1)[c]);
    }
    if (restart) g.start = j;
    g.n = j + 1;
    stepComponents();
  }

  void stepComponents() {
    const Grid& g = grid;
    const double since_first = origin_t + static_cast<double>(g.last()) * p.grid_s - first_t;
    // auto: score the candidates over the second half of the training period, then choose.
    const bool choosing = p.method == PredictionMethod::Auto && chosen == PredictionMethod::Auto;
    const double eval_from = p.train_s / 2;
    for (Candidate& c : cands) {
      const double e2 = c.errors.score(g, horizon);
      if (choosing && std::isfinite(e2) && since_first > eval_from) {
        c.sse += e2;
        ++c.count;
      }
      c.ok = c.comp->step(g, horizon, c.delta.data());
      c.errors.record(g, c.ok, c.delta.data());
    }
    if (choosing && since_first >= p.train_s - p.horizon_s - 1e-9 * p.grid_s) choose();
  }

  /// The method in use when it predicted from the newest grid point (nullptr: no prediction).
  const Candidate* active() const {
    for (const Candidate& c : cands)
      if (c.method == chosen) return c.ok ? &c : nullptr;
    return nullptr;
  }

  void choose() {
    size_t best = 0;
    double best_rms = INFINITY;
    for (size_t i = 0; i < cands.size(); ++i) {
      if (cands[i].count == 0) continue;
      const double rms = std::sqrt(cands[i].sse / static_cast<double>(cands[i].count));
      if (rms < best_rms) {
        best_rms = rms;
        best = i;
      }
    }
    if (!std::isfinite(best_rms)) return;  // nothing could be scored yet: keep training
    chosen = cands[best].method;
    Candidate keep = std::move(cands[best]);
    cands.clear();
    cands.push_back(std::move(keep));
  }

  void add(double t, const double* v) {
    if (std::isfinite(last_t) && !(t > last_t)) return;
    for (int c = 0; c < grid.d; ++c)
      if (!std::isfinite(v[c])) return;
    if (std::isnan(first_t)) first_t = t;
    if (std::isnan(last_t) || t - last_t > p.max_gap_s) {
      // A new segment starts on this sample: the grid is re-anchored so that its next index
      // falls at t (indices keep counting, so the rings never mix segments).
      origin_t = t - static_cast<double>(grid.n) * p.grid_s;
      appendGridPoint(v, true);
    } else {
      for (double gt = origin_t + static_cast<double>(grid.n) * p.grid_s; gt <= t + 1e-9 * p.grid_s;
           gt = origin_t + static_cast<double>(grid.n) * p.grid_s) {
        const double a = (gt - last_t) / (t - last_t);
        for (int c = 0; c < grid.d; ++c) point[c] = last_v[c] + a * (v[c] - last_v[c]);
        appendGridPoint(point.data(), false);
      }
    }
    last_t = t;
    std::copy(v, v + grid.d, last_v.begin());
  }
};

MotionPredictor::MotionPredictor(int dims, PredictionParams params) : dims_(dims), params_(params) {
  if (dims < 1) throw std::invalid_argument("prediction: dims must be >= 1");
  validate(params_);
  impl_ = std::make_unique<Impl>(dims_, params_);
}
MotionPredictor::~MotionPredictor() = default;
MotionPredictor::MotionPredictor(MotionPredictor&&) noexcept = default;
MotionPredictor& MotionPredictor::operator=(MotionPredictor&&) noexcept = default;

void MotionPredictor::add(double t_s, const double* values) { impl_->add(t_s, values); }

bool MotionPredictor::ready() const { return impl_->active() != nullptr; }

bool MotionPredictor::predict(double* out) const {
  const Impl::Candidate* a = impl_->active();
  if (!a) {
    std::fill(out, out + dims_, NAN);
    return false;
  }
  // The displacement predicted from the newest grid point, added to the newest input sample.
  for (int c = 0; c < dims_; ++c) out[c] = impl_->last_v[c] + a->delta[c];
  return true;
}

PredictionMethod MotionPredictor::method() const { return impl_->chosen; }

double MotionPredictor::recentRmsError() const {
  for (const auto& c : impl_->cands)
    if (c.method == impl_->chosen) return std::sqrt(c.errors.mse());
  return NAN;
}

void MotionPredictor::reset() { impl_ = std::make_unique<Impl>(dims_, params_); }

std::vector<std::vector<double>> predictSeries(const std::vector<double>& t_s,
                                               const std::vector<std::vector<double>>& rows, int dims,
                                               const PredictionParams& params, PredictionMethod* chosen) {
  MotionPredictor pred(dims, params);
  std::vector<std::vector<double>> out(rows.size(), std::vector<double>(static_cast<size_t>(dims), NAN));
  for (size_t i = 0; i < rows.size(); ++i) {
    pred.add(t_s[i], rows[i].data());
    bool complete = true;
    for (double v : rows[i]) complete = complete && std::isfinite(v);
    if (complete) pred.predict(out[i].data());  // a row with a gap predicts nothing
  }
  if (chosen) *chosen = pred.method();
  return out;
}

}  // namespace tofgate
