#pragma once
// The engine's gating step: one GatingChannel (analysis + gate) per ROI, fed with every
// engine result; the beam is on only when every ROI whose gating is configured is open
// (and off when none is). Also produces the fail-safe results the engine publishes when
// frames stop arriving (stalled or lost source), so the beam state never freezes at "on".
#include <Eigen/Core>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "tofgate/gating/gate.h"
#include "tofgate/gating/tolerance_gate.h"

namespace tofgate {

struct EngineResult;

struct RoiGating {
  std::string roi;
  BreathingState analysis;
  GateDecision gate;
  bool gated = false;  ///< this ROI's gate takes part in the beam decision
};

struct BeamState {
  bool on = false;
  GateReason reason = GateReason::Off;
  std::string roi;  ///< the ROI that decided (the first closed one, or the gating ROI)
  double value_mm = NAN, phase_rad = NAN;
  bool predicting = false;    ///< the deciding ROI gates on its predicted signal
  double predicted_mm = NAN;  ///< its prediction for t + horizon
};

class GatingStage {
 public:
  GatingStage();
  /// Gate settings by ROI name (mode Off or absent: analysed, not gated). Applies from the
  /// next sample; changing a ROI's settings restarts its gate, not its analysis.
  void setSettings(const std::map<std::string, GateConfig>& s);
  const std::map<std::string, GateConfig>& settings() const { return settings_; }
  /// The horizon of the channels that gate on the predicted signal (GateConfig::predict): the
  /// system latency, s. A change restarts their predictors.
  void setPredictionHorizon(double s);
  double predictionHorizonS() const { return horizon_s_; }
  /// Runs on a frame's result; frame_dropped: frames were lost before this one.
  void process(EngineResult& r, bool source_lost, bool frame_dropped, bool clock_jump = false);
  /// A result for "no frame since last.t_s": every channel closed with SourceStalled or
  /// SourceLost at time t_s.
  std::shared_ptr<EngineResult> noFrame(const EngineResult& last, double t_s, bool lost, bool paused = false);
  /// The position tolerances on the motion monitor's deviation (issue 34; enabled: they take
  /// part in the beam beside the ROI gates, as the channel they name: dev_long, ...).
  void setTolerances(const ToleranceConfig& t);
  const ToleranceConfig& tolerances() const { return tol_.config(); }
  void reset();

 private:
  ToleranceGate tol_;
  void decideBeam(EngineResult& r) const;
  GatingChannel& channel(const std::string& name, const GateConfig& cfg);
  double horizon_s_ = GatingChannel::kDefaultPredictionHorizonS;
  std::map<std::string, GateConfig> settings_;
  std::map<std::string, GatingChannel> channels_;
  /// Each ROI's outline when its channel last saw it: a moved or resized ROI is another
  /// signal (another mean height), so its analysis restarts (issue 17 §6: the step of the
  /// edit went into the breath amplitudes and the baseline-drift alarm).
  std::map<std::string, std::vector<Eigen::Vector2d>> roi_outlines_;
};

}  // namespace tofgate
