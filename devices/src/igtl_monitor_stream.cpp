// The monitored patient out over OpenIGTLink (issue 34 §7); see the header. The messages are
// packed by openigtlink.cpp (libOpenIGTLink, its CRC-64); the sockets are ours.
#include "tofgate/devices/igtl_monitor_stream.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>

#include "tofgate/devices/openigtlink.h"
#include "tofgate/setup/reference_surface.h"

namespace tofgate {

namespace {

constexpr int kStatusOk = 1, kStatusNotFound = 4, kStatusNotReady = 13;  // igtl::StatusMessage codes
constexpr std::size_t kMaxQueuedTransforms = 64;                         // 2.5 s at 25 Hz

double nowS() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

}  // namespace

struct IgtlMonitorStream::Client {
  int fd = -1;
  std::vector<std::uint8_t> out;  ///< unsent bytes, whole messages
  std::size_t sent = 0;           ///< of out
};

IgtlMonitorStream::IgtlMonitorStream(IgtlMonitorConfig cfg) : cfg_(std::move(cfg)) {
  if (cfg_.port < 0 || cfg_.port > 65535) throw std::runtime_error("OpenIGTLink: port must be 0..65535");
  listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) throw std::runtime_error(std::string("OpenIGTLink: socket: ") + std::strerror(errno));
  const int one = 1;
  ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(cfg_.port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);  // loopback only, never the room network
  if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) < 0 || ::listen(listen_fd_, 4) < 0) {
    const std::string err = std::strerror(errno);
    ::close(listen_fd_);
    throw std::runtime_error("OpenIGTLink: cannot listen on 127.0.0.1:" + std::to_string(cfg_.port) + ": " + err);
  }
  socklen_t len = sizeof a;
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) {
    ::close(listen_fd_);
    throw std::runtime_error(std::string("OpenIGTLink: eventfd: ") + std::strerror(errno));
  }
  thread_ = std::thread([this] { loop(); });
}

IgtlMonitorStream::~IgtlMonitorStream() {
  stop_ = true;
  const std::uint64_t one = 1;
  (void)!::write(wake_fd_, &one, sizeof one);
  if (thread_.joinable()) thread_.join();
  for (auto& c : clients_) ::close(c->fd);
  ::close(wake_fd_);
  ::close(listen_fd_);
}

std::string IgtlMonitorStream::name() const { return "igtl://127.0.0.1:" + std::to_string(port_); }

IgtlMonitorCounters IgtlMonitorStream::counters() const {
  std::lock_guard<std::mutex> lk(mu_);
  return c_;
}

void IgtlMonitorStream::publish(const ResultPtr& r) {
  if (!r || !r->deviation || r->frameless) return;
  const setup::DeviationSample& d = *r->deviation;
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (d.valid) {
      if (transforms_.size() >= kMaxQueuedTransforms) {
        transforms_.pop_front();
        ++c_.transforms_coalesced;
      }
      transforms_.push_back({r->t_s, d.patient_from_reference.matrix()});
    }
    std::string text = d.state == setup::MonitorState::Tracking ? "tracking"
                       : d.state == setup::MonitorState::NotMatched
                           ? "surface-not-matched" + (d.message.empty() ? std::string() : ": " + d.message)
                       : d.state == setup::MonitorState::Learning
                           ? "learning" + (d.message.empty() ? std::string() : ": " + d.message)
                           : std::string("starting");
    if (d.state != state_) state_changed_ = true;
    state_ = d.state;
    state_text_ = std::move(text);
    state_t_ = r->t_s;
    if (cfg_.surface_hz > 0 && r->frame && r->t_s - last_surface_t_ >= 1.0 / cfg_.surface_hz - 1e-6) {
      surface_ = r;
      last_surface_t_ = r->t_s;
    }
  }
  const std::uint64_t one = 1;
  (void)!::write(wake_fd_, &one, sizeof one);
}

std::vector<std::uint8_t> IgtlMonitorStream::statusMessage(double t_s) const {
  const int code = state_ == setup::MonitorState::Tracking     ? kStatusOk
                   : state_ == setup::MonitorState::NotMatched ? kStatusNotFound
                                                               : kStatusNotReady;
  return igtlStatusMessage(t_s, cfg_.transform_device, code, state_text_);
}

void IgtlMonitorStream::broadcast(const std::vector<std::uint8_t>& msg) {
  for (auto& c : clients_) c->out.insert(c->out.end(), msg.begin(), msg.end());
}

