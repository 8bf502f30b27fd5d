// MainWindow's widgets, layout, menus and About box (built once at start-up). Split from
// main_window.cpp along its responsibilities.
#include "tofgate/gating/gate_json.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/gating_panel.h"
#include "tofgate/version.h"

#include <QApplication>
#include <QCloseEvent>
#include <QComboBox>
#include <sys/syscall.h>
#include <unistd.h>

#include <QDateTime>
#include <QDir>
#include <QDockWidget>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFormLayout>
#include <QGroupBox>
#include <QListWidget>
#include <QPointer>
#include <QHBoxLayout>
#include <QInputDialog>
#include <QLabel>
#include <QFileInfo>
#include <QMenuBar>
#include <QPainter>
#include <QMessageBox>
#include <QProgressBar>
#include <QPushButton>
#include <QSlider>
#include <QScrollArea>
#include <QSplitter>
#include <QStatusBar>
#include <QTimer>
#include <QToolBar>
#include <QVBoxLayout>
#include <Eigen/Core>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <vtkVersion.h>

#include "tofgate/fs_util.h"
#include "tofgate/recording.h"
#include "tofgate/ui/amplitude_view.h"
#include "tofgate/ui/beam_indicator.h"
#include "tofgate/ui/registration_panel.h"
#include "tofgate/ui/signal_plots.h"
#include "tofgate/ui/status_text.h"
#include "tofgate/ui/surface_view.h"
#include "tofgate/numbers.h"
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
    const Frame& f = *r->frame;
    double best = 1e300;
    size_t bi = 0;
    for (size_t i = 0; i < f.size(); ++i) {
      const Point3f& p = f.points[i];
      if (!p.valid()) continue;
      const double d = (Eigen::Vector3d(p.x, p.y, p.z) - q).squaredNorm();
      if (d < best) { best = d; bi = i; }
    }
    if (best < 0.02 * 0.02) amp_->addMarker(QPointF(bi % f.width + 0.5, bi / f.width + 0.5));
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
  auto* status = new QWidget(side);
  status->setObjectName("statusBlock");
  auto* stl = new QVBoxLayout(status);
  stl->setContentsMargins(2, 2, 2, 2);
  auto* right = new QWidget(this);
  auto* rl = new QVBoxLayout(right);
  rl->setContentsMargins(2, 2, 2, 2);
  state_text_ = "NO SOURCE";
  state_label_ = new QLabel(state_text_, status);
  state_label_->setObjectName("sourceState");
  state_label_->setAlignment(Qt::AlignCenter);
  state_label_->setMinimumHeight(44);
  state_label_->setStyleSheet("font-size: 18px; font-weight: bold; color: white; background: #555; border-radius: 4px;");
  stl->addWidget(state_label_);
  beam_ = new BeamIndicator(status);
  beam_->setObjectName("beamIndicator");
  stl->addWidget(beam_);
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
  rl->addWidget(display_label_);
  ratio_label_ = new StatusText(1, right);
  ratio_label_->setObjectName("breathingRatio");
  rl->addWidget(ratio_label_);
  rec_label_ = new StatusText(1, status);
  rec_label_->setObjectName("recordingIndicator");
  rec_label_->setBold(true);
  stl->addWidget(rec_label_);
  state_label_->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Fixed);

  rl->addWidget(buildSourcePanel(right));
  rl->addWidget(buildGatingPanel(right, &gating_note));
  stl->addLayout(buildJobRow(status));

  auto* top = new QSplitter(Qt::Horizontal, this);
  top->addWidget(surface_);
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
  top->addWidget(side);
  top->setStretchFactor(0, 3);
  top->setStretchFactor(1, 2);
  auto* main = new QSplitter(Qt::Vertical, this);
  main->setObjectName("mainSplitter");
  main->addWidget(top);
  main->addWidget(plots_);
  main->setStretchFactor(0, 1);
  main->setStretchFactor(1, 1);
  top->setSizes({880, 620});
  main->setSizes({480, 470});
  setCentralWidget(main);
  statusBar()->showMessage(gating_note.isEmpty() ? QString("Ready") : gating_note, gating_note.isEmpty() ? 0 : 15000);
}

