// The stereo tracker in the workstation (issue 14 §8): the tracker dock, connecting and
// disconnecting a tracker beside the depth source, the calibration in use.
#include <QDateTime>
#include <QDir>
#include <QDockWidget>
#include <QFileInfo>
#include <QFormLayout>
#include <QMenuBar>
#include <QProgressBar>
#include <QPushButton>
#include <QStatusBar>

#include <cmath>

#include "tofgate/engine/calibrate_recording.h"
#include "tofgate/json.h"
#include "tofgate/session/workstation_status.h"
#include "tofgate/signal/roi.h"
#include "tofgate/tracker/calibrate.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/source_panel.h"
#include "tofgate/ui/tracker_panel.h"

namespace tofgate::ui {

void MainWindow::buildTrackerPanel() {
  tracker_panel_ = new TrackerPanel(this);
  tracker_dock_ = new QDockWidget("Tracker", this);
  tracker_dock_->setObjectName("trackerDock");
  tracker_dock_->setWidget(tracker_panel_);
  tracker_dock_->setMaximumWidth(520);
  addDockWidget(Qt::RightDockWidgetArea, tracker_dock_);
  tracker_dock_->hide();  // opened from the Tracker menu
  // The tracker is chosen and connected in its dock; the Source panel shows its state in one
  // line beside the depth source, with a button that opens the dock.
  source_panel_->form()->addRow("Tracker", tracker_panel_->summaryBox());
  connect(tracker_panel_, &TrackerPanel::dockRequested, this, [this] {
    tracker_dock_->show();
    tracker_dock_->raise();
  });
  tracker_panel_->setChoice(settings_.tracker());
  connect(tracker_panel_, &TrackerPanel::connectRequested, this, [this](const TrackerChoice& c) { connectTracker(c); });
  connect(tracker_panel_, &TrackerPanel::disconnectRequested, this, [this] { disconnectTracker(); });
  connect(tracker_panel_, &TrackerPanel::calibrationRequested, this,
          [this](const QString& path) { loadTrackerCalibration(path); });
  connect(tracker_panel_, &TrackerPanel::captureRequested, this, [this](int s) { startCalibrationCapture(s); });
  connect(tracker_panel_, &TrackerPanel::useCaptureRequested, this, [this] { useCapturedCalibration(); });
  connect(tracker_panel_, &TrackerPanel::saveCaptureRequested, this,
          [this](const QString& path) { saveCapturedCalibration(path); });
  auto* menu = menuBar()->addMenu("&Tracker");
  menu->addAction(tracker_dock_->toggleViewAction());
  updateTrackerCalibrationText();  // a calibration kept from the last session says so
}

std::optional<TrackerCalibration> MainWindow::keptTrackerCalibration(const TrackerChoice& c) const {
  if (settings_.trackerCalibrationUtc() <= 0 || settings_.trackerCalibrationFor() != WorkstationSettings::trackerKey(c))
    return std::nullopt;
  try {
    return readTrackerCalibration(settings_.trackerCalibrationFile().toStdString());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tofgate: the kept tracker calibration is not used: %s\n", e.what());
    return std::nullopt;
  }
}

void MainWindow::keepTrackerCalibration(const TrackerCalibration& c, std::int64_t made_utc) {
  calib_in_use_utc_ = made_utc;
  try {
    writeTrackerCalibration(settings_.trackerCalibrationFile().toStdString(), c);
    settings_.setTrackerCalibrationKept(made_utc, WorkstationSettings::trackerKey(tracker_panel_->choice()));
  } catch (const std::exception& e) {
    statusBar()->showMessage(QString("The calibration is in use but not kept for the next session: ") + e.what(),
                             10000);
  }
}

bool MainWindow::connectTracker(const TrackerChoice& choice) {
  disconnectTracker();
  std::string err, what;
  const bool ok = sources_->connectTracker(choice, source_panel_->simSettings(), &err, &what);
  if (!what.empty()) settings_.setTracker(choice);
  if (!ok) {
    tracker_panel_->setSource(
        what.empty() ? "cannot connect: " + QString::fromStdString(err) : QString::fromStdString(what + ": " + err),
        false);
    return false;
  }
  tracker_panel_->setSource(QString::fromStdString(what), true);
  // The calibration kept from the last session for this tracker goes back in use (issue 30 §8:
  // after a restart the dock said "not calibrated" although a captured one had been in use).
  const auto kept = keptTrackerCalibration(choice);
  if (kept) engine_->setTrackerCalibration(kept);
  calib_in_use_utc_ = kept ? settings_.trackerCalibrationUtc() : 0;
  updateTrackerCalibrationText();
  statusBar()->showMessage("Tracker connected: " + QString::fromStdString(what) +
                               (kept ? " - the calibration kept from the last session is in use" : ""),
                           kept ? 8000 : 5000);
  return true;
}

void MainWindow::disconnectTracker() {
  if (!sources_->tracker()) return;
  sources_->disconnectTracker();
  tracker_last_seen_m_.clear();
  tracker_panel_->setSource("", false);
}

bool MainWindow::loadTrackerCalibration(const QString& path) {
  TrackerCalibration c;
  try {
    c = readTrackerCalibration(path.toStdString());
  } catch (const std::exception& e) {
    tracker_panel_->setCalibrationText("not loaded: " + QString::fromStdString(e.what()));
    return false;
  }
  engine_->setTrackerCalibration(c);
  // Made when its file was written; kept for the next session.
  keepTrackerCalibration(c, QFileInfo(path).lastModified().toSecsSinceEpoch());
  updateTrackerCalibrationText();
  return true;
}

void MainWindow::updateTrackerCalibrationText() {
  const auto c = engine_->trackerCalibration();
  const std::int64_t now = QDateTime::currentSecsSinceEpoch();
  auto local = [](std::int64_t t) {
    return QDateTime::fromSecsSinceEpoch(t).toString("yyyy-MM-dd HH:mm").toStdString();
  };
  if (!c && settings_.trackerCalibrationUtc() > 0) {
    const std::int64_t t = settings_.trackerCalibrationUtc();
    tracker_panel_->setCalibrationText(QString::fromStdString(
        "not calibrated - a calibration of " + local(t) + " (" + ageText(static_cast<double>(now - t)) +
        " ago) is kept for " + settings_.trackerCalibrationFor().toStdString() + ": in use when it connects"));
    return;
  }
  const bool dated = c && calib_in_use_utc_ > 0;
  tracker_panel_->setCalibrationText(
      QString::fromStdString(trackerCalibrationText(c ? &*c : nullptr, dated ? local(calib_in_use_utc_) : std::string(),
                                                    dated ? static_cast<double>(now - calib_in_use_utc_) : 0.0)));
}

bool MainWindow::startCalibrationCapture(int seconds) {
  QString why;
  if (!engine_->running()) why = "start a ToF source first";
  else if (!sources_->tracker()) why = "connect a tracker first";
  else if (calibrationCaptureRunning()) why = "a capture is already running";
  else if (jobs_.running()) why = "a background job is running";
  else if (engine_->status().recording) why = "stop the recording first (the capture records its own)";
  if (!why.isEmpty()) {
    tracker_panel_->setCaptureText("Not started: " + why);
    return false;
  }
  const QString base = settings_.recordingsDir();
  QDir().mkpath(base);
  const QString dir = base + "/calibration-" + QDateTime::currentDateTime().toString("yyyyMMdd-HHmmss");
  if (!startRecording(dir)) {
    tracker_panel_->setCaptureText("Not started: cannot record into " + dir);
    return false;
  }
  calib_dir_ = dir;
  calib_until_wall_ = steadyNowS() + seconds;
  calib_probe_wall_ = 0;
  calib_found_.reset();
  tracker_panel_->setCapturing(true);
  tracker_panel_->setCaptureText(QString("Capturing %1 s of breathing into %2").arg(seconds).arg(dir));
  std::fprintf(stderr, "tofgate: calibration capture %d s into %s\n", seconds, dir.toStdString().c_str());
  return true;
}

void MainWindow::captureProbe(const EngineResult* r) {
  // While capturing: what the calibration will have to pair, twice a second - the marker sheets
  // found in this frame's amplitude image and the tracker markers seen now.
  if (calib_dir_.isEmpty()) return;
  const double now = steadyNowS();
  if (!engine_->status().recording) {  // the recording stopped under the capture (disk, operator)
    calib_dir_.clear();
    tracker_panel_->setCapturing(false);
    tracker_panel_->setCaptureText("Capture stopped: the recording ended before its time" +
                                   (engine_->status().recording_error.empty()
                                        ? QString()
                                        : ": " + QString::fromStdString(engine_->status().recording_error)));
    return;
  }
  if (now >= calib_until_wall_) {
    stopRecording();
    const EngineStatus st = engine_->status();
    const std::string dir = calib_dir_.toStdString();
    const double t0 = st.recording_start_camera_s;
    calib_dir_.clear();
    if (!std::isfinite(t0) || st.recorded_tracker_samples < 10) {
      tracker_panel_->setCapturing(false);
      tracker_panel_->setCaptureText(QString("Capture failed: %1 frames, %2 tracker samples recorded")
                                         .arg(st.recorded_frames)
                                         .arg(st.recorded_tracker_samples));
      return;
    }
    CalibrateOptions opt;
    opt.rois = settings_.rois();
    tracker_panel_->setCaptureText(QString("Calibrating %1 frames, %2 tracker samples...")
                                       .arg(st.recorded_frames)
                                       .arg(st.recorded_tracker_samples));
    const bool started =
        startJob(Job::Calibration, "calibrating %p %", "Calibration", [this, dir, opt, t0](QString* msg) {
          auto res = std::make_unique<CalibrateResult>(
              calibrateRecording(dir, opt, jobs_.cancelFlag(), [this](double f) { jobs_.setProgress(f); }));
          // The recording's copy in its own time base (its frames start at 0), for `signals DIR
          // --calibration`; the live one is shifted back by the first frame's camera time.
          writeTrackerCalibration(dir + "/calibration_captured.json", res->calibration);
          res->calibration.lag_s += t0;
          *msg =
              QString("Calibrated: FRE %1 mm, TRE %2 mm, lag %3 s %4 %5 ms (r %6), %7 markers, %8 pairs in %9 frames")
                  .arg(res->spatial.fre_mm, 0, 'f', 2)
                  .arg(res->spatial.tre_mm, 0, 'f', 2)
                  .arg(res->calibration.lag_s, 0, 'f', 4)
                  .arg(QChar(0x00b1))
                  .arg(1e3 * res->lag.sigma_s, 0, 'f', 1)
                  .arg(res->lag.r, 0, 'f', 3)
                  .arg(res->spatial.markers_used)
                  .arg(res->spatial.pairs)
                  .arg(res->frames_used);
          if (!(res->lag.sigma_s <= 0.0025))
            *msg += " - the lag is uncertain (shallow breathing?): capture longer for +-2.5 ms";
          if (res->spatial.tre_mm > 1.0)
            *msg += " - TRE above 1 mm: check the marker sheets (overlapping, soiled, off the skin)";
          if (!res->lag_refined_by_roi) *msg += " (lag not refined: " + QString::fromStdString(res->lag_note) + ")";
          std::lock_guard<std::mutex> lk(queue_mu_);
          calib_pending_ = std::move(res);
          return true;
        });
    if (!started) {  // the operator started another job during the capture
      tracker_panel_->setCapturing(false);
      tracker_panel_->setCaptureText("Captured to " + QString::fromStdString(dir) +
                                     ", not calibrated: another background job is running (tofgate-cli calibrate DIR)");
    }
    return;
  }
  if (!r || now - calib_probe_wall_ < 0.5) return;
  calib_probe_wall_ = now;
  const size_t sheets = r->frame ? detectMarkerSheets(*r->frame).size() : 0;
  int seen = 0;
  for (const MarkerValue& v : r->markers) seen += v.valid;
  tracker_panel_->setCaptureText(
      QString("Capturing: %1 s left; %2 marker sheets in the ToF image, %3 tracker markers seen; "
              "%4 frames, %5 tracker samples recorded")
          .arg(std::max(0.0, calib_until_wall_ - now), 0, 'f', 0)
          .arg(sheets)
          .arg(seen)
          .arg(engine_->status().recorded_frames)
          .arg(engine_->status().recorded_tracker_samples));
}

void MainWindow::onCalibrationFinished(bool ok, const QString& msg) {
  tracker_panel_->setCapturing(false);
  std::unique_ptr<CalibrateResult> res;
  {
    std::lock_guard<std::mutex> lk(queue_mu_);
    res = std::move(calib_pending_);
  }
  if (ok && res) calib_found_ = res->calibration;
  tracker_panel_->setCaptureResult(calib_found_.has_value());
  tracker_panel_->setCaptureText(msg + (calib_found_ ? QString(" - not in use yet: Use or Save") : QString()));
  std::fprintf(stderr, "tofgate: %s\n", msg.toStdString().c_str());
}

bool MainWindow::useCapturedCalibration() {
  if (!calib_found_) return false;
  engine_->setTrackerCalibration(calib_found_);
  keepTrackerCalibration(*calib_found_, QDateTime::currentSecsSinceEpoch());  // for the next session too
  updateTrackerCalibrationText();
  tracker_panel_->setCaptureText(tracker_panel_->captureText().replace(" - not in use yet: Use or Save", " - in use"));
  statusBar()->showMessage("The captured calibration is in use", 5000);
  return true;
}

bool MainWindow::saveCapturedCalibration(const QString& path) {
  if (!calib_found_) return false;
  try {
    writeTrackerCalibration(path.toStdString(), *calib_found_);
  } catch (const std::exception& e) {
    tracker_panel_->setCaptureText(QString("Not saved: ") + e.what());
    return false;
  }
  statusBar()->showMessage("Calibration saved to " + path, 5000);
  return true;
}

}  // namespace tofgate::ui
