// MainWindow's registration workflow: picking the exhale/inhale frames, the background NICP
// job and its result on the 3-D view. Split from main_window.cpp along its responsibilities.
#include "tofgate/ui/main_window.h"

#include <QApplication>
#include <QCloseEvent>
#include <QComboBox>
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


namespace tofgate::ui {

void MainWindow::buildRegistrationPanel() {
  reg_panel_ = new RegistrationPanel(this);
  reg_dock_ = new QDockWidget("Registration", this);
  reg_dock_->setObjectName("registrationDock");
  reg_dock_->setWidget(reg_panel_);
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
    plots_->setPickMode(on, history_.empty() ? NAN : history_.front()->t_s);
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
    plots_->setPickMode(pick_stage_ != 0, history_.empty() ? NAN : history_.front()->t_s);
    reg_panel_->setPickStage(pick_stage_);
    if (pick_stage_ == 0) plots_->setPaused(pick_paused_before_);
  });
  confirm_ = [this](const QString& q) {
    return QMessageBox::question(this, "Registration frame", q, QMessageBox::Yes | QMessageBox::No, QMessageBox::No) ==
           QMessageBox::Yes;
  };
  updateRegistrationReadiness();
}

void MainWindow::keepForPicking(const ResultPtr& r) {
  // Frames of the curves' window, for picking on the curves: one every history_step_s_ (0.1 s,
  // more when the frames are large: at most ~256 MB kept), the older ones dropped.
  if (!r->frame || r->frameless) return;
  // While picking the kept frames stand still (as the paused curves do): the oldest the view
  // reaches must not be dropped while the operator scrolls to it.
  if (pick_stage_ != 0) return;
  const double frame_mb = r->frame->size() * (sizeof(Point3f) + sizeof(float) + 1) / 1e6;
  // Two windows' worth: the operator can scroll back one window and still pick.
  const double keep_s = 2 * plots_->windowSeconds();
  history_step_s_ = std::max(0.1, keep_s * frame_mb / 256.0);
  if (!history_.empty() && r->t_s < history_.back()->t_s) history_.clear();  // a new session / a seek back
  if (history_.empty() || r->t_s - history_.back()->t_s >= history_step_s_ - 1e-6) history_.push_back(r);
  while (!history_.empty() && history_.front()->t_s < r->t_s - keep_s - 1.0) history_.pop_front();
}

bool MainWindow::captureRegistrationFrame(bool target) { return captureFrom(engine_->latest(), target); }

bool MainWindow::captureRegistrationAt(double t_s, bool target) {
  // The kept frame nearest t_s (frames of the curves' window are kept every history_step_s_).
  ResultPtr best;
  for (const ResultPtr& r : history_)
    if (!best || std::fabs(r->t_s - t_s) < std::fabs(best->t_s - t_s)) best = r;
  if (!best || std::fabs(best->t_s - t_s) > std::max(0.25, history_step_s_)) {
    const QString why = history_.empty()
                            ? QString("No frame kept to pick from yet")
                            : QString("No frame kept at t = %1 s: frames are kept from %2 to %3 s - pick within them")
                                  .arg(t_s, 0, 'f', 2).arg(history_.front()->t_s, 0, 'f', 1).arg(history_.back()->t_s, 0, 'f', 1);
    reg_panel_->setFrameInfo(target, why);  // in the panel, not only the status bar
    statusBar()->showMessage(why, 8000);
    return false;
  }
  return captureFrom(best, target);
}

QString MainWindow::breathPhaseProblem(const EngineResult& r, bool target) const {
  // The breathing channel that decides: the one driving the beam, else the ROI breathing the
  // most. Where the instant lies between its end-exhale and end-inhale levels (0..1).
  const RoiGating* g = nullptr;
  if (const RoiGating* b = r.beam.roi.empty() ? nullptr : r.gatingFor(r.beam.roi))
    if (b->gated && r.sample(b->roi)) g = b;
  if (!g)
    for (const RoiGating& o : r.gating)
      if (r.sample(o.roi) && std::isfinite(o.analysis.amplitude_mm) &&
          (!g || o.analysis.amplitude_mm > g->analysis.amplitude_mm))
        g = &o;
  const RoiSample* s = g ? r.sample(g->roi) : nullptr;
  const QString want = target ? "an end-inhale" : "an end-exhale";
  if (!g || !s || !s->m.valid || !std::isfinite(g->analysis.end_exhale_mm) || !std::isfinite(g->analysis.end_inhale_mm) ||
      !(g->analysis.end_inhale_mm - g->analysis.end_exhale_mm > 0.5))
    return QString("The breathing phase at t = %1 s is not known (the analysis has not settled), so it cannot be "
                   "checked that this is %2. Use this frame as the %3 anyway?")
        .arg(r.t_s, 0, 'f', 2).arg(want, target ? "target" : "source");
  const double f = (s->m.height_mm - g->analysis.end_exhale_mm) / (g->analysis.end_inhale_mm - g->analysis.end_exhale_mm);
  if (target ? f >= 0.7 : f <= 0.3) return QString();
  return QString("At t = %1 s %2 is at %3 % of its breath (0 % end-exhale, 100 % end-inhale): not %4. "
                 "Use this frame as the %5 anyway?")
      .arg(r.t_s, 0, 'f', 2).arg(QString::fromStdString(g->roi)).arg(100 * f, 0, 'f', 0).arg(want, target ? "target" : "source");
}

