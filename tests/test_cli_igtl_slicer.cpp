// The monitored patient out to 3D Slicer over OpenIGTLink (issue 34 §7), with libOpenIGTLink's
// own client classes as the outside peer - what Slicer's OpenIGTLinkIF does: connect, read each
// header, unpack each body with the library's CRC-64 check.
#include <igtlClientSocket.h>
#include <igtlMessageHeader.h>
#include <igtlPolyDataMessage.h>
#include <igtlStatusMessage.h>
#include <igtlTransformMessage.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <sstream>
#include <thread>

#include "cli_test_util.h"
#include "tofgate/devices/igtl_monitor_stream.h"
#include "tofgate/planning/dicom_rt.h"
#include "tofgate/setup/room_frame.h"
#include "tofgate/setup/setup_files.h"

using namespace tofgate;
using namespace tofgate::clitest;

namespace {

const std::string kDicom = std::string(TOFGATE_TEST_DATA) + "/dicom";
const std::string kRtss = kDicom + "/rtss.dcm";
const std::string kPlan = kDicom + "/rtplan.dcm";

struct Received {
  struct Transform {
    double t_s;
    Eigen::Matrix4d m;
  };
  std::vector<Transform> transforms;
  struct Status {
    int code;
    std::string text;
  };
  std::vector<Status> statuses;
  struct Surface {
    double t_s;
    std::vector<Eigen::Vector3d> points;
    std::vector<std::array<unsigned, 3>> triangles;
    bool indices_ok = true;
  };
  std::vector<Surface> surfaces;
  int crc_failures = 0, other = 0;
};

double timeOf(igtl::MessageBase* m) {
  igtl::TimeStamp::Pointer ts = igtl::TimeStamp::New();
  m->GetTimeStamp(ts);
  return ts->GetTimeStamp();
}

/// Connects (retrying for up to connect_s) and reads until the server closes or for at most
/// max_s. Every body is unpacked with the CRC check (Unpack(1)).
Received receiveFromServer(int port, double connect_s, double max_s) {
  Received got;
  igtl::ClientSocket::Pointer sock = igtl::ClientSocket::New();
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  while (sock->ConnectToServer("127.0.0.1", port) != 0) {
    if (elapsed() > connect_s) return got;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  sock->SetReceiveTimeout(3000);
  while (elapsed() < max_s) {
    igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
    h->InitPack();
    if (sock->Receive(h->GetPackPointer(), h->GetPackSize()) != h->GetPackSize()) break;  // closed
    h->Unpack();
    const std::string type = h->GetDeviceType(), name = h->GetDeviceName();
    auto body = [&](igtl::MessageBase* m) {
      m->SetMessageHeader(h);
      m->AllocatePack();
      if (sock->Receive(m->GetPackBodyPointer(), m->GetPackBodySize()) != m->GetPackBodySize()) return false;
      if (!(m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY)) {
        ++got.crc_failures;
        return false;
      }
      return true;
    };
    if (type == "TRANSFORM") {
      igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
      if (!body(m)) continue;
      EXPECT_EQ(name, "PatientToReference");
      igtl::Matrix4x4 a;
      m->GetMatrix(a);
      Eigen::Matrix4d M;
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) M(r, c) = a[r][c];
      got.transforms.push_back({timeOf(m), M});
    } else if (type == "STATUS") {
      igtl::StatusMessage::Pointer m = igtl::StatusMessage::New();
      if (!body(m)) continue;
      EXPECT_EQ(name, "PatientToReference");
      got.statuses.push_back({m->GetCode(), m->GetStatusString()});
    } else if (type == "POLYDATA") {
      igtl::PolyDataMessage::Pointer m = igtl::PolyDataMessage::New();
      if (!body(m)) continue;
      EXPECT_EQ(name, "LiveSurface");
      Received::Surface s;
      s.t_s = timeOf(m);
      igtl::PolyDataPointArray::Pointer pts = m->GetPoints();
      for (int i = 0; pts && i < pts->GetNumberOfPoints(); ++i) {
        igtlFloat32 p[3];
        pts->GetPoint(static_cast<unsigned>(i), p);
        s.points.emplace_back(p[0], p[1], p[2]);
      }
      igtl::PolyDataCellArray::Pointer polys = m->GetPolygons();
      for (unsigned i = 0; polys && i < polys->GetNumberOfCells(); ++i) {
        if (polys->GetCellSize(i) != 3) {
          s.indices_ok = false;
          continue;
        }
        igtlUint32 c[3];
        polys->GetCell(i, c);
        for (igtlUint32 v : c) s.indices_ok = s.indices_ok && v < s.points.size();
        s.triangles.push_back({c[0], c[1], c[2]});
      }
      got.surfaces.push_back(std::move(s));
    } else {
      ++got.other;
      sock->Skip(static_cast<int>(h->GetBodySizeToRead()), 0);
    }
  }
  sock->CloseSocket();
  return got;
}

}  // namespace

