// igtl-serve: a tracker recording replayed as PlusServer would, over OpenIGTLink on loopback
// (devices/openigtlink.h), optionally with one kind of fault injected.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <thread>
#include <vector>

#include "command.h"
#include "commands.h"
#include "tofgate/devices/openigtlink.h"
#include "tofgate/json.h"
#include "tofgate/tracker/tracker_csv.h"
#include "tofgate/tracker/tracker_sample.h"

namespace tofgate::cli {

namespace {

// Fault injection (igtl-serve --fault): what a misbehaving server or a damaged network does to
// the client, one kind per run, on a fixed schedule of samples. Modifies the sample or sends raw
// bytes; false = the sample was consumed (not to be sent normally).
bool injectFault(const std::string& fault, unsigned long n, IgtlServer& server, TrackerSample& s) {
  auto firstOk = [&]() -> ToolPose* {
    for (ToolPose& p : s.tools)
      if (p.ok()) return &p;
    return nullptr;
  };
  if (fault == "crc" && n % 10 == 5) {
    if (ToolPose* p = firstOk()) {
      auto m = igtlTransformMessage(p->tool + "ToTracker", p->matrix(), s.t_s);
      m[58 + 4] ^= 0x5a;  // a body byte: the CRC no longer matches
      server.sendRaw(m);
      p->status = ToolStatus::Missing;  // not sent again below
    }
  } else if (fault == "unknown") {
    auto m = igtlStatusMessage(s.t_s);
    std::memcpy(m.data() + 2, "WOBBLE\0\0\0\0\0\0", 12);
    server.sendRaw(m);
  } else if (fault == "empty" && n % 10 == 5) {
    auto m = igtlTransformMessage("EmptyToTracker", Eigen::Matrix4d::Identity(), s.t_s);
    m.resize(58);
    for (int i = 42; i < 50; ++i) m[i] = 0;  // body size 0
    server.sendRaw(m);
  } else if (fault == "identity") {
    for (ToolPose& p : s.tools)
      if (p.tool == "Stylus" && n % 10 == 5)
        server.sendRaw(igtlTransformMessage("StylusToTracker", Eigen::Matrix4d::Identity(), s.t_s)),
            p.status = ToolStatus::Missing;
  } else if (fault == "nan" && n % 10 == 5) {
    if (ToolPose* p = firstOk()) {
      Eigen::Matrix4d m = p->matrix();
      m(0, 3) = NAN;
      server.sendRaw(igtlTransformMessage(p->tool + "ToTracker", m, s.t_s));
      p->status = ToolStatus::Missing;
    }
  } else if (fault == "time-back" && n % 50 == 25) {
    s.t_s -= 1.0;
  } else if (fault == "rename" && n >= 200) {
    for (ToolPose& p : s.tools)
      if (p.tool == "Stylus") p.tool = "Pointer";
  } else if ((fault == "oversize" || fault == "stall" || fault == "garbage") && n == 200) {
    auto m = igtlTransformMessage("ProbeToTracker", s.tools.front().matrix(), s.t_s);
    if (fault == "oversize") {
      for (int i = 42; i < 50; ++i) m[i] = 0;
      m[44] = 1;  // 2^40 bytes
      server.sendRaw(m);
    } else if (fault == "garbage") {
      std::vector<std::uint8_t> g(200);
      for (size_t i = 0; i < g.size(); ++i) g[i] = static_cast<std::uint8_t>(i * 37 + 11);
      server.sendRaw(g);
    } else {
      m.resize(30);  // half a header, then silence for 2 s
      server.sendRaw(m);
      const double until = steadyNowS() + 2.0;
      while (steadyNowS() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  return true;
}

// Replays a tracker recording as PlusServer would, on 127.0.0.1:PORT, to one client at a time;
// stops at the end of the recording (without --loop), after --seconds, or when no client comes
// for --wait-s.
int runIgtlServe(const Command& a) {
  const TrackerRecording rec = readTrackerFile(a.positional()[0]);
  if (rec.samples.empty()) throw std::runtime_error(a.positional()[0] + ": no samples");
  const double speed = a.getDouble("speed"), limit = a.getDouble("seconds"), wait = a.getDouble("wait-s");
  if (!(speed > 0)) throw UsageError("--speed must be > 0");
  const bool loop = a.has("loop");
  const std::string fault = a.get("fault");
  static const char* const kFaults[] = {"",          "crc",    "unknown",  "empty", "identity", "nan",
                                        "time-back", "rename", "oversize", "stall", "garbage"};
  bool known_fault = false;
  for (const char* f : kFaults) known_fault = known_fault || fault == f;
  if (!known_fault)
    throw UsageError("--fault: one of crc, unknown, empty, identity, nan, time-back, rename, oversize, stall, garbage");
  IgtlServer server(static_cast<int>(a.getInt("port")));
  std::fprintf(stderr, "igtl-serve: listening on 127.0.0.1:%d\n", server.port());
  const double start = steadyNowS();
  unsigned long sent = 0, clients = 0;
  size_t k = 0;
  int pass = 0;
  const double spacing = rec.samples.size() > 1 ? rec.durationS() / (rec.samples.size() - 1) : 0.05;
  bool finished = false;
  while (!finished && (limit <= 0 || steadyNowS() - start < limit)) {
    if (!server.connected()) {
      if (!server.waitForClient(wait)) break;
      ++clients;
    }
    const double t0 =
        steadyNowS() - (rec.samples[k].t_s - rec.samples.front().t_s + pass * (rec.durationS() + spacing)) / speed;
    while (server.connected() && (limit <= 0 || steadyNowS() - start < limit)) {
      TrackerSample s = rec.samples[k];
      s.t_s += pass * (rec.durationS() + spacing);
      const double due = t0 + (s.t_s - rec.samples.front().t_s) / speed;
      while (steadyNowS() < due && server.idle())
        std::this_thread::sleep_for(
            std::chrono::microseconds(static_cast<long>(std::min(2000.0, std::max(0.0, (due - steadyNowS()) * 1e6)))));
      const bool normal = fault.empty() || injectFault(fault, sent, server, s);
      if (normal && !server.send(s)) break;
      ++sent;
      if (++k == rec.samples.size()) {
        if (!loop) {
          finished = true;
          break;
        }
        k = 0;
        ++pass;
      }
    }
  }
  Json j = Json::object();
  j.set("command", "igtl-serve");
  j.set("file", a.positional()[0]);
  j.set("port", server.port());
  j.set("samples_sent", sent);
  j.set("messages_sent", static_cast<unsigned long>(server.messagesSent()));
  j.set("clients", clients);
  j.set("finished", finished);
  j.set("seconds", steadyNowS() - start);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addIgtlServe(Commands& cli) {
  cli.add("igtl-serve",
          "Replay a tracker recording as PlusServer does (127.0.0.1 only: TRANSFORM per tool, STATUS every 0.25 s, "
          "TDATA after STT_TDATA), to one client at a time",
          runIgtlServe)
      .positional("FILE", "tracker.csv or a PLUS sequence (.igs.mha)")
      .required("--port", "N", "the TCP port on 127.0.0.1 (0: any free port, printed on stderr)")
      .option("--speed", "X", "replay speed factor", "1")
      .flag("--loop", "start again at the end (the time keeps running)")
      .option("--seconds", "S", "stop after this long, s (0: at the end of the recording)", "0")
      .option("--wait-s", "W", "stop when no client connects within this long, s", "30")
      .option("--fault", "crc|unknown|empty|identity|nan|time-back|rename|oversize|stall|garbage",
              "inject one kind of fault on a fixed schedule of samples");
}

}  // namespace tofgate::cli
