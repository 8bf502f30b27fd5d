#pragma once
// Live gate stream on loopback TCP (a GateOutput): a server bound to 127.0.0.1 only; every
// connected client receives the header line, then one line per gate decision
// (formatGateLine: "t_s,roi,value_mm,phase_rad,gate,reason"). Off unless the operator gives
// a port. publish() never blocks the engine: a client that does not read is sent nothing
// until its socket drains (the lines are counted as dropped for it); a client that hangs up
// is removed.
#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "tofgate/gating/gate_output.h"

namespace tofgate {

class TcpGateStream : public GateOutput {
 public:
  /// port 0: any free port (see port()). Throws std::runtime_error if it cannot listen.
  explicit TcpGateStream(int port);
  ~TcpGateStream() override;
  TcpGateStream(const TcpGateStream&) = delete;
  TcpGateStream& operator=(const TcpGateStream&) = delete;

  std::string name() const override;
  void publish(const GateSample& s) override;
  int port() const { return port_; }
  size_t clients() const;
  std::uint64_t linesSent() const { return sent_; }
  std::uint64_t linesDropped() const { return dropped_; }

 private:
  void acceptLoop();
  int listen_fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<bool> with_prediction_{false};  ///< the last line had pred_mm: new clients' header says so
  std::thread thread_;
  mutable std::mutex mu_;
  std::vector<int> clients_;
  std::atomic<std::uint64_t> sent_{0}, dropped_{0};
};

}  // namespace tofgate
