#pragma once
// Online respiratory motion prediction: the value of every channel H seconds ahead, to cancel
// the latency between the patient's motion and the beam's response (camera, processing, gate
// stream and the linac's own beam-on/off delay).
//
// Causal: a prediction made after the sample at t uses the samples up to t only (adding a
// later sample never changes an earlier prediction). Adaptive: every method keeps learning
// online from the targets as they arrive (the value at t becomes the target of the prediction
// made at t - H). Multivariate: the channels are predicted jointly (one predictor for, e.g.,
// 3 markers x 3 coordinates; the k-nearest-neighbour search uses all of them), and a single
// channel is the case dims = 1.
//
// Sampling: the input may be irregular (ToF frames, 5 Hz tracker samples, jittered clocks).
// The predictor keeps its own uniform grid (grid_s, 0.1 s by default: the ExtMarker rate),
// linearly interpolated from the input samples; gaps longer than max_gap_s restart the history
// (the learnt weights are kept). A prediction asked between grid points adds the change of the
// input since the last grid point to that grid point's predicted displacement.
//
// Methods (each predicts the displacement x(t + H) - x(t), so "no change" is the prior):
//   hold      the last value held (what a gate without prediction does).
//   lms       normalised least mean squares on the regressor below, per channel.
//   rls       recursive least squares with exponential forgetting (rls_lambda) on the
//             regressor: the last history_s of first differences of the channel, its level
//             against a slow mean (level_tau_s) and a constant - a direct (not iterated)
//             predictor for the horizon, one per channel.
//   knn       analogue forecasting: the knn_k past windows (knn_window grid points at stride
//             knn_stride, over the last knn_memory_s) most like the current one - all channels,
//             shape relative to the current value, plus the level - vote with the
//             displacement that followed them over H, weighted by 1 / distance.
//   ensemble  rls and knn weighted by the inverse of their recent mean squared error
//             (time constant error_tau_s).
//   offline   least squares on the rls regressor fitted once over the first train_s and frozen
//             (the "offline linear regression" baseline of Pohl et al. 2022).
//   auto      every method above runs over the first train_s; the one with the lowest RMS error
//             over the second half of that period is kept, the others are dropped. No
//             prediction is given until the choice is made.
// Ref: Pohl M. et al., Computer Methods and Programs in Biomedicine 2022, 106908 (protocol,
// horizons and the baselines); docs/prediction.md has the measured table.
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tofgate {

enum class PredictionMethod { Hold, Lms, Rls, Knn, Ensemble, Offline, Auto };
const char* toString(PredictionMethod m);
/// false, *out untouched, for an unknown name.
bool parsePredictionMethod(const std::string& s, PredictionMethod* out);

struct PredictionParams {
  PredictionMethod method = PredictionMethod::Auto;
  double horizon_s = 0.1;      ///< how far ahead, s (> 0)
  double grid_s = 0.1;         ///< the predictor's internal sample period, s
  double train_s = 60.0;       ///< auto: the choice; offline: the fit window (from the first sample)
  double history_s = 4.0;      ///< rls / lms / offline: span of the regressor's differences
  double rls_lambda = 0.999;   ///< forgetting factor per grid step (0.999: ~100 s memory at 10 Hz)
  double lms_mu = 0.05;        ///< normalised LMS step
  int knn_window = 15;         ///< grid points in a knn window
  int knn_stride = 2;          ///< grid steps between them
  int knn_k = 20;              ///< neighbours voting
  double knn_memory_s = 60.0;  ///< how far back the knn search looks
  double level_tau_s = 10.0;   ///< the slow mean the level regressor is taken against
  double error_tau_s = 5.0;    ///< recent-error averaging (ensemble weights, recentRmsError)
  double max_gap_s = 1.0;      ///< a longer input gap restarts the history
};

/// Throws std::invalid_argument naming the parameter when one is out of range.
void validate(const PredictionParams& p);

class MotionPredictor {
 public:
  MotionPredictor(int dims, PredictionParams params);
  ~MotionPredictor();
  MotionPredictor(MotionPredictor&&) noexcept;
  MotionPredictor& operator=(MotionPredictor&&) noexcept;

  /// One input sample: t_s strictly increasing (an older or equal time is ignored), values[dims]
  /// in the channels' units. A sample with a NaN in any channel is skipped (a gap).
  void add(double t_s, const double* values);
  /// The prediction of every channel at (time of the last sample) + horizon_s into out[dims];
  /// false (out filled with NaN) while the predictor is not ready: not enough history yet, a
  /// restart after a gap, or auto before its choice.
  bool predict(double* out) const;
  bool ready() const;
  /// The method in use: the configured one, or auto's choice (Auto until it is made).
  PredictionMethod method() const;
  /// RMS over channels of the recent prediction error (the 3-D-free, per-channel root mean
  /// square, exponentially weighted over error_tau_s), in the channels' units; NaN before any
  /// prediction could be checked.
  double recentRmsError() const;
  int dims() const { return dims_; }
  const PredictionParams& params() const { return params_; }
  void reset();

  struct Impl;

 private:
  int dims_;
  PredictionParams params_;
  std::unique_ptr<Impl> impl_;
};

/// Offline convenience over a whole table (the CLI's predict): rows[t][dims] sampled at t_s;
/// returns one row per input row, its prediction for t + horizon made from the rows up to t
/// (NaN while not ready). *chosen receives the method in use at the end.
std::vector<std::vector<double>> predictSeries(const std::vector<double>& t_s,
                                               const std::vector<std::vector<double>>& rows, int dims,
                                               const PredictionParams& params, PredictionMethod* chosen = nullptr);

}  // namespace tofgate