/// The simulated patient's settings (pattern, noise, rate) with Apply / Revert: pending until
/// the simulator restarts, and the group says so while they differ from the running one's.
void MainWindow::buildSimulatorRows(QWidget* src, QFormLayout* sf) {
  pattern_box_ = new QComboBox(src);
  pattern_box_->setObjectName("simPattern");
  pattern_box_->addItems({"mixed", "abdominal", "thoracic", "switch"});
  const SimSettings saved_sim = settings_.simulator();
  pattern_box_->setCurrentText(QString::fromStdString(saved_sim.pattern));
  // A simulator setting: range, step, unit, the saved value.
  auto simBox = [&](const char* name, double lo, double hi, double step, const char* suffix, double saved,
                    const char* tip) {
    auto* b = new QDoubleSpinBox(src);
    b->setObjectName(name);
    b->setRange(lo, hi);
    b->setSingleStep(step);
    b->setDecimals(step < 1 ? 1 : 0);
    b->setSuffix(suffix);
    b->setValue(saved);
    b->setToolTip(tip);
    return b;
  };
  noise_box_ = simBox("simNoise", 0.0, 20.0, 0.5, " mm", saved_sim.noise_mm, "Depth noise sigma along the ray, skin at 1 m");
  fps_box_ = simBox("simFps", 5.0, 60.0, 1.0, " fps", saved_sim.fps,
                    "Frame rate of the simulated camera (SR4000-like: 25 fps; Kinect-like: 30 fps)");
  sf->addRow("Simulated pattern", pattern_box_);
  sf->addRow("Simulated noise", noise_box_);
  sf->addRow("Simulated rate", fps_box_);
  {
    // The simulator's settings take effect when it (re)starts: while they differ from the
    // running simulator's, the group says so (as the gating group does).
    sim_apply_ = new QPushButton("Apply (restart simulator)", src);
    sim_apply_->setObjectName("simApply");
    sim_revert_ = new QPushButton("Revert", src);
    sim_revert_->setObjectName("simRevert");
    sim_edited_ = new QLabel(src);
    sim_edited_->setObjectName("simEdited");
    sim_edited_->setWordWrap(true);
    sim_edited_->setStyleSheet("color: #e65100; font-weight: bold;");
    auto* row = new QHBoxLayout;
    row->addWidget(sim_apply_, 1);
    row->addWidget(sim_revert_);
    sf->addRow(row);
    sf->addRow(sim_edited_);
    connect(sim_apply_, &QPushButton::clicked, this, [this] { connectSimulated(simSettingsFromPanel()); });
    connect(sim_revert_, &QPushButton::clicked, this, [this] {
      if (!sim_running_) return;
      pattern_box_->setCurrentText(QString::fromStdString(sim_running_->pattern));
      noise_box_->setValue(sim_running_->noise_mm);
      fps_box_->setValue(sim_running_->fps);
    });
    connect(pattern_box_, &QComboBox::currentTextChanged, this, [this] { updateSimEdited(); });
    for (auto* b : {noise_box_, fps_box_})
      connect(b, QOverload<double>::of(&QDoubleSpinBox::valueChanged), this, [this] { updateSimEdited(); });
    updateSimEdited();
  }
}