void MainWindow::clearRegistrationPicks() {
  for (int k = 0; k < 2; ++k) {
    reg_have_[k] = false;
    reg_frames_[k] = Frame{};
    reg_markers_[k].clear();
    reg_panel_->setFrameInfo(k == 1, "not captured");
    plots_->setMark(k, NAN);
  }
  history_.clear();
  if (pick_stage_ != 0) {
    pick_stage_ = 0;
    plots_->setPickMode(false);
    reg_panel_->setPickStage(0);
  }
  updateRegistrationReadiness();
}

bool MainWindow::captureFrom(const ResultPtr& r, bool target) {
  if (!r || !r->frame || !r->patient_mask || r->frameless) {
    statusBar()->showMessage(r && r->frameless ? "No fresh frame to capture (the camera is stalled)"
                                               : "No tracked patient to capture yet", 6000);
    return false;
  }
  // The phase check: a source near an end-exhale, a target near an end-inhale (an "exhale"
  // that fell in the inhale breath-hold was accepted without a word).
  const QString problem = breathPhaseProblem(*r, target);
  if (!problem.isEmpty() && !(confirm_ && confirm_(problem))) {
    reg_panel_->setFrameInfo(target, "not taken: " + problem.left(problem.indexOf(". Use") + 1));
    statusBar()->showMessage("Frame not taken: wrong breathing phase", 8000);
    return false;
  }
  Frame f = *r->frame;
  const auto& mask = *r->patient_mask;
  for (size_t i = 0; i < f.size(); ++i)
    if (i >= mask.size() || !mask[i]) f.points[i] = Point3f{};  // patient points only
  const int k = target ? 1 : 0;
  // Markers of that frame: the source's own (simulated skin markers, by id), the stereo
  // tracker's, then the operator's (ids from 1001, in placing order, found on that frame's
  // surface).
  reg_markers_[k].clear();
  if (source_.markers) reg_markers_[k] = source_.markers(r->frame_index);
  // The stereo tracker's markers at that frame's time (issue 14 §6), through the calibration:
  // ids from 2001 in the tracker's tool order (the same tool keeps its id).
  if (r->has_tracker)
    if (const auto cal = engine_->trackerCalibration())
      for (size_t t = 0; t < r->markers.size(); ++t)
        if (r->markers[t].valid)
          reg_markers_[k].push_back(
              Marker{2001 + static_cast<int>(t), cal->camera_from_tracker * (1e-3 * r->markers[t].p_tracker_mm)});
  int id = 1001;
  for (auto& m : operatorMarkers3d(*r->frame)) reg_markers_[k].push_back(Marker{id++, m});
  reg_frames_[k] = std::move(f);
  reg_have_[k] = true;
  const QString info = QString("t = %1 s, %2 patient points, %3 markers")
                           .arg(r->t_s, 0, 'f', 2).arg(reg_frames_[k].validCount()).arg(reg_markers_[k].size());
  reg_panel_->setFrameInfo(target, info);
  plots_->setMark(k, r->t_s);
  updateRegistrationReadiness();
  statusBar()->showMessage(QString("Captured the %1 frame: %2").arg(target ? "target" : "source").arg(info), 8000);
  return true;
}

QString MainWindow::registrationBlocker() const {
  if (jobs_.running()) return "A background job is running";
  if (!reg_have_[0] || !reg_have_[1]) return "Capture or pick a source (exhale) and a target (inhale) frame first";
  const Correspondence c = reg_panel_->strategy();
  if (c != Correspondence::Euclidean) {
    // Marker strategies pair markers by id: at least 3 in both frames.
    const size_t shared = pairMarkersById(reg_markers_[0], reg_markers_[1]).size();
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
  NicpParams p;
  p.correspondence = reg_panel_->strategy();
  if (p.correspondence == Correspondence::Euclidean) p.beta = 0;  // no marker term without markers
  std::vector<Marker> ms, mt;
  if (p.correspondence != Correspondence::Euclidean) {
    MarkerPairs both = pairMarkersById(reg_markers_[0], reg_markers_[1]);
    ms = std::move(both.source);
    mt = std::move(both.target);
  }
  startJob(Job::Registration, "registering %p %", "Registration",
           [this, src = reg_frames_[0], tgt = reg_frames_[1], ms, mt, p](QString* msg) {
             auto res = std::make_unique<NicpResult>(registerNonRigid(
                 src, tgt, ms, mt, p, nullptr,
                 [this](const NicpProgress& pr) { jobs_.setProgress(pr.fraction); }, jobs_.cancelFlag()));
             if (res->cancelled) {
               *msg = "Registration cancelled";
               return false;
             }
             *msg = QString("Registration (%1): distance to target mean %2 mm, p95 %3 mm, %4 iterations, %5 s")
                        .arg(toString(p.correspondence)).arg(res->metrics.distance_mean_mm, 0, 'f', 2)
                        .arg(res->metrics.distance_p95_mm, 0, 'f', 2).arg(res->iterations).arg(res->seconds, 0, 'f', 2);
             if (std::isfinite(res->metrics.marker_error_mm))
               *msg += QString(", marker error %1 mm").arg(res->metrics.marker_error_mm, 0, 'f', 2);
             std::lock_guard<std::mutex> lk(queue_mu_);
             reg_pending_ = std::move(res);
             return true;
           });
  updateRegistrationReadiness();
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

}  // namespace tofgate::ui