TEST(CliIgtlSlicer, MonitorServesPatientToReferenceAndTheLiveSurfaceToAnOpenIGTLinkClient) {
  const std::string dir = test::freshDir("igtl_slicer");
  const std::string rec = dir + "/patient";
  Result s = cli("simulate " + rec + " --structure " + kRtss + " --plan " + kPlan +
                 " --shift-mm 2,-3,1.5 --rotate-deg 0.5,-0.5,1 --seconds 14 --fps 20 --seed 23");
  ASSERT_EQ(s.code, 0) << s.err;
  const std::string ref = " --reference " + kRtss + " --plan " + kPlan + " --room " + rec + "/room.json";
  Result su = cli("setup " + rec + ref + " --frames 10 --out " + dir + "/setup.json");
  ASSERT_EQ(su.code, 0) << su.err;
  const Eigen::Isometry3d setup_pose = setup::readSetupJson(dir + "/setup.json");

  // 1. The live stream from `monitor` (the recording in real time), received by libOpenIGTLink.
  const int port = freeLoopbackPort();
  const std::string cmd = std::string(TOFGATE_CLI) + " monitor " + rec + ref + " --setup " + dir +
                          "/setup.json --igtl-port " + std::to_string(port) + " --igtl-surface-hz 2 >" + dir +
                          "/monitor.out 2>" + dir + "/monitor.err &";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const Received got = receiveFromServer(port, 10.0, 60.0);
  // The monitor has ended (it closed the connection at the recording's end): its summary.
  std::string out, e;
  for (int i = 0; i < 200 && (out.empty() || out.back() != '\n' || out.find("\"command\"") == std::string::npos); ++i) {
    readWholeFile(dir + "/monitor.out", out, &e);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  Result m;
  m.out = out;
  const Json summary = m.last();
  std::printf("OpenIGTLink: %zu transforms, %zu statuses, %zu surfaces, %d CRC failures, %d other\n",
              got.transforms.size(), got.statuses.size(), got.surfaces.size(), got.crc_failures, got.other);
  EXPECT_EQ(got.crc_failures, 0);
  EXPECT_EQ(got.other, 0);
  ASSERT_TRUE(summary.find("igtl") != nullptr) << out;
  EXPECT_EQ(summary.at("igtl").at("clients").number(), 1);
  EXPECT_EQ(summary.at("igtl").at("transforms").number(), static_cast<double>(got.transforms.size()));

  // The state first: not ready while the breathing is learned (10 s), then OK "tracking".
  ASSERT_GE(got.statuses.size(), 2u);
  EXPECT_EQ(got.statuses.front().code, 13) << got.statuses.front().text;
  bool tracking = false;
  for (const auto& st : got.statuses) tracking = tracking || (st.code == 1 && st.text == "tracking");
  EXPECT_TRUE(tracking);

  // A transform per tracked frame (about 4 s x 20 fps after learning), each the deviation the
  // gate stream reports for that frame (its dev_* lines, 4 decimals) within 1e-3 mm / degree.
  ASSERT_GE(got.transforms.size(), 40u);
  // The gate stream names, per frame, the channel that decides (dev_long, dev_mag, ...).
  std::map<long, std::map<std::string, double>> dev;  // frame (t * 20) -> channel -> value
  for (const auto& f : gateStreamLines(out)) {
    if (f.size() >= 3 && f[1].rfind("dev_", 0) == 0 && !f[2].empty())
      dev[std::lround(std::stod(f[0]) * 20)][f[1]] = std::stod(f[2]);
  }
  const char* names[7] = {"dev_lat", "dev_long", "dev_vert", "dev_pitch", "dev_roll", "dev_yaw", "dev_mag"};
  size_t compared = 0;
  double worst_stream = 0, worst_setup_mm = 0, worst_setup_deg = 0;
  for (const auto& t : got.transforms) {
    Eigen::Isometry3d T;
    T.matrix() = t.m;
    const setup::Pose6 p = setup::toPose6(T);
    const double v[7] = {p.lat_mm, p.long_mm, p.vert_mm, p.pitch_deg, p.roll_deg, p.yaw_deg, T.translation().norm()};
    auto it = dev.find(std::lround(t.t_s * 20));
    if (it != dev.end()) {
      for (int k = 0; k < 7; ++k) {
        auto c = it->second.find(names[k]);
        if (c != it->second.end()) worst_stream = std::max(worst_stream, std::fabs(v[k] - c->second));
      }
      ++compared;
    }
    // The patient does not move after the setup: the same pose as setup.json, within the
    // monitor's per-frame accuracy (the isocentre's displacement, the rotation angle).
    const Eigen::Isometry3d d = setup_pose.inverse() * T;
    worst_setup_mm = std::max(worst_setup_mm, d.translation().norm());
    worst_setup_deg = std::max(worst_setup_deg, setup::rotationAngleDeg(d));
  }
  std::printf("transforms: %zu compared with the gate stream, worst %.5f; from setup.json worst %.3f mm, %.3f deg\n",
              compared, worst_stream, worst_setup_mm, worst_setup_deg);
  EXPECT_GE(compared, got.transforms.size() * 9 / 10);
  EXPECT_LT(worst_stream, 1e-3);
  EXPECT_LT(worst_setup_mm, 0.6);
  EXPECT_LT(worst_setup_deg, 0.3);

  // The live surface at 2 Hz: triangles in the room frame (mm) that, taken back by the
  // transform of their frame, lie on the reference (the planning CT's BODY).
  ASSERT_GE(got.surfaces.size(), 4u);
  const planning::Plan plan = planning::readPlan(kPlan);
  const planning::Reference body = planning::loadReference(kRtss, &plan);
  const Received::Surface& last = got.surfaces.back();
  EXPECT_TRUE(last.indices_ok);
  EXPECT_GT(last.points.size(), 2000u);
  EXPECT_GT(last.triangles.size(), 2000u);
  Eigen::Isometry3d T_last = setup_pose;
  for (const auto& t : got.transforms)
    if (t.t_s <= last.t_s + 1e-6) T_last.matrix() = t.m;
  // The points within the CT's longitudinal extent (the simulated body goes on past both ends
  // of the planning CT, as a real one does; the surface sent is all of it).
  Eigen::Vector3d lo, hi;
  body.mesh.bounds(&lo, &hi);
  std::vector<double> dist;
  for (size_t i = 0; i < last.points.size(); i += std::max<size_t>(1, last.points.size() / 400)) {
    const Eigen::Vector3d q = T_last.inverse() * last.points[i];
    if (q.y() < lo.y() + 10 || q.y() > hi.y() - 10) continue;
    double best = 1e30;
    for (const Eigen::Vector3d& v : body.mesh.vertices) best = std::min(best, (v - q).squaredNorm());
    dist.push_back(std::sqrt(best));
  }
  std::sort(dist.begin(), dist.end());
  const double median = dist[dist.size() / 2];
  std::printf(
      "live surface: %zu points, %zu triangles; to the BODY: 10 %% %.2f, 25 %% %.2f, median %.2f mm, 90 %% %.2f mm\n",
      last.points.size(), last.triangles.size(), dist[dist.size() / 10], dist[dist.size() / 4], median,
      dist[dist.size() * 9 / 10]);
  ASSERT_GE(dist.size(), 100u);
  EXPECT_LT(median, 3.0);  // sensor noise 3 mm (sigma), to the nearest vertex
  EXPECT_LT(dist[dist.size() * 9 / 10], 6.0);

  // 2. setup.json's matrix through the stream: what the client unpacks equals it within 1e-3 mm.
  IgtlMonitorConfig ic;
  ic.port = 0;
  ic.surface_hz = 0;
  IgtlMonitorStream stream(ic);
  std::thread peer([&] {
    const Received r = receiveFromServer(stream.port(), 5.0, 4.0);
    ASSERT_FALSE(r.transforms.empty());
    Eigen::Isometry3d T;
    T.matrix() = r.transforms.back().m;
    const Eigen::Isometry3d d = setup_pose.inverse() * T;
    EXPECT_LT(d.translation().norm(), 1e-3);
    EXPECT_LT((T.matrix() - setup_pose.matrix()).cwiseAbs().maxCoeff(), 1e-3);
    EXPECT_NEAR(r.transforms.back().t_s, 12.5, 1e-6);
  });
  for (int i = 0; i < 40 && stream.counters().clients_now == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  auto res = std::make_shared<EngineResult>();
  res->t_s = 12.5;
  setup::DeviationSample dv;
  dv.state = setup::MonitorState::Tracking;
  dv.valid = true;
  dv.patient_from_reference = setup_pose;
  res->deviation = dv;
  stream.publish(res);
  peer.join();
}

TEST(CliIgtlSlicer, AClientThatStopsReadingIsDroppedAndTheOthersGoOn) {
  // publish() never waits: a peer that connects and never reads fills its socket, its backlog
  // passes the limit and it is disconnected; a reading peer gets every transform.
  IgtlMonitorConfig ic;
  ic.port = 0;
  ic.surface_hz = 0;
  ic.max_backlog_bytes = 64 * 1024;
  IgtlMonitorStream stream(ic);
  // The silent peer: a plain socket with a small receive buffer that never reads.
  const int silent = socket(AF_INET, SOCK_STREAM, 0);
  const int rcvbuf = 4096;
  setsockopt(silent, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(stream.port()));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(connect(silent, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  for (int i = 0; i < 40 && stream.counters().clients_now < 1; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  Received reader;
  std::thread peer([&] { reader = receiveFromServer(stream.port(), 5.0, 10.0); });
  for (int i = 0; i < 80 && stream.counters().clients_now < 2; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  ASSERT_EQ(stream.counters().clients_now, 2u);
  const int n = 20000;  // 20000 x 106 bytes: far beyond the silent peer's socket buffers + 64 KiB
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < n; ++i) {
    auto res = std::make_shared<EngineResult>();
    res->t_s = i * 0.04;
    setup::DeviationSample dv;
    dv.state = setup::MonitorState::Tracking;
    dv.valid = true;
    dv.patient_from_reference = Eigen::Translation3d(0.001 * i, 0, 0) * Eigen::Isometry3d::Identity();
    res->deviation = dv;
    stream.publish(res);
    if (i % 50 == 49) std::this_thread::sleep_for(std::chrono::milliseconds(2));  // a 25 Hz engine, compressed
  }
  const double publish_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (int i = 0; i < 200 && stream.counters().clients_dropped_slow == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  const IgtlMonitorCounters c = stream.counters();
  std::printf("publish of %d results: %.3f s; dropped slow clients %llu, coalesced %llu\n", n, publish_s,
              static_cast<unsigned long long>(c.clients_dropped_slow),
              static_cast<unsigned long long>(c.transforms_coalesced));
  EXPECT_EQ(c.clients_dropped_slow, 1u);
  peer.join();
  EXPECT_EQ(reader.crc_failures, 0);
  // Every transform reached the reader, in order (none overtaken in the queue at this rate).
  ASSERT_EQ(reader.transforms.size() + c.transforms_coalesced, static_cast<size_t>(n));
  for (size_t k = 1; k < reader.transforms.size(); ++k)
    ASSERT_GT(reader.transforms[k].m(0, 3), reader.transforms[k - 1].m(0, 3));
  close(silent);
}
