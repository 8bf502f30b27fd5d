#pragma once
// One background job at a time - the workstation's offline analysis, registration and tracker
// calibration (issue 13 §2): a worker thread below the engine's and the GUI's priority, a cancel
// flag the work polls (NICP and the analysis at least every 50 ms of work), a progress fraction.
// Cancel never waits for the worker: the GUI thread sets the flag and goes on; the job's end is
// reported once, by `done`, on the worker thread (the workstation posts it to the GUI thread).
// Qt-free, so that it is tested without a QApplication.
//
// Threads: start(), cancel() and the destructor from one owner thread; progress(), running() and
// cancelRequested() from any; setProgress() and the cancel flag from the work.
#include <atomic>
#include <functional>
#include <string>
#include <thread>

namespace tofgate {

class BackgroundJob {
 public:
  struct Outcome {
    bool ok = false;
    std::string message;  ///< for the operator: the result's summary, or why it failed
  };
  using Work = std::function<Outcome(BackgroundJob& job)>;
  using Done = std::function<void(const Outcome& outcome)>;

  BackgroundJob() = default;
  /// Cancels a running job and waits for it (its work polls the flag: a short wait).
  ~BackgroundJob();
  BackgroundJob(const BackgroundJob&) = delete;
  BackgroundJob& operator=(const BackgroundJob&) = delete;

  /// Starts `work` on the worker thread; false (nothing started) while a job runs, cancelled or
  /// not. An exception from `work` ends the job with ok = false and "<name> failed: <what>"
  /// ("<name> cancelled" when the cancel was requested). `done` runs on the worker, after
  /// running() turned false.
  bool start(const std::string& name, Work work, Done done);
  /// Asks the running job to stop; returns at once. No effect without a job.
  void cancel() { cancel_ = true; }
  /// Waits until the worker (its work and its `done`) has returned: for an owner about to be
  /// destroyed, after cancel(). Not from within `done`.
  void wait();
  bool running() const { return running_; }
  bool cancelRequested() const { return cancel_; }
  /// For work that takes a flag (registerNonRigid, calibrateRecording).
  const std::atomic<bool>* cancelFlag() const { return &cancel_; }
  /// 0..1, set by the work; 0 at the start of every job.
  void setProgress(double fraction);
  double progress() const { return progress_; }

 private:
  std::thread worker_;
  std::atomic<bool> running_{false};
  std::atomic<bool> cancel_{false};
  std::atomic<double> progress_{0.0};
};

}  // namespace tofgate
