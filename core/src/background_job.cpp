#include "tofgate/background_job.h"

#include <algorithm>
#include <exception>

#ifdef __linux__
#include <sys/resource.h>  // setpriority: the worker runs below the engine and the GUI
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace tofgate {

BackgroundJob::~BackgroundJob() {
  cancel_ = true;
  wait();
}

void BackgroundJob::wait() {
  if (worker_.joinable()) worker_.join();
}

bool BackgroundJob::start(const std::string& name, Work work, Done done) {
  if (running_) return false;
  // The previous worker has returned from its work; what is left of it is its `done`.
  wait();
  cancel_ = false;
  progress_ = 0.0;
  running_ = true;
  worker_ = std::thread([this, name, work = std::move(work), done = std::move(done)] {
#ifdef __linux__
    // Per-thread nice value on Linux: the job yields to the engine and the GUI.
    setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
#endif
    Outcome out;
    try {
      out = work(*this);
    } catch (const std::exception& e) {
      out.ok = false;
      out.message = cancel_ ? name + " cancelled" : name + " failed: " + e.what();
    } catch (...) {
      out.ok = false;
      out.message = name + " failed";
    }
    running_ = false;
    if (done) done(out);
  });
  return true;
}

void BackgroundJob::setProgress(double fraction) { progress_ = std::clamp(fraction, 0.0, 1.0); }

}  // namespace tofgate
