#pragma once
// The monitored patient out to 3D Slicer over OpenIGTLink (issue 34 §7): a server on
// 127.0.0.1 only (like the gate stream; off unless a port is given) that every connected
// client (Slicer's OpenIGTLinkIF connects as a client) receives
//  - TRANSFORM "PatientToReference": the monitor's patient_from_reference of every frame whose
//    deviation is valid (breathing removed), in the room frame (IEC 61217 fixed system,
//    origin at the isocentre), millimetres - the matrix setup.json writes as
//    patient_from_reference_mm. Frames without a valid deviation send no transform (a
//    receiver keeps the last one: it must watch the STATUS);
//  - STATUS "PatientToReference" on every change of the monitor's state and once a second:
//    code 1 (OK) "tracking", 13 (not ready) "learning: ..." / "starting", 4 (not found)
//    "surface-not-matched: ..." - a new client gets the current one at once;
//  - POLYDATA "LiveSurface": the live surface (the patient's pixels when the segmentation found
//    them, else every valid pixel) as triangles in the room frame, mm, at surface_hz.
// The surface's room frame is the one the deviation was computed in
// (DeviationSample::camera_from_room_m). Message times are the frames' times (s). publish() runs on the engine thread
// and never waits for a client: it hands the result to the stream's own thread, which builds and packs the messages and
// writes them without blocking; a client whose unsent backlog exceeds max_backlog_bytes (it stopped reading) is
// disconnected and counted, the others go on.
#include <Eigen/Geometry>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "tofgate/engine/result_output.h"

namespace tofgate {

struct IgtlMonitorConfig {
  int port = 18944;         ///< OpenIGTLink's default; 0: any free port (see port())
  double surface_hz = 2.0;  ///< POLYDATA rate; 0: no surface
  std::string transform_device = "PatientToReference";
  std::string surface_device = "LiveSurface";
  std::size_t max_clients = 4;
  std::size_t max_backlog_bytes = 16u << 20;
};

struct IgtlMonitorCounters {
  std::uint64_t transforms = 0, surfaces = 0, statuses = 0;  ///< messages packed (sent to every client)
  std::uint64_t clients_accepted = 0, clients_refused = 0, clients_dropped_slow = 0;
  std::uint64_t transforms_coalesced = 0;  ///< frames whose transform was overtaken before it was sent
  std::size_t clients_now = 0;
};

class IgtlMonitorStream : public ResultOutput {
 public:
  /// Throws std::runtime_error when it cannot listen.
  explicit IgtlMonitorStream(IgtlMonitorConfig cfg);
  ~IgtlMonitorStream() override;
  IgtlMonitorStream(const IgtlMonitorStream&) = delete;
  IgtlMonitorStream& operator=(const IgtlMonitorStream&) = delete;

  int port() const { return port_; }
  std::string name() const override;
  /// On the engine thread (Engine::addResultOutput): results without a deviation are ignored.
  void publish(const ResultPtr& r) override;
  IgtlMonitorCounters counters() const;

 private:
  struct Client;
  void loop();
  void broadcast(const std::vector<std::uint8_t>& msg);
  std::vector<std::uint8_t> statusMessage(double t_s) const;

  IgtlMonitorConfig cfg_;
  int listen_fd_ = -1, wake_fd_ = -1, port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  mutable std::mutex mu_;
  // Handed over by publish() (under mu_).
  struct PendingTransform {
    double t_s;
    Eigen::Matrix4d m;
  };
  std::deque<PendingTransform> transforms_;
  ResultPtr surface_;  ///< the latest result whose surface is due
  double last_surface_t_ = -1e300;
  setup::MonitorState state_ = setup::MonitorState::Starting;
  std::string state_text_ = "starting";
  bool state_changed_ = true;
  double state_t_ = 0;
  IgtlMonitorCounters c_;
  std::vector<std::unique_ptr<Client>> clients_;  ///< the stream's thread only
};

}  // namespace tofgate
