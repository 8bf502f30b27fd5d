#pragma once
// CoachingWindow (issue 34 §5): the patient-facing display - a second top-level window for a
// monitor the patient sees (or video goggles): the current breathing value and its target band,
// drawn large enough to read from 2 m (the value's digits a sixth of the window's height, the
// band and the marker across its whole width), with one word of instruction. For deep-
// inspiration breath hold the value is the chest's vertical deviation from the breath-hold
// reference and the band the DIBH window; for free-breathing amplitude gating, the gated ROI's
// signal and its gating window. Paint-only: a new value never re-lays out anything.
#include <QString>
#include <QWidget>
#include <cmath>

namespace tofgate::ui {

struct CoachingState {
  bool valid = false;            ///< a value and a band to show
  QString title;                 ///< "BREATH HOLD" / "BREATHING"
  double value = NAN;            ///< mm
  double low = NAN, high = NAN;  ///< the target band, mm
  QString instruction;           ///< "HOLD" / "BREATHE IN" / "BREATHE OUT" / "RELAX" ...
  QString note;                  ///< why there is nothing to show
};

/// The state for a value and its band: the instruction from where the value lies (inside: the
/// mode's "hold" word; below: breathe in; above: breathe out). An infinite bound (an open-ended
/// window) is drawn 5 mm from the other one.
CoachingState coachingState(const QString& title, double value, double low, double high, bool breath_hold);

class CoachingWindow : public QWidget {
  Q_OBJECT
 public:
  explicit CoachingWindow(QWidget* parent = nullptr);
  void setState(const CoachingState& s);
  const CoachingState& state() const { return state_; }

 protected:
  void paintEvent(QPaintEvent*) override;

 private:
  CoachingState state_;
};

}  // namespace tofgate::ui
