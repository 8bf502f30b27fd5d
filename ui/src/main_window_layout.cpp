// MainWindow's widgets, layout, menus and About box (built once at start-up). Split from
// main_window.cpp along its responsibilities.
#include "tofgate/gating/gate_json.h"
#include "tofgate/ui/gating_panel.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/source_panel.h"
#include "tofgate/ui/status_panel.h"
#include "tofgate/version.h"

#include <sys/syscall.h>
#include <unistd.h>
#include <QApplication>
#include <QCloseEvent>
#include <QComboBox>

#include <vtkVersion.h>
#include <Eigen/Core>
#include <QDateTime>
#include <QDir>
#include <QDockWidget>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QInputDialog>
#include <QLabel>
#include <QListWidget>
#include <QMenuBar>
#include <QMessageBox>
#include <QPainter>
#include <QPointer>
#include <QProgressBar>
#include <QPushButton>
#include <QScrollArea>
#include <QSlider>
#include <QSplitter>
#include <QStatusBar>
#include <QTimer>
#include <QToolBar>
#include <QVBoxLayout>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"
#include "tofgate/recording.h"
#include "tofgate/ui/amplitude_view.h"
#include "tofgate/ui/beam_indicator.h"
#include "tofgate/ui/registration_panel.h"
#include "tofgate/ui/signal_plots.h"
#include "tofgate/ui/status_text.h"
#include "tofgate/ui/surface_view.h"
#include "tofgate/ui/wheel_guard.h"

#ifndef TOFGATE_PCL_VERSION
#define TOFGATE_PCL_VERSION "not found at build time"
#endif

