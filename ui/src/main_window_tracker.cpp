// The stereo tracker in the workstation (issue 14 §8): the tracker dock, connecting and
// disconnecting a tracker beside the depth source, the calibration in use.
#include <QDockWidget>
#include <QMenuBar>
#include <QStatusBar>

#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/tracker_panel.h"

namespace tofgate::ui {

void MainWindow::buildTrackerPanel() {
  tracker_panel_ = new TrackerPanel(this);
  tracker_dock_ = new QDockWidget("Tracker", this);
  tracker_dock_->setObjectName("trackerDock");
  tracker_dock_->setWidget(tracker_panel_);
  addDockWidget(Qt::RightDockWidgetArea, tracker_dock_);
  tracker_dock_->hide();  // opened from the Tracker menu
  TrackerChoice c;
  c.kind = settings_.value("tracker/kind", "sim").toString().toStdString();
  c.path = settings_.value("tracker/path").toString().toStdString();
  c.host = settings_.value("tracker/host", "127.0.0.1").toString().toStdString();
  c.port = settings_.value("tracker/port", 18944).toInt();
  tracker_panel_->setChoice(c);
  connect(tracker_panel_, &TrackerPanel::connectRequested, this, [this](const TrackerChoice& c) { connectTracker(c); });
  connect(tracker_panel_, &TrackerPanel::disconnectRequested, this, [this] { disconnectTracker(); });
  connect(tracker_panel_, &TrackerPanel::calibrationRequested, this,
          [this](const QString& path) { loadTrackerCalibration(path); });
  auto* menu = menuBar()->addMenu("&Tracker");
  menu->addAction(tracker_dock_->toggleViewAction());
}

bool MainWindow::connectTracker(const TrackerChoice& choice) {
  disconnectTracker();
  TrackerChoice c = choice;
  if (const ResultPtr r = engine_->latest()) c.start_camera_s = r->t_s;
  std::string err;
  TrackerHandle h = factory_.tracker ? factory_.tracker(c, simSettingsFromPanel(), &err) : TrackerHandle{};
  if (!h.source) {
    tracker_panel_->setSource("cannot connect: " + QString::fromStdString(err.empty() ? "no tracker backend" : err), false);
    return false;
  }
  settings_.setValue("tracker/kind", QString::fromStdString(c.kind));
  settings_.setValue("tracker/path", QString::fromStdString(c.path));
  settings_.setValue("tracker/host", QString::fromStdString(c.host));
  settings_.setValue("tracker/port", c.port);
  if (h.calibration) engine_->setTrackerCalibration(h.calibration);
  tracker_ = std::move(h.source);
  if (!engine_->attachTracker(tracker_.get())) {
    tracker_panel_->setSource(QString::fromStdString(h.what) + ": " +
                                  QString::fromStdString(tracker_->status().message),
                              false);
    tracker_.reset();
    return false;
  }
  tracker_panel_->setSource(QString::fromStdString(h.what), true);
  updateTrackerCalibrationText();
  statusBar()->showMessage("Tracker connected: " + QString::fromStdString(h.what), 5000);
  return true;
}

void MainWindow::disconnectTracker() {
  if (!tracker_) return;
  engine_->detachTracker();
  tracker_.reset();
  tracker_panel_->setSource("", false);
}

bool MainWindow::loadTrackerCalibration(const QString& path) {
  try {
    engine_->setTrackerCalibration(readTrackerCalibration(path.toStdString()));
  } catch (const std::exception& e) {
    tracker_panel_->setCalibrationText("not loaded: " + QString::fromStdString(e.what()));
    return false;
  }
  updateTrackerCalibrationText();
  return true;
}

void MainWindow::updateTrackerCalibrationText() {
  const auto c = engine_->trackerCalibration();
  if (!c) {
    tracker_panel_->setCalibrationText("not calibrated");
    return;
  }
  tracker_panel_->setCalibrationText(
      c->fre_mm >= 0 ? QString("FRE %1 mm, TRE %2 mm, lag %3 s, %4 markers")
                           .arg(c->fre_mm, 0, 'f', 2)
                           .arg(c->tre_mm, 0, 'f', 2)
                           .arg(c->lag_s, 0, 'f', 4)
                           .arg(c->markers_used)
                     : QString("the simulator's true calibration (lag %1 s)").arg(c->lag_s, 0, 'f', 4));
}

}  // namespace tofgate::ui
