#include "tofgate/ui/plan_panel.h"

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFormLayout>
#include <QGridLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QProgressBar>
#include <QPushButton>
#include <QSignalBlocker>
#include <QSpinBox>
#include <QVBoxLayout>
#include <cmath>

namespace tofgate::ui {

namespace {

const char* kAxis[6] = {"LAT", "LONG", "VERT", "PITCH", "ROLL", "YAW"};
const char* kUnit[6] = {"mm", "mm", "mm", "°", "°", "°"};

/// What the couch does for a correction value, in the therapist's words (IEC 61217 couch).
QString direction(int k, double v) {
  if (std::fabs(v) < 0.05) return "no move";
  const bool pos = v > 0;
  switch (k) {
    case 0: return pos ? "couch to +X (right, facing the gantry)" : "couch to -X (left, facing the gantry)";
    case 1: return pos ? "couch towards the gantry" : "couch away from the gantry";
    case 2: return pos ? "couch up" : "couch down";
    case 3: return pos ? "gantry end up" : "gantry end down";
    case 4: return pos ? "+X side down" : "+X side up";
    default: return pos ? "counter-clockwise from above" : "clockwise from above";
  }
}

}  // namespace

PlanPanel::PlanPanel(QWidget* parent) : QWidget(parent) {
  setObjectName("planPanel");
  auto* lay = new QVBoxLayout(this);

  auto* refbox = new QGroupBox("Reference (planning CT)", this);
  auto* rl = new QVBoxLayout(refbox);
  ref_text_ = new QLabel("none: open the structure set and its plan, a mesh, or capture the live surface", refbox);
  ref_text_->setObjectName("planReferenceText");
  ref_text_->setWordWrap(true);
  rl->addWidget(ref_text_);
  auto* rrow = new QHBoxLayout;
  auto* open_ss = new QPushButton("Structure set + plan...", refbox);
  open_ss->setObjectName("planOpenStructureSet");
  open_ss->setToolTip(
      "An RT Structure Set (its external contour, or a ROI) and the RT Plan (isocentre, patient position)");
  auto* open_mesh = new QPushButton("Mesh...", refbox);
  open_mesh->setObjectName("planOpenMesh");
  open_mesh->setToolTip("A reference surface in room coordinates (mm): STL, PLY, OBJ or VTK");
  auto* capture = new QPushButton("Capture reference", refbox);
  capture->setObjectName("planCaptureReference");
  capture->setToolTip("The live surface (the last frames averaged, the patient only) becomes the reference");
  rrow->addWidget(open_ss);
  rrow->addWidget(open_mesh);
  rrow->addWidget(capture);
  rl->addLayout(rrow);
  auto* form = new QFormLayout;
  region_ = new QComboBox(refbox);
  region_->setObjectName("planRegion");
  region_->addItem("whole reference", QString());
  region_->setToolTip("Register on this structure of the structure set only (+30 mm), e.g. Breast");
  form->addRow("Region", region_);
  rl->addLayout(form);
  lay->addWidget(refbox);
  connect(open_ss, &QPushButton::clicked, this, [this] { emit openStructureSetRequested(); });
  connect(open_mesh, &QPushButton::clicked, this, [this] { emit openMeshRequested(); });
  connect(capture, &QPushButton::clicked, this, [this] { emit captureReferenceRequested(); });
  connect(region_, QOverload<int>::of(&QComboBox::activated), this,
          [this] { emit regionChanged(region_->currentData().toString()); });

  auto* roombox = new QGroupBox("Room (IEC 61217, origin at the isocentre)", this);
  auto* ml = new QVBoxLayout(roombox);
  room_text_ = new QLabel("not calibrated", roombox);
  room_text_->setObjectName("planRoomText");
  room_text_->setWordWrap(true);
  ml->addWidget(room_text_);
  auto* mrow = new QHBoxLayout;
  auto* open_room = new QPushButton("Open room.json...", roombox);
  open_room->setObjectName("planOpenRoom");
  auto* calib = new QPushButton("Calibrate from board", roombox);
  calib->setObjectName("planCalibrateRoom");
  calib->setToolTip(
      "The 8x5 chessboard (50 mm squares) lying at the isocentre, aligned with the lasers, its first corner at "
      "-175,-100,0 mm: found in the amplitude image, its plane from the depth");
  mrow->addWidget(open_room);
  mrow->addWidget(calib);
  ml->addLayout(mrow);
  lay->addWidget(roombox);
  connect(open_room, &QPushButton::clicked, this, [this] { emit openRoomRequested(); });
  connect(calib, &QPushButton::clicked, this, [this] { emit calibrateRoomRequested(); });

  auto* setbox = new QGroupBox("Setup: couch correction", this);
  auto* sl = new QVBoxLayout(setbox);
  auto* crow = new QHBoxLayout;
  frames_ = new QSpinBox(setbox);
  frames_->setObjectName("planFrames");
  frames_->setRange(1, 40);
  frames_->setValue(10);
  frames_->setToolTip("Frames averaged: those nearest end-exhale among the last 8 s (kept at 5 Hz)");
  frames_->setFocusPolicy(Qt::StrongFocus);
  compute_ = new QPushButton("Compute setup", setbox);
  compute_->setObjectName("planCompute");
  compute_->setEnabled(false);
  save_ = new QPushButton("Save setup.json...", setbox);
  save_->setObjectName("planSave");
  save_->setEnabled(false);
  crow->addWidget(new QLabel("Frames", setbox));
  crow->addWidget(frames_);
  crow->addWidget(compute_, 1);
  crow->addWidget(save_);
  sl->addLayout(crow);
  why_ = new QLabel(setbox);
  why_->setObjectName("planWhyNot");
  why_->setWordWrap(true);
  sl->addWidget(why_);
  auto* grid = new QGridLayout;
  QFont big = font();
  big.setPointSizeF(big.pointSizeF() * 1.9);
  big.setBold(true);
  QFont small = font();
  small.setPointSizeF(small.pointSizeF() * 0.85);
  for (int k = 0; k < 6; ++k) {
    auto* cell = new QVBoxLayout;
    auto* name = new QLabel(QString("%1 (%2)").arg(kAxis[k]).arg(kUnit[k]), setbox);
    name->setAlignment(Qt::AlignCenter);
    value_[k] = new QLabel("-", setbox);
    value_[k]->setObjectName(QString("planValue%1").arg(kAxis[k]));
    value_[k]->setFont(big);
    value_[k]->setAlignment(Qt::AlignCenter);
    direction_[k] = new QLabel(" ", setbox);
    direction_[k]->setFont(small);
    direction_[k]->setAlignment(Qt::AlignCenter);
    direction_[k]->setWordWrap(true);
    cell->addWidget(name);
    cell->addWidget(value_[k]);
    cell->addWidget(direction_[k]);
    grid->addLayout(cell, k / 3, k % 3);
  }
  sl->addLayout(grid);
  quality_ = new QLabel("no setup computed", setbox);
  quality_->setObjectName("planQuality");
  quality_->setWordWrap(true);
  sl->addWidget(quality_);
  colour_ = new QCheckBox("Colour the live surface by its distance to the reference", setbox);
  colour_->setObjectName("planColourByDistance");
  colour_->setChecked(true);
  sl->addWidget(colour_);
  lay->addWidget(setbox);

  auto* monbox = new QGroupBox("Monitoring: deviation from the plan (IEC 61217)", this);
  auto* nl = new QVBoxLayout(monbox);
  auto* nrow = new QHBoxLayout;
  monitor_ = new QPushButton("Monitor the patient", monbox);
  monitor_->setObjectName("planMonitor");
  monitor_->setCheckable(true);
  monitor_->setEnabled(false);
  monitor_->setToolTip(
      "Register every frame to the reference: the 6-DoF deviation, and the beam held beyond the site's tolerances");
  site_ = new QComboBox(monbox);
  site_->setObjectName("planSite");
  for (const std::string& name : toleranceSites()) {
    const ToleranceConfig t = tolerancePreset(name);
    site_->addItem(QString("%1 (%2 mm, %3°)")
                       .arg(QString::fromStdString(name))
                       .arg(t.lat_mm, 0, 'f', 0)
                       .arg(t.pitch_deg, 0, 'f', 0),
                   QString::fromStdString(name));
  }
  site_->setToolTip("The treatment site's tolerances: per axis and on the magnitude");
  site_->setFocusPolicy(Qt::StrongFocus);
  nrow->addWidget(monitor_, 1);
  nrow->addWidget(new QLabel("Site", monbox));
  nrow->addWidget(site_);
  nl->addLayout(nrow);
  auto* drow = new QHBoxLayout;
  dibh_ = new QCheckBox("DIBH window (mm)", monbox);
  dibh_->setObjectName("planDibh");
  dibh_->setToolTip(
      "Deep-inspiration breath hold against a breath-hold reference: the beam only while the vertical deviation is "
      "within the window (the breathing is then not taken out: the rise is the signal)");
  dibh_low_ = new QDoubleSpinBox(monbox);
  dibh_low_->setObjectName("planDibhLow");
  dibh_high_ = new QDoubleSpinBox(monbox);
  dibh_high_->setObjectName("planDibhHigh");
  for (QDoubleSpinBox* b : {dibh_low_, dibh_high_}) {
    b->setRange(-30, 30);
    b->setDecimals(1);
    b->setSingleStep(0.5);
    b->setFocusPolicy(Qt::StrongFocus);  // the wheel never changes an unfocused control
  }
  dibh_low_->setValue(-3);
  dibh_high_->setValue(3);
  drow->addWidget(dibh_, 1);
  drow->addWidget(dibh_low_);
  drow->addWidget(new QLabel("to", monbox));
  drow->addWidget(dibh_high_);
  nl->addLayout(drow);
  connect(dibh_, &QCheckBox::toggled, this, [this] { emit dibhChanged(); });
  for (QDoubleSpinBox* b : {dibh_low_, dibh_high_})
    connect(b, &QDoubleSpinBox::editingFinished, this, [this] {
      if (dibh_low_->value() >= dibh_high_->value()) dibh_high_->setValue(dibh_low_->value() + 0.5);
      if (dibh_->isChecked()) emit dibhChanged();
    });
  monitor_state_ = new QLabel("not monitoring", monbox);
  monitor_state_->setObjectName("planMonitorState");
  monitor_state_->setWordWrap(true);
  nl->addWidget(monitor_state_);
  auto* dgrid = new QGridLayout;
  const char* names[7] = {"LAT", "LONG", "VERT", "PITCH", "ROLL", "YAW", "|d|"};
  QFont mid = font();
  mid.setPointSizeF(mid.pointSizeF() * 1.4);
  mid.setBold(true);
  for (int k = 0; k < 7; ++k) {
    auto* name = new QLabel(QString("%1 (%2)").arg(names[k]).arg(k >= 3 && k < 6 ? "°" : "mm"), monbox);
    dev_value_[k] = new QLabel("-", monbox);
    dev_value_[k]->setObjectName(QString("planDeviation%1").arg(k));
    dev_value_[k]->setFont(mid);
    dev_value_[k]->setAlignment(Qt::AlignRight | Qt::AlignVCenter);
    dev_value_[k]->setMinimumWidth(70);
    dev_bar_[k] = new QProgressBar(monbox);
    dev_bar_[k]->setRange(0, 150);  // % of the tolerance
    dev_bar_[k]->setValue(0);
    dev_bar_[k]->setTextVisible(true);
    dev_bar_[k]->setFormat("");
    dgrid->addWidget(name, k, 0);
    dgrid->addWidget(dev_value_[k], k, 1);
    dgrid->addWidget(dev_bar_[k], k, 2);
  }
  dgrid->setColumnStretch(2, 1);
  nl->addLayout(dgrid);
  lay->addWidget(monbox);
  connect(monitor_, &QPushButton::toggled, this, [this](bool on) {
    monitor_->setText(on ? "Stop monitoring" : "Monitor the patient");
    emit monitorToggled(on);
  });
  connect(site_, QOverload<int>::of(&QComboBox::activated), this,
          [this] { emit siteChanged(site_->currentData().toString()); });
  lay->addStretch(1);
  connect(compute_, &QPushButton::clicked, this, [this] { emit computeRequested(); });
  connect(save_, &QPushButton::clicked, this, [this] { emit saveRequested(); });
  connect(colour_, &QCheckBox::toggled, this, [this](bool on) { emit colourByDistanceToggled(on); });
}

void PlanPanel::setReferenceText(const QString& text) { ref_text_->setText(text); }

void PlanPanel::setRegions(const QStringList& rois, const QString& current) {
  QSignalBlocker b(region_);
  region_->clear();
  region_->addItem("whole reference", QString());
  for (auto& r : rois) region_->addItem(r, r);
  const int i = region_->findData(current);
  region_->setCurrentIndex(i >= 0 ? i : 0);
}

QString PlanPanel::region() const { return region_->currentData().toString(); }

void PlanPanel::setRoomText(const QString& text) { room_text_->setText(text); }

int PlanPanel::framesAveraged() const { return frames_->value(); }

void PlanPanel::setCanCompute(bool can, const QString& why_not) {
  compute_->setEnabled(can);
  compute_->setToolTip(can ? "Register the live surface (end-exhale frames averaged) onto the reference" : why_not);
  why_->setText(can ? QString() : why_not);
  why_->setVisible(!can);
}

void PlanPanel::setResult(const setup::SetupResult* r, const QString& line) {
  quality_->setText(line);
  save_->setEnabled(r != nullptr);
  for (int k = 0; k < 6; ++k) {
    if (!r) {
      value_[k]->setText("-");
      direction_[k]->setText(" ");
      value_[k]->setStyleSheet("");
      continue;
    }
    const setup::Pose6& c = r->couch_correction;
    const double v[6] = {c.lat_mm, c.long_mm, c.vert_mm, c.pitch_deg, c.roll_deg, c.yaw_deg};
    QString s = QString::number(v[k], 'f', 1);
    if (s == "-0.0") s = "0.0";
    if (v[k] > 0.05) s = "+" + s;
    value_[k]->setText(s);
    direction_[k]->setText(direction(k, v[k]));
    // Amber beyond 3 mm / 2 degrees (the usual action levels), else the default.
    const bool big_move = k < 3 ? std::fabs(v[k]) > 3.0 : std::fabs(v[k]) > 2.0;
    value_[k]->setStyleSheet(big_move ? "color: #c77c00;" : "");
  }
}

QStringList PlanPanel::shownNumbers() const {
  QStringList l;
  for (auto* v : value_) l << v->text();
  return l;
}

void PlanPanel::setCanMonitor(bool can, const QString& why_not) {
  monitor_->setEnabled(can || monitor_->isChecked());  // a running monitor can always be stopped
  if (!monitor_->isChecked()) monitor_state_->setText(can ? "not monitoring" : why_not);
}

bool PlanPanel::monitoring() const { return monitor_->isChecked(); }

void PlanPanel::setMonitoring(bool on) { monitor_->setChecked(on); }

QString PlanPanel::site() const { return site_->currentData().toString(); }

bool PlanPanel::dibh() const { return dibh_->isChecked(); }
double PlanPanel::dibhLowMm() const { return dibh_low_->value(); }
double PlanPanel::dibhHighMm() const { return dibh_high_->value(); }

void PlanPanel::setDeviation(const setup::DeviationSample* d, const ToleranceConfig& tol,
                             const BreathHoldStats* holds) {
  const double tols[7] = {tol.lat_mm, tol.long_mm, tol.vert_mm, tol.pitch_deg, tol.roll_deg, tol.yaw_deg, tol.mag_mm};
  if (!d) {
    monitor_state_->setText(monitor_->isChecked() ? "starting: waiting for frames" : "not monitoring");
  } else if (d->valid) {
    monitor_state_->setText(
        QString("tracking: RMS %1 mm, overlap %2, %3 ms per frame")
            .arg(d->rms_mm, 0, 'f', 2)
            .arg(d->overlap, 0, 'f', 2)
            .arg(d->ms, 0, 'f', 1) +
        (tol.dibh && holds
             ? QString("; breath holds %1%2")
                   .arg(holds->holds)
                   .arg(std::isfinite(holds->current_s) ? QString(", this one %1 s").arg(holds->current_s, 0, 'f', 1)
                                                        : QString())
             : QString()));
  } else {
    monitor_state_->setText(QString::fromStdString(d->message.empty() ? toString(d->state) : d->message));
  }
  for (int k = 0; k < 7; ++k) {
    const double v = d ? setup::deviationValue(*d, k) : NAN;
    if (!std::isfinite(v)) {
      dev_value_[k]->setText("-");
      dev_value_[k]->setStyleSheet("");
      dev_bar_[k]->setValue(0);
      dev_bar_[k]->setFormat("");
      continue;
    }
    QString t = QString::number(v, 'f', 1);
    if (t == "-0.0") t = "0.0";
    if (v > 0.05 && k < 6) t = "+" + t;
    dev_value_[k]->setText(t);
    const bool vert_window = k == 2 && tol.dibh;
    const double lim = vert_window ? (v < 0 ? -tol.dibh_low_mm : tol.dibh_high_mm) : tols[k];
    const double frac = lim > 0 ? std::fabs(v) / lim : 2.0;
    const char* colour = frac > 1.0 ? "#c62828" : frac > 2.0 / 3.0 ? "#c77c00" : "#2e7d32";
    dev_value_[k]->setStyleSheet(QString("color: %1;").arg(colour));
    dev_bar_[k]->setValue(static_cast<int>(std::min(150.0, 100.0 * frac)));
    dev_bar_[k]->setFormat(QString("%1 / %2").arg(std::fabs(v), 0, 'f', 1).arg(lim, 0, 'f', 1));
    dev_bar_[k]->setStyleSheet(QString("QProgressBar::chunk { background: %1; }").arg(colour));
  }
}

QStringList PlanPanel::shownDeviation() const {
  QStringList l;
  for (auto* v : dev_value_) l << v->text();
  return l;
}

QString PlanPanel::monitorStateText() const { return monitor_state_->text(); }

bool PlanPanel::colourByDistance() const { return colour_->isChecked(); }

void PlanPanel::setColourByDistance(bool on) { colour_->setChecked(on); }

}  // namespace tofgate::ui
