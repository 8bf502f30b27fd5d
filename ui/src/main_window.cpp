#include "tofgate/ui/main_window.h"
#include "tofgate/ui/gating_panel.h"
#include "tofgate/ui/source_panel.h"
#include "tofgate/ui/status_panel.h"

#include <Eigen/Core>
#include <QApplication>
#include <QCloseEvent>
#include <QDateTime>
#include <QFileDialog>
#include <QFileInfo>
#include <QGuiApplication>
#include <QInputDialog>
#include <QLabel>
#include <QListWidget>
#include <QMessageBox>
#include <QPainter>
#include <QPointer>
#include <QProgressBar>
#include <QPushButton>
#include <QScreen>
#include <QSlider>
#include <QStatusBar>

#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"
#include "tofgate/recording.h"
#include "tofgate/ui/amplitude_view.h"
#include "tofgate/ui/beam_indicator.h"
#include "tofgate/ui/cpu_time.h"
#include "tofgate/ui/export_image.h"
#include "tofgate/ui/registration_panel.h"
#include "tofgate/ui/signal_plots.h"
#include "tofgate/ui/status_text.h"
#include "tofgate/ui/surface_view.h"
#include "tofgate/ui/wheel_guard.h"

namespace tofgate::ui {

namespace {
constexpr double kPollTickS = 0.008;  ///< the GUI's pull timer
}  // namespace

MainWindow::MainWindow(SourceFactory factory, QWidget* parent)
    : QMainWindow(parent),
      factory_(std::move(factory)),
      engine_(std::make_unique<Engine>()),
      sources_(std::make_unique<SourceSession>(*engine_, factory_)),
      settings_() {  // organisation and application names from QApplication
  setObjectName("mainWindow");
  setWindowTitle(QString::fromStdString(workstationTitle(nullptr)));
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
  stats_t0_wall_ = steadyNowS();
  stats_t0_cpu_ = threadCpuS();
  stats_t0_gl_cpu_ = rasteriserCpuS();
  refreshCameras();
  if (factory_.watch_cameras) {
    std::string err;
    // The watcher's thread posts to the GUI thread; the window outlives the factory's watcher.
    QPointer<MainWindow> self(this);
    if (!factory_.watch_cameras(
            [self] {
              QMetaObject::invokeMethod(
                  qApp,
                  [self] {
                    if (self) self->refreshCameras();
                  },
                  Qt::QueuedConnection);
            },
            &err))
      source_panel_->setCameraStatus(source_panel_->cameraStatus() +
                                     QString::fromStdString(" (no hot-plug: " + err + ")"));
  }
  restoreGeometry(settings_.windowGeometry());
  restoreState(settings_.windowState());
  // Never larger than the screen (a first start at 1280x800 opened 1500x950; a geometry saved
  // on a larger screen the same).
  QSize want = settings_.hasWindowGeometry() ? size() : QSize(1500, 950);
  if (const QScreen* sc = screen() ? screen() : QGuiApplication::primaryScreen())
    want = want.boundedTo(sc->availableGeometry().size());
  resize(want);
  connect(this, &MainWindow::analysisFinished, this, &MainWindow::onJobFinished);
}

MainWindow::~MainWindow() {
  jobs_.cancel();
  jobs_.wait();  // before the members its work uses go
  disconnectTracker();
  disconnectSource();
}

void MainWindow::onRoisEdited(const std::vector<Roi>& rois) {
  engine_->setRois(rois);
  // The gating ROI list follows the ROI set (settings of vanished ROIs are kept).
  std::vector<std::string> names;
  for (auto& r : rois) names.push_back(r.name);
  if (gating_.setRoiNames(std::move(names))) gating_panel_->channelsChanged();
  settings_.setRois(rois);
  statusBar()->showMessage(rois.empty() ? "Automatic ROIs (thorax / abdomen halves)"
                                        : QString("%1 ROIs, applied from the next frame").arg(rois.size()),
                           4000);
}

QString MainWindow::sourceStateText() const { return status_panel_->bannerText(); }

void MainWindow::poll() {
  // Data: every queued result goes into the curves (cheap).
  std::deque<ResultPtr> batch;
  {
    std::lock_guard<std::mutex> lk(queue_mu_);
    batch.swap(queue_);
  }
  for (auto& r : batch) {
    // Playback paused: the curves stand still (the engine's frameless "stalled" results would
    // scroll them empty). A live source that stops shows the time passing: its frameless
    // results (stamped by the engine with the last frame's time) are drawn at that time plus
    // the wall time since the last frame came. A recording that stalls or ends stands still.
    if (!r->frameless) plots_->addResult(*r);
    else if (!source_panel_->playbackPaused()) {
      const bool live = sources_->hasSource() && sources_->source().kind != "recording";
      plots_->addResult(
          *r, live && std::isfinite(last_frame_t_s_) ? last_frame_t_s_ + (steadyNowS() - last_result_wall_) : NAN);
    }
    keepForPicking(r);
    if (!r->frameless && r->frame) setup_.keep(r->frame, r->t_s);  // the setup's end-exhale window
    // The lost-source counter runs from the last *new frame*: while the camera is gone the
    // engine still publishes (held) decisions on the last frame, which must not reset it.
    if (r->frame_index != last_frame_index_seen_) {
      last_frame_index_seen_ = r->frame_index;
      last_result_wall_ = steadyNowS();
      if (!r->frameless) last_frame_t_s_ = r->t_s;
    }
  }
  updateSetupReadiness();  // frames kept for the setup: the button follows (text set only on a change)
  if (!batch.empty()) {
    showDeviation(batch.back());
    updateCoaching(batch.back());
  }

  // Display: one pass per new frame - 3-D view, amplitude image, curves and status together,
  // so a frame is shown everywhere at once and within one tick of its arrival. A governor
  // keeps the event loop responsive on any hardware: passes are at least display_interval_s_
  // apart; the interval never falls below 1/60 s nor below twice the pass's own cost (the
  // display takes at most half of the GUI thread), and grows by 25 % whenever this timer fires
  // late (the loop is busy: a job, a resize, a dialog), shrinking by 3 % per on-time tick.
  // Without a new frame (paused, lost, finished) the curves and status still refresh at 5 Hz.
  const double now = steadyNowS();
  const double lag = last_poll_end_wall_ > 0 ? now - last_poll_end_wall_ - kPollTickS : 0.0;
  const double floor_s = std::max(1.0 / 60.0, 2.0 * display_cost_s_);
  if (lag > 0.015) display_interval_s_ = std::min(0.25, display_interval_s_ * 1.25);
  else if (lag < 0.004) display_interval_s_ *= 0.97;
  display_interval_s_ = std::max(display_interval_s_, floor_s);
  const ResultPtr r = engine_->latest();
  const bool fresh = r && engine_->running() && r->frame_index != shown_index_;
  const double since = now - last_display_wall_;
  if (since < display_interval_s_ || (!fresh && since < 0.2)) {
    last_poll_end_wall_ = steadyNowS();
    return;
  }
  last_display_wall_ = now;
  if (fresh) {
    shown_index_ = r->frame_index;
    if (!show_map_) {  // the live surface (paused while a distance map is shown)
      std::vector<Eigen::Vector3d> markers;
      if (sources_->source().markers)
        for (auto& m : sources_->source().markers(r->frame_index)) markers.push_back(m.p);
      for (auto& m : operatorMarkerPoints(*r->frame, operator_markers_px_)) markers.push_back(m);
      // The tracker's markers through the calibration: those seen now, and the others greyed
      // at their last known position with the reason (out of view, missing, tracker stale).
      std::vector<Eigen::Vector3d> greyed;
      std::vector<std::string> why;
      const auto cal = r->has_tracker ? engine_->trackerCalibration() : std::nullopt;
      if (cal) {
        for (const MarkerValue& v : r->markers) {
          if (v.valid) {
            const Eigen::Vector3d p = cal->camera_from_tracker * (1e-3 * v.p_tracker_mm);
            markers.push_back(p);
            tracker_last_seen_m_[v.tool] = p;
          } else if (auto it = tracker_last_seen_m_.find(v.tool); it != tracker_last_seen_m_.end()) {
            greyed.push_back(it->second);
            why.push_back(v.reason.rfind(v.tool, 0) == 0 ? v.reason : v.tool + ": " + v.reason);
          }
        }
      } else {
        tracker_last_seen_m_.clear();
      }
      surface_->setMarkers(markers);
      surface_->setGreyedMarkers(greyed, why);
      if (!stereo_corners_.empty()) {
        const auto d = stereo_corners_.distancesMm(*r->frame);
        const auto s = stereo::StereoCornerOverlay::summarise(d);
        // The bar's title carries the median, rounded to 0.5 mm so that it is not re-rendered
        // on every frame.
        surface_->setOverlayPoints(
            stereo_corners_.cameraPoints(), d,
            std::isfinite(s.median_mm)
                ? QString::asprintf("stereo - ToF mm\nmedian %+.1f", std::round(2 * s.median_mm) / 2).toStdString()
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
  if (fresh) {
    tracker_panel_->addResult(*r);
    if (gating_.noteChannels(*r)) gating_panel_->channelsChanged();
  }
  captureProbe(fresh ? r.get() : nullptr);
  std::uint64_t newest = 0;
  for (const TrackerResultPtr& tr : engine_->trackerResultsSince(tracker_results_seen_, &newest))
    tracker_panel_->addTrackerResult(*tr);
  tracker_results_seen_ = newest;
  tracker_panel_->refresh();
  updateStatus(engine_->status(), r);
  if (const SourceHandle& src = sources_->source(); src.position_fraction)
    source_panel_->setPosition(src.position_fraction(), src.position_s ? src.position_s() : NAN);
  const int job_percent = static_cast<int>(100 * jobs_.progress());
  if (jobs_.running()) status_panel_->jobProgress(job_percent);
  last_poll_end_wall_ = steadyNowS();
  display_cost_s_ = 0.8 * display_cost_s_ + 0.2 * (last_poll_end_wall_ - now);
  ++display_passes_;
}

MainWindow::DisplayStats MainWindow::displayStats() const {
  DisplayStats d;
  d.seconds = steadyNowS() - stats_t0_wall_;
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
  stats_t0_wall_ = steadyNowS();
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
  cameras_.clear();
  source_panel_->setCameras(cameras_);
  if (!factory_.list_cameras) {
    source_panel_->setCameraStatus("camera discovery not built");
    return;
  }
  std::vector<CameraEntry> cams;
  std::string err;
  if (!factory_.list_cameras(&cams, &err)) {
    source_panel_->setCameraStatus(QString::fromStdString("USB not accessible: " + err));
    return;
  }
  cameras_ = cams;
  source_panel_->setCameras(cameras_);
  source_panel_->setCameraStatus(cams.empty() ? "no known depth camera on USB"
                                              : QString("%1 camera(s) on USB").arg(cams.size()));
}

bool MainWindow::exportPlots(const QString& path, QSize size, QString* error) {
  return plots_->exportImage(path, size, error);
}

bool MainWindow::export3d(const QString& path, QSize size, QString* error) {
  const QImage view = surface_->snapshot(size.width(), size.height());
  if (view.isNull()) {
    if (error) *error = "cannot write " + path + ": the 3-D view gave no image";
    return false;
  }
  // What the image shows, above it (issue 30 §7: the PNG had no date, session or legend).
  QImage img(view.width(), view.height() + 44, QImage::Format_RGB32);
  img.fill(Qt::white);
  {
    QPainter p(&img);
    p.drawImage(0, 44, view);
    QFont f = font();
    f.setPixelSize(14);
    f.setBold(true);
    p.setFont(f);
    p.setPen(Qt::black);
    const QRect line1(8, 2, img.width() - 16, 20), line2(8, 22, img.width() - 16, 20);
    const QString source =
        sources_->hasSource() ? QString::fromStdString(sources_->source().source->name()) : "no source";
    p.drawText(line1, Qt::AlignLeft | Qt::AlignVCenter,
               p.fontMetrics().elidedText("tofgate 3-D view - " + source, Qt::ElideMiddle, line1.width()));
    f.setBold(false);
    p.setFont(f);
    p.drawText(line2, Qt::AlignLeft | Qt::AlignVCenter,
               p.fontMetrics().elidedText(QDateTime::currentDateTime().toString("yyyy-MM-dd HH:mm:ss") +
                                              "   colour: " + surface_->colourLegend() +
                                              "   camera frame (x right, y down, z away from the camera)",
                                          Qt::ElideRight, line2.width()));
  }
  return saveImagePrivate(img, path, error);
}

QString MainWindow::exportPath(const QString& title, const QString& file_name, const QString& filter) {
  return QFileDialog::getSaveFileName(this, title, settings_.exportDir() + "/" + file_name, filter);
}

void MainWindow::exported(bool ok, const QString& path, const QString& err) {
  if (!ok) {
    QMessageBox::warning(this, "Export", err);
    return;
  }
  settings_.setExportDir(QFileInfo(path).absolutePath());  // the next export starts there
  statusBar()->showMessage("Exported " + path + " (owner-only, 0600)", 15000);
}

void MainWindow::exportPlotsDialog() {
  const QString path = exportPath("Export plots", "signals.png", "PNG (*.png);;SVG (*.svg);;PDF (*.pdf)");
  if (path.isEmpty()) return;
  bool ok = false;
  const int w = QInputDialog::getInt(this, "Export plots", "Width (px)", 1600, 200, 10000, 100, &ok);
  if (!ok) return;
  QString err;
  exported(exportPlots(path, QSize(w, w * 3 / 8 * std::max(1, plots_->curveCount())), &err), path, err);
}

void MainWindow::export3dDialog() {
  const QString path = exportPath("Export 3-D view", "surface.png", "PNG (*.png)");
  if (path.isEmpty()) return;
  QString err;
  exported(export3d(path, QSize(), &err), path, err);
}

void MainWindow::exportCsvDialog() {
  const QString path = exportPath("Export signals", "signals.csv", "CSV (*.csv)");
  if (path.isEmpty()) return;
  QString err;
  exported(plots_->exportCsv(path, &err), path, err);
}

void MainWindow::saveSettings() { settings_.setWindow(saveGeometry(), saveState()); }

void MainWindow::closeEvent(QCloseEvent* e) {
  // The operator's quit (the window's close button, File > Quit) while gating or recording asks
  // first; a programmatic close (--quit-after, tests) does not.
  if (e->spontaneous() || operator_close_) {
    const bool live = sources_->hasSource() && sources_->source().kind != "recording";
    const ResultPtr r = engine_->latest();
    const std::string q = quitQuestion(engine_->status(), engine_->running() ? r.get() : nullptr, live);
    if (!q.empty() && !(confirm_ && confirm_(QString::fromStdString(q)))) {
      e->ignore();
      statusBar()->showMessage("Not quit: gating and recording go on", 5000);
      return;
    }
  }
  saveSettings();
  disconnectSource();
  e->accept();
}

}  // namespace tofgate::ui
