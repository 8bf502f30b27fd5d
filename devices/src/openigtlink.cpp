// OpenIGTLink client, server and decoder (issue 14 §3). The library's headers stay in this file.
#include "tofgate/devices/openigtlink.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <igtlMessageHeader.h>
#include <igtlPolyDataMessage.h>
#include <igtlPositionMessage.h>
#include <igtlStatusMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>

namespace tofgate {

namespace {

constexpr std::size_t kHeader = 58;        // IGTL_HEADER_SIZE: version 2, type 12, name 20, time 8, size 8, crc 8
constexpr std::size_t kTdataElement = 70;  // name 20, type 1, reserved 1, 12 floats

std::uint64_t be64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}

std::string field(const std::uint8_t* p, std::size_t n) {
  std::size_t len = 0;
  while (len < n && p[len] != 0) ++len;
  return std::string(reinterpret_cast<const char*>(p), len);
}

bool printable(const std::string& s) {
  for (unsigned char c : s)
    if (c < 0x20 || c > 0x7e) return false;
  return true;
}

const std::string kSuffix = "ToTracker";

void splitTime(double t_s, unsigned* sec, unsigned* frac) {
  const double s = std::floor(std::max(0.0, t_s));
  *sec = static_cast<unsigned>(s);
  *frac = static_cast<unsigned>(std::min(4294967295.0, std::round((t_s - s) * 4294967296.0)));
}

void toIgtl(const Eigen::Matrix4d& m, igtl::Matrix4x4& out) {
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out[r][c] = static_cast<float>(m(r, c));
}

std::vector<std::uint8_t> packed(igtl::MessageBase* msg) {
  msg->Pack();
  const auto* p = static_cast<const std::uint8_t*>(msg->GetPackPointer());
  return std::vector<std::uint8_t>(p, p + msg->GetPackSize());
}

double nowS() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// Decoder

IgtlDecoder::IgtlDecoder(std::size_t max_body_bytes) : max_body_(max_body_bytes) {}
IgtlDecoder::~IgtlDecoder() = default;

void IgtlDecoder::reset() {
  buf_.clear();
  problem_.clear();
}

bool IgtlDecoder::feed(const std::uint8_t* data, std::size_t n, std::vector<Pose>* out) {
  if (broken()) return false;
  // Decode in place when nothing is buffered (the common case: whole messages per read); only
  // an incomplete tail is copied.
  const bool direct = buf_.empty();
  if (!direct) buf_.insert(buf_.end(), data, data + n);
  const std::uint8_t* base = direct ? data : buf_.data();
  const std::size_t size = direct ? n : buf_.size();
  std::size_t pos = 0;
  while (size - pos >= kHeader) {
    const std::uint8_t* h = base + pos;
    const unsigned version = (h[0] << 8) | h[1];
    const std::string type = field(h + 2, 12), device = field(h + 14, 20);
    const std::uint64_t body = be64(h + 42);
    if (version != 1 && version != 2) {
      problem_ = "bad OpenIGTLink header (version " + std::to_string(version) + "): stream desynchronised";
    } else if (type.empty() || !printable(type) || !printable(device)) {
      problem_ = "bad OpenIGTLink header (unprintable type or device name): stream desynchronised";
    } else if (body > max_body_) {
      problem_ = "OpenIGTLink " + type + " message of " + std::to_string(body) + " bytes (limit " +
                 std::to_string(max_body_) + ")";
    }
    if (broken()) {
      c_.last_problem = problem_;
      buf_.clear();
      return false;
    }
    if (size - pos < kHeader + body) break;  // wait for the rest
    decodeOne(h, kHeader + static_cast<std::size_t>(body), out);
    pos += kHeader + static_cast<std::size_t>(body);
  }
  if (direct) buf_.assign(data + pos, data + n);
  else buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(pos));
  return true;
}

