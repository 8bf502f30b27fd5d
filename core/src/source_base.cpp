#include "tofgate/source_base.h"
#include "tofgate/enum_names.h"

namespace tofgate {

namespace {
constexpr EnumName<SourceState> kSourceStates[] = {
    {SourceState::Closed, "closed"}, {SourceState::Ready, "ready"},       {SourceState::Streaming, "streaming"},
    {SourceState::Lost, "lost"},     {SourceState::Finished, "finished"}, {SourceState::Error, "error"}};
static_assert(std::size(kSourceStates) == static_cast<size_t>(SourceState::Error) + 1);
}  // namespace

const char* toString(SourceState s) { return enumName(kSourceStates, s); }

SourceBase::~SourceBase() {
  // Derived classes must call stop() in their destructor; this only joins as a last resort.
  stop_ = true;
  stop_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void SourceBase::setState(SourceState s, const std::string& msg) {
  std::lock_guard<std::mutex> lk(mu_);
  status_.state = s;
  status_.message = msg;
}

SourceStatus SourceBase::status() const {
  std::lock_guard<std::mutex> lk(mu_);
  return status_;
}

bool SourceBase::open() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (status_.state != SourceState::Closed && status_.state != SourceState::Error) return true;
  }
  std::string err;
  if (!doOpen(&err)) {
    setState(SourceState::Error, err.empty() ? "cannot open " + name() : err);
    return false;
  }
  setState(SourceState::Ready, "");
  return true;
}

bool SourceBase::startThread() {
  if (thread_.joinable()) return true;
  if (!open()) return false;
  stop_ = false;
  setState(SourceState::Streaming, "");
  thread_ = std::thread([this] { runLoop(); });
  return true;
}

void SourceBase::stop() {
  stop_ = true;
  stop_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (status().state != SourceState::Closed) {
    doClose();
    setState(SourceState::Closed, "");
  }
}

void SourceBase::pause(std::chrono::milliseconds d) {
  std::unique_lock<std::mutex> lk(mu_);
  stop_cv_.wait_for(lk, d, [this] { return stop_.load(); });
}

void SourceBase::delivered() {
  std::lock_guard<std::mutex> lk(mu_);
  if (status_.state == SourceState::Lost) {
    ++status_.reconnects;
    status_.message = "reconnected";
  }
  status_.state = SourceState::Streaming;
  ++status_.frames_delivered;
}

}  // namespace tofgate
