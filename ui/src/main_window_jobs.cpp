// MainWindow: the background job (offline analysis, registration, calibration - one at a time).
#include <QProgressBar>
#include <QPushButton>
#include <QStatusBar>

#include <mutex>

#include "tofgate/engine/recording_analysis.h"
#include "tofgate/fs_util.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/registration_panel.h"
#include "tofgate/ui/status_panel.h"

namespace tofgate::ui {

bool MainWindow::startJob(Job kind, const QString& progress_format, const QString& name,
                          std::function<bool(QString* message)> work) {
  if (jobs_.running()) return false;
  job_ = kind;
  status_panel_->jobStarted(progress_format);
  return jobs_.start(
      name.toStdString(),
      [work = std::move(work)](BackgroundJob&) {
        QString msg;
        BackgroundJob::Outcome out;
        out.ok = work(&msg);
        out.message = msg.toStdString();
        return out;
      },
      // On the worker: analysisFinished is queued to the GUI thread (a signal across threads).
      [this](const BackgroundJob::Outcome& out) {
        emit analysisFinished(out.ok, QString::fromStdString(out.message));
      });
}

void MainWindow::startAnalysis(const QString& recording_dir, const QString& out_csv) {
  if (jobs_.running()) return;
  RecordingAnalysisOptions opt;
  opt.rois = settings_.rois();  // the operator's ROIs (empty: automatic); the live pipeline's defaults
  opt.cancel = jobs_.cancelFlag();
  opt.progress = [this](double f) { jobs_.setProgress(f); };
  const std::string dir = recording_dir.toStdString(), out = out_csv.toStdString();
  startJob(Job::Analysis, "analysing %p %", "Analysis", [dir, out, opt](QString* msg) {
    const RecordingAnalysis a = analyseRecording(dir, opt);
    if (a.cancelled) {
      *msg = "Analysis cancelled";
      return false;
    }
    std::string err;
    const bool ok = writeFileAtomic(out, a.csv, &err);
    *msg = ok ? QString("Analysis written to %1: %2 frames (%3 with a signal), %4 signal columns")
                    .arg(QString::fromStdString(out))
                    .arg(a.frames)
                    .arg(a.valid_frames)
                    .arg(a.columns.size())
              : QString::fromStdString("Analysis not written: " + out + ": " + err);
    return ok;
  });
}

void MainWindow::cancelAnalysis() {
  if (!jobs_.running()) return;
  jobs_.cancel();  // the worker stops at its next check; analysisFinished follows
  status_panel_->jobCancelling();
}

void MainWindow::onJobFinished(bool ok, const QString& msg) {
  status_panel_->jobIdle();
  statusBar()->showMessage(msg, 10000);
  bool registered = false;
  if (ok) {
    std::lock_guard<std::mutex> lk(queue_mu_);
    if (reg_pending_) {
      reg_result_ = std::move(reg_pending_);
      registered = true;
    }
  }
  if (job_ == Job::Reference || job_ == Job::Setup) onPlanJobFinished(ok, msg);
  else if (job_ == Job::Calibration) onCalibrationFinished(ok, msg);
  else if (registered) onRegistrationFinished(msg);
  else if (job_ == Job::Registration) {
    // Cancelled or failed: the previous result is not this registration's - cleared, with
    // its distance map (it stayed on screen under "Registration cancelled").
    reg_result_.reset();
    reg_panel_->setShowDistanceMap(false);
    showDistanceMap(false);
    reg_panel_->setResult(nullptr, msg);
  }
  updateRegistrationReadiness();
  updateSetupReadiness();
}

}  // namespace tofgate::ui
