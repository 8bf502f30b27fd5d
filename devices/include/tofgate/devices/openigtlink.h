#pragma once
// OpenIGTLink (protocol v2 headers, OpenIGTLink 1.11 as Debian 12 ships it) for the stereo
// tracker - the path a real MicronTracker takes to a Linux workstation, through PlusServer
// (issue 14 §3). The library packs and unpacks the messages (and checks their CRC-64); the
// sockets, the framing checks and the timeouts are ours, so malformed input cannot hang or crash
// the client:
//  - the 58-byte header is checked (version 1 or 2, a printable type and name, a body of at
//    most max_body_bytes): otherwise the connection is closed with the reason;
//  - a body whose CRC does not match, an empty or short TRANSFORM/POSITION/TDATA body, or an
//    unknown type is skipped and counted (the framing is intact);
//  - STATUS is a keep-alive (PlusServer sends one every 0.25 s): it keeps the stream alive;
//  - no byte for timeout_s in the middle of a message: the stream is desynchronised - closed
//    and reconnected; no message at all for timeout_s: Lost, reconnected.
// Device names follow PlusServer ("Marker3ToTracker" -> tool "Marker3"); a device without the
// "ToTracker" suffix is another frame and ignored (counted). An exact identity matrix is
// PlusServer's invalid tool: MISSING. TRANSFORMs with one timestamp form one sample.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "tofgate/setup/mesh.h"
#include "tofgate/tracker/marker_source.h"

namespace tofgate {

struct IgtlCounters {
  std::uint64_t messages = 0, transforms = 0, positions = 0, tdata = 0, status = 0;
  std::uint64_t crc_errors = 0, malformed = 0, unknown_types = 0, other_frames = 0, identity_poses = 0;
  std::uint64_t connections = 0;
  std::string last_problem;
};

/// Push decoder of an OpenIGTLink byte stream (the socket reader, the tests and the fuzz
/// target feed it): decoded poses come out with their message time (s).
class IgtlDecoder {
 public:
  struct Pose {
    double t_s;
    ToolPose pose;
  };
  explicit IgtlDecoder(std::size_t max_body_bytes = 1 << 20);
  ~IgtlDecoder();
  /// Consumes bytes; appends decoded poses. False once the stream is broken (broken() says why;
  /// nothing more is decoded until reset()).
  bool feed(const std::uint8_t* data, std::size_t n, std::vector<Pose>* out);
  bool broken() const { return !problem_.empty(); }
  const std::string& problem() const { return problem_; }
  bool midMessage() const { return !buf_.empty(); }
  const IgtlCounters& counters() const { return c_; }
  void reset();

 private:
  void decodeOne(const std::uint8_t* msg, std::size_t header_and_body, std::vector<Pose>* out);
  std::size_t max_body_;
  std::vector<std::uint8_t> buf_;
  std::string problem_;
  IgtlCounters c_;
};

struct IgtlClientConfig {
  std::string host = "127.0.0.1";
  int port = 18944;
  bool request_tdata = false;  ///< send STT_TDATA after connecting (TDATA streams)
  double timeout_s = 1.0;
  std::size_t max_body_bytes = 1 << 20;
};

/// MarkerSource over OpenIGTLink (PlusServer's TRANSFORM / POSITION / TDATA).
class IgtlTracker : public MarkerSource {
 public:
  explicit IgtlTracker(IgtlClientConfig cfg);
  ~IgtlTracker() override;
  std::string name() const override;
  IgtlCounters igtlCounters() const;

 protected:
  bool doOpen(std::string* error) override;
  GrabResult doGrab(TrackerSample& out, std::string* error) override;
  void doClose() override;

 private:
  bool connectNow(std::string* error);
  void closeSocket();
  IgtlClientConfig cfg_;
  int fd_ = -1;
  IgtlDecoder dec_;
  std::vector<IgtlDecoder::Pose> pending_;
  double last_byte_s_ = 0;
  std::vector<std::string> last_tools_;  // tools of the previous complete sample
  std::uint64_t connections_ = 0;
  mutable std::mutex cmu_;
  IgtlCounters snapshot_;
};

/// Replays samples as PlusServer would: a TRANSFORM per OK tool (device "<Tool>ToTracker",
/// invalid tools not sent - PlusServer's default), or one TDATA per sample once the client
/// sent STT_TDATA (until STP_TDATA); STATUS every 0.25 s. Loopback only; one client at a time.
class IgtlServer {
 public:
  explicit IgtlServer(int port);  ///< binds 127.0.0.1:port (0: any free port); throws
  ~IgtlServer();
  int port() const { return port_; }
  /// Waits up to timeout_s for a client; true when one is connected.
  bool waitForClient(double timeout_s);
  bool connected() const { return client_ >= 0; }
  /// Sends the sample (and a STATUS if 0.25 s passed); reads the client's requests. False when
  /// the client went away.
  bool send(const TrackerSample& s);
  /// Keep-alives only (between samples, while waiting).
  bool idle();
  /// Raw bytes (tests: malformed input from a real process).
  bool sendRaw(const std::vector<std::uint8_t>& bytes);
  std::uint64_t messagesSent() const { return sent_; }

 private:
  bool pollClient();
  bool writeAll(const std::vector<std::uint8_t>& b);
  int listen_ = -1, client_ = -1, port_ = 0;
  bool tdata_ = false;
  double last_status_s_ = 0;
  std::uint64_t sent_ = 0;
  std::vector<std::uint8_t> in_;
};

/// Packed messages (the server and the tests).
std::vector<std::uint8_t> igtlTransformMessage(const std::string& device, const Eigen::Matrix4d& m, double t_s);
std::vector<std::uint8_t> igtlStatusMessage(double t_s);
/// A STATUS of a device (code: OpenIGTLink's status codes, 1 = OK, 13 = not ready, ...).
std::vector<std::uint8_t> igtlStatusMessage(double t_s, const std::string& device, int code, const std::string& text);
/// POLYDATA: the mesh's vertices (float32, the mesh's unit) and its triangles as polygons.
std::vector<std::uint8_t> igtlPolyDataMessage(const std::string& device, const setup::TriangleMesh& mesh, double t_s);
std::vector<std::uint8_t> igtlTdataMessage(const TrackerSample& s);
std::vector<std::uint8_t> igtlPositionMessage(const std::string& device, const ToolPose& p, double t_s);
std::vector<std::uint8_t> igtlStartTdataMessage(int resolution_ms);

}  // namespace tofgate
