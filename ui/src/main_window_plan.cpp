// MainWindow's patient setup (issue 33 §5): the Plan panel, the reference and room calibration,
// the setup job and its result on the 3-D view. The rules are planning::SetupSession's (shared
// with the CLI's `setup`); this file wires them to the panel, the dialogs and the job row.
#include <QDockWidget>
#include <QFileDialog>
#include <QFileInfo>
#include <QGuiApplication>
#include <QMenu>
#include <QMessageBox>
#include <QScreen>
#include <QSignalBlocker>
#include <QStatusBar>
#include <cmath>
#include <mutex>

#include "tofgate/setup/room_calibration.h"
#include "tofgate/stereo/amplitude_board.h"
#include "tofgate/ui/coaching_window.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/plan_panel.h"
#include "tofgate/ui/signal_plots.h"
#include "tofgate/ui/status_panel.h"
#include "tofgate/ui/surface_view.h"

namespace tofgate::ui {

using planning::LoadedReference;
using planning::SetupSession;

namespace {

QString roomText(const setup::RoomCalibration& r, const QString& from) {
  const Eigen::Vector3d c = 1e3 * r.camera_from_room_m.inverse().translation();
  return QString("%1: %2; residual %3 mm; camera at X %4, Y %5, Z %6 mm")
      .arg(from, QString::fromStdString(r.method.empty() ? std::string("room calibration") : r.method))
      .arg(std::isfinite(r.residual_mm) ? QString::number(r.residual_mm, 'f', 2) : QString("-"))
      .arg(c.x(), 0, 'f', 0)
      .arg(c.y(), 0, 'f', 0)
      .arg(c.z(), 0, 'f', 0);
}

}  // namespace

void MainWindow::buildPlanPanel(QMenu* menu) {
  plan_panel_ = new PlanPanel(this);
  plan_dock_ = new QDockWidget("Plan (patient setup)", this);
  plan_dock_->setObjectName("planDock");
  plan_dock_->setWidget(plan_panel_);
  plan_dock_->setMaximumWidth(460);
  addDockWidget(Qt::RightDockWidgetArea, plan_dock_);
  plan_dock_->hide();  // from the Plan menu
  menu->addAction(plan_dock_->toggleViewAction());
  auto open_ss = [this] {
    const QString ss =
        QFileDialog::getOpenFileName(this, "RT Structure Set", QString(), "DICOM (*.dcm);;All files (*)");
    if (ss.isEmpty()) return;
    const QString plan = QFileDialog::getOpenFileName(this, "RT Plan (isocentre, patient position)",
                                                      QFileInfo(ss).absolutePath(), "DICOM (*.dcm);;All files (*)");
    if (plan.isEmpty()) return;
    loadSetupReference(ss, plan);
  };
  auto open_mesh = [this] {
    const QString m = QFileDialog::getOpenFileName(this, "Reference surface (room coordinates, mm)", QString(),
                                                   "Meshes (*.stl *.ply *.obj *.vtk);;All files (*)");
    if (!m.isEmpty()) loadSetupReference(m, QString());
  };
  auto open_room = [this] {
    const QString p = QFileDialog::getOpenFileName(this, "Room calibration", QString(), "room.json (*.json)");
    QString err;
    if (!p.isEmpty() && !loadRoomCalibration(p, &err)) QMessageBox::warning(this, "Room calibration", err);
  };
  auto calibrate = [this] {
    QString err;
    if (!calibrateRoomFromBoard(&err)) QMessageBox::warning(this, "Room calibration", err);
  };
  menu->addAction("Open &structure set and plan...", this, open_ss)->setObjectName("planOpenStructureSetAction");
  menu->addAction("Open reference &mesh...", this, open_mesh);
  menu->addAction("Open &room calibration...", this, open_room);
  menu->addAction("Calibrate the room from the &board", this, calibrate);
  menu->addAction("&Compute setup", this, [this] { startSetup(); })->setObjectName("planComputeAction");
  connect(plan_panel_, &PlanPanel::openStructureSetRequested, this, open_ss);
  connect(plan_panel_, &PlanPanel::openMeshRequested, this, open_mesh);
  connect(plan_panel_, &PlanPanel::openRoomRequested, this, open_room);
  connect(plan_panel_, &PlanPanel::calibrateRoomRequested, this, calibrate);
  connect(plan_panel_, &PlanPanel::captureReferenceRequested, this, [this] { captureSetupReference(); });
  connect(plan_panel_, &PlanPanel::computeRequested, this, [this] { startSetup(); });
  connect(plan_panel_, &PlanPanel::regionChanged, this, [this](const QString& region) {
    if (!plan_spec_.isEmpty()) loadSetupReference(plan_spec_, plan_plan_, region);
  });
  connect(plan_panel_, &PlanPanel::colourByDistanceToggled, this, [this] { applySetupReference(); });
  connect(plan_panel_, &PlanPanel::monitorToggled, this, [this](bool on) { setMonitoring(on, plan_panel_->site()); });
  connect(plan_panel_, &PlanPanel::siteChanged, this, [this](const QString& site) {
    monitor_tolerances_ = monitorTolerances(site);
    if (plan_panel_->monitoring()) {
      engine_->setTolerances(monitor_tolerances_);
      plots_->setTolerances(monitor_tolerances_);
    }
  });
  // DIBH on or off changes what the monitor takes out (the breathing): it restarts.
  connect(plan_panel_, &PlanPanel::dibhChanged, this, [this] {
    monitor_tolerances_ = monitorTolerances(plan_panel_->site());
    if (plan_panel_->monitoring()) setMonitoring(true, plan_panel_->site());
  });
  connect(plan_panel_, &PlanPanel::saveRequested, this, [this] {
    if (!setup_.result()) return;
    const QString p = QFileDialog::getSaveFileName(this, "Save setup.json", "setup.json", "JSON (*.json)");
    if (p.isEmpty()) return;
    try {
      const LoadedReference* ref = setup_.reference();
      setup::writeSetupJson(p.toStdString(),
                            setup::setupToJson(*setup_.result(), ref ? ref->reference.description : std::string(),
                                               plan_plan_.toStdString()));
      statusBar()->showMessage("Setup written to " + p, 8000);
    } catch (const std::exception& e) {
      QMessageBox::warning(this, "Save setup.json", e.what());
    }
  });
  updateSetupReadiness();
}

bool MainWindow::loadSetupReference(const QString& spec, const QString& plan, const QString& region) {
  if (jobs_.running()) {
    statusBar()->showMessage("A job runs: load the reference when it has finished", 8000);
    return false;
  }
  const std::string s = spec.toStdString(), p = plan.toStdString(), r = region.toStdString();
  plan_dock_->show();
  plan_panel_->setReferenceText("loading " + spec + (region.isEmpty() ? QString() : " (region " + region + ")") +
                                "...");
  const bool started =
      startJob(Job::Reference, "loading the reference %p %", "Loading the reference", [this, s, p, r](QString* msg) {
        auto ref = SetupSession::load(s, p, r, jobs_.cancelFlag(), [this](double f) { jobs_.setProgress(f); });
        *msg = QString::fromStdString("Reference: " + ref->reference.description);
        std::lock_guard<std::mutex> lk(queue_mu_);
        plan_pending_ref_ = std::move(ref);
        return true;
      });
  if (started) {
    plan_spec_ = plan.isEmpty() ? QString() : spec;  // regions: structure sets only
    plan_plan_ = plan;
  }
  updateSetupReadiness();
  return started;
}

bool MainWindow::captureSetupReference() {
  if (!setup_.room()) {
    statusBar()->showMessage("Capture reference: calibrate the room first (the reference lives in room coordinates)",
                             8000);
    return false;
  }
  if (jobs_.running()) {
    statusBar()->showMessage("Capture reference: a job runs; capture when it has finished", 8000);
    return false;
  }
  const ResultPtr latest = engine_->latest();
  if (!latest || !latest->frame || setup_.keptFrames() == 0) {
    statusBar()->showMessage("Capture reference: no frame yet", 8000);
    return false;
  }
  // The kept frames of the last seconds and the latest patient mask go to the job: the frames
  // nearest end-exhale are averaged - the phase the setup itself uses, or the breathing
  // abdomen would bias every later setup against this reference -, then the mesh, its samples
  // and the distance field (a few seconds).
  const auto in = setup_.jobInputs(plan_panel_->framesAveraged());
  auto frames = std::make_shared<std::vector<FramePtr>>(in.frames);
  const size_t n_avg = static_cast<size_t>(in.frames_averaged);
  const auto mask = latest->patient_mask;
  const setup::RoomCalibration room = *setup_.room();
  std::string kept = settings_.trackerCalibrationFile().toStdString();
  kept = kept.substr(0, kept.rfind('/') + 1) + "captured_reference.stl";
  plan_dock_->show();
  plan_panel_->setReferenceText("capturing the live surface...");
  const bool started =
      startJob(Job::Reference, "capturing the reference %p %", "Capturing the reference",
               [this, frames, mask, room, kept, n_avg](QString* msg) {
                 std::vector<Frame> fs, chosen;
                 for (auto& f : *frames) fs.push_back(*f);
                 for (size_t k : setup::exhaleFrames(fs, room.camera_from_room_m, n_avg)) chosen.push_back(fs[k]);
                 const Frame avg = setup::averageFrames(chosen);
                 jobs_.setProgress(0.2);
                 auto ref = SetupSession::capture(avg, mask && mask->size() == avg.size() ? mask.get() : nullptr, room);
                 auto out = std::make_shared<LoadedReference>(*ref);
                 // Kept beside the settings for the next fractions (Mesh... opens it).
                 try {
                   planning::writeStlFile(kept, out->reference.mesh, true);
                   out->setup.description += " - kept in " + kept;
                 } catch (const std::exception& e) {
                   out->setup.description += std::string(" - not kept: ") + e.what();
                 }
                 *msg = QString::fromStdString("Reference captured: " + out->setup.description);
                 std::lock_guard<std::mutex> lk(queue_mu_);
                 plan_pending_ref_ = std::move(out);
                 return true;
               });
  if (started) {
    plan_spec_.clear();
    plan_plan_.clear();
  }
  updateSetupReadiness();
  return started;
}

bool MainWindow::loadRoomCalibration(const QString& path, QString* error) {
  try {
    setup_.setRoom(setup::readRoomJson(path.toStdString()));
  } catch (const std::exception& e) {
    if (error) *error = e.what();
    statusBar()->showMessage(QString("Room calibration not loaded: ") + e.what(), 10000);
    return false;
  }
  plan_panel_->setRoomText(roomText(*setup_.room(), QFileInfo(path).fileName()));
  if (plan_panel_->monitoring()) plan_panel_->setMonitoring(false);  // another room: monitoring stops
  plan_panel_->setResult(nullptr, "no setup computed");
  applySetupReference();
  updateSetupReadiness();
  return true;
}

bool MainWindow::calibrateRoomFromBoard(QString* error) {
  const auto fail = [&](const QString& why) {
    if (error) *error = why;
    statusBar()->showMessage("Room calibration: " + why, 10000);
    return false;
  };
  const auto in = setup_.jobInputs(10);
  if (in.frames.empty()) return fail("no frame yet");
  try {
    std::vector<Frame> frames;
    for (size_t k = in.frames.size() > 10 ? in.frames.size() - 10 : 0; k < in.frames.size(); ++k)
      frames.push_back(*in.frames[k]);
    const Frame f = setup::averageFrames(frames);
    stereo::BoardSpec spec;
    spec.cols = 8;
    spec.rows = 5;
    const stereo::BoardDetection d = stereo::detectBoardInAmplitude(f, spec);
    if (!d.found)
      return fail(
          "no 8x5 chessboard in the amplitude image - every inner corner must be seen (lay the board at the "
          "isocentre, aligned with the lasers)");
    const setup::BoardRoomFit fit = setup::roomFromBoard(f, d.corners, setup::BoardPlacement{});
    setup_.setRoom(fit.room);
    std::string kept = settings_.trackerCalibrationFile().toStdString();
    kept = kept.substr(0, kept.rfind('/') + 1) + "room.json";
    setup::writeRoomJson(kept, fit.room);
    plan_panel_->setRoomText(roomText(fit.room, "board") + QString(" (kept in %1)").arg(QString::fromStdString(kept)));
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  plan_panel_->setResult(nullptr, "no setup computed");
  applySetupReference();
  updateSetupReadiness();
  statusBar()->showMessage("Room calibrated from the board", 8000);
  return true;
}

bool MainWindow::startSetup() {
  if (const std::string why = setup_.blocker(jobs_.running()); !why.empty()) {
    statusBar()->showMessage(QString::fromStdString("Setup: " + why), 8000);
    return false;
  }
  auto in = std::make_shared<const SetupSession::JobInputs>(setup_.jobInputs(plan_panel_->framesAveraged()));
  const bool started = startJob(Job::Setup, "registering the setup %p %", "Setup", [this, in](QString* msg) {
    const setup::SetupResult r =
        SetupSession::compute(*in, jobs_.cancelFlag(), [this](double f) { jobs_.setProgress(f); });
    *msg = QString("Setup: %1 mm at the isocentre, %2 deg; RMS %3 mm, overlap %4 %, %5 iterations, %6 s%7")
               .arg(r.patient_from_reference.translation().norm(), 0, 'f', 1)
               .arg(setup::rotationAngleDeg(r.patient_from_reference), 0, 'f', 1)
               .arg(r.rms_mm, 0, 'f', 2)
               .arg(100 * r.overlap, 0, 'f', 0)
               .arg(r.iterations)
               .arg(r.seconds, 0, 'f', 2)
               .arg(r.converged ? "" : " - NOT CONVERGED: do not apply");
    std::lock_guard<std::mutex> lk(queue_mu_);
    setup_pending_ = r;
    return true;
  });
  if (started) plan_panel_->setResult(nullptr, "computing the setup... progress and Cancel under the beam indicator");
  updateSetupReadiness();
  return started;
}

void MainWindow::onPlanJobFinished(bool ok, const QString& msg) {
  planning::LoadedReferencePtr ref;
  std::optional<setup::SetupResult> res;
  {
    std::lock_guard<std::mutex> lk(queue_mu_);
    ref = std::move(plan_pending_ref_);
    plan_pending_ref_.reset();
    res = setup_pending_;
    setup_pending_.reset();
  }
  if (job_ == Job::Reference) {
    if (ok && ref) {
      setup_.setReference(ref);
      QStringList rois;
      for (auto& s : ref->reference.structures.structures)
        if (!s.contours.empty()) rois << QString::fromStdString(s.name);
      plan_panel_->setRegions(rois, QString::fromStdString(ref->region));
      if (plan_panel_->monitoring()) plan_panel_->setMonitoring(false);  // another reference: monitoring stops
      plan_panel_->setReferenceText(QString::fromStdString(ref->setup.description));
      plan_panel_->setResult(nullptr, "no setup computed");
      applySetupReference();
    } else {
      plan_panel_->setReferenceText(setup_.reference() ? QString::fromStdString(setup_.reference()->setup.description) +
                                                             " (kept; the new one failed: " + msg + ")"
                                                       : "none - " + msg);
    }
  } else {
    if (ok && res) {
      setup_.setResult(*res);
      plan_panel_->setResult(&*res, msg.mid(QString("Setup: ").size()));
    } else {
      setup_.clearResult();
      plan_panel_->setResult(nullptr, msg);
    }
  }
  updateSetupReadiness();
}

void MainWindow::applySetupReference() {
  const LoadedReference* ref = setup_.reference();
  if (!ref || !setup_.room()) {
    surface_->setReferencePoints({});
    surface_->setDistanceColouring({});
    surface_->setColoring(settings_.colourByHeight() ? SurfaceColoring::Height : SurfaceColoring::Amplitude);
    return;
  }
  const Eigen::Isometry3d cam_from_room = setup_.room()->camera_from_room_m;
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(ref->display.size());
  for (auto& p : ref->display) pts.push_back(cam_from_room * (1e-3 * p));
  surface_->setReferencePoints(pts);
  if (plan_panel_->colourByDistance()) {
    const Eigen::Isometry3d room_from_cam = cam_from_room.inverse();
    planning::LoadedReferencePtr keep = setup_.referencePtr();  // the field outlives a reload
    surface_->setDistanceColouring([keep, room_from_cam](const Point3f& p) {
      return keep->field.at(1e3 * (room_from_cam * Eigen::Vector3d(p.x, p.y, p.z)));
    });
    surface_->setColoring(SurfaceColoring::ReferenceDistance);
  } else {
    surface_->setDistanceColouring({});
    surface_->setColoring(settings_.colourByHeight() ? SurfaceColoring::Height : SurfaceColoring::Amplitude);
  }
  shown_index_ = -1;  // redraw with the next display pass
}

bool MainWindow::setMonitoring(bool on, const QString& site) {
  if (!on) {
    engine_->setMonitor(nullptr);
    engine_->setTolerances(ToleranceConfig{});
    plots_->setTolerances(ToleranceConfig{});
    if (plan_panel_) plan_panel_->setDeviation(nullptr, monitor_tolerances_);
    statusBar()->showMessage("Monitoring stopped", 5000);
    return true;
  }
  const planning::LoadedReferencePtr ref = setup_.referencePtr();
  if (!ref || !setup_.room()) {
    statusBar()->showMessage("Monitoring needs the reference and the room calibration (Plan panel)", 8000);
    if (plan_panel_) plan_panel_->setMonitoring(false);
    return false;
  }
  auto ms = std::make_shared<setup::MonitorSetup>();
  ms->reference = std::shared_ptr<const setup::SetupReference>(ref, &ref->setup);  // kept alive with the reference
  ms->camera_from_room_m = setup_.room()->camera_from_room_m;
  if (setup_.result()) ms->start = setup_.result()->patient_from_reference;
  ms->description = ref->setup.description;
  monitor_tolerances_ = monitorTolerances(site);
  ms->params.remove_breathing = !monitor_tolerances_.dibh;  // DIBH: the rise is the signal
  engine_->setTolerances(monitor_tolerances_);
  plots_->setTolerances(monitor_tolerances_);
  engine_->setMonitor(ms);
  if (plan_panel_ && !plan_panel_->monitoring()) {
    QSignalBlocker b(plan_panel_);
    plan_panel_->setMonitoring(true);
  }
  statusBar()->showMessage(QString("Monitoring against %1, site %2: the first 10 s learn the breathing")
                               .arg(QString::fromStdString(ref->setup.description), site),
                           8000);
  return true;
}

void MainWindow::showDeviation(const ResultPtr& r) {
  if (!plan_panel_ || !plan_panel_->monitoring()) return;
  plan_panel_->setDeviation(r && r->deviation ? &*r->deviation : nullptr, monitor_tolerances_,
                            r && r->tolerance ? &r->tolerance->breath_holds : nullptr);
}

ToleranceConfig MainWindow::monitorTolerances(const QString& site) const {
  ToleranceConfig t;
  try {
    t = tolerancePreset(site.toStdString());
  } catch (const std::invalid_argument&) {
    t = tolerancePreset("default");
  }
  if (plan_panel_ && plan_panel_->dibh()) {
    t.dibh = true;
    t.dibh_low_mm = plan_panel_->dibhLowMm();
    t.dibh_high_mm = plan_panel_->dibhHighMm();
  }
  return t;
}

CoachingWindow* MainWindow::showCoaching() {
  if (!coaching_) {
    coaching_ = new CoachingWindow(this);
    // A second screen (the patient's monitor), else beside the workstation.
    const QList<QScreen*> screens = QGuiApplication::screens();
    if (screens.size() > 1) coaching_->setGeometry(screens[1]->availableGeometry());
  }
  coaching_->show();
  coaching_->raise();
  updateCoaching(engine_->latest());
  return coaching_;
}

// The coaching display's value: with DIBH monitoring the vertical deviation and its window;
// otherwise the ROI (or marker) that decides the beam, its signal and its gating window.
void MainWindow::updateCoaching(const ResultPtr& r) {
  if (!coaching_ || !coaching_->isVisible()) return;
  if (!r) {
    coaching_->setState(CoachingState{});
    return;
  }
  if (plan_panel_ && plan_panel_->monitoring() && monitor_tolerances_.dibh) {
    const double v = r->deviation && r->deviation->valid ? r->deviation->deviation.vert_mm : NAN;
    coaching_->setState(
        coachingState("BREATH HOLD", v, monitor_tolerances_.dibh_low_mm, monitor_tolerances_.dibh_high_mm, true));
    return;
  }
  for (const RoiGating& g : r->gating) {
    if (!g.gated || g.roi.rfind("dev", 0) == 0) continue;
    const bool hold = gating_.settings().count(g.roi) && gating_.settings().at(g.roi).mode == GateMode::BreathHold;
    coaching_->setState(coachingState(hold ? "BREATH HOLD" : "BREATHING", g.analysis.value_mm, g.gate.window_low_mm,
                                      g.gate.window_high_mm, hold));
    return;
  }
  CoachingState none;
  none.note = "no gating configured";
  coaching_->setState(none);
}

void MainWindow::updateSetupReadiness() {
  if (!plan_panel_) return;
  const QString why_mon = !setup_.reference() ? "Monitoring needs a reference (above)"
                          : !setup_.room()    ? "Monitoring needs the room calibration (above)"
                                              : QString();
  if (why_mon != monitor_why_shown_) {
    monitor_why_shown_ = why_mon;
    plan_panel_->setCanMonitor(why_mon.isEmpty(), why_mon);
  }
  const QString why = QString::fromStdString(setup_.blocker(jobs_.running()));
  if (why == setup_blocker_shown_) return;
  setup_blocker_shown_ = why;
  plan_panel_->setCanCompute(why.isEmpty(), why.isEmpty() ? QString() : "Compute setup: " + why);
}

}  // namespace tofgate::ui
