// MainWindow: the source lifecycle - connecting the simulated patient, a recording or a camera,
// the last session's source, disconnecting; the simulator's pending settings; the seek readout;
// recording what the engine processes.
#include <QAction>
#include <QDateTime>
#include <QDir>
#include <QDoubleSpinBox>
#include <QComboBox>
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
#include "tofgate/ui/surface_view.h"

namespace tofgate::ui {

bool MainWindow::startSource(SourceHandle h, const QString& connected) {
  source_ = std::move(h);
  plots_->clear();
  clearRegistrationPicks();  // frames picked from another source are not this one's
  if (source_.source) plots_->setSessionLabel(QString::fromStdString(source_.source->name()));
  // The saved ROI set applies to every source (ROIs persist between runs).
  const std::vector<Roi> rois = settings_.rois();
  if (!rois.empty()) engine_->setRois(rois);
  if (source_.set_marker_sheets && !tracker_sheets_.empty()) source_.set_marker_sheets(tracker_sheets_);
  DepthSource* feed = source_.source.get();
  injector_.reset();
  if (fault_injection_ && feed) {
    injector_ = std::make_unique<FaultInjectingSource>(*source_.source);
    feed = injector_.get();
  }
  if (!engine_->start(feed)) {
    last_start_error_ = QString::fromStdString(feed->status().message);
    statusBar()->showMessage("Cannot start " + QString::fromStdString(source_.source->name()) + ": " + last_start_error_);
    injector_.reset();
    source_ = SourceHandle{};
    return false;
  }
  if (tracker_) engine_->attachTracker(tracker_.get());  // the tracker goes on beside the new source
  unplug_action_->setEnabled(static_cast<bool>(source_.set_unplugged));
  seek_slider_->setEnabled(static_cast<bool>(source_.seek_fraction));
  showSeekTime(0.0);
  play_button_->setChecked(false);
  play_button_->setEnabled(static_cast<bool>(source_.set_paused));
  last_result_wall_ = steadyNowS();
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
  settings_.setSimulator(s);
  const bool ok = startSource(std::move(h), "Simulated patient connected");
  if (ok) {
    sim_running_ = s;
    // The panel shows what runs (a caller may start it with other settings than the panel's).
    pattern_box_->setCurrentText(QString::fromStdString(s.pattern));
    noise_box_->setValue(s.noise_mm);
    fps_box_->setValue(s.fps);
  }
  updateSimEdited();
  return ok;
}

bool MainWindow::connectRecording(const QString& dir) {
  disconnectSource();
  std::string err;
  SourceHandle h = factory_.recording ? factory_.recording(dir.toStdString(), &err) : SourceHandle{};
  if (!h.source) {
    QMessageBox::warning(this, "Open recording", QString::fromStdString(err));
    return false;
  }
  settings_.setRecordingSource(dir);
  return startSource(std::move(h), "Playing " + dir);
}

bool MainWindow::connectLastSource() {
  // The source of the last session: a recording that is still there, a camera that is still
  // plugged in (and openable), else the simulated patient with the panel's saved settings.
  const QString kind = settings_.sourceKind();
  QString note;
  if (kind == "recording") {
    const QString dir = settings_.recordingSource();
    if (!dir.isEmpty() && QDir(dir).exists()) return connectRecording(dir);
    note = "The last recording (" + dir + ") is gone: simulated patient instead";
  } else if (kind == "camera") {
    const std::string id = settings_.camera();
    for (const CameraEntry& c : cameras_)
      if (c.id == id && c.openable) return connectCamera(c);
    camera_status_->setText(camera_status_->text() + " - the last camera (" + QString::fromStdString(id) +
                            ") is not connected");
  }
  const bool ok = connectSimulated(simSettingsFromPanel());
  if (kind != "sim") settings_.setSourceKind(kind);  // keep trying it next time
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
  settings_.setCamera(c.id);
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
  injector_.reset();  // stopped with the engine; it wraps source_, so it goes first
  source_ = SourceHandle{};
  sim_running_.reset();
  updateSimEdited();
  std::lock_guard<std::mutex> lk(queue_mu_);
  queue_.clear();
}

void MainWindow::enableFaultInjection() {
  if (fault_injection_) return;
  fault_injection_ = true;
  debug_menu_ = menuBar()->addMenu("&Debug");
  debug_menu_->setObjectName("debugMenu");
  auto* inject = debug_menu_->addMenu("Inject &fault");
  inject->setToolTip("Commissioning and QA: the stream fails on purpose; the beam must hold with the fault's reason");
  const struct {
    FaultKind kind;
    const char* text;
  } faults[] = {{FaultKind::Stall, "&Stall (no frames for 1 s)"},     {FaultKind::Nan, "&NaN frames for 1 s"},
                {FaultKind::Drop, "&Drop 3 frames"},                  {FaultKind::ClockJump, "&Clock jump +1 s"},
                {FaultKind::Burst, "&Burst (6 frames held, then at once)"}, {FaultKind::Unplug, "&Unplug for 2 s"}};
  for (const auto& f : faults) {
    QAction* a = inject->addAction(f.text, this, [this, k = f.kind] { injectFault(k, defaultFaultAmount(k)); });
    a->setObjectName(QString("inject_") + toString(f.kind));
  }
  // The source running now is not wrapped: reconnect it so that the menu acts on it.
  if (source_.kind == "sim" && sim_running_) connectSimulated(*sim_running_);
}

bool MainWindow::injectFault(FaultKind kind, double amount) {
  if (!injector_) {
    statusBar()->showMessage("Fault injection: no source (or not enabled: tofgate --fault-injection)", 5000);
    return false;
  }
  injector_->injectNow(kind, amount);
  const bool frames = kind == FaultKind::Drop || kind == FaultKind::Burst;
  statusBar()->showMessage(QString("Injected fault: %1 %2 %3 - the beam must hold with its reason")
                               .arg(toString(kind))
                               .arg(QString::fromStdString(formatGeneral(amount, 3)))
                               .arg(frames ? "frames" : "s"),
                           8000);
  return true;
}

QString clockText(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const int whole = static_cast<int>(seconds);
  if (whole >= 3600)
    return QString("%1:%2:%3").arg(whole / 3600).arg(whole / 60 % 60, 2, 10, QChar('0')).arg(whole % 60, 2, 10, QChar('0'));
  return QString("%1:%2").arg(whole / 60).arg(seconds - 60 * (whole / 60), 4, 'f', 1, QChar('0'));
}

void MainWindow::seekToSlider() {
  if (!source_.seek_fraction) return;
  source_.seek_fraction(seek_slider_->sliderPosition() / 1000.0);
  if (source_.position_s) showSeekTime(source_.position_s());
}

void MainWindow::showSeekTime(double position_s) {
  // "position / length" of the recording; dashes for a source without a position.
  const QString t = source_.position_s ? clockText(position_s) + " / " + clockText(source_.duration_s) : QString("--:-- / --:--");
  if (seek_time_->text() != t) seek_time_->setText(t);
}

void MainWindow::setUnplugged(bool u) {
  if (source_.set_unplugged) source_.set_unplugged(u);
  if (unplug_action_->isChecked() != u) unplug_action_->setChecked(u);
}

SimSettings MainWindow::simSettingsFromPanel() const {
  SimSettings s;
  s.pattern = pattern_box_->currentText().toStdString();
  s.noise_mm = noise_box_->value();
  s.fps = fps_box_->value();
  return s;
}

void MainWindow::updateSimEdited() {
  if (!sim_edited_) return;
  bool edited = false;
  if (sim_running_) {
    const SimSettings p = simSettingsFromPanel();
    edited = p.pattern != sim_running_->pattern || std::fabs(p.noise_mm - sim_running_->noise_mm) > 0.05 ||
             std::fabs(p.fps - sim_running_->fps) > 0.5;
    if (edited)
      sim_edited_->setText(QString("Edited - not applied. The simulated patient runs with: %1, noise %2 mm, %3 fps")
                               .arg(QString::fromStdString(sim_running_->pattern))
                               .arg(sim_running_->noise_mm, 0, 'f', 1)
                               .arg(sim_running_->fps, 0, 'f', 0));
  }
  sim_edited_->setVisible(edited);
  sim_apply_->setEnabled(edited);
  sim_revert_->setEnabled(edited);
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
  statusBar()->showMessage(QString("Recording saved: %1 frames in %2").arg(st.recorded_frames).arg(QString::fromStdString(st.recording_dir)), 10000);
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