void IgtlMonitorStream::loop() {
  double last_status_s = 0;
  for (;;) {
    const bool stopping = stop_;  // a last pass: what was published before the stop goes out
    std::vector<pollfd> fds;
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({listen_fd_, POLLIN, 0});
    for (auto& c : clients_)
      fds.push_back({c->fd, static_cast<short>(POLLIN | (c->out.size() > c->sent ? POLLOUT : 0)), 0});
    ::poll(fds.data(), fds.size(), stopping ? 0 : 250);
    if (fds[0].revents & POLLIN) {
      std::uint64_t n;
      (void)!::read(wake_fd_, &n, sizeof n);
    }
    // Clients: new ones get the current state at once; what they send is read and ignored
    // (Slicer's GET_ requests have no answer here); a hang-up removes them.
    std::vector<bool> gone(clients_.size(), false);
    for (std::size_t i = 0; i < clients_.size(); ++i) {
      if (!(fds[i + 2].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      std::uint8_t buf[4096];
      const ssize_t k = ::recv(clients_[i]->fd, buf, sizeof buf, MSG_DONTWAIT);
      if (k == 0 || (k < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) gone[i] = true;
    }
    if (fds[1].revents & POLLIN) {
      const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
      if (fd >= 0) {
        std::lock_guard<std::mutex> lk(mu_);
        if (clients_.size() >= cfg_.max_clients) {
          ::close(fd);
          ++c_.clients_refused;
        } else {
          const int one = 1;
          ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
          // A bounded kernel queue, so that the backlog rule (not the kernel's autotuning, up
          // to megabytes on loopback) decides when a client that stopped reading goes.
          const int sndbuf = 256 * 1024;
          ::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
          auto c = std::make_unique<Client>();
          c->fd = fd;
          const auto st = statusMessage(state_t_);
          c->out.assign(st.begin(), st.end());
          clients_.push_back(std::move(c));
          gone.push_back(false);
          ++c_.clients_accepted;
        }
      }
    }
    // What publish() handed over: packed once, queued for every client.
    std::deque<PendingTransform> transforms;
    ResultPtr surface;
    bool status_due = false;
    std::vector<std::uint8_t> status;
    {
      std::lock_guard<std::mutex> lk(mu_);
      transforms.swap(transforms_);
      surface.swap(surface_);
      const double now = nowS();
      status_due = state_changed_ || now - last_status_s >= 1.0;
      if (status_due) {
        status = statusMessage(state_t_);
        state_changed_ = false;
        last_status_s = now;
      }
    }
    std::uint64_t n_status = 0, n_transforms = 0, n_surfaces = 0;
    if (status_due && !clients_.empty()) {
      broadcast(status);
      ++n_status;
    }
    for (const PendingTransform& t : transforms) {
      if (clients_.empty()) break;
      broadcast(igtlTransformMessage(cfg_.transform_device, t.m, t.t_s));
      ++n_transforms;
    }
    if (surface && !clients_.empty()) {
      try {
        const std::vector<std::uint8_t>* mask = surface->patient_mask ? surface->patient_mask.get() : nullptr;
        if (mask && mask->size() != surface->frame->points.size()) mask = nullptr;
        setup::TriangleMesh mesh;
        try {
          mesh = setup::surfaceMesh(*surface->frame, surface->deviation->camera_from_room_m, mask);
        } catch (const setup::SetupError&) {
          if (!mask) throw;
          mesh = setup::surfaceMesh(*surface->frame, surface->deviation->camera_from_room_m, nullptr);  // no patient
        }
        broadcast(igtlPolyDataMessage(cfg_.surface_device, mesh, surface->t_s));
        ++n_surfaces;
      } catch (const setup::SetupError&) {
        // Fewer than 100 triangles in view: nothing to show (the STATUS says why).
      }
    }
    // Write what each client can take now; a client that stopped reading is dropped.
    std::uint64_t dropped_slow = 0;
    for (std::size_t i = 0; i < clients_.size(); ++i) {
      Client& c = *clients_[i];
      while (!gone[i] && c.sent < c.out.size()) {
        const ssize_t k = ::send(c.fd, c.out.data() + c.sent, c.out.size() - c.sent, MSG_DONTWAIT | MSG_NOSIGNAL);
        if (k > 0) {
          c.sent += static_cast<std::size_t>(k);
        } else if (k < 0 && errno == EINTR) {
          continue;
        } else if (k < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
          break;
        } else {
          gone[i] = true;
        }
      }
      if (c.sent == c.out.size()) {
        c.out.clear();
        c.sent = 0;
      } else if (c.sent > (1u << 20)) {
        c.out.erase(c.out.begin(), c.out.begin() + static_cast<std::ptrdiff_t>(c.sent));
        c.sent = 0;
      }
      if (!gone[i] && c.out.size() - c.sent > cfg_.max_backlog_bytes) {
        gone[i] = true;
        ++dropped_slow;
      }
    }
    if (stopping) {
      // The backlog of each client, for at most 0.5 s, before the connections close.
      const double until = nowS() + 0.5;
      for (std::size_t i = 0; i < clients_.size(); ++i) {
        Client& c = *clients_[i];
        while (!gone[i] && c.sent < c.out.size() && nowS() < until) {
          pollfd p{c.fd, POLLOUT, 0};
          if (::poll(&p, 1, 50) != 1) continue;
          const ssize_t k = ::send(c.fd, c.out.data() + c.sent, c.out.size() - c.sent, MSG_DONTWAIT | MSG_NOSIGNAL);
          if (k > 0) c.sent += static_cast<std::size_t>(k);
          else if (!(k < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR))) gone[i] = true;
        }
      }
    }
    std::lock_guard<std::mutex> lk(mu_);
    for (std::size_t i = clients_.size(); i-- > 0;)
      if (gone[i]) {
        ::close(clients_[i]->fd);
        clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));
      }
    c_.statuses += n_status;
    c_.transforms += n_transforms;
    c_.surfaces += n_surfaces;
    c_.clients_dropped_slow += dropped_slow;
    c_.clients_now = clients_.size();
    if (stopping) break;
  }
}

}  // namespace tofgate