/// The Source group: the simulator's settings (pending until applied), the source buttons,
/// playback (position, pause, speed) and the USB cameras.
QGroupBox* MainWindow::buildSourcePanel(QWidget* parent) {
  auto* src = new QGroupBox("Source", parent);
  auto* sf = new QFormLayout(src);
  buildSimulatorRows(src, sf);
  auto* buttons = new QHBoxLayout;
  auto* sim_btn = new QPushButton("Simulated patient", src);
  sim_btn->setObjectName("connectSim");
  auto* rec_btn = new QPushButton("Open recording...", src);
  rec_btn->setObjectName("openRecording");
  auto* disc_btn = new QPushButton("Disconnect", src);
  disc_btn->setObjectName("disconnectSource");
  buttons->addWidget(sim_btn);
  buttons->addWidget(rec_btn);
  buttons->addWidget(disc_btn);
  sf->addRow(buttons);
  seek_slider_ = new QSlider(Qt::Horizontal, src);
  seek_slider_->setObjectName("seekSlider");
  seek_slider_->setRange(0, 1000);
  seek_slider_->setEnabled(false);
  seek_slider_->setToolTip("Seek in the recording: drag, click the track, or with focus the arrow keys, "
                           "Page Up/Down, Home and End - while playing or paused");
  seek_slider_->setPageStep(50);  // 5 % of the recording per click on the track / Page key
  seek_time_ = new QLabel("--:-- / --:--", src);
  seek_time_->setObjectName("seekTime");
  seek_time_->setToolTip("Recording time of the frame being played / length of the recording");
  play_button_ = new QPushButton("Pause playback", src);
  play_button_->setObjectName("playPause");
  play_button_->setCheckable(true);
  play_button_->setEnabled(false);
  play_button_->setToolTip("Pause / resume the recording");
  {
    auto* pos_row = new QHBoxLayout;
    pos_row->addWidget(seek_slider_, 1);
    pos_row->addWidget(seek_time_);
    sf->addRow("Position", pos_row);
  }
  sf->addRow(play_button_);
  connect(play_button_, &QPushButton::toggled, this, [this](bool paused) {
    if (source_.set_paused) source_.set_paused(paused);
    play_button_->setText(paused ? "Resume playback" : "Pause playback");
  });
  auto* speed = new QComboBox(src);
  speed->setObjectName("playSpeed");
  speed->addItems({"0.5x", "1x", "2x", "4x"});
  speed->setCurrentIndex(1);
  sf->addRow("Speed", speed);
  // Depth cameras on USB: listed at start and on every hot-plug event.
  camera_list_ = new QListWidget(src);
  camera_list_->setObjectName("cameraList");
  camera_list_->setMaximumHeight(64);
  camera_list_->setToolTip("Known depth cameras found on USB (vendor:product id) and the driver each needs");
  camera_status_ = new QLabel(src);
  camera_status_->setObjectName("cameraStatus");
  camera_status_->setWordWrap(true);
  auto* cam_refresh = new QPushButton("Rescan", src);
  cam_refresh->setObjectName("rescanCameras");
  connect(cam_refresh, &QPushButton::clicked, this, [this] { refreshCameras(); });
  connect(camera_list_, &QListWidget::itemActivated, this, [this](QListWidgetItem* item) {
    const int row = camera_list_->row(item);
    if (row >= 0 && row < static_cast<int>(cameras_.size())) connectCamera(cameras_[static_cast<size_t>(row)]);
  });
  auto* cam_row = new QHBoxLayout;
  cam_row->addWidget(camera_status_, 1);
  cam_row->addWidget(cam_refresh);
  sf->addRow("Cameras", camera_list_);
  sf->addRow(cam_row);
  source_form_ = sf;  // the tracker's row joins it (buildTrackerPanel)
  connect(sim_btn, &QPushButton::clicked, this, [this] {
    connectSimulated(simSettingsFromPanel());
  });
  connect(rec_btn, &QPushButton::clicked, this, [this] {
    const QString dir = QFileDialog::getExistingDirectory(this, "Open recording", settings_.recordingSource());
    if (!dir.isEmpty()) connectRecording(dir);
  });
  connect(disc_btn, &QPushButton::clicked, this, [this] { disconnectSource(); });
  // Seeking: at the release of a drag, and at once for a click on the track or a key (every
  // slider action but the drag itself). While dragging the readout previews the time.
  connect(seek_slider_, &QSlider::sliderReleased, this, [this] { seekToSlider(); });
  connect(seek_slider_, &QAbstractSlider::actionTriggered, this, [this](int action) {
    if (action != QAbstractSlider::SliderMove && action != QAbstractSlider::SliderNoAction)
      QTimer::singleShot(0, this, [this] { seekToSlider(); });  // after the slider applied it
  });
  connect(seek_slider_, &QSlider::sliderMoved, this, [this](int v) {
    if (source_.duration_s > 0) showSeekTime(v / 1000.0 * source_.duration_s);  // a preview while dragging
  });
  connect(speed, &QComboBox::currentTextChanged, this, [this](const QString& t) {
    if (source_.set_speed) source_.set_speed(t.left(t.size() - 1).toDouble());
  });

  return src;
}

/// The Gating group (GatingPanel over the GatingSession): the saved gating restored (a problem
/// with it into gating_note), applied to the engine at once.
QGroupBox* MainWindow::buildGatingPanel(QWidget* parent, QString* gating_note) {
  // The saved gating (WorkstationSettings: the gating JSON, or an older version's list); the
  // first start gates exhale on the abdomen, 0-30 % of the breathing range. (gating_note:
  // shown once the status bar exists.)
  gating_ = GatingSession(settings_.gating(gating_note));
  engine_->setGating(gating_.settings());
  gating_panel_ = new GatingPanel(
      &gating_, [this] { return engine_->latest(); },
      [this](const std::string& ch, const GateConfig& c) { setGateConfig(ch, c); }, parent);
  connect(gating_panel_, &GatingPanel::message, this, [this](const QString& m, int ms) { statusBar()->showMessage(m, ms); });
  return gating_panel_;
}