void IgtlDecoder::decodeOne(const std::uint8_t* msg, std::size_t total, std::vector<Pose>* out) {
  ++c_.messages;
  const std::string type = field(msg + 2, 12), device = field(msg + 14, 20);
  const std::size_t body = total - kHeader;
  const std::uint64_t ts = be64(msg + 34);
  const double t = static_cast<double>(ts >> 32) + static_cast<double>(ts & 0xffffffffu) / 4294967296.0;
  auto problem = [&](std::uint64_t& counter, const std::string& why) {
    ++counter;
    c_.last_problem = type + " '" + device + "': " + why;
  };
  auto unpackInto = [&](igtl::MessageBase* m) {
    igtl::MessageHeader::Pointer hdr = igtl::MessageHeader::New();
    hdr->InitPack();
    std::memcpy(hdr->GetPackPointer(), msg, kHeader);
    hdr->Unpack();
    m->SetMessageHeader(hdr);
    m->AllocatePack();
    // The library sizes the body from the header it was given (its version 2 extended header
    // counts differently): never copy more than it allocated. Found by fuzz_igtl (a heap
    // buffer overflow in this memcpy).
    if (static_cast<std::size_t>(m->GetPackBodySize()) != body) return false;
    std::memcpy(m->GetPackBodyPointer(), msg + kHeader, body);
    return (m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY) != 0;
  };
  auto emit = [&](const std::string& name, const Eigen::Matrix4d& m) {
    if (name.size() <= kSuffix.size() || name.compare(name.size() - kSuffix.size(), kSuffix.size(), kSuffix) != 0) {
      ++c_.other_frames;  // e.g. ProbeToReference: another frame
      return;
    }
    Pose p{t, {}};
    p.pose.tool = name.substr(0, name.size() - kSuffix.size());
    if (m == Eigen::Matrix4d::Identity()) {
      ++c_.identity_poses;  // PlusServer's invalid tool
      p.pose.status = ToolStatus::Missing;
    } else if (poseFromMatrix(m, &p.pose.p_mm, &p.pose.q)) {
      p.pose.status = ToolStatus::Ok;
    } else {
      problem(c_.malformed, "not a rigid transform (NaN, scaled or sheared)");
      p.pose.status = ToolStatus::Missing;
    }
    out->push_back(std::move(p));
  };
  if (type == "STATUS") {
    ++c_.status;
  } else if (type == "TRANSFORM") {
    if (body != 48) return problem(c_.malformed, "body of " + std::to_string(body) + " bytes, not 48");
    igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
    if (!unpackInto(m)) return problem(c_.crc_errors, "CRC mismatch: skipped");
    igtl::Matrix4x4 a;
    m->GetMatrix(a);
    Eigen::Matrix4d M;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = a[r][c];
    ++c_.transforms;
    emit(device, M);
  } else if (type == "POSITION") {
    if (body != 28) return problem(c_.malformed, "body of " + std::to_string(body) + " bytes, not 28");
    igtl::PositionMessage::Pointer m = igtl::PositionMessage::New();
    if (!unpackInto(m)) return problem(c_.crc_errors, "CRC mismatch: skipped");
    float pos[3], q[4];  // q: x, y, z, w
    m->GetPosition(pos);
    m->GetQuaternion(q);
    Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
    const Eigen::Quaterniond qq(q[3], q[0], q[1], q[2]);
    if (std::isfinite(qq.norm()) && qq.norm() > 0.5) M.topLeftCorner<3, 3>() = qq.normalized().toRotationMatrix();
    else M(0, 0) = NAN;
    M.topRightCorner<3, 1>() = Eigen::Vector3d(pos[0], pos[1], pos[2]);
    ++c_.positions;
    emit(device, M);
  } else if (type == "TDATA") {
    if (body == 0 || body % kTdataElement != 0)
      return problem(c_.malformed, "body of " + std::to_string(body) + " bytes, not a multiple of 70");
    igtl::TrackingDataMessage::Pointer m = igtl::TrackingDataMessage::New();
    if (!unpackInto(m)) return problem(c_.crc_errors, "CRC mismatch: skipped");
    ++c_.tdata;
    for (int i = 0; i < m->GetNumberOfTrackingDataElements(); ++i) {
      igtl::TrackingDataElement::Pointer e;
      m->GetTrackingDataElement(i, e);
      igtl::Matrix4x4 a;
      e->GetMatrix(a);
      Eigen::Matrix4d M;
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) M(r, c) = a[r][c];
      const std::string name = e->GetName();
      if (!printable(name)) {
        problem(c_.malformed, "unprintable element name");
        continue;
      }
      emit(name, M);
    }
  } else {
    problem(c_.unknown_types, "unknown message type: skipped");
  }
}

// ---------------------------------------------------------------------------------------------
// Messages

std::vector<std::uint8_t> igtlTransformMessage(const std::string& device, const Eigen::Matrix4d& m, double t_s) {
  igtl::TransformMessage::Pointer msg = igtl::TransformMessage::New();
  msg->SetDeviceName(device.c_str());
  igtl::Matrix4x4 a;
  toIgtl(m, a);
  msg->SetMatrix(a);
  unsigned sec, frac;
  splitTime(t_s, &sec, &frac);
  msg->SetTimeStamp(sec, frac);
  return packed(msg);
}

