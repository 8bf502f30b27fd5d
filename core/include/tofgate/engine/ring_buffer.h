#pragma once
// Bounded multi-producer / single-consumer ring with drop-oldest overflow (DESIGN.md: device
// thread -> bounded ring -> engine thread). Drops are counted, never silent.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>

namespace tofgate {

template <typename T>
class DropOldestRing {
 public:
  explicit DropOldestRing(size_t capacity) : cap_(capacity ? capacity : 1) {}
  /// Never blocks. Returns true if an older item was dropped to make room.
  bool push(T v) {
    bool dropped = false;
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (q_.size() >= cap_) {
        q_.pop_front();
        ++dropped_;
        dropped = true;
      }
      q_.push_back(std::move(v));
      ++pushed_;
    }
    cv_.notify_one();
    return dropped;
  }
  /// Waits up to timeout for an item; nullopt on timeout or close().
  std::optional<T> pop(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lk(mu_);
    if (!cv_.wait_for(lk, timeout, [&] { return !q_.empty() || closed_; })) return std::nullopt;
    if (q_.empty()) return std::nullopt;
    T v = std::move(q_.front());
    q_.pop_front();
    return v;
  }
  void close() {
    {
      std::lock_guard<std::mutex> lk(mu_);
      closed_ = true;
    }
    cv_.notify_all();
  }
  void reopen() {
    std::lock_guard<std::mutex> lk(mu_);
    closed_ = false;
    q_.clear();
  }
  std::uint64_t dropped() const {
    std::lock_guard<std::mutex> lk(mu_);
    return dropped_;
  }
  std::uint64_t pushed() const {
    std::lock_guard<std::mutex> lk(mu_);
    return pushed_;
  }
  size_t size() const {
    std::lock_guard<std::mutex> lk(mu_);
    return q_.size();
  }

 private:
  const size_t cap_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<T> q_;
  bool closed_ = false;
  std::uint64_t dropped_ = 0, pushed_ = 0;
};

}  // namespace tofgate
