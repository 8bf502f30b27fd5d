// MainWindow's gating panel: the per-ROI settings (applied to the engine at once and persisted),
// the controls that show them, and each mode's own limits (issue 17 §2). Split from
// main_window.cpp along its responsibilities; the panel's widgets are built in buildUi().
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QLabel>
#include <QPushButton>
#include <QStatusBar>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "tofgate/gating/gate_json.h"
#include "tofgate/ui/main_window.h"

namespace tofgate::ui {

void MainWindow::setGateConfig(const std::string& roi, const GateConfig& cfg) {
  gate_settings_[roi] = cfg;
  engine_->setGating(gate_settings_);
  settings_.setGating(gate_settings_);
  if (gate_roi_box_->findText(QString::fromStdString(roi)) < 0) {
    if (roi.size() > 3 && roi.compare(roi.size() - 3, 3, "_ap") == 0) gate_marker_channels_.push_back(roi);
    else gate_roi_names_ << QString::fromStdString(roi);
    rebuildGateChannelList();
  }
  if (gate_roi_box_->currentText().toStdString() == roi) loadGateControls();
}

void MainWindow::rebuildGateChannelList() {
  const QString cur = gate_roi_box_->currentText();
  QStringList names = gate_roi_names_;
  for (const std::string& m : gate_marker_channels_) names << QString::fromStdString(m);
  QStringList have;
  for (int i = 0; i < gate_roi_box_->count(); ++i) have << gate_roi_box_->itemText(i);
  if (have == names) return;
  gate_roi_box_->blockSignals(true);
  gate_roi_box_->clear();
  gate_roi_box_->addItems(names);
  gate_roi_box_->setCurrentText(names.contains(cur) ? cur : names.front());
  gate_roi_box_->blockSignals(false);
  if (gate_roi_box_->currentText() != cur) loadGateControls();
}

void MainWindow::noteGateChannels(const EngineResult& r) {
  bool added = false;
  if (r.has_tracker) {
    for (const MarkerValue& v : r.markers) {
      if (!v.has_channels) continue;  // no calibration or table yet: no AP to gate on
      const std::string name = v.tool + "_ap";
      if (std::find(gate_marker_channels_.begin(), gate_marker_channels_.end(), name) != gate_marker_channels_.end())
        continue;
      gate_marker_channels_.push_back(name);
      added = true;
    }
  } else if (!gate_marker_channels_.empty()) {
    // The tracker went: its channels leave the list, except those still gated (they hold the
    // beam, "ROI missing", until the operator switches them off).
    std::vector<std::string> keep;
    for (const std::string& m : gate_marker_channels_)
      if (gate_settings_.count(m) && gate_settings_.at(m).mode != GateMode::Off) keep.push_back(m);
    added = keep.size() != gate_marker_channels_.size();
    gate_marker_channels_ = std::move(keep);
  }
  if (added) rebuildGateChannelList();
}

namespace {
/// The channel's value now: an ROI's height or a marker's AP (mm, table frame); NaN if none.
double channelNowMm(const EngineResult* r, const std::string& name) {
  if (!r) return NAN;
  if (const RoiSample* s = r->sample(name)) return s->m.valid ? s->m.height_mm : NAN;
  for (const MarkerValue& v : r->markers)
    if (v.tool + "_ap" == name) return v.valid && v.has_channels ? v.ap_mm : NAN;
  return NAN;
}
}  // namespace

void MainWindow::loadGateControls() {
  const std::string roi = gate_roi_box_->currentText().toStdString();
  auto it = gate_settings_.find(roi);
  const GateConfig c = it != gate_settings_.end() ? it->second : GateConfig{};
  loading_gate_controls_ = true;
  gate_mode_box_->setCurrentText(toString(c.mode));
  loading_gate_controls_ = false;
  gate_low_box_->setValue(c.low);
  gate_high_box_->setValue(c.high);
  gate_hold_box_->setValue(c.max_hold_s);
  shown_gate_mode_ = toString(c.mode);
  updateGateEdited();
}

void MainWindow::updateGateEdited() {
  if (!gate_dirty_) return;
  const std::string roi = gate_roi_box_->currentText().toStdString();
  auto it = gate_settings_.find(roi);
  const GateConfig c = it != gate_settings_.end() ? it->second : GateConfig{};
  GateMode m = GateMode::Off;
  parseGateMode(gate_mode_box_->currentText().toStdString(), &m);
  // Within the boxes' own rounding (2 decimals) a value is the applied one.
  auto differs = [](const QDoubleSpinBox* b, double applied) {
    return std::fabs(b->value() - applied) > 0.5 * std::pow(10.0, -b->decimals()) + 1e-12;
  };
  const bool edited = m != c.mode ||
                      (m != GateMode::Off && (differs(gate_low_box_, c.low) || differs(gate_high_box_, c.high))) ||
                      (m == GateMode::BreathHold && differs(gate_hold_box_, c.max_hold_s));
  gate_revert_->setEnabled(edited);
  if (edited) {
    const QString applied = c.mode == GateMode::Off ? QString("off") : QString("%1 %2").arg(toString(c.mode)).arg(gateWindowText(c));
    gate_dirty_->setText(QString("Edited - not applied. %1 gates with: %2").arg(QString::fromStdString(roi), applied));
  }
  gate_dirty_->setVisible(edited);
}

void MainWindow::switchGateModeLimits(const QString& mode) {
  const std::string roi = gate_roi_box_->currentText().toStdString();
  // Keep what the operator had typed for the mode being left.
  mode_limits_[roi + "|" + shown_gate_mode_.toStdString()] = {gate_low_box_->value(), gate_high_box_->value()};
  shown_gate_mode_ = mode;
  std::pair<double, double> lim;
  auto remembered = mode_limits_.find(roi + "|" + mode.toStdString());
  auto applied = gate_settings_.find(roi);
  GateMode gm = GateMode::Off;
  parseGateMode(mode.toStdString(), &gm);
  if (remembered != mode_limits_.end()) {
    lim = remembered->second;
  } else if (applied != gate_settings_.end() && applied->second.mode == gm) {
    lim = {applied->second.low, applied->second.high};
  } else {
    // A first window in this mode's own units, from the ROI's current breathing where needed:
    // amplitude (mm) at the bottom 30 % of the recent breath, breath-hold at the current level
    // +- 2 mm; exhale (0-30 %, phase 0-1.26 rad) otherwise.
    const ResultPtr r = engine_->latest();
    const RoiGating* g = r ? r->gatingFor(roi) : nullptr;
    const double ex = g ? g->analysis.end_exhale_mm : NAN, amp = g ? g->analysis.amplitude_mm : NAN;
    const double now = channelNowMm(r.get(), roi);
    switch (gm) {
      case GateMode::Amplitude:
        lim = std::isfinite(ex) && std::isfinite(amp) ? std::make_pair(ex - 0.5, ex + 0.3 * amp)
              : std::isfinite(now)                    ? std::make_pair(now - 1.0, now + 1.0)
                                                      : std::make_pair(0.0, 0.0);
        break;
      case GateMode::BreathHold: lim = {std::isfinite(now) ? now : 0.0, 2.0}; break;
      case GateMode::Phase: lim = {0.0, 1.26}; break;
      case GateMode::AmplitudePercent: lim = {0.0, 30.0}; break;
      case GateMode::AmplitudeBaseline:
        lim = {-0.5, std::isfinite(amp) ? std::max(1.0, 0.3 * amp) : 3.0};  // mm above end-exhale
        break;
      default: lim = {0.0, 0.0}; break;
    }
  }
  gate_low_box_->setValue(lim.first);
  gate_high_box_->setValue(lim.second);
}

QString MainWindow::unreachableWindow(const std::string& roi, const GateConfig& c) const {
  if ((c.mode == GateMode::Amplitude || c.mode == GateMode::AmplitudePercent || c.mode == GateMode::AmplitudeBaseline) &&
      !(c.high > c.low))
    return QString("the window's high (%1) must be above its low (%2)").arg(c.high).arg(c.low);
  if (c.mode != GateMode::Amplitude && c.mode != GateMode::BreathHold && c.mode != GateMode::AmplitudeBaseline) return {};
  // Amplitude and breath-hold are in the signal's millimetres: the window must overlap what the
  // ROI has recently done (its end-exhale .. end-inhale levels and the current value), widened
  // by one breath amplitude (at least 5 mm). Without a signal there is nothing to check against.
  const ResultPtr r = engine_->latest();
  const RoiGating* g = r ? r->gatingFor(roi) : nullptr;
  double lo = INFINITY, hi = -INFINITY;
  for (double v : {g ? g->analysis.end_exhale_mm : NAN, g ? g->analysis.end_inhale_mm : NAN, channelNowMm(r.get(), roi)})
    if (std::isfinite(v)) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  if (!(hi >= lo)) return {};
  const double amp = g && std::isfinite(g->analysis.amplitude_mm) ? g->analysis.amplitude_mm : 0.0;
  const double margin = std::max(5.0, amp);
  // Baseline-relative: in heights from the end-exhale reference (when there is one yet).
  const double ref = c.mode == GateMode::AmplitudeBaseline ? (g ? g->analysis.baseline_reference_mm : NAN) : 0.0;
  if (!std::isfinite(ref)) return {};
  const double wlo = ref + (c.mode == GateMode::BreathHold ? c.low - c.high : c.low);
  const double whi = ref + (c.mode == GateMode::BreathHold ? c.low + c.high : c.high);
  if (whi < lo - margin || wlo > hi + margin)
    return QString("the window %1 .. %2 mm is out of reach of %3's signal (%4 .. %5 mm lately)")
        .arg(wlo, 0, 'f', 1).arg(whi, 0, 'f', 1).arg(QString::fromStdString(roi)).arg(lo, 0, 'f', 1).arg(hi, 0, 'f', 1);
  return {};
}

QString gateWindowText(const GateConfig& c) {
  switch (c.mode) {
    case GateMode::Amplitude: return QString("%1-%2 mm").arg(c.low, 0, 'f', 1).arg(c.high, 0, 'f', 1);
    case GateMode::AmplitudePercent: return QString("%1-%2 %").arg(c.low, 0, 'f', 0).arg(c.high, 0, 'f', 0);
    case GateMode::AmplitudeBaseline:
      return QString("%1%2 .. %3%4 mm from end-exhale")
          .arg(c.low >= 0 ? "+" : "").arg(c.low, 0, 'f', 1).arg(c.high >= 0 ? "+" : "").arg(c.high, 0, 'f', 1);
    case GateMode::Phase: return QString("%1-%2 rad").arg(c.low, 0, 'f', 2).arg(c.high, 0, 'f', 2);
    case GateMode::BreathHold:
      return QString("level %1 %2 %3 mm").arg(c.low, 0, 'f', 1).arg(QChar(0x00b1)).arg(c.high, 0, 'f', 1);
    default: return {};
  }
}

void MainWindow::applyGateControls() {
  const std::string roi = gate_roi_box_->currentText().toStdString();
  GateConfig c = gate_settings_.count(roi) ? gate_settings_[roi] : GateConfig{};
  parseGateMode(gate_mode_box_->currentText().toStdString(), &c.mode);
  c.low = gate_low_box_->value();
  c.high = gate_high_box_->value();
  c.max_hold_s = gate_hold_box_->value();
  if (c.mode == GateMode::BreathHold && c.high <= 0) {
    statusBar()->showMessage("Breath-hold needs a tolerance > 0 mm", 8000);
    return;
  }
  const QString why = unreachableWindow(roi, c);
  if (!why.isEmpty()) {
    // Refused: the engine keeps the window it has (a window the signal never reaches would
    // hold the beam for good, and it is almost always a number in the wrong units).
    statusBar()->showMessage("Not applied: " + why, 15000);
    std::fprintf(stderr, "tofgate: gating %s not applied: %s\n", roi.c_str(), why.toStdString().c_str());
    return;
  }
  setGateConfig(roi, c);
  updateGateEdited();
  std::fprintf(stderr, "tofgate: gating %s: %s %.2f..%.2f\n", roi.c_str(), toString(c.mode), c.low, c.high);
  statusBar()->showMessage(QString("Gating on %1: %2 %3 .. %4").arg(QString::fromStdString(roi)).arg(toString(c.mode))
                               .arg(c.low).arg(c.high), 8000);
}

}  // namespace tofgate::ui