std::vector<std::uint8_t> igtlPositionMessage(const std::string& device, const ToolPose& p, double t_s) {
  igtl::PositionMessage::Pointer msg = igtl::PositionMessage::New();
  msg->SetDeviceName(device.c_str());
  msg->SetPackType(igtl::PositionMessage::ALL);
  msg->SetPosition(static_cast<float>(p.p_mm.x()), static_cast<float>(p.p_mm.y()), static_cast<float>(p.p_mm.z()));
  msg->SetQuaternion(static_cast<float>(p.q.x()), static_cast<float>(p.q.y()), static_cast<float>(p.q.z()),
                     static_cast<float>(p.q.w()));
  unsigned sec, frac;
  splitTime(t_s, &sec, &frac);
  msg->SetTimeStamp(sec, frac);
  return packed(msg);
}

std::vector<std::uint8_t> igtlStatusMessage(double t_s) { return igtlStatusMessage(t_s, "", 1, ""); }

std::vector<std::uint8_t> igtlStatusMessage(double t_s, const std::string& device, int code, const std::string& text) {
  igtl::StatusMessage::Pointer msg = igtl::StatusMessage::New();
  msg->SetDeviceName(device.c_str());
  msg->SetCode(code);
  msg->SetSubCode(0);
  msg->SetErrorName("");
  msg->SetStatusString(text.c_str());
  unsigned sec, frac;
  splitTime(t_s, &sec, &frac);
  msg->SetTimeStamp(sec, frac);
  return packed(msg);
}

std::vector<std::uint8_t> igtlPolyDataMessage(const std::string& device, const setup::TriangleMesh& mesh, double t_s) {
  igtl::PolyDataMessage::Pointer msg = igtl::PolyDataMessage::New();
  msg->SetDeviceName(device.c_str());
  igtl::PolyDataPointArray::Pointer points = igtl::PolyDataPointArray::New();
  points->SetNumberOfPoints(static_cast<int>(mesh.vertices.size()));
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d& v = mesh.vertices[i];
    points->SetPoint(static_cast<unsigned>(i), static_cast<float>(v.x()), static_cast<float>(v.y()),
                     static_cast<float>(v.z()));
  }
  igtl::PolyDataCellArray::Pointer polygons = igtl::PolyDataCellArray::New();
  for (const auto& t : mesh.triangles) {
    igtlUint32 cell[3] = {static_cast<igtlUint32>(t[0]), static_cast<igtlUint32>(t[1]), static_cast<igtlUint32>(t[2])};
    polygons->AddCell(3, cell);
  }
  msg->SetPoints(points);
  msg->SetPolygons(polygons);
  unsigned sec, frac;
  splitTime(t_s, &sec, &frac);
  msg->SetTimeStamp(sec, frac);
  return packed(msg);
}

std::vector<std::uint8_t> igtlTdataMessage(const TrackerSample& s) {
  igtl::TrackingDataMessage::Pointer msg = igtl::TrackingDataMessage::New();
  msg->SetDeviceName("Tracker");
  for (const ToolPose& p : s.tools) {
    if (!p.ok()) continue;
    igtl::TrackingDataElement::Pointer e = igtl::TrackingDataElement::New();
    e->SetName((p.tool + kSuffix).c_str());
    e->SetType(igtl::TrackingDataElement::TYPE_6D);
    igtl::Matrix4x4 a;
    toIgtl(p.matrix(), a);
    e->SetMatrix(a);
    msg->AddTrackingDataElement(e);
  }
  unsigned sec, frac;
  splitTime(s.t_s, &sec, &frac);
  msg->SetTimeStamp(sec, frac);
  return packed(msg);
}

std::vector<std::uint8_t> igtlStartTdataMessage(int resolution_ms) {
  igtl::StartTrackingDataMessage::Pointer msg = igtl::StartTrackingDataMessage::New();
  msg->SetDeviceName("tofgate");
  msg->SetResolution(resolution_ms);
  msg->SetCoordinateName("Tracker");
  return packed(msg);
}

// ---------------------------------------------------------------------------------------------
// Client

IgtlTracker::IgtlTracker(IgtlClientConfig cfg) : cfg_(std::move(cfg)), dec_(cfg_.max_body_bytes) {}

IgtlTracker::~IgtlTracker() { stop(); }

std::string IgtlTracker::name() const { return "OpenIGTLink " + cfg_.host + ":" + std::to_string(cfg_.port); }

