// MainWindow: the source lifecycle - connecting the simulated patient, a recording or a camera,
// the last session's source, disconnecting; the simulator's pending settings; the seek readout;
// recording what the engine processes.
#include <QAction>
#include <QComboBox>
#include <QDateTime>
#include <QDir>
#include <QDoubleSpinBox>
#include <QFileInfo>
#include <QLabel>
#include <QListWidget>
#include <QMenu>
#include <QMenuBar>
#include <QMessageBox>
#include <QPushButton>
#include <QSlider>
#include <QStatusBar>
#include <cmath>

#include "tofgate/numbers.h"
#include "tofgate/ui/beam_indicator.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/signal_plots.h"
#include "tofgate/ui/source_panel.h"
#include "tofgate/ui/surface_view.h"

namespace tofgate::ui {

bool MainWindow::startSource(SourceHandle h, const QString& connected, std::optional<SimSettings> sim) {
  plots_->clear();
  clearRegistrationPicks();  // frames picked from another source are not this one's
  const QString name = h.source ? QString::fromStdString(h.source->name()) : QString();
  plots_->setSessionLabel(name);
  // The saved ROI set applies to every source (ROIs persist between runs).
  const std::vector<Roi> rois = settings_.rois();
  if (!rois.empty()) engine_->setRois(rois);
  std::string err;
  const bool ok = sources_->start(std::move(h), &err, std::move(sim));
  source_panel_->setSimulatorRunning(sources_->simulatorRunning());
  if (!ok) {
    last_start_error_ = QString::fromStdString(err);
    statusBar()->showMessage("Cannot start " + name + ": " + last_start_error_);
    return false;
  }
  const SourceHandle& s = sources_->source();
  playback_.reset();
  if (s.kind == "recording") {
    PlaybackInfo p;
    p.name = QFileInfo(QString::fromStdString(s.recording_dir)).fileName().toStdString();
    if (s.recorded_unix_s > 0)
      p.recorded = QDateTime::fromSecsSinceEpoch(s.recorded_unix_s).toString("yyyy-MM-dd HH:mm").toStdString();
    playback_ = p;
  }
  setWindowTitle(QString::fromStdString(workstationTitle(playback_ ? &*playback_ : nullptr)));
  unplug_action_->setEnabled(static_cast<bool>(s.set_unplugged));
  source_panel_->setPlayback(static_cast<bool>(s.seek_fraction), static_cast<bool>(s.set_paused),
                             static_cast<bool>(s.position_s), s.duration_s);
  last_result_wall_ = steadyNowS();
  last_frame_index_seen_ = -1;
  last_frame_t_s_ = NAN;
  statusBar()->showMessage(connected, 5000);
  return true;
}

bool MainWindow::connectSimulated(const SimSettings& s) {
  disconnectSource();
  std::string err;
  SourceHandle h = sources_->openSimulated(s, &err);
  if (!h.source) {
    QMessageBox::warning(this, "Simulated patient", QString::fromStdString(err));
    return false;
  }
  settings_.setSimulator(s);
  return startSource(std::move(h), "Simulated patient connected", s);
}

bool MainWindow::connectRecording(const QString& dir) {
  disconnectSource();
  std::string err;
  SourceHandle h = sources_->openRecording(dir.toStdString(), &err);
  if (!h.source) {
    QMessageBox::warning(this, "Open recording", QString::fromStdString(err));
    return false;
  }
  settings_.setRecordingSource(dir);
  const bool ok = startSource(std::move(h), "Playing " + dir);
  // A room calibration beside the recording (simulate --structure writes it; a recording made
  // in a calibrated room keeps it) is the one the recording was made with: put it in use.
  if (ok && QFileInfo::exists(dir + "/room.json")) loadRoomCalibration(dir + "/room.json");
  return ok;
}

bool MainWindow::connectLastSource() {
  // The source of the last session: a recording that is still there, a camera that is still
  // plugged in (and openable), else the simulated patient with the panel's saved settings.
  const QString kind = settings_.sourceKind();
  const StartPlan plan =
      planStart(kind.toStdString(), settings_.recordingSource().toStdString(), settings_.camera(), cameras_);
  if (plan.kind == StartPlan::Kind::Recording) return connectRecording(QString::fromStdString(plan.recording_dir));
  if (plan.kind == StartPlan::Kind::Camera) return connectCamera(plan.camera);
  if (plan.camera_missing)
    source_panel_->setCameraStatus(source_panel_->cameraStatus() + " - " + QString::fromStdString(plan.note));
  const bool ok = connectSimulated(source_panel_->simSettings());
  if (kind != "sim") settings_.setSourceKind(kind);  // keep trying it next time
  if (!plan.note.empty() && !plan.camera_missing) statusBar()->showMessage(QString::fromStdString(plan.note), 10000);
  return ok;
}

bool MainWindow::connectCamera(const CameraEntry& c) {
  disconnectSource();
  const QString label = QString::fromStdString(c.label);
  std::string err;
  SourceHandle h = sources_->openCamera(c, &err);
  // A camera that cannot be opened is a state in the panel, not a dialog: the operator may be
  // plugging it in right now.
  if (!h.source) {
    source_panel_->setCameraStatus("cannot open " + label + ": " + QString::fromStdString(err));
    return false;
  }
  settings_.setCamera(c.id);
  if (!startSource(std::move(h), "Camera connected: " + label)) {
    source_panel_->setCameraStatus("cannot open " + label + ": " + last_start_error_);
    return false;
  }
  source_panel_->setCameraStatus("streaming from " + label);
  return true;
}

void MainWindow::disconnectSource() {
  stopRecording();
  sources_->stop();
  playback_.reset();
  setWindowTitle(QString::fromStdString(workstationTitle(nullptr)));
  source_panel_->setSimulatorRunning(std::nullopt);
  std::lock_guard<std::mutex> lk(queue_mu_);
  queue_.clear();
}

void MainWindow::enableFaultInjection() {
  if (sources_->faultInjection()) return;
  const bool restart = sources_->enableFaultInjection();
  debug_menu_ = menuBar()->addMenu("&Debug");
  debug_menu_->setObjectName("debugMenu");
  auto* inject = debug_menu_->addMenu("Inject &fault");
  inject->setToolTip("Commissioning and QA: the stream fails on purpose; the beam must hold with the fault's reason");
  const struct {
    FaultKind kind;
    const char* text;
  } faults[] = {{FaultKind::Stall, "&Stall (no frames for 1 s)"},
                {FaultKind::Nan, "&NaN frames for 1 s"},
                {FaultKind::Drop, "&Drop 3 frames"},
                {FaultKind::ClockJump, "&Clock jump +1 s"},
                {FaultKind::Burst, "&Burst (6 frames held, then at once)"},
                {FaultKind::Unplug, "&Unplug for 2 s"}};
  for (const auto& f : faults) {
    QAction* a = inject->addAction(f.text, this, [this, k = f.kind] { injectFault(k, defaultFaultAmount(k)); });
    a->setObjectName(QString("inject_") + toString(f.kind));
  }
  // The source running now is not wrapped: reconnect it so that the menu acts on it.
  if (restart && sources_->source().kind == "sim" && sources_->simulatorRunning())
    connectSimulated(*sources_->simulatorRunning());
}

bool MainWindow::injectFault(FaultKind kind, double amount) {
  if (!sources_->inject(kind, amount)) {
    statusBar()->showMessage("Fault injection: no source (or not enabled: tofgate --fault-injection)", 5000);
    return false;
  }
  const bool frames = kind == FaultKind::Drop || kind == FaultKind::Burst;
  statusBar()->showMessage(QString("Injected fault: %1 %2 %3 - the beam must hold with its reason")
                               .arg(toString(kind))
                               .arg(QString::fromStdString(formatGeneral(amount, 3)))
                               .arg(frames ? "frames" : "s"),
                           8000);
  return true;
}

void MainWindow::setUnplugged(bool u) {
  if (sources_->source().set_unplugged) sources_->source().set_unplugged(u);
  if (unplug_action_->isChecked() != u) unplug_action_->setChecked(u);
}

bool MainWindow::startRecording(const QString& dir) {
  std::string err;
  if (!engine_->startRecording(dir.toStdString(), &err)) {
    statusBar()->showMessage(QString::fromStdString("Recording failed: " + err), 10000);
    record_action_->setChecked(false);
    return false;
  }
  rec_started_wall_ = steadyNowS();
  record_action_->setChecked(true);
  return true;
}

void MainWindow::stopRecording() {
  if (!engine_->status().recording) return;
  engine_->stopRecording();
  record_action_->setChecked(false);
  const auto st = engine_->status();
  statusBar()->showMessage(
      QString("Recording saved: %1 frames in %2").arg(st.recorded_frames).arg(QString::fromStdString(st.recording_dir)),
      10000);
}

void MainWindow::toggleRecording() {
  if (engine_->status().recording) {
    stopRecording();
    return;
  }
  const QString base = settings_.recordingsDir();
  QDir().mkpath(base);
  startRecording(base + "/" + QDateTime::currentDateTime().toString("yyyyMMdd-HHmmss"));
}

}  // namespace tofgate::ui
