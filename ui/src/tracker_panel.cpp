#include "tofgate/ui/tracker_panel.h"

#include <QComboBox>
#include <QFileDialog>
#include <QGridLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QPainter>
#include <QPushButton>
#include <QSpinBox>
#include <QVBoxLayout>
#include <QtCharts/QChart>
#include <QtCharts/QChartView>
#include <QtCharts/QLineSeries>
#include <QtCharts/QValueAxis>
#include <algorithm>
#include <cmath>

#include "tofgate/ui/export_image.h"

namespace tofgate::ui {

using namespace QtCharts;

namespace {
constexpr double kWindowS = 30.0;
const char* const kChannel[3] = {"AP", "SI", "RL"};
const QColor kColour[3] = {QColor(0x1f, 0x77, 0xb4), QColor(0x2c, 0xa0, 0x2c), QColor(0xd6, 0x27, 0x28)};
}  // namespace

TrackerPanel::TrackerPanel(QWidget* parent) : QWidget(parent) {
  auto* l = new QVBoxLayout(this);
  l->setContentsMargins(0, 0, 0, 0);
  // The tracker is chosen, connected and its state shown here, in the dock (issue 30 §8: Connect
  // sat in the side panel); the Source panel shows the state in one line (summaryBox).
  l->addWidget(buildSourceBox());
  summary_box_ = new QWidget(this);
  summary_box_->setObjectName("trackerSummaryBox");
  auto* sum = new QHBoxLayout(summary_box_);
  sum->setContentsMargins(0, 0, 0, 0);
  dock_state_ = new QLabel("NO TRACKER", summary_box_);
  dock_state_->setObjectName("trackerSummary");
  dock_state_->setWordWrap(true);
  dock_state_->setStyleSheet("font-weight: bold;");
  auto* open_dock = new QPushButton("Tracker...", summary_box_);
  open_dock->setObjectName("openTrackerDock");
  open_dock->setToolTip("The Tracker dock: connect a tracker, its calibration, a marker's trajectory");
  connect(open_dock, &QPushButton::clicked, this, [this] { emit dockRequested(); });
  sum->addWidget(dock_state_, 1);
  sum->addWidget(open_dock);
  auto* cl = new QHBoxLayout;
  calib_ = new QPushButton("Load calibration...", this);
  calib_->setObjectName("trackerCalibration");
  calib_label_ = new QLabel("not calibrated", this);
  calib_label_->setObjectName("trackerCalibrationText");
  calib_label_->setWordWrap(true);
  cl->addWidget(calib_);
  cl->addWidget(calib_label_, 1);
  l->addLayout(cl);
  l->addWidget(buildCaptureBox());
  buildTrajectoryPlot(l);

  connect(connect_, &QPushButton::clicked, this, [this] { emit connectRequested(choice()); });
  connect(disconnect_, &QPushButton::clicked, this, [this] { emit disconnectRequested(); });
  connect(calib_, &QPushButton::clicked, this, [this] {
    const QString f = QFileDialog::getOpenFileName(this, "Tracker calibration", QString(), "calibration (*.json)");
    if (!f.isEmpty()) emit calibrationRequested(f);
  });
  connect(export_, &QPushButton::clicked, this, [this] {
    const QString f = QFileDialog::getSaveFileName(this, "Export trajectory plot", "trajectory.png",
                                                   "PNG (*.png);;SVG (*.svg);;PDF (*.pdf)");
    QString err;
    if (!f.isEmpty() && !exportImage(f, QSize(1200, 500), &err)) setCaptureText("Not exported: " + err);
  });
  connect(capture_, &QPushButton::clicked, this, [this] { emit captureRequested(capture_secs_->value()); });
  connect(capture_use_, &QPushButton::clicked, this, [this] { emit useCaptureRequested(); });
  connect(capture_save_, &QPushButton::clicked, this, [this] {
    const QString f =
        QFileDialog::getSaveFileName(this, "Save calibration", "calibration.json", "calibration (*.json)");
    if (!f.isEmpty()) emit saveCaptureRequested(f);
  });
  connect(marker_, &QComboBox::currentTextChanged, this, [this] {
    dirty_ = true;
    refresh();
  });
}

/// The tracker's choice, Connect / Disconnect and state, at the top of the dock.
QWidget* TrackerPanel::buildSourceBox() {
  source_box_ = new QWidget(this);
  source_box_->setObjectName("trackerSourceBox");
  auto* sl = new QVBoxLayout(source_box_);
  sl->setContentsMargins(0, 0, 0, 0);
  auto* g = new QGridLayout;
  kind_ = new QComboBox(this);
  kind_->setObjectName("trackerKind");
  kind_->addItem("Simulated MicronTracker", "sim");
  kind_->addItem("Tracker recording (tracker.csv, .igs.mha)", "file");
  kind_->addItem("OpenIGTLink (PlusServer) host:port", "igtl");
  where_ = new QLineEdit(this);
  where_->setObjectName("trackerWhere");
  where_->setPlaceholderText("file, or host:port (127.0.0.1:18944)");
  connect_ = new QPushButton("Connect tracker", this);
  connect_->setObjectName("trackerConnect");
  disconnect_ = new QPushButton("Disconnect", this);
  disconnect_->setObjectName("trackerDisconnect");
  g->addWidget(kind_, 0, 0, 1, 2);
  g->addWidget(where_, 1, 0, 1, 2);
  g->addWidget(connect_, 2, 0);
  g->addWidget(disconnect_, 2, 1);
  sl->addLayout(g);
  source_ = new QLabel("no tracker", this);
  source_->setObjectName("trackerSource");
  source_->setWordWrap(true);
  state_ = new QLabel("NO TRACKER", this);
  state_->setObjectName("trackerState");
  state_->setWordWrap(true);
  state_->setStyleSheet("font-weight: bold;");
  sl->addWidget(source_);
  sl->addWidget(state_);
  return source_box_;
}

/// Calibration capture: the ToF stream and the tracker recorded together for N seconds of
/// breathing, then the calibration of that recording (the CLI's `calibrate`, on a worker).
QWidget* TrackerPanel::buildCaptureBox() {
  auto* cap = new QGroupBox("Calibrate ToF - tracker", this);
  auto* capl = new QGridLayout(cap);
  capture_secs_ = new QSpinBox(cap);
  capture_secs_->setObjectName("trackerCaptureSeconds");
  capture_secs_->setRange(10, 180);
  capture_secs_->setValue(30);
  capture_secs_->setSuffix(" s");
  capture_secs_->setToolTip("Breathing to capture: at least 3 breaths; markers on the skin, sheets in the ToF view");
  capture_ = new QPushButton("Capture and calibrate", cap);
  capture_->setObjectName("trackerCapture");
  capture_use_ = new QPushButton("Use", cap);
  capture_use_->setObjectName("trackerCaptureUse");
  capture_use_->setToolTip("Use the captured calibration for the marker channels, gating and landmarks");
  capture_save_ = new QPushButton("Save...", cap);
  capture_save_->setObjectName("trackerCaptureSave");
  capture_text_ = new QLabel("no capture", cap);
  capture_text_->setObjectName("trackerCaptureText");
  capture_text_->setWordWrap(true);
  capl->addWidget(capture_secs_, 0, 0);
  capl->addWidget(capture_, 0, 1);
  capl->addWidget(capture_use_, 0, 2);
  capl->addWidget(capture_save_, 0, 3);
  capl->addWidget(capture_text_, 1, 0, 1, 4);
  setCaptureResult(false);
  return cap;
}

/// The chosen marker's trajectory (AP, SI, RL in the table frame) over the last 30 s.
void TrackerPanel::buildTrajectoryPlot(QVBoxLayout* l) {
  auto* ml = new QHBoxLayout;
  marker_ = new QComboBox(this);
  marker_->setObjectName("trackerMarker");
  export_ = new QPushButton("Export plot...", this);
  export_->setObjectName("trackerExport");
  ml->addWidget(new QLabel("Trajectory of", this));
  ml->addWidget(marker_, 1);
  ml->addWidget(export_);
  l->addLayout(ml);
  auto* chart = new QChart;
  chart->setTitle("table frame, mm (minus mean)");
  chart->legend()->setAlignment(Qt::AlignBottom);
  ax_ = new QValueAxis;
  ax_->setTitleText("s before now");
  ax_->setRange(-kWindowS, 0);
  ay_ = new QValueAxis;
  ay_->setTitleText("mm");
  chart->addAxis(ax_, Qt::AlignBottom);
  chart->addAxis(ay_, Qt::AlignLeft);
  for (int k = 0; k < 3; ++k) {
    series_[k] = new QLineSeries;
    series_[k]->setName(kChannel[k]);
    series_[k]->setPen(QPen(kColour[k], 1.6));
    chart->addSeries(series_[k]);
    series_[k]->attachAxis(ax_);
    series_[k]->attachAxis(ay_);
  }
  view_ = new QChartView(chart, this);
  view_->setObjectName("trackerPlot");
  view_->setMinimumHeight(200);
  view_->setRenderHint(QPainter::Antialiasing);
  l->addWidget(view_);
}

TrackerChoice TrackerPanel::choice() const {
  TrackerChoice c;
  c.kind = kind_->currentData().toString().toStdString();
  const QString w = where_->text().trimmed();
  if (c.kind == "file") c.path = w.toStdString();
  if (c.kind == "igtl" && !w.isEmpty()) {
    const int colon = w.lastIndexOf(':');
    c.host = (colon > 0 ? w.left(colon) : w).toStdString();
    if (colon > 0) c.port = w.mid(colon + 1).toInt();
  }
  return c;
}

void TrackerPanel::setChoice(const TrackerChoice& c) {
  const int i = kind_->findData(QString::fromStdString(c.kind));
  if (i >= 0) kind_->setCurrentIndex(i);
  where_->setText(c.kind == "file"   ? QString::fromStdString(c.path)
                  : c.kind == "igtl" ? QString("%1:%2").arg(QString::fromStdString(c.host)).arg(c.port)
                                     : QString());
}

void TrackerPanel::setSource(const QString& what, bool connected) {
  source_->setText(what.isEmpty() ? "no tracker" : what);
  if (!connected) {
    setState(what.isEmpty() ? "NO TRACKER" : "TRACKER LOST",
             what.isEmpty() ? "font-weight: bold;" : "font-weight: bold; color: #b00000;");
    history_.clear();
    last_t_ = 0;
    dirty_ = true;
  }
}

void TrackerPanel::setCalibrationText(const QString& t) { calib_label_->setText(t); }
void TrackerPanel::setCaptureText(const QString& t) {
  if (capture_text_->text() != t) capture_text_->setText(t);
}
QString TrackerPanel::captureText() const { return capture_text_->text(); }
void TrackerPanel::setCaptureResult(bool available) {
  capture_use_->setEnabled(available);
  capture_save_->setEnabled(available);
}
void TrackerPanel::setCapturing(bool on) {
  capture_->setEnabled(!on);
  capture_secs_->setEnabled(!on);
  if (on) setCaptureResult(false);
}
QString TrackerPanel::stateText() const { return state_->text(); }
void TrackerPanel::setState(const QString& text, const QString& style) {
  for (QLabel* l : {state_, dock_state_}) {
    if (l->text() != text) l->setText(text);
    if (l->styleSheet() != style) l->setStyleSheet(style);
  }
}
QString TrackerPanel::calibrationText() const { return calib_label_->text(); }
QString TrackerPanel::plottedMarker() const { return marker_->currentText(); }
int TrackerPanel::plottedPoints() const { return series_[0]->count(); }
std::vector<double> TrackerPanel::plottedTimes() const {
  std::vector<double> t;
  for (const QPointF& p : series_[0]->points()) t.push_back(p.x());
  return t;
}

bool TrackerPanel::selectMarker(const QString& tool) {
  const int i = marker_->findText(tool);
  if (i >= 0) marker_->setCurrentIndex(i);
  return i >= 0;
}

void TrackerPanel::addResult(const EngineResult& r) {
  if (!r.has_tracker) return;
  last_t_ = r.t_s;  // "now": the newest frame's camera time
  // The state: the tracker's own first, then the markers.
  QString text, style = "font-weight: bold; color: #006000;";
  std::vector<std::string> out;
  bool calibrated = true;
  int valid = 0;
  for (const MarkerValue& v : r.markers) {
    valid += v.valid;
    if (!v.valid) out.push_back(v.tool);
    calibrated = calibrated && v.reason != "tracker not calibrated";
  }
  if (r.tracker.state == SourceState::Lost || r.tracker.state == SourceState::Error) {
    text = "TRACKER LOST: " + QString::fromStdString(r.tracker.message);
    style = "font-weight: bold; color: #b00000;";
  } else if (r.tracker.state == SourceState::Finished) {
    text = "TRACKER RECORDING ENDED";
    style = "font-weight: bold; color: #b00000;";
  } else if (r.markers.empty()) {  // connected, nothing received yet: not "TRACKING: 0"
    text = "TRACKER CONNECTED: waiting for its first sample";
    style = "font-weight: bold; color: #a05000;";
  } else if (!calibrated) {
    text = "NOT CALIBRATED: load a calibration to see the markers in the table frame";
    style = "font-weight: bold; color: #a05000;";
  } else if (!out.empty()) {
    QStringList names;
    for (auto& s : out) names << QString::fromStdString(s);
    text = QString("MARKER OUT OF VIEW: %1 (%2 of %3 tracked)").arg(names.join(", ")).arg(valid).arg(r.markers.size());
    style = "font-weight: bold; color: #a05000;";
  } else {
    text = QString("TRACKING: %1 markers").arg(valid);
  }
  setState(text, style);
  for (const MarkerValue& v : r.markers)
    if (marker_->findText(QString::fromStdString(v.tool)) < 0) marker_->addItem(QString::fromStdString(v.tool));
  dirty_ = true;
}

void TrackerPanel::addTrackerResult(const TrackerResult& r) {
  // Each tracker sample at its own time (camera clock: tracker time + lag), not the value the
  // ToF frames interpolate or hold: the tracker samples at 5-20 Hz, the frames at 20-25.
  if (!std::isfinite(r.t_camera_s)) return;
  for (const MarkerValue& v : r.markers) {
    if (!v.valid || !v.has_channels) continue;
    auto& h = history_[v.tool];
    if (!h.empty() && r.t_camera_s < h.back().t - 1.0) h.clear();  // the clock restarted (a new source)
    if (!h.empty() && r.t_camera_s <= h.back().t) continue;
    h.push_back(Point{r.t_camera_s, v.ap_mm, v.si_mm, v.rl_mm});
    while (!h.empty() && r.t_camera_s - h.front().t > 2 * kWindowS) h.pop_front();
  }
  dirty_ = true;
}

void TrackerPanel::refresh() {
  if (!dirty_) return;
  dirty_ = false;
  auto it = history_.find(marker_->currentText().toStdString());
  QVector<QPointF> pts[3];
  double lo = INFINITY, hi = -INFINITY;
  if (it != history_.end() && !it->second.empty()) {
    double mean[3] = {0, 0, 0};
    size_t n = 0;
    for (const Point& p : it->second)
      if (last_t_ - p.t <= kWindowS) mean[0] += p.ap, mean[1] += p.si, mean[2] += p.rl, ++n;
    for (double& m : mean) m /= std::max<size_t>(1, n);
    for (const Point& p : it->second) {
      if (last_t_ - p.t > kWindowS) continue;
      const double v[3] = {p.ap - mean[0], p.si - mean[1], p.rl - mean[2]};
      for (int k = 0; k < 3; ++k) {
        pts[k].append(QPointF(p.t - last_t_, v[k]));
        lo = std::min(lo, v[k]);
        hi = std::max(hi, v[k]);
      }
    }
  }
  for (int k = 0; k < 3; ++k) series_[k]->replace(pts[k]);
  const QString title = marker_->currentText() + ": table frame, mm (minus mean)";
  if (view_->chart()->title() != title) view_->chart()->setTitle(title);
  if (std::isfinite(lo)) {
    const double pad = std::max(1.0, 0.1 * (hi - lo));
    ay_->setRange(std::floor(lo - pad), std::ceil(hi + pad));
  }
}

void TrackerPanel::renderTo(QPainter& p, const QRect& r) { view_->render(&p, QRectF(r), view_->rect()); }

bool TrackerPanel::exportImage(const QString& path, QSize size, QString* error) {
  refresh();
  if (series_[0]->count() == 0) {
    if (error) *error = "no trajectory to export yet";
    return false;
  }
  return exportPainted(
      path, size, "tofgate marker trajectory " + marker_->currentText(),
      [this](QPainter& p, const QRect& r) { renderTo(p, r); }, error);
}

}  // namespace tofgate::ui