IgtlCounters IgtlTracker::igtlCounters() const {
  std::lock_guard<std::mutex> lk(cmu_);
  return snapshot_;
}

void IgtlTracker::closeSocket() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  dec_.reset();
  pending_.clear();
}

bool IgtlTracker::connectNow(std::string* error) {
  closeSocket();
  addrinfo hints{}, *res = nullptr;
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  if (getaddrinfo(cfg_.host.c_str(), std::to_string(cfg_.port).c_str(), &hints, &res) != 0 || !res) {
    *error = "cannot resolve " + cfg_.host;
    return false;
  }
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  int rc = fd_ < 0 ? -1 : ::connect(fd_, res->ai_addr, res->ai_addrlen);
  freeaddrinfo(res);
  if (rc != 0 && errno == EINPROGRESS) {
    pollfd p{fd_, POLLOUT, 0};
    int err = 0;
    socklen_t len = sizeof err;
    if (::poll(&p, 1, static_cast<int>(cfg_.timeout_s * 1000)) == 1 &&
        getsockopt(fd_, SOL_SOCKET, SO_ERROR, &err, &len) == 0 && err == 0)
      rc = 0;
    else errno = err ? err : ETIMEDOUT;
  }
  if (rc != 0) {
    *error = name() + ": " + std::strerror(errno);
    closeSocket();
    return false;
  }
  const int one = 1;
  setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  ++connections_;
  last_byte_s_ = nowS();
  if (cfg_.request_tdata) {
    const auto m = igtlStartTdataMessage(25);
    if (::send(fd_, m.data(), m.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(m.size())) {
      *error = name() + ": cannot send STT_TDATA";
      closeSocket();
      return false;
    }
  }
  return true;
}

bool IgtlTracker::doOpen(std::string* error) { return connectNow(error); }

void IgtlTracker::doClose() { closeSocket(); }

MarkerSource::GrabResult IgtlTracker::doGrab(TrackerSample& out, std::string* error) {
  if (fd_ < 0 && !connectNow(error)) return GrabResult::Lost;
  auto publish = [&] {
    std::lock_guard<std::mutex> lk(cmu_);
    snapshot_ = dec_.counters();
    snapshot_.connections = connections_;
  };
  // A sample: the poses with the first pending timestamp, once a later timestamp arrived, or
  // every tool of the previous sample is there, or 50 ms passed.
  auto takeSample = [&](bool force) {
    if (pending_.empty()) return false;
    const double t = pending_.front().t_s;
    std::size_t n = 0;
    while (n < pending_.size() && pending_[n].t_s == t) ++n;
    bool complete = force || n < pending_.size();
    if (!complete && !last_tools_.empty()) {
      complete = true;
      for (const std::string& tool : last_tools_) {
        bool have = false;
        for (std::size_t k = 0; k < n && !have; ++k) have = pending_[k].pose.tool == tool;
        complete = complete && have;
      }
    }
    if (!complete) return false;
    out.t_s = t;
    out.tools.clear();
    last_tools_.clear();
    for (std::size_t k = 0; k < n; ++k) {
      if (out.find(pending_[k].pose.tool)) continue;  // a repeated tool: the first one counts
      last_tools_.push_back(pending_[k].pose.tool);
      out.tools.push_back(std::move(pending_[k].pose));
    }
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
    return true;
  };
  if (takeSample(false)) return GrabResult::Sample;
  const double deadline = nowS() + 0.1;
  std::uint8_t buf[65536];
  while (nowS() < deadline) {
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, 10);
    if (r < 0 && errno != EINTR) {
      *error = name() + ": " + std::strerror(errno);
      closeSocket();
      return GrabResult::Lost;
    }
    if (r > 0) {
      const ssize_t k = ::recv(fd_, buf, sizeof buf, 0);
      if (k == 0 || (k < 0 && errno != EAGAIN && errno != EINTR)) {
        *error = name() + (k == 0 ? ": the server closed the connection" : std::string(": ") + std::strerror(errno));
        publish();
        closeSocket();
        return GrabResult::Lost;
      }
      if (k > 0) {
        last_byte_s_ = nowS();
        if (!dec_.feed(buf, static_cast<std::size_t>(k), &pending_)) {
          *error = name() + ": " + dec_.problem() + "; reconnecting";
          publish();
          closeSocket();
          return GrabResult::Lost;
        }
        publish();
        if (takeSample(false)) return GrabResult::Sample;
      }
    }
    if (!pending_.empty() && nowS() - last_byte_s_ > 0.05 && takeSample(true)) return GrabResult::Sample;
    if (nowS() - last_byte_s_ > cfg_.timeout_s) {
      *error =
          name() + (dec_.midMessage() ? ": timeout in the middle of a message (stream desynchronised); reconnecting"
                                      : ": no data (not even a STATUS keep-alive) for " +
                                            std::to_string(static_cast<int>(cfg_.timeout_s * 1000)) + " ms");
      publish();
      closeSocket();
      return GrabResult::Lost;
    }
  }
  return GrabResult::Again;
}

