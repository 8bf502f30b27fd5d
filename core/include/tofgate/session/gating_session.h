#pragma once
// The workstation's gating configuration, without Qt (issue 13 §1): the settings per channel
// (an ROI, or a tracker marker's AP channel "<tool>_ap"), the list of channels the operator can
// gate on, each mode's own limits (a mode switch never reads one mode's numbers in the units of
// another, issue 17 §2), and the checks that refuse a window the signal cannot reach. The
// gating panel shows and edits this; the engine gates with settings() (GatingStage).
//
// Units: amplitude and breath-hold limits in mm of the channel's signal (table frame heights,
// or a marker's AP), baseline windows in mm from the end-exhale reference, amplitude-percent in
// % of the recent breath, phase in rad, hold times in s. Threads: one (the GUI thread).

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "tofgate/engine/pipeline.h"
#include "tofgate/gating/gate.h"

namespace tofgate {

/// "thorax - amplitude 12.0-15.0 mm" style text of a window: "12.0-15.0 mm", "0-30 %",
/// "+0.0 .. +3.0 mm from end-exhale", "0.00-1.26 rad", "level 170.0 ± 2.0 mm" (UTF-8); empty
/// for Off.
std::string gateWindowText(const GateConfig& c);

/// The channel's value in r: an ROI's height or a marker's AP (mm); NaN if none or invalid.
double gateChannelNowMm(const EngineResult* r, const std::string& channel);

/// A tracker marker's AP channel ("<tool>_ap").
bool isMarkerChannel(const std::string& channel);

class GatingSession {
 public:
  /// The saved settings (empty: the first start's default - exhale on the abdomen, 0-30 %).
  explicit GatingSession(std::map<std::string, GateConfig> settings = {});

  const std::map<std::string, GateConfig>& settings() const { return settings_; }
  /// The channel's settings (Off when it has none).
  GateConfig config(const std::string& channel) const;
  /// Sets one channel's settings; a channel not listed yet joins the list. True when the
  /// channel list changed.
  bool set(const std::string& channel, const GateConfig& c);

  /// The channels to choose from: the ROIs (automatic: abdomen, thorax), then the marker
  /// channels seen since the tracker connected and those still gated after it went.
  std::vector<std::string> channels() const;
  /// A new ROI set (empty names: automatic ROIs). True when the list changed.
  bool setRoiNames(std::vector<std::string> names);
  /// A new result: marker channels with AP values join the list; without a tracker they leave
  /// it, except those still gated (they hold the beam until switched off). True when changed.
  bool noteChannels(const EngineResult& r);

  /// What the operator had typed for a mode, kept when switching to another.
  void rememberTyped(const std::string& channel, GateMode mode, double low, double high);
  /// The limits to show for a newly chosen mode: the typed ones, else the applied ones when
  /// the channel gates in that mode, else a first window in the mode's own units from the
  /// channel's breathing in `latest` (amplitude: end-exhale - 0.5 .. + 30 % of the breath;
  /// breath-hold: the current level +- 2 mm; baseline -0.5 .. max(1, 30 % of the breath);
  /// percent 0-30; phase 0-1.26 rad).
  std::pair<double, double> limitsFor(const std::string& channel, GateMode mode, const EngineResult* latest) const;

  /// Why c cannot be applied to channel now (empty: it can): a breath-hold tolerance <= 0, a
  /// window whose high is not above its low, or an amplitude / breath-hold / baseline window
  /// that the channel's recent signal in `latest` (end-exhale .. end-inhale and now, widened
  /// by one breath amplitude, >= 5 mm) does not come near - almost always a number in the
  /// wrong units, and a window never reached would hold the beam for good.
  static std::string refusal(const std::string& channel, const GateConfig& c, const EngineResult* latest);

  /// Whether the shown controls (mode, low, high, hold, gating on the predicted signal) differ from what the channel
  /// gates with, each number within `tolerance` (the controls' rounding) counting as the same.
  bool edited(const std::string& channel, const GateConfig& shown, double tolerance) const;

 private:
  std::map<std::string, GateConfig> settings_;
  std::vector<std::string> roi_names_{"abdomen", "thorax"};
  std::vector<std::string> marker_channels_;
  std::map<std::pair<std::string, GateMode>, std::pair<double, double>> typed_;
};

}  // namespace tofgate
