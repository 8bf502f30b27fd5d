#include "tofgate/devices/tcp_gate_stream.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace tofgate {

TcpGateStream::TcpGateStream(int port) {
  if (port < 0 || port > 65535) throw std::runtime_error("gate stream: port must be 0..65535");
  listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) throw std::runtime_error(std::string("gate stream: socket: ") + std::strerror(errno));
  int one = 1;
  ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);  // loopback only, never the room network
  if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) < 0 || ::listen(listen_fd_, 8) < 0) {
    const std::string err = std::strerror(errno);
    ::close(listen_fd_);
    throw std::runtime_error("gate stream: cannot listen on 127.0.0.1:" + std::to_string(port) + ": " + err);
  }
  socklen_t len = sizeof a;
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
  thread_ = std::thread([this] { acceptLoop(); });
}

TcpGateStream::~TcpGateStream() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  ::close(listen_fd_);
  std::lock_guard<std::mutex> lk(mu_);
  for (int c : clients_) ::close(c);
}

std::string TcpGateStream::name() const { return "tcp://127.0.0.1:" + std::to_string(port_); }

size_t TcpGateStream::clients() const {
  std::lock_guard<std::mutex> lk(mu_);
  return clients_.size();
}

void TcpGateStream::acceptLoop() {
  while (!stop_) {
    pollfd p{listen_fd_, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    const int c = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (c < 0) continue;
    const char* h = gateLineHeader(with_prediction_);
    ::send(c, h, std::strlen(h), MSG_DONTWAIT | MSG_NOSIGNAL);
    std::lock_guard<std::mutex> lk(mu_);
    clients_.push_back(c);
  }
}

void TcpGateStream::publish(const GateSample& s) {
  const std::string line = formatGateLine(s);
  with_prediction_ = s.predicting;
  std::lock_guard<std::mutex> lk(mu_);
  for (size_t i = 0; i < clients_.size();) {
    const ssize_t n = ::send(clients_[i], line.data(), line.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n == static_cast<ssize_t>(line.size())) {
      ++sent_;
    } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      ++dropped_;  // the client is not reading; it misses this line
    } else if (n >= 0) {
      // A partial line would corrupt the stream for this client: drop the client.
      ::close(clients_[i]);
      clients_.erase(clients_.begin() + i);
      continue;
    } else {
      ::close(clients_[i]);
      clients_.erase(clients_.begin() + i);
      continue;
    }
    ++i;
  }
}

}  // namespace tofgate