// ---------------------------------------------------------------------------------------------
// Server

IgtlServer::IgtlServer(int port) {
  listen_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_ < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
  const int one = 1;
  setsockopt(listen_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);  // loopback only
  if (::bind(listen_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_, 1) != 0) {
    const std::string e = std::strerror(errno);
    ::close(listen_);
    throw std::runtime_error("cannot listen on 127.0.0.1:" + std::to_string(port) + ": " + e);
  }
  socklen_t len = sizeof a;
  getsockname(listen_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
}

IgtlServer::~IgtlServer() {
  if (client_ >= 0) ::close(client_);
  if (listen_ >= 0) ::close(listen_);
}

bool IgtlServer::waitForClient(double timeout_s) {
  if (client_ >= 0) return true;
  pollfd p{listen_, POLLIN, 0};
  if (::poll(&p, 1, static_cast<int>(timeout_s * 1000)) != 1) return false;
  client_ = ::accept4(listen_, nullptr, nullptr, SOCK_CLOEXEC);
  if (client_ < 0) return false;
  const int one = 1;
  setsockopt(client_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  tdata_ = false;
  in_.clear();
  last_status_s_ = 0;
  return true;
}

bool IgtlServer::writeAll(const std::vector<std::uint8_t>& b) {
  std::size_t off = 0;
  while (off < b.size()) {
    const ssize_t k = ::send(client_, b.data() + off, b.size() - off, MSG_NOSIGNAL);
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) {
      ::close(client_);
      client_ = -1;
      return false;
    }
    off += static_cast<std::size_t>(k);
  }
  return true;
}

bool IgtlServer::pollClient() {
  if (client_ < 0) return false;
  for (;;) {
    pollfd p{client_, POLLIN, 0};
    if (::poll(&p, 1, 0) != 1) break;
    std::uint8_t buf[4096];
    const ssize_t k = ::recv(client_, buf, sizeof buf, 0);
    if (k <= 0) {
      ::close(client_);
      client_ = -1;
      return false;
    }
    in_.insert(in_.end(), buf, buf + k);
  }
  // The client's requests: STT_TDATA / STP_TDATA (anything else is read and ignored).
  while (in_.size() >= kHeader) {
    const std::uint64_t body = be64(in_.data() + 42);
    if (body > (1u << 16)) {  // not OpenIGTLink: drop the client
      ::close(client_);
      client_ = -1;
      return false;
    }
    if (in_.size() < kHeader + body) break;
    const std::string type = field(in_.data() + 2, 12);
    if (type == "STT_TDATA") tdata_ = true;
    if (type == "STP_TDATA") tdata_ = false;
    in_.erase(in_.begin(), in_.begin() + static_cast<std::ptrdiff_t>(kHeader + body));
  }
  return true;
}

bool IgtlServer::idle() {
  if (!pollClient()) return false;
  const double now = nowS();
  if (now - last_status_s_ >= 0.25) {
    last_status_s_ = now;
    if (!writeAll(igtlStatusMessage(0))) return false;
    ++sent_;
  }
  return true;
}

bool IgtlServer::send(const TrackerSample& s) {
  if (!idle()) return false;
  std::vector<std::uint8_t> out;
  if (tdata_) {
    bool any = false;
    for (const ToolPose& p : s.tools) any = any || p.ok();
    if (!any) return true;  // an empty TDATA is malformed
    out = igtlTdataMessage(s);
    ++sent_;
  } else {
    for (const ToolPose& p : s.tools) {
      if (!p.ok()) continue;  // PlusServer's default: invalid tools are not sent
      const auto m = igtlTransformMessage(p.tool + kSuffix, p.matrix(), s.t_s);
      out.insert(out.end(), m.begin(), m.end());
      ++sent_;
    }
  }
  return writeAll(out);
}

bool IgtlServer::sendRaw(const std::vector<std::uint8_t>& bytes) { return client_ >= 0 && writeAll(bytes); }

}  // namespace tofgate
