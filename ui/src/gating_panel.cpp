#include "tofgate/ui/gating_panel.h"

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QLabel>
#include <QPushButton>
#include <QScrollArea>
#include <QTimer>
#include <cmath>
#include <cstdio>

#include "tofgate/numbers.h"

namespace tofgate::ui {

namespace {
// The limit boxes' rounding: within it a shown value is the applied one.
constexpr int kDecimals = 2;
const double kTolerance = 0.5 * std::pow(10.0, -kDecimals) + 1e-12;
}  // namespace

GatingPanel::GatingPanel(GatingSession* session, std::function<ResultPtr()> latest,
                         std::function<void(const std::string&, const GateConfig&)> apply, QWidget* parent)
    : QGroupBox("Gating", parent), session_(session), latest_(std::move(latest)), apply_(std::move(apply)) {
  setObjectName("gatingPanel");
  auto* gf = new QFormLayout(this);
  channel_box_ = new QComboBox(this);
  channel_box_->setObjectName("gateRoi");
  mode_box_ = new QComboBox(this);
  mode_box_->setObjectName("gateMode");
  for (GateMode m : {GateMode::Off, GateMode::Amplitude, GateMode::AmplitudeBaseline, GateMode::AmplitudePercent,
                     GateMode::Phase, GateMode::BreathHold})
    mode_box_->addItem(toString(m));
  low_box_ = new QDoubleSpinBox(this);
  low_box_->setObjectName("gateLow");
  high_box_ = new QDoubleSpinBox(this);
  high_box_->setObjectName("gateHigh");
  for (auto* b : {low_box_, high_box_}) {
    b->setRange(-1000, 1000);
    b->setDecimals(kDecimals);
  }
  hold_box_ = new QDoubleSpinBox(this);
  hold_box_->setObjectName("gateHold");
  hold_box_->setRange(1, 120);
  hold_box_->setDecimals(kDecimals);
  hold_box_->setSuffix(" s");
  hold_box_->setToolTip("Breath-hold: longest hold before the beam is held");
  predict_box_ = new QCheckBox("Gate on the predicted signal", this);
  predict_box_->setObjectName("gatePredict");
  predict_box_->setToolTip(
      "Latency compensation: the window is tested on the signal predicted the system latency ahead (beam latency + "
      "the measured frame-to-gate latency), so the beam switches when the patient crosses the window, not one "
      "latency later. While the prediction is unreliable (irregular breathing, a cough) the measured signal decides "
      "and the beam indicator says so (prediction-unreliable).");
  auto* apply_btn = new QPushButton("Apply gating", this);
  apply_btn->setObjectName("gateApply");
  revert_ = new QPushButton("Revert", this);
  revert_->setObjectName("gateRevert");
  revert_->setToolTip("Back to the settings the engine gates with");
  revert_->setEnabled(false);
  // Shown while the controls differ from what the engine applies: the panel never claims a
  // setting the beam does not use (it said "off" while the beam still gated).
  edited_ = new QLabel(this);
  edited_->setObjectName("gateEdited");
  edited_->setWordWrap(true);
  edited_->setStyleSheet("color: #e65100; font-weight: bold;");
  edited_->hide();
  gf->addRow("ROI / marker", channel_box_);
  gf->addRow("Mode", mode_box_);
  gf->addRow("Low / level", low_box_);
  gf->addRow("High / tolerance", high_box_);
  gf->addRow("Max hold", hold_box_);
  gf->addRow(predict_box_);
  auto* buttons_row = new QHBoxLayout;
  buttons_row->addWidget(apply_btn, 1);
  buttons_row->addWidget(revert_);
  gf->addRow(buttons_row);
  gf->addRow(edited_);

  connect(channel_box_, &QComboBox::currentTextChanged, this, [this] { loadControls(); });
  connect(mode_box_, &QComboBox::currentTextChanged, this, [this](const QString& m) {
    // Each mode keeps its own limits: switching never reads the numbers of one mode in the
    // units of another (0-30 % became 0-30 mm against a 165-176 mm signal: a beam held forever).
    if (!loading_) switchModeLimits(m);
    // Units follow the mode.
    const QString unit = m == "amplitude-percent" ? " %" : m == "phase" ? " rad" : " mm";
    low_box_->setSuffix(unit);
    high_box_->setSuffix(unit);
    hold_box_->setEnabled(m == "breath-hold");
    updateEdited();
  });
  connect(apply_btn, &QPushButton::clicked, this, [this] { applyControls(); });
  connect(revert_, &QPushButton::clicked, this, [this] { loadControls(); });
  for (auto* b : {low_box_, high_box_, hold_box_})
    connect(b, QOverload<double>::of(&QDoubleSpinBox::valueChanged), this, [this] { updateEdited(); });
  connect(predict_box_, &QCheckBox::toggled, this, [this] { updateEdited(); });
  channelsChanged();
  loadControls();
}

std::string GatingPanel::channel() const { return channel_box_->currentText().toStdString(); }

void GatingPanel::channelsChanged() {
  const QString cur = channel_box_->currentText();
  QStringList names;
  for (const std::string& n : session_->channels()) names << QString::fromStdString(n);
  QStringList have;
  for (int i = 0; i < channel_box_->count(); ++i) have << channel_box_->itemText(i);
  if (have == names) return;
  channel_box_->blockSignals(true);
  channel_box_->clear();
  channel_box_->addItems(names);
  channel_box_->setCurrentText(names.contains(cur) ? cur : names.front());
  channel_box_->blockSignals(false);
  if (channel_box_->currentText() != cur) loadControls();
}

void GatingPanel::configChanged(const std::string& ch) {
  if (ch == channel()) loadControls();
}

void GatingPanel::loadControls() {
  const GateConfig c = session_->config(channel());
  loading_ = true;
  mode_box_->setCurrentText(toString(c.mode));
  loading_ = false;
  low_box_->setValue(c.low);
  high_box_->setValue(c.high);
  hold_box_->setValue(c.max_hold_s);
  predict_box_->setChecked(c.predict);
  shown_mode_ = toString(c.mode);
  updateEdited();
}

GateConfig GatingPanel::shown() const {
  GateConfig c = session_->config(channel());  // the settings the controls do not show stay
  parseGateMode(mode_box_->currentText().toStdString(), &c.mode);
  c.low = low_box_->value();
  c.high = high_box_->value();
  c.max_hold_s = hold_box_->value();
  c.predict = predict_box_->isChecked();
  return c;
}

void GatingPanel::updateEdited() {
  const std::string ch = channel();
  const bool edited = session_->edited(ch, shown(), kTolerance);
  revert_->setEnabled(edited);
  if (edited) edited_->setText(QString("Edited - not applied. %1").arg(appliedText(ch)));
  edited_->setVisible(edited);
}

QString GatingPanel::appliedText(const std::string& ch) const {
  const GateConfig c = session_->config(ch);
  const QString applied = c.mode == GateMode::Off
                              ? QString("off")
                              : QString("%1 %2%3").arg(toString(c.mode), QString::fromStdString(gateWindowText(c)),
                                                       c.predict ? QString(", on the predicted signal") : QString());
  return QString("%1 gates with: %2").arg(QString::fromStdString(ch), applied);
}

void GatingPanel::switchModeLimits(const QString& mode) {
  const std::string ch = channel();
  // Keep what the operator had typed for the mode being left.
  GateMode left = GateMode::Off, gm = GateMode::Off;
  if (parseGateMode(shown_mode_.toStdString(), &left))
    session_->rememberTyped(ch, left, low_box_->value(), high_box_->value());
  shown_mode_ = mode;
  parseGateMode(mode.toStdString(), &gm);
  const ResultPtr r = latest_ ? latest_() : nullptr;
  const auto lim = session_->limitsFor(ch, gm, r.get());
  low_box_->setValue(lim.first);
  high_box_->setValue(lim.second);
}

void GatingPanel::applyControls() {
  const std::string ch = channel();
  const GateConfig c = shown();
  const ResultPtr r = latest_ ? latest_() : nullptr;
  if (const std::string why = GatingSession::refusal(ch, c, r.get()); !why.empty()) {
    // Refused: the engine keeps the window it has. The reason stands in the panel, beside the
    // button just pressed, until the next edit (and in the status bar).
    emit message("Not applied: " + QString::fromStdString(why), 15000);
    edited_->setText(QString("Not applied: %1. %2").arg(QString::fromStdString(why), appliedText(ch)));
    edited_->setVisible(true);
    // Scrolled into view once laid out: the reason is not left below the panel's fold.
    QTimer::singleShot(0, this, [this] {
      for (QWidget* p = parentWidget(); p; p = p->parentWidget())
        if (auto* area = qobject_cast<QScrollArea*>(p)) {
          area->ensureWidgetVisible(edited_, 0, 4);
          break;
        }
    });
    std::fprintf(stderr, "tofgate: gating %s not applied: %s\n", ch.c_str(), why.c_str());
    return;
  }
  apply_(ch, c);
  updateEdited();
  std::fprintf(stderr, "tofgate: gating %s: %s %s..%s\n", ch.c_str(), toString(c.mode), formatFixed(c.low, 2).c_str(),
               formatFixed(c.high, 2).c_str());
  // In the panel's words ("breath-hold level 173.7 ± 2.0 mm"; it read "173.7 .. 2" like a range).
  emit message(QString("Gating on %1: %2 %3")
                   .arg(QString::fromStdString(ch), toString(c.mode), QString::fromStdString(gateWindowText(c))),
               8000);
}

}  // namespace tofgate::ui
