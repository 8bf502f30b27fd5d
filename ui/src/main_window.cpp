#include "tofgate/ui/main_window.h"

#include <QApplication>
#include <QCloseEvent>
#include <QComboBox>
#include <sys/resource.h>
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

#include <sys/resource.h>

#ifndef TOFGATE_PCL_VERSION
#define TOFGATE_PCL_VERSION "not found at build time"
#endif

namespace tofgate::ui {

namespace {
double wallS() { return steadyNowS(); }
}  // namespace

namespace {
constexpr double kPollTickS = 0.008;  ///< the GUI's pull timer

/// CPU time (s) of the software GL rasteriser's worker threads in this process (Mesa names
/// them llvmpipe-N / softpipe); 0 with a GPU. From /proc/self/task/*/stat (utime + stime).
double rasteriserCpuS() {
  double total = 0;
  QDir tasks("/proc/self/task");
  const long hz = sysconf(_SC_CLK_TCK);
  for (const QString& tid : tasks.entryList(QDir::Dirs | QDir::NoDotAndDotDot)) {
    std::ifstream comm(("/proc/self/task/" + tid + "/comm").toStdString());
    std::string name;
    std::getline(comm, name);
    if (name.rfind("llvmpipe", 0) != 0 && name.rfind("softpipe", 0) != 0) continue;
    std::ifstream st(("/proc/self/task/" + tid + "/stat").toStdString());
    std::string line;
    std::getline(st, line);
    const size_t close = line.rfind(')');  // the name may hold spaces; fields follow it
    if (close == std::string::npos) continue;
    std::istringstream in(line.substr(close + 2));
    std::string field;
    unsigned long long utime = 0, stime = 0;
    for (int k = 3; k <= 15 && in >> field; ++k) {
      if (k == 14) utime = std::stoull(field);
      if (k == 15) stime = std::stoull(field);
    }
    total += static_cast<double>(utime + stime) / (hz > 0 ? hz : 100);
  }
  return total;
}

double threadCpuS() {
  rusage u{};
  getrusage(RUSAGE_THREAD, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}
}  // namespace

MainWindow::MainWindow(SourceFactory factory, QWidget* parent)
    : QMainWindow(parent), factory_(std::move(factory)), engine_(std::make_unique<Engine>()),
      settings_() {  // organisation and application names from QApplication
  setObjectName("mainWindow");
  setWindowTitle("tofgate - respiratory surface monitoring");
  buildUi();
  buildMenus();
  (new WheelGuard(this))->install(this);  // the wheel scrolls the panel, never a setting
  engine_->setResultListener([this](const ResultPtr& r) {
    std::lock_guard<std::mutex> lk(queue_mu_);
    queue_.push_back(r);
    while (queue_.size() > 2000) queue_.pop_front();  // GUI stalled for over a minute
  });
  connect(&timer_, &QTimer::timeout, this, &MainWindow::poll);
  timer_.start(static_cast<int>(kPollTickS * 1000));
  stats_t0_wall_ = wallS();
  stats_t0_cpu_ = threadCpuS();
  stats_t0_gl_cpu_ = rasteriserCpuS();
  refreshCameras();
  if (factory_.watch_cameras) {
    std::string err;
    // The watcher's thread posts to the GUI thread; the window outlives the factory's watcher.
    QPointer<MainWindow> self(this);
    if (!factory_.watch_cameras([self] {
          QMetaObject::invokeMethod(qApp, [self] { if (self) self->refreshCameras(); }, Qt::QueuedConnection);
        }, &err))
      camera_status_->setText(camera_status_->text() + QString::fromStdString(" (no hot-plug: " + err + ")"));
  }
  restoreGeometry(settings_.value("window/geometry").toByteArray());
  restoreState(settings_.value("window/state").toByteArray());
  resize(settings_.contains("window/geometry") ? size() : QSize(1500, 950));
  connect(this, &MainWindow::analysisFinished, this, [this](bool ok, const QString& msg) {
    progress_->setFormat("no background job");
    progress_->setValue(0);
    cancel_button_->setEnabled(false);
    statusBar()->showMessage(msg, 10000);
    bool registered = false;
    if (ok) {
      std::lock_guard<std::mutex> lk(queue_mu_);
      if (reg_pending_) {
        reg_result_ = std::move(reg_pending_);
        registered = true;
      }
    }
    if (registered) onRegistrationFinished(msg);
    else if (job_is_registration_) reg_panel_->setResult(reg_result_.get(), msg);  // cancelled / failed
    updateRegistrationReadiness();
  });
}

MainWindow::~MainWindow() {
  cancelAnalysis();
  disconnectSource();
}

void MainWindow::buildUi() {
  surface_ = new SurfaceView(this);
  surface_->setObjectName("surfaceView");
  amp_ = new AmplitudeView(this);
  plots_ = new SignalPlots(this);
  plots_->setObjectName("signalPlots");
  connect(amp_, &AmplitudeView::roisEdited, this, &MainWindow::onRoisEdited);
  connect(amp_, &AmplitudeView::markersEdited, this, [this](const std::vector<QPointF>& m) {
    operator_markers_px_ = m;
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
  state_label_ = new QLabel("NO SOURCE", status);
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
  stats_label_ = new StatusText(1, right);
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

  // Source panel.
  auto* src = new QGroupBox("Source", right);
  auto* sf = new QFormLayout(src);
  pattern_box_ = new QComboBox(src);
  pattern_box_->setObjectName("simPattern");
  pattern_box_->addItems({"mixed", "abdominal", "thoracic", "switch"});
  pattern_box_->setCurrentText(settings_.value("sim/pattern", "mixed").toString());
  // A simulator setting: range, step, unit, the saved value.
  auto simBox = [&](const char* name, double lo, double hi, double step, const char* suffix, const char* key,
                    double fallback, const char* tip) {
    auto* b = new QDoubleSpinBox(src);
    b->setObjectName(name);
    b->setRange(lo, hi);
    b->setSingleStep(step);
    b->setDecimals(step < 1 ? 1 : 0);
    b->setSuffix(suffix);
    b->setValue(settings_.value(key, fallback).toDouble());
    b->setToolTip(tip);
    return b;
  };
  noise_box_ = simBox("simNoise", 0.0, 20.0, 0.5, " mm", "sim/noise_mm", 3.0, "Depth noise sigma along the ray, skin at 1 m");
  fps_box_ = simBox("simFps", 5.0, 60.0, 1.0, " fps", "sim/fps", 25.0,
                    "Frame rate of the simulated camera (SR4000-like: 25 fps; Kinect-like: 30 fps)");
  sf->addRow("Simulated pattern", pattern_box_);
  sf->addRow("Simulated noise", noise_box_);
  sf->addRow("Simulated rate", fps_box_);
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
  seek_slider_->setToolTip("Seek in the recording");
  play_button_ = new QPushButton("Pause playback", src);
  play_button_->setObjectName("playPause");
  play_button_->setCheckable(true);
  play_button_->setEnabled(false);
  play_button_->setToolTip("Pause / resume the recording");
  sf->addRow("Position", seek_slider_);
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
  rl->addWidget(src);

  // Gating panel: settings per ROI (mode, window, breath-hold timer), applied at once.
  auto* gate = new QGroupBox("Gating", right);
  auto* gf = new QFormLayout(gate);
  gate_roi_box_ = new QComboBox(gate);
  gate_roi_box_->setObjectName("gateRoi");
  gate_roi_box_->addItems({"abdomen", "thorax"});
  gate_mode_box_ = new QComboBox(gate);
  gate_mode_box_->setObjectName("gateMode");
  for (GateMode m : {GateMode::Off, GateMode::Amplitude, GateMode::AmplitudePercent, GateMode::Phase, GateMode::BreathHold})
    gate_mode_box_->addItem(toString(m));
  gate_low_box_ = new QDoubleSpinBox(gate);
  gate_low_box_->setObjectName("gateLow");
  gate_high_box_ = new QDoubleSpinBox(gate);
  gate_high_box_->setObjectName("gateHigh");
  for (auto* b : {gate_low_box_, gate_high_box_}) {
    b->setRange(-1000, 1000);
    b->setDecimals(2);
  }
  gate_hold_box_ = new QDoubleSpinBox(gate);
  gate_hold_box_->setObjectName("gateHold");
  gate_hold_box_->setRange(1, 120);
  gate_hold_box_->setSuffix(" s");
  gate_hold_box_->setToolTip("Breath-hold: longest hold before the beam is held");
  auto* gate_apply = new QPushButton("Apply gating", gate);
  gate_apply->setObjectName("gateApply");
  gf->addRow("ROI", gate_roi_box_);
  gf->addRow("Mode", gate_mode_box_);
  gf->addRow("Low / level", gate_low_box_);
  gf->addRow("High / tolerance", gate_high_box_);
  gf->addRow("Max hold", gate_hold_box_);
  gf->addRow(gate_apply);
  rl->addWidget(gate);
  connect(gate_roi_box_, &QComboBox::currentTextChanged, this, [this] { loadGateControls(); });
  connect(gate_mode_box_, &QComboBox::currentTextChanged, this, [this](const QString& m) {
    // Each mode keeps its own limits: switching never reads the numbers of one mode in the
    // units of another (0-30 % became 0-30 mm against a 165-176 mm signal: a beam held forever).
    if (!loading_gate_controls_) switchGateModeLimits(m);
    // Units follow the mode.
    const QString unit = m == "amplitude-percent" ? " %" : m == "phase" ? " rad" : " mm";
    gate_low_box_->setSuffix(unit);
    gate_high_box_->setSuffix(unit);
    gate_hold_box_->setEnabled(m == "breath-hold");
  });
  connect(gate_apply, &QPushButton::clicked, this, [this] { applyGateControls(); });
  {
    // Gating settings persist ("gating/rois": "roi|mode|low|high|max_hold;..."); the first
    // start gates exhale on the abdomen, 0-30 % of the breathing range.
    const QString saved = settings_.value("gating/rois", "abdomen|amplitude-percent|0|30|20").toString();
    for (const QString& item : saved.split(';', Qt::SkipEmptyParts)) {
      const QStringList f = item.split('|');
      GateConfig c;
      if (f.size() != 5 || !parseGateMode(f[1].toStdString(), &c.mode)) continue;
      c.low = f[2].toDouble();
      c.high = f[3].toDouble();
      c.max_hold_s = f[4].toDouble() > 0 ? f[4].toDouble() : c.max_hold_s;
      gate_settings_[f[0].toStdString()] = c;
    }
    engine_->setGating(gate_settings_);
    loadGateControls();
  }
  connect(sim_btn, &QPushButton::clicked, this, [this] {
    connectSimulated(simSettingsFromPanel());
  });
  connect(rec_btn, &QPushButton::clicked, this, [this] {
    const QString dir = QFileDialog::getExistingDirectory(this, "Open recording", settings_.value("source/dir").toString());
    if (!dir.isEmpty()) connectRecording(dir);
  });
  connect(disc_btn, &QPushButton::clicked, this, [this] { disconnectSource(); });
  connect(seek_slider_, &QSlider::sliderReleased, this, [this] {
    if (source_.seek_fraction) source_.seek_fraction(seek_slider_->value() / 1000.0);
  });
  connect(speed, &QComboBox::currentTextChanged, this, [this](const QString& t) {
    if (source_.set_speed) source_.set_speed(t.left(t.size() - 1).toDouble());
  });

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
  stl->addLayout(job);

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
  statusBar()->showMessage("Ready");
}

void MainWindow::buildMenus() {
  auto* tb = addToolBar("Main");
  tb->setObjectName("mainToolbar");
  auto* file = menuBar()->addMenu("&File");
  auto* open = file->addAction("&Open recording...", this, [this] {
    const QString dir = QFileDialog::getExistingDirectory(this, "Open recording", settings_.value("source/dir").toString());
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
  view->addAction("Colour by &amplitude", this, [this] { surface_->setColoring(SurfaceColoring::Amplitude); settings_.setValue("view/coloring", 0); });
  view->addAction("Colour by &height above table", this, [this] { surface_->setColoring(SurfaceColoring::Height); settings_.setValue("view/coloring", 1); });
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
      settings_.setValue("plots/window_s", s);
    }
  });
  surface_->setColoring(settings_.value("view/coloring", 0).toInt() == 1 ? SurfaceColoring::Height : SurfaceColoring::Amplitude);
  plots_->setWindowSeconds(settings_.value("plots/window_s", 30.0).toDouble());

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

void MainWindow::about() {
  QMessageBox::about(this, "About tofgate",
                     QString("<b>tofgate %1</b><br>Markerless multi-ROI respiratory signals from a ToF surface "
                             "(Schaller et al. 2008), gating and non-rigid surface registration.<br><br>"
                             "Qt %2<br>VTK %3<br>PCL %4<br>Eigen %5.%6.%7")
                         .arg(TOFGATE_VERSION)
                         .arg(qVersion())
                         .arg(vtkVersion::GetVTKVersion())
                         .arg(TOFGATE_PCL_VERSION)
                         .arg(EIGEN_WORLD_VERSION)
                         .arg(EIGEN_MAJOR_VERSION)
                         .arg(EIGEN_MINOR_VERSION));
}

bool MainWindow::startSource(SourceHandle h, const QString& connected) {
  source_ = std::move(h);
  plots_->clear();
  // The saved ROI set applies to every source (ROIs persist between runs).
  const QString rois = settings_.value("rois/json").toString();
  if (!rois.isEmpty()) {
    try {
      engine_->setRois(roisFromJson(Json::parse(rois.toStdString())));
    } catch (const std::exception&) {
    }
  }
  if (!engine_->start(source_.source.get())) {
    last_start_error_ = QString::fromStdString(source_.source->status().message);
    statusBar()->showMessage("Cannot start " + QString::fromStdString(source_.source->name()) + ": " + last_start_error_);
    source_ = SourceHandle{};
    return false;
  }
  unplug_action_->setEnabled(static_cast<bool>(source_.set_unplugged));
  seek_slider_->setEnabled(static_cast<bool>(source_.seek_fraction));
  play_button_->setChecked(false);
  play_button_->setEnabled(static_cast<bool>(source_.set_paused));
  last_result_wall_ = wallS();
  last_frame_index_seen_ = -1;
  statusBar()->showMessage(connected, 5000);
  return true;
}

bool MainWindow::connectSimulated(const SimSettings& s) {
  disconnectSource();
  std::string err;
  SourceHandle h = factory_.simulated ? factory_.simulated(s, &err) : SourceHandle{};
  if (!h.source) {
    QMessageBox::warning(this, "Simulated patient", QString::fromStdString(err.empty() ? "not available" : err));
    return false;
  }
  settings_.setValue("source/kind", "sim");
  settings_.setValue("sim/pattern", QString::fromStdString(s.pattern));
  settings_.setValue("sim/noise_mm", s.noise_mm);
  settings_.setValue("sim/fps", s.fps);
  return startSource(std::move(h), "Simulated patient connected");
}

bool MainWindow::connectRecording(const QString& dir) {
  disconnectSource();
  std::string err;
  SourceHandle h = factory_.recording ? factory_.recording(dir.toStdString(), &err) : SourceHandle{};
  if (!h.source) {
    QMessageBox::warning(this, "Open recording", QString::fromStdString(err));
    return false;
  }
  settings_.setValue("source/kind", "recording");
  settings_.setValue("source/dir", dir);
  return startSource(std::move(h), "Playing " + dir);
}

bool MainWindow::connectLastSource() {
  // The source of the last session: a recording that is still there, a camera that is still
  // plugged in (and openable), else the simulated patient with the panel's saved settings.
  const QString kind = settings_.value("source/kind", "sim").toString();
  QString note;
  if (kind == "recording") {
    const QString dir = settings_.value("source/dir").toString();
    if (!dir.isEmpty() && QDir(dir).exists()) return connectRecording(dir);
    note = "The last recording (" + dir + ") is gone: simulated patient instead";
  } else if (kind == "camera") {
    const std::string id = settings_.value("source/camera").toString().toStdString();
    for (const CameraEntry& c : cameras_)
      if (c.id == id && c.openable) return connectCamera(c);
    camera_status_->setText(camera_status_->text() + " - the last camera (" + QString::fromStdString(id) +
                            ") is not connected");
  }
  const bool ok = connectSimulated(simSettingsFromPanel());
  if (kind != "sim") settings_.setValue("source/kind", kind);  // keep trying it next time
  if (!note.isEmpty()) statusBar()->showMessage(note, 10000);
  return ok;
}

bool MainWindow::connectCamera(const CameraEntry& c) {
  disconnectSource();
  const QString label = QString::fromStdString(c.label);
  std::string err = c.openable ? "" : "needs the " + c.backend + " backend, not built";
  SourceHandle h = c.openable && factory_.camera ? factory_.camera(c, &err) : SourceHandle{};
  // A camera that cannot be opened is a state in the panel, not a dialog: the operator may be
  // plugging it in right now.
  if (!h.source) {
    camera_status_->setText("cannot open " + label + ": " + QString::fromStdString(err));
    return false;
  }
  settings_.setValue("source/kind", "camera");
  settings_.setValue("source/camera", QString::fromStdString(c.id));
  if (!startSource(std::move(h), "Camera connected: " + label)) {
    camera_status_->setText("cannot open " + label + ": " + last_start_error_);
    return false;
  }
  camera_status_->setText("streaming from " + label);
  return true;
}

void MainWindow::disconnectSource() {
  stopRecording();
  engine_->stop();
  source_ = SourceHandle{};
  std::lock_guard<std::mutex> lk(queue_mu_);
  queue_.clear();
}

void MainWindow::setUnplugged(bool u) {
  if (source_.set_unplugged) source_.set_unplugged(u);
  if (unplug_action_->isChecked() != u) unplug_action_->setChecked(u);
}

bool MainWindow::startRecording(const QString& dir) {
  std::string err;
  if (!engine_->startRecording(dir.toStdString(), &err)) {
    statusBar()->showMessage(QString::fromStdString("Recording failed: " + err), 10000);
    record_action_->setChecked(false);
    return false;
  }
  rec_started_wall_ = wallS();
  record_action_->setChecked(true);
  return true;
}

void MainWindow::stopRecording() {
  if (!engine_->status().recording) return;
  engine_->stopRecording();
  record_action_->setChecked(false);
  const auto st = engine_->status();
  statusBar()->showMessage(QString("Recording saved: %1 frames in %2").arg(st.recorded_frames).arg(QString::fromStdString(st.recording_dir)), 10000);
}

void MainWindow::toggleRecording() {
  if (engine_->status().recording) {
    stopRecording();
    return;
  }
  const QString base = settings_.value("recording/dir", QDir::homePath() + "/tofgate-recordings").toString();
  QDir().mkpath(base);
  startRecording(base + "/" + QDateTime::currentDateTime().toString("yyyyMMdd-HHmmss"));
}

void MainWindow::onRoisEdited(const std::vector<Roi>& rois) {
  engine_->setRois(rois);
  // The gating ROI list follows the ROI set (settings of vanished ROIs are kept).
  const QString cur = gate_roi_box_->currentText();
  QStringList names;
  for (auto& r : rois) names << QString::fromStdString(r.name);
  if (rois.empty()) names = QStringList{"abdomen", "thorax"};
  gate_roi_box_->blockSignals(true);
  gate_roi_box_->clear();
  gate_roi_box_->addItems(names);
  gate_roi_box_->setCurrentText(names.contains(cur) ? cur : names.front());
  gate_roi_box_->blockSignals(false);
  loadGateControls();
  settings_.setValue("rois/json", rois.empty() ? QString() : QString::fromStdString(roisToJson(rois).dump()));
  statusBar()->showMessage(rois.empty() ? "Automatic ROIs (thorax / abdomen halves)"
                                        : QString("%1 ROIs, applied from the next frame").arg(rois.size()), 4000);
}

std::vector<Eigen::Vector3d> MainWindow::operatorMarkers3d(const Frame& f) const {
  std::vector<Eigen::Vector3d> out;
  for (const QPointF& m : operator_markers_px_) {
    // The valid pixel nearest the marker (within 3 px): markers sit on bright, valid skin.
    const int u0 = static_cast<int>(m.x()), v0 = static_cast<int>(m.y());
    double best = 1e9;
    const Point3f* bp = nullptr;
    for (int dv = -3; dv <= 3; ++dv)
      for (int du = -3; du <= 3; ++du) {
        const int u = u0 + du, v = v0 + dv;
        if (u < 0 || v < 0 || u >= f.width || v >= f.height) continue;
        const Point3f& p = f.at(u, v);
        if (p.valid() && du * du + dv * dv < best) { best = du * du + dv * dv; bp = &p; }
      }
    if (bp) out.emplace_back(bp->x, bp->y, bp->z);
  }
  return out;
}

SimSettings MainWindow::simSettingsFromPanel() const {
  SimSettings s;
  s.pattern = pattern_box_->currentText().toStdString();
  s.noise_mm = noise_box_->value();
  s.fps = fps_box_->value();
  return s;
}

QString MainWindow::sourceStateText() const { return state_label_->text(); }

void MainWindow::poll() {
  // Data: every queued result goes into the curves (cheap).
  std::deque<ResultPtr> batch;
  {
    std::lock_guard<std::mutex> lk(queue_mu_);
    batch.swap(queue_);
  }
  for (auto& r : batch) {
    plots_->addResult(*r);
    keepForPicking(r);
    // The lost-source counter runs from the last *new frame*: while the camera is gone the
    // engine still publishes (held) decisions on the last frame, which must not reset it.
    if (r->frame_index != last_frame_index_seen_) {
      last_frame_index_seen_ = r->frame_index;
      last_result_wall_ = wallS();
    }
  }
  // Display: one pass per new frame - 3-D view, amplitude image, curves and status together,
  // so a frame is shown everywhere at once and within one tick of its arrival. A governor
  // keeps the event loop responsive on any hardware: passes are at least display_interval_s_
  // apart; the interval never falls below 1/60 s nor below twice the pass's own cost (the
  // display takes at most half of the GUI thread), and grows by 25 % whenever this timer fires
  // late (the loop is busy: a job, a resize, a dialog), shrinking by 3 % per on-time tick.
  // Without a new frame (paused, lost, finished) the curves and status still refresh at 5 Hz.
  const double now = wallS();
  const double lag = last_poll_end_wall_ > 0 ? now - last_poll_end_wall_ - kPollTickS : 0.0;
  const double floor_s = std::max(1.0 / 60.0, 2.0 * display_cost_s_);
  if (lag > 0.015) display_interval_s_ = std::min(0.25, display_interval_s_ * 1.25);
  else if (lag < 0.004) display_interval_s_ *= 0.97;
  display_interval_s_ = std::max(display_interval_s_, floor_s);
  const ResultPtr r = engine_->latest();
  const bool fresh = r && engine_->running() && r->frame_index != shown_index_;
  const double since = now - last_display_wall_;
  if (since < display_interval_s_ || (!fresh && since < 0.2)) {
    last_poll_end_wall_ = wallS();
    return;
  }
  last_display_wall_ = now;
  if (fresh) {
    shown_index_ = r->frame_index;
    if (!show_map_) {  // the live surface (paused while a distance map is shown)
      std::vector<Eigen::Vector3d> markers;
      if (source_.markers)
        for (auto& m : source_.markers(r->frame_index)) markers.push_back(m.p);
      for (auto& m : operatorMarkers3d(*r->frame)) markers.push_back(m);
      surface_->setMarkers(markers);
      if (!stereo_corners_.empty()) {
        const auto d = stereo_corners_.distancesMm(*r->frame);
        const auto s = stereo::StereoCornerOverlay::summarise(d);
        // The bar's title carries the median, rounded to 0.5 mm so that it is not re-rendered
        // on every frame.
        surface_->setOverlayPoints(stereo_corners_.cameraPoints(), d,
                                   std::isfinite(s.median_mm)
                                       ? QString::asprintf("stereo - ToF mm\nmedian %+.1f", std::round(2 * s.median_mm) / 2)
                                             .toStdString()
                                       : std::string("stereo - ToF mm"));
        stereo_summary_ = QString("%1 stereo corners: median %2 mm beyond the ToF surface (%3 on it)")
                              .arg(s.corners)
                              .arg(std::isfinite(s.median_mm) ? QString::asprintf("%+.1f", s.median_mm) : QString("-"))
                              .arg(s.on_surface);
      }
      surface_->showResult(*r);
      build_ms_sum_ += surface_->lastBuildMs();
      draw_ms_sum_ += surface_->lastDrawMs();
    }
    amp_->setFrame(*r->frame);
    amp_->setRois(r->rois);
  }
  plots_->refresh();
  updateStatus(engine_->status(), r);
  if (source_.position_fraction && !seek_slider_->isSliderDown())
    seek_slider_->setValue(static_cast<int>(1000 * source_.position_fraction()));
  if (analysis_running_ && analysis_progress_ / 5 != progress_->value() / 5) progress_->setValue(analysis_progress_);
  last_poll_end_wall_ = wallS();
  display_cost_s_ = 0.8 * display_cost_s_ + 0.2 * (last_poll_end_wall_ - now);
  ++display_passes_;
}

void MainWindow::buildRegistrationPanel() {
  reg_panel_ = new RegistrationPanel(this);
  reg_dock_ = new QDockWidget("Registration", this);
  reg_dock_->setObjectName("registrationDock");
  reg_dock_->setWidget(reg_panel_);
  addDockWidget(Qt::RightDockWidgetArea, reg_dock_);
  reg_dock_->hide();  // opened from the Registration menu, and when a result arrives
  Correspondence c = Correspondence::DynamicMarkers;
  parseCorrespondence(settings_.value("registration/strategy", "dynamic-markers").toString().toStdString(), &c);
  reg_panel_->setStrategy(c);
  connect(reg_panel_, &RegistrationPanel::captureRequested, this, [this](bool t) { captureRegistrationFrame(t); });
  connect(reg_panel_, &RegistrationPanel::startRequested, this, [this] { startRegistration(); });
  connect(reg_panel_, &RegistrationPanel::strategyChanged, this, [this] {
    settings_.setValue("registration/strategy", toString(reg_panel_->strategy()));
    updateRegistrationReadiness();
  });
  connect(reg_panel_, &RegistrationPanel::showDistanceMapToggled, this, [this](bool on) { showDistanceMap(on); });
  connect(reg_panel_, &RegistrationPanel::pickOnCurvesToggled, this, [this](bool on) {
    pick_stage_ = on ? 1 : 0;
    plots_->setPickMode(on);
    reg_panel_->setPickStage(pick_stage_);
    if (on) statusBar()->showMessage("Click a curve at the source (exhale), then at the target (inhale)", 8000);
  });
  connect(plots_, &SignalPlots::timePicked, this, [this](double t_s) {
    if (pick_stage_ == 0) return;
    if (!captureRegistrationAt(t_s, pick_stage_ == 2)) return;  // stays at this stage: click again
    pick_stage_ = pick_stage_ == 1 ? 2 : 0;
    plots_->setPickMode(pick_stage_ != 0);
    reg_panel_->setPickStage(pick_stage_);
  });
  updateRegistrationReadiness();
}

void MainWindow::keepForPicking(const ResultPtr& r) {
  // Frames of the curves' window, for picking on the curves: one every history_step_s_ (0.1 s,
  // more when the frames are large: at most ~256 MB kept), the older ones dropped.
  if (!r->frame || r->frameless) return;
  const double frame_mb = r->frame->size() * (sizeof(Point3f) + sizeof(float) + 1) / 1e6;
  history_step_s_ = std::max(0.1, plots_->windowSeconds() * frame_mb / 256.0);
  if (!history_.empty() && r->t_s < history_.back()->t_s) history_.clear();  // a new session / a seek back
  if (history_.empty() || r->t_s - history_.back()->t_s >= history_step_s_ - 1e-6) history_.push_back(r);
  while (!history_.empty() && history_.front()->t_s < r->t_s - plots_->windowSeconds() - 1.0) history_.pop_front();
}

void MainWindow::updateStatus(const EngineStatus& st, const ResultPtr& r) {
  auto setText = [](StatusText* l, const QString& t) { l->setText(t); };
  QString text, color;
  const double stale_s = wallS() - last_result_wall_;
  if (!engine_->running() || !source_.source) {
    text = "NO SOURCE";
    color = "#555";
  } else if (play_button_->isChecked()) {
    text = "PLAYBACK PAUSED";
    color = "#6d4c41";
  } else if (st.source.state == SourceState::Lost || (st.source.state == SourceState::Streaming && stale_s > 1.0)) {
    text = QString("SOURCE LOST - no frames for %1 s").arg(stale_s, 0, 'f', 1);
    color = "#c62828";
  } else if (st.source.state == SourceState::Finished) {
    text = "END OF RECORDING";
    color = "#6d4c41";
  } else if (st.source.state == SourceState::Error) {
    text = "SOURCE ERROR: " + QString::fromStdString(st.source.message);
    color = "#c62828";
  } else if (r && r->state != PipelineState::Tracking) {
    text = QString("SETTLING - %1").arg(QString::fromStdString(r->state_message.empty() ? toString(r->state) : r->state_message));
    color = "#ef6c00";
  } else {
    text = "TRACKING";
    color = "#2e7d32";
  }
  // Style sheets re-polish the widget: only touch them when the state changes.
  if (state_label_->text() != text) state_label_->setText(text);
  if (color != state_color_) {
    state_color_ = color;
    state_label_->setStyleSheet(QString("font-size: 18px; font-weight: bold; color: white; background: %1; border-radius: 4px;").arg(color));
  }
  {
    // The beam: only a live engine result can turn it on; no engine / no source = hold.
    const bool live = engine_->running() && source_.source && r;
    const BeamState b = live ? r->beam : BeamState{};
    QString detail;
    if (live && !b.roi.empty()) {
      auto it = gate_settings_.find(b.roi);
      detail = QString("%1 - %2").arg(QString::fromStdString(b.roi)).arg(it != gate_settings_.end() ? toString(it->second.mode) : "");
      if (it != gate_settings_.end() && it->second.mode != GateMode::Off) detail += " " + gateWindowText(it->second);
      const RoiGating* g = r->gatingFor(b.roi);
      if (g && std::isfinite(g->gate.duty_cycle)) detail += QString(" - duty %1 %").arg(100 * g->gate.duty_cycle, 0, 'f', 0);
      if (g && g->analysis.baseline_alarm)
        detail += QString(" - BASELINE DRIFT %1 mm").arg(g->analysis.baseline_drift_mm, 0, 'f', 1);
    }
    beam_->setState(live && b.on, live ? describe(b.reason) : "no source", detail);
  }
  {
    const double now = wallS();
    if (now - view_rate_t0_ >= 1.0) {
      view_rate_hz_ = view_rate_t0_ > 0 ? (surface_->rendersShown() - view_rate_n0_) / (now - view_rate_t0_) : 0.0;
      view_rate_t0_ = now;
      view_rate_n0_ = surface_->rendersShown();
    }
  }
  setText(display_label_, QString("3-D view %1 Hz   mesh %2 ms   draw %3 ms")
                              .arg(view_rate_hz_, 0, 'f', 1)
                              .arg(surface_->lastBuildMs(), 0, 'f', 1)
                              .arg(surface_->lastDrawMs(), 0, 'f', 1));
  // Without frames for over a second, rates and per-frame costs are not numbers to show.
  const bool frames_flowing = engine_->running() && source_.source && stale_s <= 1.0;
  auto num = [&](double v, int decimals) { return frames_flowing ? QString::number(v, 'f', decimals) : QString("-"); };
  setText(stats_label_, QString("fps %1   dropped %2   processing %3 ms   latency %4 ms   valid %5 %")
                            .arg(num(st.fps_measured, 1))
                            .arg(st.frames_dropped)
                            .arg(num(st.processing_ms_last, 2))
                            .arg(num(st.latency_ms_last, 1))
                            .arg(num(r ? 100.0 * r->valid_fraction : 0.0, 1)));
  setText(ratio_label_, r && std::isfinite(r->abdominal_ratio)
                            ? QString("Breathing type: %1 % abdominal (last 20 s)").arg(100 * r->abdominal_ratio, 0, 'f', 0)
                            : QString("Breathing type: --"));
  if (st.recording) {
    const double el = wallS() - rec_started_wall_;
    rec_label_->setColor(QColor("#d32f2f"));
    setText(rec_label_, QString::fromUtf8("\u25cf REC %1:%2  %3 frames%4")
                            .arg(static_cast<int>(el) / 60, 2, 10, QChar('0'))
                            .arg(static_cast<int>(el) % 60, 2, 10, QChar('0'))
                            .arg(st.recorded_frames)
                            .arg(st.recording_error.empty() ? QString() : " - ERROR: " + QString::fromStdString(st.recording_error)));
  } else {
    rec_label_->setColor(QColor());
    setText(rec_label_, "not recording");
  }
}

MainWindow::DisplayStats MainWindow::displayStats() const {
  DisplayStats d;
  d.seconds = wallS() - stats_t0_wall_;
  d.backend3d = SurfaceView::backendName(surface_->backend());
  if (d.seconds <= 0) return d;
  d.gui_cpu_share = (threadCpuS() - stats_t0_cpu_) / d.seconds;  // called on the GUI thread
  d.gl_cpu_share = (rasteriserCpuS() - stats_t0_gl_cpu_) / d.seconds;
  d.display_hz = (display_passes_ - passes_t0_) / d.seconds;
  const std::uint64_t n = surface_->rendersShown() - renders_t0_;
  d.view3d_hz = n / d.seconds;
  d.build_ms = n ? build_ms_sum_ / n : 0;
  d.draw_ms = n ? draw_ms_sum_ / n : 0;
  return d;
}

void MainWindow::resetDisplayStats() {
  stats_t0_wall_ = wallS();
  stats_t0_cpu_ = threadCpuS();
  stats_t0_gl_cpu_ = rasteriserCpuS();
  renders_t0_ = surface_->rendersShown();
  passes_t0_ = display_passes_;
  build_ms_sum_ = draw_ms_sum_ = 0;
}

QImage MainWindow::screenshot() {
  QImage img = grab().toImage();
  if (surface_->backend() == SurfaceView::Backend::Window) {
    QWidget* v = surface_->vtkWidget();
    const QImage view = surface_->snapshot();
    QPainter p(&img);
    p.drawImage(QRect(v->mapTo(this, QPoint(0, 0)), v->size()), view);
  }
  return img;
}

void MainWindow::refreshCameras() {
  camera_list_->clear();
  cameras_.clear();
  if (!factory_.list_cameras) {
    camera_status_->setText("camera discovery not built");
    return;
  }
  std::vector<CameraEntry> cams;
  std::string err;
  if (!factory_.list_cameras(&cams, &err)) {
    camera_status_->setText(QString::fromStdString("USB not accessible: " + err));
    return;
  }
  for (const auto& c : cams) {
    auto* item = new QListWidgetItem(QString::fromStdString(c.label + (c.openable ? "" : "  [needs the " + c.backend + " backend, not built]")));
    if (!c.openable) item->setFlags(item->flags() & ~Qt::ItemIsEnabled);
    item->setToolTip(c.openable ? "Double-click to connect" : QString::fromStdString("tofgate was built without the " + c.backend + " backend (see the README: camera backends)"));
    camera_list_->addItem(item);
  }
  cameras_ = cams;
  camera_status_->setText(cams.empty() ? "no known depth camera on USB" : QString("%1 camera(s) on USB").arg(cams.size()));
}

bool MainWindow::exportPlots(const QString& path, QSize size, QString* error) { return plots_->exportImage(path, size, error); }

bool MainWindow::export3d(const QString& path, QSize size, QString* error) {
  QImage img = surface_->snapshot(size.width(), size.height());
  if (img.isNull() || !img.save(path)) {
    if (error) *error = "cannot write " + path;
    return false;
  }
  return true;
}

void MainWindow::exportPlotsDialog() {
  const QString path = QFileDialog::getSaveFileName(this, "Export plots", "signals.png", "PNG (*.png);;SVG (*.svg);;PDF (*.pdf)");
  if (path.isEmpty()) return;
  bool ok = false;
  const int w = QInputDialog::getInt(this, "Export plots", "Width (px)", 1600, 200, 10000, 100, &ok);
  if (!ok) return;
  QString err;
  if (!exportPlots(path, QSize(w, w * 3 / 8 * std::max(1, plots_->curveCount())), &err)) QMessageBox::warning(this, "Export", err);
}

void MainWindow::export3dDialog() {
  const QString path = QFileDialog::getSaveFileName(this, "Export 3-D view", "surface.png", "PNG (*.png)");
  if (path.isEmpty()) return;
  QString err;
  if (!export3d(path, QSize(), &err)) QMessageBox::warning(this, "Export", err);
}

void MainWindow::exportCsvDialog() {
  const QString path = QFileDialog::getSaveFileName(this, "Export signals", "signals.csv", "CSV (*.csv)");
  if (path.isEmpty()) return;
  QString err;
  if (!plots_->exportCsv(path, &err)) QMessageBox::warning(this, "Export", err);
}

void MainWindow::startAnalysis(const QString& recording_dir, const QString& out_csv) {
  if (analysis_running_) return;
  if (analysis_thread_.joinable()) analysis_thread_.join();
  analysis_cancel_ = false;
  analysis_progress_ = 0;
  analysis_running_ = true;
  job_is_registration_ = false;
  progress_->setRange(0, 100);
  progress_->setValue(0);
  progress_->setFormat("analysing %p %");
  cancel_button_->setEnabled(true);
  const std::string dir = recording_dir.toStdString(), out = out_csv.toStdString();
  analysis_thread_ = std::thread([this, dir, out] {
    // A background job yields to the engine and the GUI (Linux: per-thread nice value).
    setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
    bool ok = false;
    QString msg;
    try {
      RecordingReader rec(dir);
      SignalPipeline pipe;
      std::string csv = "t,thorax_mm,abdomen_mm\n";
      for (size_t k = 0; k < rec.size() && !analysis_cancel_; ++k) {
        auto r = pipe.process(std::make_shared<const Frame>(rec.read(k)));
        const RoiSample* th = r->sample("thorax");
        const RoiSample* ab = r->sample("abdomen");
        // formatFixed, not snprintf / std::to_string: those follow the user's LC_NUMERIC here.
        csv += formatFixed(r->t_s, 6) + ",";
        if (th && th->m.valid) csv += formatFixed(th->m.height_mm, 6);
        csv += ",";
        if (ab && ab->m.valid) csv += formatFixed(ab->m.height_mm, 6);
        csv += "\n";
        analysis_progress_ = static_cast<int>(100 * (k + 1) / rec.size());
      }
      if (analysis_cancel_) {
        msg = "Analysis cancelled";
      } else {
        std::string err;
        ok = writeFileAtomic(out, csv, &err);
        msg = ok ? "Analysis written to " + QString::fromStdString(out)
                 : QString::fromStdString("Analysis not written: " + out + ": " + err);
      }
    } catch (const std::exception& e) {
      msg = QString("Analysis failed: ") + e.what();
    }
    analysis_running_ = false;
    emit analysisFinished(ok, msg);
  });
}

bool MainWindow::captureRegistrationFrame(bool target) { return captureFrom(engine_->latest(), target); }

bool MainWindow::captureRegistrationAt(double t_s, bool target) {
  // The kept frame nearest t_s (frames of the curves' window are kept every history_step_s_).
  ResultPtr best;
  for (const ResultPtr& r : history_)
    if (!best || std::fabs(r->t_s - t_s) < std::fabs(best->t_s - t_s)) best = r;
  if (!best || std::fabs(best->t_s - t_s) > std::max(0.25, history_step_s_)) {
    statusBar()->showMessage(QString("No frame kept near t = %1 s (the last %2 s are kept)")
                                 .arg(t_s, 0, 'f', 2).arg(plots_->windowSeconds(), 0, 'f', 0), 6000);
    return false;
  }
  return captureFrom(best, target);
}

bool MainWindow::captureFrom(const ResultPtr& r, bool target) {
  if (!r || !r->frame || !r->patient_mask || r->frameless) {
    statusBar()->showMessage(r && r->frameless ? "No fresh frame to capture (the camera is stalled)"
                                               : "No tracked patient to capture yet", 6000);
    return false;
  }
  Frame f = *r->frame;
  const auto& mask = *r->patient_mask;
  for (size_t i = 0; i < f.size(); ++i)
    if (i >= mask.size() || !mask[i]) f.points[i] = Point3f{};  // patient points only
  const int k = target ? 1 : 0;
  // Markers of that frame: the source's own (tracker / simulated, by id), then the operator's
  // (ids from 1001, in placing order, found on that frame's surface).
  reg_markers_[k].clear();
  if (source_.markers) reg_markers_[k] = source_.markers(r->frame_index);
  int id = 1001;
  for (auto& m : operatorMarkers3d(*r->frame)) reg_markers_[k].push_back(Marker{id++, m});
  reg_frames_[k] = std::move(f);
  reg_have_[k] = true;
  const QString info = QString("t = %1 s, %2 patient points, %3 markers")
                           .arg(r->t_s, 0, 'f', 2).arg(reg_frames_[k].validCount()).arg(reg_markers_[k].size());
  reg_panel_->setFrameInfo(target, info);
  updateRegistrationReadiness();
  statusBar()->showMessage(QString("Captured the %1 frame: %2").arg(target ? "target" : "source").arg(info), 8000);
  return true;
}

std::pair<std::vector<Marker>, std::vector<Marker>> MainWindow::sharedMarkers() const {
  // The markers both captured frames have (same id), in the same order.
  std::pair<std::vector<Marker>, std::vector<Marker>> out;
  for (auto& a : reg_markers_[0])
    for (auto& b : reg_markers_[1])
      if (a.id == b.id) {
        out.first.push_back(a);
        out.second.push_back(b);
      }
  return out;
}

QString MainWindow::registrationBlocker() const {
  if (analysis_running_) return "A background job is running";
  if (!reg_have_[0] || !reg_have_[1]) return "Capture or pick a source (exhale) and a target (inhale) frame first";
  const Correspondence c = reg_panel_->strategy();
  if (c != Correspondence::Euclidean) {
    // Marker strategies pair markers by id: at least 3 in both frames.
    const size_t shared = sharedMarkers().first.size();
    if (shared < 3)
      return QString("%1 needs >= 3 markers with the same ids in both frames (%2 shared); place markers or "
                     "choose euclidean").arg(toString(c)).arg(shared);
  }
  return QString();
}

void MainWindow::updateRegistrationReadiness() {
  const QString why = registrationBlocker();
  register_action_->setEnabled(why.isEmpty());
  register_action_->setToolTip(why.isEmpty() ? "Amberg NICP of the two frames on a worker thread" : why);
  reg_panel_->setCanStart(why.isEmpty(), why);
}

void MainWindow::startRegistration() {
  const QString why = registrationBlocker();
  if (!why.isEmpty()) {
    statusBar()->showMessage(why, 8000);
    return;
  }
  if (analysis_thread_.joinable()) analysis_thread_.join();
  analysis_cancel_ = false;
  analysis_progress_ = 0;
  analysis_running_ = true;
  job_is_registration_ = true;
  updateRegistrationReadiness();
  progress_->setRange(0, 100);
  progress_->setValue(0);
  progress_->setFormat("registering %p %");
  cancel_button_->setEnabled(true);
  NicpParams p;
  p.correspondence = reg_panel_->strategy();
  if (p.correspondence == Correspondence::Euclidean) p.beta = 0;  // no marker term without markers
  std::vector<Marker> ms, mt;
  if (p.correspondence != Correspondence::Euclidean) std::tie(ms, mt) = sharedMarkers();
  analysis_thread_ = std::thread([this, src = reg_frames_[0], tgt = reg_frames_[1], ms, mt, p] {
    setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
    bool ok = false;
    QString msg;
    try {
      auto res = std::make_unique<NicpResult>(registerNonRigid(
          src, tgt, ms, mt, p, nullptr,
          [this](const NicpProgress& pr) { analysis_progress_ = static_cast<int>(100 * pr.fraction); }, &analysis_cancel_));
      if (res->cancelled) {
        msg = "Registration cancelled";
      } else {
        ok = true;
        msg = QString("Registration (%1): distance to target mean %2 mm, p95 %3 mm, %4 iterations, %5 s")
                  .arg(toString(p.correspondence)).arg(res->metrics.distance_mean_mm, 0, 'f', 2)
                  .arg(res->metrics.distance_p95_mm, 0, 'f', 2).arg(res->iterations).arg(res->seconds, 0, 'f', 2);
        if (std::isfinite(res->metrics.marker_error_mm))
          msg += QString(", marker error %1 mm").arg(res->metrics.marker_error_mm, 0, 'f', 2);
        std::lock_guard<std::mutex> lk(queue_mu_);
        reg_pending_ = std::move(res);
      }
    } catch (const std::exception& e) {
      msg = QString("Registration failed: ") + e.what();
    }
    analysis_running_ = false;
    emit analysisFinished(ok, msg);
  });
}

void MainWindow::onRegistrationFinished(const QString& summary) {
  reg_panel_->setResult(reg_result_.get(), summary);
  if (!reg_result_) return;
  reg_dock_->show();
  if (reg_panel_->showDistanceMap()) showDistanceMap(true);  // a new result replaces the shown one
  else reg_panel_->setShowDistanceMap(true);                  // shows it (toggled signal)
}

void MainWindow::showDistanceMap(bool on) {
  show_map_ = on && reg_result_ != nullptr;
  if (show_map_) {
    surface_->showDistanceMap(reg_result_->registered, reg_result_->metrics.distance_map_mm);
    statusBar()->showMessage("3-D view: the registration's distance map (live view paused; untick it to resume)", 8000);
  } else {
    shown_index_ = -1;  // the next display pass redraws the live surface
  }
}

void MainWindow::cancelAnalysis() {
  analysis_cancel_ = true;
  if (analysis_thread_.joinable()) analysis_thread_.join();
  analysis_running_ = false;
}

void MainWindow::saveSettings() {
  settings_.setValue("window/geometry", saveGeometry());
  settings_.setValue("window/state", saveState());
}

void MainWindow::closeEvent(QCloseEvent* e) {
  saveSettings();
  disconnectSource();
  e->accept();
}

}  // namespace tofgate::ui