/// The job row of the status block: the background job's progress and its Cancel.
QLayout* MainWindow::buildJobRow(QWidget* status) {
  progress_ = new QProgressBar(status);
  progress_->setObjectName("jobProgress");
  // The job row is always laid out (showing or hiding it would resize - and redraw - the 3-D
  // view at the start and end of every job); it is just idle between jobs.
  progress_->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Fixed);
  progress_->setFormat("no background job");
  progress_->setValue(0);
  cancel_button_ = new QPushButton("Cancel", status);
  cancel_button_->setObjectName("jobCancel");
  cancel_button_->setEnabled(false);
  connect(cancel_button_, &QPushButton::clicked, this, [this] { cancelAnalysis(); });
  auto* job = new QHBoxLayout;
  job->addWidget(progress_, 1);
  job->addWidget(cancel_button_);
  return job;
}

void MainWindow::buildMenus() {
  auto* tb = addToolBar("Main");
  tb->setObjectName("mainToolbar");
  auto* file = menuBar()->addMenu("&File");
  auto* open = file->addAction("&Open recording...", this, [this] {
    const QString dir = QFileDialog::getExistingDirectory(this, "Open recording", settings_.recordingSource());
    if (!dir.isEmpty()) connectRecording(dir);
  });
  open->setShortcut(QKeySequence::Open);
  auto* sim = file->addAction("&Simulated patient", this, [this] {
    connectSimulated(simSettingsFromPanel());
  });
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
    const QString csv = QFileDialog::getOpenFileName(this, "Triangulated corners (markers CSV)", QString(), "CSV (*.csv)");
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
  auto* quit = file->addAction("&Quit", this, [this] { close(); });
  quit->setShortcut(QKeySequence::Quit);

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

  auto* view = menuBar()->addMenu("&View");
  view->addAction("Colour by &amplitude", this, [this] { surface_->setColoring(SurfaceColoring::Amplitude); settings_.setColourByHeight(false); });
  view->addAction("Colour by &height above table", this, [this] { surface_->setColoring(SurfaceColoring::Height); settings_.setColourByHeight(true); });
  view->addSeparator();
  view->addAction("From the &sensor", this, [this] { surface_->setCameraPreset(SurfaceView::Preset::Sensor); })->setShortcut(QKeySequence("1"));
  view->addAction("From the s&ide", this, [this] { surface_->setCameraPreset(SurfaceView::Preset::Side); })->setShortcut(QKeySequence("2"));
  view->addAction("From the &feet", this, [this] { surface_->setCameraPreset(SurfaceView::Preset::Feet); })->setShortcut(QKeySequence("3"));
  view->addSeparator();
  view->addAction("Curve &window...", this, [this] {
    bool ok = false;
    const double s = QInputDialog::getDouble(this, "Curve window", "Seconds shown", plots_->windowSeconds(), 5, 600, 0, &ok);
    if (ok) {
      plots_->setWindowSeconds(s);
      settings_.setCurveWindowS(s);
    }
  });
  surface_->setColoring(settings_.colourByHeight() ? SurfaceColoring::Height : SurfaceColoring::Amplitude);
  plots_->setWindowSeconds(settings_.curveWindowS());

  auto* reg = menuBar()->addMenu("Re&gistration");
  capture_src_action_ = reg->addAction("Capture &source (exhale) frame", this, [this] { captureRegistrationFrame(false); });
  capture_src_action_->setObjectName("captureSource");
  capture_tgt_action_ = reg->addAction("Capture &target (inhale) frame", this, [this] { captureRegistrationFrame(true); });
  capture_tgt_action_->setObjectName("captureTarget");
  register_action_ = reg->addAction("&Non-rigid registration of the two frames", this, [this] { startRegistration(); });
  register_action_->setObjectName("registerAction");
  register_action_->setEnabled(false);
  register_action_->setToolTip("Capture or pick a source (exhale) and a target (inhale) frame first");
  reg->setToolTipsVisible(true);
  buildRegistrationPanel();
  reg->addAction(reg_dock_->toggleViewAction());
  buildTrackerPanel();

  auto* help = menuBar()->addMenu("&Help");
  help->addAction("&About tofgate", this, [this] { about(); });

  tb->addAction(sim);
  tb->addAction(open);
  tb->addAction(record_action_);
  tb->addAction(pause_action_);
  tb->addSeparator();
  tb->addAction(a_sel);
  tb->addAction(a_rect);
  tb->addAction(a_poly);
  tb->addAction(a_mark);
  tb->addSeparator();
  tb->addAction(exp_plots);
  tb->addAction(exp3d);
  tb->addAction(unplug_action_);
  tb->addAction(register_action_);
}

QString MainWindow::aboutText() const {
  return QString("<b>tofgate %1</b><br>Markerless multi-ROI respiratory signals from a ToF surface "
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
