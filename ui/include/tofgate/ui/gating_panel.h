#pragma once
// GatingPanel: the Gating group of the workstation - per channel (an ROI or a tracker marker's
// AP) the mode, the window in the mode's units, the breath-hold timer; Apply and Revert, and a
// warning while the controls differ from what the engine gates with (issue 17 §1). It shows and
// edits a GatingSession (core, Qt-free): the checks, each mode's own limits and the channel
// list live there. Applying goes through the `apply` callback (the window sets the engine's
// gating and saves it), so the panel never talks to the engine or the other panels.
#include <QGroupBox>
#include <functional>
#include <string>

#include "tofgate/session/gating_session.h"

class QCheckBox;
class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QPushButton;

namespace tofgate::ui {

class GatingPanel : public QGroupBox {
  Q_OBJECT
 public:
  /// session: the settings shown (outlives the panel); latest: the newest engine result (for
  /// first windows and the reach check; may return nullptr); apply: sets one channel's
  /// settings everywhere (and calls channelsChanged / configChanged back).
  GatingPanel(GatingSession* session, std::function<ResultPtr()> latest,
              std::function<void(const std::string&, const GateConfig&)> apply, QWidget* parent = nullptr);
  /// The channel list changed in the session: the list is rebuilt, the current choice kept.
  void channelsChanged();
  /// A channel's settings changed in the session: the controls follow if it is shown.
  void configChanged(const std::string& channel);
  /// The channel shown.
  std::string channel() const;
  /// Applies the controls to the shown channel (the Apply button), or says why not.
  void applyControls();

 signals:
  /// For the status bar: what happened (applied, refused and why).
  void message(const QString& text, int timeout_ms);

 private:
  void loadControls();
  void switchModeLimits(const QString& mode);
  void updateEdited();
  QString appliedText(const std::string& channel) const;  ///< "<channel> gates with: <mode> <window>"
  GateConfig shown() const;

  GatingSession* session_;
  std::function<ResultPtr()> latest_;
  std::function<void(const std::string&, const GateConfig&)> apply_;
  QComboBox* channel_box_ = nullptr;
  QComboBox* mode_box_ = nullptr;
  QDoubleSpinBox* low_box_ = nullptr;
  QDoubleSpinBox* high_box_ = nullptr;
  QDoubleSpinBox* hold_box_ = nullptr;
  QCheckBox* predict_box_ = nullptr;  ///< GateConfig::predict (latency compensation)
  QPushButton* revert_ = nullptr;
  QLabel* edited_ = nullptr;  ///< "Edited - not applied" while the controls differ from the engine's
  QString shown_mode_;        ///< the mode the limit boxes hold numbers of
  bool loading_ = false;      ///< the controls are being loaded: no mode-switch limits
};

}  // namespace tofgate::ui
