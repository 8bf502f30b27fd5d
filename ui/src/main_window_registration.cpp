// MainWindow's registration workflow: picking the exhale/inhale frames, the background NICP
// job and its result on the 3-D view. Split from main_window.cpp along its responsibilities.
#include "tofgate/ui/main_window.h"

#include <unistd.h>
#include <QApplication>
#include <QCloseEvent>
#include <QComboBox>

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

namespace tofgate::ui {

void MainWindow::buildRegistrationPanel() {
  reg_panel_ = new RegistrationPanel(this);
  reg_dock_ = new QDockWidget("Registration", this);
  reg_dock_->setObjectName("registrationDock");
  reg_dock_->setWidget(reg_panel_);
  reg_dock_->setMaximumWidth(460);  // a dock never pushes the window past the screen
  addDockWidget(Qt::RightDockWidgetArea, reg_dock_);
  reg_dock_->hide();  // opened from the Registration menu, and when a result arrives
  reg_panel_->setStrategy(settings_.registrationStrategy());
  connect(reg_panel_, &RegistrationPanel::captureRequested, this, [this](bool t) { captureRegistrationFrame(t); });
  connect(reg_panel_, &RegistrationPanel::startRequested, this, [this] { startRegistration(); });
  connect(reg_panel_, &RegistrationPanel::strategyChanged, this, [this] {
    settings_.setRegistrationStrategy(reg_panel_->strategy());
    updateRegistrationReadiness();
  });
  connect(reg_panel_, &RegistrationPanel::showDistanceMapToggled, this, [this](bool on) { showDistanceMap(on); });
  connect(reg_panel_, &RegistrationPanel::pickOnCurvesToggled, this, [this](bool on) {
    if (on == (pick_stage_ != 0)) return;
    pick_stage_ = on ? 1 : 0;
    plots_->setPickMode(on, picks_.firstS());
    reg_panel_->setPickStage(pick_stage_);
    // Picking holds the curves still (they scrolled under the pointer) and gives them back as
    // they were when it ends.
    if (on) {
      pick_paused_before_ = plots_->paused();
      plots_->setPaused(true);
      statusBar()->showMessage("Click a curve at the source (end-exhale), then at the target (end-inhale)", 8000);
    } else {
      plots_->setPaused(pick_paused_before_);
    }
  });
  connect(plots_, &SignalPlots::timePicked, this, [this](double t_s) {
    if (pick_stage_ == 0) return;
    if (!captureRegistrationAt(t_s, pick_stage_ == 2)) return;  // stays at this stage: click again
    pick_stage_ = pick_stage_ == 1 ? 2 : 0;
    plots_->setPickMode(pick_stage_ != 0, picks_.firstS());
    reg_panel_->setPickStage(pick_stage_);
    if (pick_stage_ == 0) plots_->setPaused(pick_paused_before_);
  });
  confirm_ = [this](const QString& q) {
    return QMessageBox::question(this, "Please confirm", q, QMessageBox::Yes | QMessageBox::No, QMessageBox::No) ==
           QMessageBox::Yes;
  };
  updateRegistrationReadiness();
}

void MainWindow::keepForPicking(const ResultPtr& r) {
  // While picking the kept frames stand still (as the paused curves do).
  picks_.setFrozen(pick_stage_ != 0);
  picks_.keep(r, plots_->windowSeconds());
}

bool MainWindow::captureRegistrationFrame(bool target) { return captureFrom(engine_->latest(), target); }

bool MainWindow::captureRegistrationAt(double t_s, bool target) {
  // The kept frame nearest t_s (frames of the curves' window are kept every picks_.stepS()).
  const ResultPtr best = picks_.nearest(t_s);
  if (!best) {
    const QString why = picks_.empty()
                            ? QString("No frame kept to pick from yet")
                            : QString("No frame kept at t = %1 s: frames are kept from %2 to %3 s - pick within them")
                                  .arg(t_s, 0, 'f', 2)
                                  .arg(picks_.firstS(), 0, 'f', 1)
                                  .arg(picks_.lastS(), 0, 'f', 1);
    reg_panel_->setFrameInfo(target, why);  // in the panel, not only the status bar
    statusBar()->showMessage(why, 8000);
    return false;
  }
  return captureFrom(best, target);
}

void MainWindow::clearRegistrationPicks() {
  reg_session_.clear();
  for (int k = 0; k < 2; ++k) {
    reg_panel_->setFrameInfo(k == 1, "not captured");
    plots_->setMark(k, NAN);
  }
  picks_.clear();
  if (pick_stage_ != 0) {
    pick_stage_ = 0;
    plots_->setPickMode(false);
    reg_panel_->setPickStage(0);
  }
  updateRegistrationReadiness();
}

bool MainWindow::captureFrom(const ResultPtr& r, bool target) {
  if (const std::string why = RegistrationSession::cannotCapture(r); !why.empty()) {
    statusBar()->showMessage(QString::fromStdString(why), 6000);
    return false;
  }
  // The phase check: a source near an end-exhale, a target near an end-inhale (an "exhale"
  // that fell in the inhale breath-hold was accepted without a word).
  const QString problem = QString::fromStdString(RegistrationSession::phaseProblem(*r, target));
  if (!problem.isEmpty() && !(confirm_ && confirm_(problem))) {
    reg_panel_->setFrameInfo(target, "not taken: " + problem.left(problem.indexOf(". Use") + 1));
    statusBar()->showMessage("Frame not taken: wrong breathing phase", 8000);
    return false;
  }
  // Markers of that frame: the source's own (simulated skin markers, by id), the stereo
  // tracker's through its calibration (issue 14 §6), then the operator's on that frame.
  std::vector<Marker> own;
  if (sources_->source().markers) own = sources_->source().markers(r->frame_index);
  const auto cal = r->has_tracker ? engine_->trackerCalibration() : std::nullopt;
  const QString info = QString::fromStdString(
      reg_session_.capture(*r, target, markersOfResult(*r, std::move(own), cal, operator_markers_px_)));
  reg_panel_->setFrameInfo(target, info);
  plots_->setMark(target ? 1 : 0, r->t_s);
  updateRegistrationReadiness();
  statusBar()->showMessage(QString("Captured the %1 frame: %2").arg(target ? "target" : "source").arg(info), 8000);
  return true;
}

void MainWindow::updateRegistrationReadiness() {
  const QString why = QString::fromStdString(reg_session_.blocker(reg_panel_->strategy(), jobs_.running()));
  register_action_->setEnabled(why.isEmpty());
  register_action_->setToolTip(why.isEmpty() ? "Amberg NICP of the two frames on a worker thread" : why);
  reg_panel_->setCanStart(why.isEmpty(), why);
}

void MainWindow::startRegistration() {
  const Correspondence c = reg_panel_->strategy();
  if (const std::string why = reg_session_.blocker(c, jobs_.running()); !why.empty()) {
    statusBar()->showMessage(QString::fromStdString(why), 8000);
    return;
  }
  startJob(
      Job::Registration, "registering %p %", "Registration",
      [this, in = std::make_shared<const RegistrationSession::JobInputs>(reg_session_.jobInputs(c))](QString* msg) {
        const NicpParams& p = in->params;
        auto res = std::make_unique<NicpResult>(registerNonRigid(
            in->source, in->target, in->source_markers, in->target_markers, p, nullptr,
            [this](const NicpProgress& pr) { jobs_.setProgress(pr.fraction); }, jobs_.cancelFlag()));
        if (res->cancelled) {
          *msg = "Registration cancelled";
          return false;
        }
        *msg = QString("Registration (%1): distance to target mean %2 mm, p95 %3 mm, %4 iterations, %5 s")
                   .arg(toString(p.correspondence))
                   .arg(res->metrics.distance_mean_mm, 0, 'f', 2)
                   .arg(res->metrics.distance_p95_mm, 0, 'f', 2)
                   .arg(res->iterations)
                   .arg(res->seconds, 0, 'f', 2);
        if (std::isfinite(res->metrics.marker_error_mm))
          *msg += QString(", marker error %1 mm").arg(res->metrics.marker_error_mm, 0, 'f', 2);
        std::lock_guard<std::mutex> lk(queue_mu_);
        reg_pending_ = std::move(res);
        return true;
      });
  // The dock says what runs now (issue 30 §9: it still said "Registration cancelled").
  if (jobs_.running() && job_ == Job::Registration)
    reg_panel_->setResult(reg_result_.get(),
                          QString("Registering (%1)... progress and Cancel under the beam indicator").arg(toString(c)));
  updateRegistrationReadiness();
}

void MainWindow::onRegistrationFinished(const QString& summary) {
  reg_panel_->setResult(reg_result_.get(), summary);
  if (!reg_result_) return;
  reg_dock_->show();
  if (reg_panel_->showDistanceMap()) showDistanceMap(true);  // a new result replaces the shown one
  else reg_panel_->setShowDistanceMap(true);                 // shows it (toggled signal)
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

}  // namespace tofgate::ui
