#include "tofgate/ui/plan_panel.h"

#include <QCheckBox>
#include <QComboBox>
#include <QFormLayout>
#include <QGridLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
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

bool PlanPanel::colourByDistance() const { return colour_->isChecked(); }

void PlanPanel::setColourByDistance(bool on) { colour_->setChecked(on); }

}  // namespace tofgate::ui