namespace tofgate::ui {

/// The 3-D view, the amplitude image and the curves, and what the operator does in them (ROIs,
/// markers placed in the image or picked on the surface).
void MainWindow::buildViews() {
  surface_ = new SurfaceView(this);
  surface_->setObjectName("surfaceView");
  amp_ = new AmplitudeView(this);
  plots_ = new SignalPlots(this);
  plots_->setObjectName("signalPlots");
  connect(amp_, &AmplitudeView::roisEdited, this, &MainWindow::onRoisEdited);
  connect(amp_, &AmplitudeView::markersEdited, this, [this](const std::vector<QPointF>& m) {
    operator_markers_px_.clear();
    for (const QPointF& px : m) operator_markers_px_.emplace_back(px.x(), px.y());
    shown_index_ = -1;  // redraw the 3-D view with them
  });
  connect(surface_, &SurfaceView::surfacePicked, this, [this](const Eigen::Vector3d& q) {
    // The picked 3-D point becomes a marker at the nearest pixel of the current frame.
    const ResultPtr r = engine_->latest();
    if (!r || !r->frame) return;
    if (const auto px = pixelNearestPoint(*r->frame, q, 0.02)) amp_->addMarker(QPointF(px->x(), px->y()));
  });
}

void MainWindow::buildUi() {
  QString gating_note;  // a problem with the saved gating settings, for the status bar
  buildViews();
  // The side column: a fixed status block (source state, beam, recording, background job) that
  // never scrolls out of view, above the scrolling panel of plots, figures and settings.
  auto* side = new QWidget(this);
  side->setObjectName("sideColumn");
  auto* sl = new QVBoxLayout(side);
  sl->setContentsMargins(0, 0, 0, 0);
  sl->setSpacing(2);
  auto* status = new StatusPanel(side);
  status_panel_ = status;
  connect(status, &StatusPanel::cancelRequested, this, [this] { cancelAnalysis(); });
  auto* right = new QWidget(this);
  auto* rl = new QVBoxLayout(right);
  rl->setContentsMargins(2, 2, 2, 2);
  rl->addWidget(amp_, 1);
  amp_->setMinimumSize(264, 216);
  // Values that change every refresh are paint-only StatusText widgets: a new value must not
  // re-layout the window (which would resize and redraw the 3-D view).
  stats_label_ = new StatusText(2, right);  // wraps between items in a narrow panel
  stats_label_->setObjectName("sourceStats");
  stats_label_->setFont(QFont("monospace"));
  rl->addWidget(stats_label_);
  display_label_ = new StatusText(1, right);
  display_label_->setObjectName("displayStats");
  display_label_->setFont(QFont("monospace"));
  display_label_->setToolTip("3-D view refresh rate and the cost of its last redraw (mesh build, OpenGL draw)");
  ratio_label_ = new StatusText(1, right);
  ratio_label_->setObjectName("breathingRatio");

  // Gating right under the image and the stream's figures: what decides the beam is in view at
  // 1280x800 without scrolling (issue 30 §6); the source (chosen once per session), the
  // breathing type and the 3-D view's costs below it.
  QWidget* source_group = buildSourcePanel(right);
  rl->addWidget(buildGatingPanel(right, &gating_note));
  rl->addWidget(source_group);
  rl->addWidget(ratio_label_);
  rl->addWidget(display_label_);

  // The side column spans the window's height, beside the 3-D view over the curves (issue 30
  // §6: under the views' half only, its scrolling part was ~200 px at 1280x800 and the Gating
  // panel needed scrolling).
  auto* views = new QSplitter(Qt::Vertical, this);
  views->setObjectName("mainSplitter");
  views->addWidget(surface_);
  // The side panel scrolls when the window is short, instead of forcing the window taller
  // than the screen and squeezing the curves.
  auto* right_scroll = new QScrollArea(side);
  right_scroll->setObjectName("sidePanel");
  right_scroll->setWidget(right);
  right_scroll->setWidgetResizable(true);
  right_scroll->setFrameShape(QFrame::NoFrame);
  right_scroll->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  right_scroll->setMinimumWidth(right->sizeHint().width() + 16);
  sl->addWidget(status);
  sl->addWidget(right_scroll, 1);
  views->addWidget(plots_);
  views->setStretchFactor(0, 1);
  views->setStretchFactor(1, 1);
  views->setSizes({480, 470});
  auto* main = new QSplitter(Qt::Horizontal, this);
  main->setObjectName("sideSplitter");
  main->addWidget(views);
  main->addWidget(side);
  main->setStretchFactor(0, 3);
  main->setStretchFactor(1, 1);
  main->setSizes({1050, 450});
  setCentralWidget(main);
  statusBar()->showMessage(gating_note.isEmpty() ? QString("Ready") : gating_note, gating_note.isEmpty() ? 0 : 15000);
}

/// The Source group (SourcePanel): its requests go to the source lifecycle here.
QWidget* MainWindow::buildSourcePanel(QWidget* parent) {
  source_panel_ = new SourcePanel(settings_.simulator(), parent);
  connect(source_panel_, &SourcePanel::simulatedRequested, this, [this](const SimSettings& s) { connectSimulated(s); });
  connect(source_panel_, &SourcePanel::recordingRequested, this, [this] {
    const QString dir = QFileDialog::getExistingDirectory(this, "Open recording", settings_.recordingSource());
    if (!dir.isEmpty()) connectRecording(dir);
  });
  connect(source_panel_, &SourcePanel::disconnectRequested, this, [this] { disconnectSource(); });
  connect(source_panel_, &SourcePanel::rescanRequested, this, [this] { refreshCameras(); });
  connect(source_panel_, &SourcePanel::cameraRequested, this, [this](int row) {
    if (row >= 0 && row < static_cast<int>(cameras_.size())) connectCamera(cameras_[static_cast<size_t>(row)]);
  });
  connect(source_panel_, &SourcePanel::pauseToggled, this, [this](bool paused) {
    if (sources_->source().set_paused) sources_->source().set_paused(paused);
  });
  connect(source_panel_, &SourcePanel::seekRequested, this, [this](double fraction) {
    const SourceHandle& s = sources_->source();
    if (!s.seek_fraction) return;
    s.seek_fraction(fraction);
    if (s.position_s) source_panel_->showTime(s.position_s());
  });
  connect(source_panel_, &SourcePanel::speedChanged, this, [this](double factor) {
    if (sources_->source().set_speed) sources_->source().set_speed(factor);
  });
  return source_panel_;
}

/// The Gating group (GatingPanel over the GatingSession): the saved gating restored (a problem
/// with it into gating_note), applied to the engine at once.
QGroupBox* MainWindow::buildGatingPanel(QWidget* parent, QString* gating_note) {
  // The saved gating (WorkstationSettings: the gating JSON, or an older version's list); the
  // first start gates exhale on the abdomen, 0-30 % of the breathing range. (gating_note:
  // shown once the status bar exists.)
  gating_ = GatingSession(settings_.gating(gating_note));
  engine_->setGating(gating_.settings());
  plots_->setGateSettings(gating_.settings());
  gating_panel_ = new GatingPanel(
      &gating_, [this] { return engine_->latest(); },
      [this](const std::string& ch, const GateConfig& c) { setGateConfig(ch, c); }, parent);
  connect(gating_panel_, &GatingPanel::message, this,
          [this](const QString& m, int ms) { statusBar()->showMessage(m, ms); });
  return gating_panel_;
}

void MainWindow::buildMenus() {
  auto* tb = addToolBar("Main");
  tb->setObjectName("mainToolbar");
  const QList<QAction*> file = buildFileMenu();  // open, simulated, export plots, export 3-D
  buildAcquisitionMenu();
  const QList<QAction*> modes = buildRoiMenu();  // select, rectangle, polygon, markers
  buildViewMenu();
  buildRegistrationMenu();
  auto* help = menuBar()->addMenu("&Help");
  help->addAction("&About tofgate", this, [this] { about(); });

  // Short button texts (the menus keep the full ones, the tooltips too): the whole toolbar fits
  // a 1280 px screen. Its overflow menu opened behind the native 3-D window there (issue 30 §6)
  // and "Simulate cable unplug" was reachable from the menu only.
  const struct {
    QAction* a;
    const char* text;
  } buttons[] = {{file[1], "Simulate"},
                 {file[0], "Open"},
                 {record_action_, "Record"},
                 {pause_action_, "Pause curves"},
                 {nullptr, nullptr},
                 {modes[0], "Select"},
                 {modes[1], "Rectangle"},
                 {modes[2], "Polygon"},
                 {modes[3], "Markers"},
                 {nullptr, nullptr},
                 {file[2], "Export plots"},
                 {file[3], "Export 3-D"},
                 {unplug_action_, "Unplug (sim)"},
                 {register_action_, "Register"}};
  for (const auto& b : buttons) {
    if (!b.a) {
      tb->addSeparator();
      continue;
    }
    if (b.a->toolTip().isEmpty() || b.a->toolTip() == b.a->iconText())
      b.a->setToolTip(QString(b.a->text()).remove('&'));
    b.a->setIconText(b.text);
    tb->addAction(b.a);
  }
}

/// File: sources, exports, stereo corners, the offline analysis, quit. Returns the actions the
/// toolbar shows: open recording, simulated patient, export plots, export 3-D view.
QList<QAction*> MainWindow::buildFileMenu() {
  auto* file = menuBar()->addMenu("&File");
  auto* open = file->addAction("&Open recording...", this, [this] {
    const QString dir = QFileDialog::getExistingDirectory(this, "Open recording", settings_.recordingSource());
    if (!dir.isEmpty()) connectRecording(dir);
  });
  open->setShortcut(QKeySequence::Open);
  auto* sim = file->addAction("&Simulated patient", this, [this] { connectSimulated(source_panel_->simSettings()); });
  sim->setShortcut(QKeySequence("Ctrl+Shift+S"));
  file->addAction("&Disconnect", this, [this] { disconnectSource(); });
  file->addSeparator();
  auto* exp_plots = file->addAction("Export &plots (PNG, SVG, PDF)...", this, [this] { exportPlotsDialog(); });
  exp_plots->setShortcut(QKeySequence("Ctrl+E"));
  exp_plots->setObjectName("exportPlots");
  auto* exp3d = file->addAction("Export &3-D view (PNG)...", this, [this] { export3dDialog(); });
  exp3d->setShortcut(QKeySequence("Ctrl+Shift+E"));
  file->addAction("Export &signals (CSV)...", this, [this] { exportCsvDialog(); });
  file->addSeparator();
  auto* corners = file->addAction("Load stereo &corners (CSV)...", this, [this] {
    const QString csv =
        QFileDialog::getOpenFileName(this, "Triangulated corners (markers CSV)", QString(), "CSV (*.csv)");
    if (csv.isEmpty()) return;
    // The transform is optional: without it the corners must already be in the camera frame.
    const QString tf = QFileDialog::getOpenFileName(this, "camera_from_stereo transform (Cancel: none)",
                                                    QFileInfo(csv).path(), "JSON (*.json)");
    QString err;
    if (!loadStereoCorners(csv, tf, &err)) statusBar()->showMessage("Stereo corners not loaded: " + err, 15000);
  });
  corners->setObjectName("loadStereoCorners");
  file->addAction("Clear stereo corners", this, [this] { clearStereoCorners(); });
  file->addSeparator();
  file->addAction("&Analyse a recording (CSV)...", this, [this] {
    const QString dir = QFileDialog::getExistingDirectory(this, "Recording to analyse");
    if (dir.isEmpty()) return;
    const QString out = QFileDialog::getSaveFileName(this, "Signals CSV", dir + "/signals.csv", "CSV (*.csv)");
    if (!out.isEmpty()) startAnalysis(dir, out);
  });
  file->addSeparator();
  auto* quit = file->addAction("&Quit", this, [this] {
    operator_close_ = true;  // asks first while gating or recording (closeEvent)
    close();
    operator_close_ = false;
  });
  quit->setObjectName("quitAction");
  quit->setShortcut(QKeySequence::Quit);

  return {open, sim, exp_plots, exp3d};
}

/// Acquisition: record, the simulated cable pull, pausing the curves.
void MainWindow::buildAcquisitionMenu() {
  auto* acq = menuBar()->addMenu("&Acquisition");
  record_action_ = acq->addAction("&Record", this, [this] { toggleRecording(); });
  record_action_->setObjectName("recordAction");
  record_action_->setCheckable(true);
  record_action_->setShortcut(QKeySequence("Ctrl+R"));
  record_action_->setToolTip("Start/stop recording the stream (DESIGN.md recording layout)");
  unplug_action_ = acq->addAction("Simulate cable &unplug", this, [this](bool on) { setUnplugged(on); });
  unplug_action_->setObjectName("unplugAction");
  unplug_action_->setCheckable(true);
  unplug_action_->setToolTip("Stop the simulated camera's stream to see the lost state (fail-safe check)");
  pause_action_ = acq->addAction("&Pause curves", this, [this](bool on) { plots_->setPaused(on); });
  pause_action_->setCheckable(true);
  pause_action_->setShortcut(QKeySequence("Space"));
}

/// ROIs: the amplitude image's modes (returned for the toolbar), automatic ROIs, save / load.
QList<QAction*> MainWindow::buildRoiMenu() {
  auto* roi = menuBar()->addMenu("&ROIs");
  auto mode = [this](AmplitudeView::Mode m) { return [this, m] { amp_->setMode(m); }; };
  auto* a_sel = roi->addAction("&Select / move", this, mode(AmplitudeView::Mode::Select));
  a_sel->setShortcut(QKeySequence("S"));
  auto* a_rect = roi->addAction("Draw &rectangle", this, mode(AmplitudeView::Mode::DrawRect));
  a_rect->setShortcut(QKeySequence("R"));
  auto* a_poly = roi->addAction("Draw &polygon", this, mode(AmplitudeView::Mode::DrawPolygon));
  a_poly->setShortcut(QKeySequence("P"));
  auto* a_mark = roi->addAction("Place &markers", this, mode(AmplitudeView::Mode::PlaceMarker));
  for (QAction* a : {a_sel, a_rect, a_poly})
    connect(a, &QAction::triggered, this, [this] { surface_->setPickMode(false); });
  connect(a_mark, &QAction::triggered, this, [this] { surface_->setPickMode(true); });
  a_mark->setToolTip("Click in the amplitude image or on the 3-D surface to place a marker; drag to move it");
  a_mark->setShortcut(QKeySequence("M"));
  roi->addSeparator();
  roi->addAction("&Automatic thorax / abdomen", this, [this] { onRoisEdited({}); });
  roi->addAction("Save ROIs...", this, [this] {
    const QString path = QFileDialog::getSaveFileName(this, "Save ROIs", "rois.json", "JSON (*.json)");
    if (path.isEmpty()) return;
    std::ofstream(path.toStdString()) << roisToJson(amp_->rois()).dump(2) << "\n";
  });
  roi->addAction("Load ROIs...", this, [this] {
    const QString path = QFileDialog::getOpenFileName(this, "Load ROIs", QString(), "JSON (*.json)");
    if (path.isEmpty()) return;
    try {
      onRoisEdited(loadRoisFile(path.toStdString()));
    } catch (const std::exception& e) {
      QMessageBox::warning(this, "ROIs", e.what());
    }
  });

  return {a_sel, a_rect, a_poly, a_mark};
}

/// View: surface colouring, camera presets, the curves' window (each remembered).
void MainWindow::buildViewMenu() {
  auto* view = menuBar()->addMenu("&View");
  view->addAction("Colour by &amplitude", this, [this] {
    surface_->setColoring(SurfaceColoring::Amplitude);
    settings_.setColourByHeight(false);
  });
  view->addAction("Colour by &height above table", this, [this] {
    surface_->setColoring(SurfaceColoring::Height);
    settings_.setColourByHeight(true);
  });
  view->addSeparator();
  view->addAction("From the &sensor", this, [this] { surface_->setCameraPreset(SurfaceView::Preset::Sensor); })
      ->setShortcut(QKeySequence("1"));
  view->addAction("From the s&ide", this, [this] { surface_->setCameraPreset(SurfaceView::Preset::Side); })
      ->setShortcut(QKeySequence("2"));
  view->addAction("From the &feet", this, [this] { surface_->setCameraPreset(SurfaceView::Preset::Feet); })
      ->setShortcut(QKeySequence("3"));
  view->addSeparator();
  view->addAction("&Patient display", this, [this] { showCoaching(); });
  view->addSeparator();
  view->addAction("Curve &window...", this, [this] {
    bool ok = false;
    const double s =
        QInputDialog::getDouble(this, "Curve window", "Seconds shown", plots_->windowSeconds(), 5, 600, 0, &ok);
    if (ok) {
      plots_->setWindowSeconds(s);
      settings_.setCurveWindowS(s);
    }
  });
  surface_->setColoring(settings_.colourByHeight() ? SurfaceColoring::Height : SurfaceColoring::Amplitude);
  plots_->setWindowSeconds(settings_.curveWindowS());
}

/// Registration: capture, run, the registration and tracker docks.
void MainWindow::buildRegistrationMenu() {
  auto* reg = menuBar()->addMenu("Re&gistration");
  capture_src_action_ =
      reg->addAction("Capture &source (exhale) frame", this, [this] { captureRegistrationFrame(false); });
  capture_src_action_->setObjectName("captureSource");
  capture_tgt_action_ =
      reg->addAction("Capture &target (inhale) frame", this, [this] { captureRegistrationFrame(true); });
  capture_tgt_action_->setObjectName("captureTarget");
  register_action_ = reg->addAction("&Non-rigid registration of the two frames", this, [this] { startRegistration(); });
  register_action_->setObjectName("registerAction");
  register_action_->setEnabled(false);
  register_action_->setToolTip("Capture or pick a source (exhale) and a target (inhale) frame first");
  reg->setToolTipsVisible(true);
  buildRegistrationPanel();
  reg->addAction(reg_dock_->toggleViewAction());
  buildTrackerPanel();
  buildPlanPanel(menuBar()->addMenu("&Plan"));
}

QString MainWindow::aboutText() const {
  return QString(
             "<b>tofgate %1</b><br>Markerless multi-ROI respiratory signals from a ToF surface "
             "(Schaller et al. 2008), gating and non-rigid surface registration.<br><br>"
             "Qt %2<br>VTK %3<br>PCL %4<br>Eigen %5.%6.%7")
      .arg(QString::fromStdString(versionString()))
      .arg(qVersion())
      .arg(vtkVersion::GetVTKVersion())
      .arg(TOFGATE_PCL_VERSION)
      .arg(EIGEN_WORLD_VERSION)
      .arg(EIGEN_MAJOR_VERSION)
      .arg(EIGEN_MINOR_VERSION);
}

void MainWindow::about() { QMessageBox::about(this, "About tofgate", aboutText()); }

}  // namespace tofgate::ui
