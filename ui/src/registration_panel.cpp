#include "tofgate/ui/registration_panel.h"

#include <QCheckBox>
#include <QComboBox>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QLabel>
#include <QPushButton>
#include <QVBoxLayout>
#include <QtCharts/QBarCategoryAxis>
#include <QtCharts/QBarSeries>
#include <QtCharts/QBarSet>
#include <QtCharts/QChart>
#include <QtCharts/QChartView>
#include <QtCharts/QValueAxis>
#include <algorithm>

namespace tofgate::ui {

using namespace QtCharts;

namespace {
constexpr int kBars = 6;  // k = 0 .. 4, and 5 or more
}

RegistrationPanel::RegistrationPanel(QWidget* parent) : QWidget(parent) {
  setObjectName("registrationPanel");
  auto* lay = new QVBoxLayout(this);
  auto* form = new QFormLayout;
  src_info_ = new QLabel("not captured", this);
  src_info_->setObjectName("regSourceInfo");
  tgt_info_ = new QLabel("not captured", this);
  tgt_info_->setObjectName("regTargetInfo");
  // Long texts (a refusal with its numbers) wrap: the dock never widens the window past the
  // screen (issue 30 §4: 1628 px on a 1600 px screen).
  for (QLabel* l : {src_info_, tgt_info_}) l->setWordWrap(true);
  form->addRow("Source (exhale)", src_info_);
  form->addRow("Target (inhale)", tgt_info_);
  lay->addLayout(form);
  auto* row = new QHBoxLayout;
  auto* cap_s = new QPushButton("Source now", this);
  cap_s->setObjectName("regCaptureSource");
  cap_s->setToolTip("Take the latest frame's patient points (and markers) as the source");
  auto* cap_t = new QPushButton("Target now", this);
  cap_t->setObjectName("regCaptureTarget");
  cap_t->setToolTip("Take the latest frame's patient points (and markers) as the target");
  pick_ = new QPushButton("Pick on curves", this);
  pick_->setObjectName("regPickOnCurves");
  pick_->setCheckable(true);
  pick_->setToolTip(
      "Click a curve twice: first the source (e.g. an exhale), then the target (an inhale); "
      "frames of the curves' window are kept for it");
  row->addWidget(cap_s);
  row->addWidget(cap_t);
  row->addWidget(pick_);
  lay->addLayout(row);
  connect(cap_s, &QPushButton::clicked, this, [this] { emit captureRequested(false); });
  connect(cap_t, &QPushButton::clicked, this, [this] { emit captureRequested(true); });
  connect(pick_, &QPushButton::toggled, this, [this](bool on) { emit pickOnCurvesToggled(on); });

  auto* row2 = new QHBoxLayout;
  strategy_ = new QComboBox(this);
  strategy_->setObjectName("regStrategy");
  for (Correspondence c : {Correspondence::DynamicMarkers, Correspondence::StaticMarkers, Correspondence::Euclidean,
                           Correspondence::NormalShooting})
    strategy_->addItem(toString(c), static_cast<int>(c));
  strategy_->setToolTip(
      "Correspondences (Amberg NICP, docs/registration.md): marker strategies need >= 3 markers "
      "with the same ids in both frames; dynamic markers measured best");
  connect(strategy_, QOverload<int>::of(&QComboBox::currentIndexChanged), this, [this] { emit strategyChanged(); });
  start_ = new QPushButton("Register", this);
  start_->setObjectName("regStart");
  start_->setEnabled(false);
  connect(start_, &QPushButton::clicked, this, [this] { emit startRequested(); });
  row2->addWidget(strategy_, 1);
  row2->addWidget(start_);
  lay->addLayout(row2);

  result_ = new QLabel("no registration yet", this);
  result_->setObjectName("regResult");
  result_->setWordWrap(true);
  lay->addWidget(result_);
  show_map_ = new QCheckBox("Distance map on the 3-D surface (pauses the live view)", this);
  show_map_->setObjectName("showDistanceMap");
  show_map_->setEnabled(false);
  connect(show_map_, &QCheckBox::toggled, this, [this](bool on) { emit showDistanceMapToggled(on); });
  lay->addWidget(show_map_);

  bars_ = new QBarSet("target points");
  bars_->setColor(QColor(0x1f, 0x77, 0xb4));
  for (int k = 0; k < kBars; ++k) *bars_ << 0;
  auto* series = new QBarSeries;
  series->append(bars_);
  auto* chart = new QChart;
  chart->addSeries(series);
  chart->legend()->hide();
  chart->setTitle("Correspondences: target points chosen k times");
  QFont small;
  small.setPointSizeF(7.5);
  chart->setTitleFont(small);
  chart->setMargins(QMargins(2, 2, 2, 2));
  hist_x_ = new QBarCategoryAxis;
  hist_x_->append({"0", "1", "2", "3", "4", ">=5"});
  hist_x_->setTitleText("k");
  hist_x_->setLabelsFont(small);
  hist_x_->setTitleFont(small);
  hist_y_ = new QValueAxis;
  hist_y_->setLabelFormat("%.0f");
  hist_y_->setLabelsFont(small);
  hist_y_->setRange(0, 5);
  chart->addAxis(hist_x_, Qt::AlignBottom);
  chart->addAxis(hist_y_, Qt::AlignLeft);
  series->attachAxis(hist_x_);
  series->attachAxis(hist_y_);
  hist_view_ = new QChartView(chart, this);
  hist_view_->setObjectName("correspondenceHistogram");
  hist_view_->setMinimumHeight(150);
  lay->addWidget(hist_view_);
  lay->addStretch(1);
}

void RegistrationPanel::setFrameInfo(bool target, const QString& text) {
  (target ? tgt_info_ : src_info_)->setText(text);
}

Correspondence RegistrationPanel::strategy() const {
  return static_cast<Correspondence>(strategy_->currentData().toInt());
}

void RegistrationPanel::setStrategy(Correspondence c) {
  const int i = strategy_->findData(static_cast<int>(c));
  if (i >= 0) strategy_->setCurrentIndex(i);
}

void RegistrationPanel::setPickStage(int stage) {
  pick_->blockSignals(true);
  pick_->setChecked(stage != 0);
  pick_->blockSignals(false);
  pick_->setText(stage == 1 ? "Click the source..." : stage == 2 ? "Click the target..." : "Pick on curves");
}

void RegistrationPanel::setCanStart(bool can, const QString& why_not) {
  start_->setEnabled(can);
  start_->setToolTip(can ? "Amberg NICP of the two frames on a worker thread (progress and Cancel below the views)"
                         : why_not);
}

void RegistrationPanel::setResult(const NicpResult* r, const QString& summary) {
  result_->setText(summary);
  show_map_->setEnabled(r != nullptr);
  std::vector<double> v(kBars, 0.0);
  if (r)
    for (size_t k = 0; k < r->metrics.correspondence_histogram.size(); ++k)
      v[std::min<size_t>(k, kBars - 1)] += r->metrics.correspondence_histogram[k];
  double top = 1;
  for (int k = 0; k < kBars; ++k) {
    bars_->replace(k, v[static_cast<size_t>(k)]);
    top = std::max(top, v[static_cast<size_t>(k)]);
  }
  // Whole counts on the axis (an empty histogram read "1, 1, 1, 0, 0" with 0..1.05).
  hist_y_->setRange(0, std::max(5.0, top * 1.05));
  hist_y_->applyNiceNumbers();
}

bool RegistrationPanel::showDistanceMap() const { return show_map_->isChecked(); }

void RegistrationPanel::setShowDistanceMap(bool on) { show_map_->setChecked(on); }

std::vector<double> RegistrationPanel::histogramBars() const {
  std::vector<double> v;
  for (int k = 0; k < bars_->count(); ++k) v.push_back(bars_->at(k));
  return v;
}

}  // namespace tofgate::ui
