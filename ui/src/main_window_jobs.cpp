// MainWindow: the background job (offline analysis, registration, calibration - one at a time).
#include <sys/resource.h>  // setpriority: the worker runs below the GUI
#include <sys/syscall.h>
#include <unistd.h>

#include <QProgressBar>
#include <QPushButton>

#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"
#include "tofgate/recording.h"
#include "tofgate/ui/main_window.h"

namespace tofgate::ui {

void MainWindow::startJob(Job kind, const QString& progress_format, const QString& name,
                          std::function<bool(QString* message)> work) {
  if (analysis_thread_.joinable()) analysis_thread_.join();
  analysis_cancel_ = false;
  analysis_progress_ = 0;
  analysis_running_ = true;
  job_ = kind;
  progress_->setRange(0, 100);
  progress_->setValue(0);
  progress_->setFormat(progress_format);
  cancel_button_->setEnabled(true);
  analysis_thread_ = std::thread([this, name, work = std::move(work)] {
    // A background job yields to the engine and the GUI (Linux: per-thread nice value).
    setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
    bool ok = false;
    QString msg;
    try {
      ok = work(&msg);
    } catch (const std::exception& e) {
      ok = false;
      msg = analysis_cancel_ ? name + " cancelled" : name + " failed: " + e.what();
    }
    analysis_running_ = false;
    emit analysisFinished(ok, msg);
  });
}

void MainWindow::startAnalysis(const QString& recording_dir, const QString& out_csv) {
  if (analysis_running_) return;
  const std::string dir = recording_dir.toStdString(), out = out_csv.toStdString();
  startJob(Job::Analysis, "analysing %p %", "Analysis", [this, dir, out](QString* msg) {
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
      *msg = "Analysis cancelled";
      return false;
    }
    std::string err;
    const bool ok = writeFileAtomic(out, csv, &err);
    *msg = ok ? "Analysis written to " + QString::fromStdString(out)
              : QString::fromStdString("Analysis not written: " + out + ": " + err);
    return ok;
  });
}

}  // namespace tofgate::ui
