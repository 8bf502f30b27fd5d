// Tracker recordings and OpenIGTLink (issue 14 §3, §4, §7): tracker-info, igtl-serve, igtl-record.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>

#include "cli_args.h"
#include "commands.h"
#include "tofgate/devices/openigtlink.h"
#include "tofgate/engine/calibrate_recording.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_csv.h"
#include "tofgate/tracker/tracker_sample.h"

namespace tofgate::cli {

int cmdTrackerInfo(int argc, char** argv) {
  Args a(argc, argv, 2, {}, {});
  if (a.positional().size() != 1) throw UsageError("tracker-info needs exactly one FILE (tracker.csv or .igs.mha)");
  const std::string path = a.positional()[0];
  const TrackerRecording rec = readTrackerFile(path);
  for (const std::string& w : rec.report.warnings) std::fprintf(stderr, "tracker-info: %s\n", w.c_str());
  Json j = Json::object();
  j.set("command", "tracker-info");
  j.set("file", path);
  j.set("frames", static_cast<unsigned long>(rec.samples.size()));
  Json tools = Json::array();
  for (auto& t : rec.tools) tools.push(t);
  j.set("tools", tools);
  const double dur = rec.durationS();
  j.set("duration_s", dur);
  j.set("rate_hz", dur > 0 ? Json(static_cast<double>(rec.samples.size() - 1) / dur) : Json());
  Json per = Json::object();
  for (const std::string& tool : rec.tools) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sq = Eigen::Vector3d::Zero();
    unsigned long n = 0;
    for (const TrackerSample& s : rec.samples) {
      const ToolPose* p = s.find(tool);
      if (!p || !p->ok()) continue;
      sum += p->p_mm;
      ++n;
    }
    const Eigen::Vector3d mean = n ? Eigen::Vector3d(sum / static_cast<double>(n)) : Eigen::Vector3d::Constant(NAN);
    for (const TrackerSample& s : rec.samples) {
      const ToolPose* p = s.find(tool);
      if (p && p->ok()) sq += (p->p_mm - mean).cwiseAbs2();
    }
    Json t = Json::object();
    t.set("ok_frames", n);
    Json jm = Json::array(), js = Json::array();
    for (int k = 0; k < 3; ++k) {
      jm.push(n ? Json(mean[k]) : Json());
      js.push(n > 1 ? Json(std::sqrt(sq[k] / static_cast<double>(n - 1))) : Json());
    }
    t.set("mean_mm", jm);
    t.set("std_mm", js);
    per.set(tool, t);
  }
  j.set("per_tool", per);
  j.set("truncated_lines", static_cast<unsigned long>(rec.report.truncated_lines));
  j.set("time_reversals", static_cast<unsigned long>(rec.report.time_reversals));
  j.set("invalid_poses", static_cast<unsigned long>(rec.report.invalid_poses));
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

namespace {
double nowS() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

Json countersJson(const IgtlCounters& c) {
  Json j = Json::object();
  j.set("messages", static_cast<unsigned long>(c.messages));
  j.set("transforms", static_cast<unsigned long>(c.transforms));
  j.set("positions", static_cast<unsigned long>(c.positions));
  j.set("tdata", static_cast<unsigned long>(c.tdata));
  j.set("status", static_cast<unsigned long>(c.status));
  j.set("crc_errors", static_cast<unsigned long>(c.crc_errors));
  j.set("malformed", static_cast<unsigned long>(c.malformed));
  j.set("unknown_types", static_cast<unsigned long>(c.unknown_types));
  j.set("other_frames", static_cast<unsigned long>(c.other_frames));
  j.set("identity_poses", static_cast<unsigned long>(c.identity_poses));
  j.set("connections", static_cast<unsigned long>(c.connections));
  j.set("last_problem", c.last_problem);
  return j;
}
}  // namespace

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
      const double until = nowS() + 2.0;
      while (nowS() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  return true;
}

// Replays a tracker recording as PlusServer would, on 127.0.0.1:PORT, to one client at a time;
// stops at the end of the recording (without --loop), after --seconds, or when no client comes
// for --wait-s.
int cmdIgtlServe(int argc, char** argv) {
  Args a(argc, argv, 2, {"port", "speed", "seconds", "wait-s", "fault"}, {"loop"});
  if (a.positional().size() != 1) throw UsageError("igtl-serve needs exactly one FILE (tracker.csv or .igs.mha)");
  if (!a.has("port")) throw UsageError("igtl-serve needs --port N");
  const TrackerRecording rec = readTrackerFile(a.positional()[0]);
  if (rec.samples.empty()) throw std::runtime_error(a.positional()[0] + ": no samples");
  const double speed = a.getDouble("speed", 1.0), limit = a.getDouble("seconds", 0), wait = a.getDouble("wait-s", 30);
  if (!(speed > 0)) throw UsageError("--speed must be > 0");
  const bool loop = a.has("loop");
  const std::string fault = a.get("fault", "");
  static const char* const kFaults[] = {"",          "crc",    "unknown",  "empty", "identity", "nan",
                                        "time-back", "rename", "oversize", "stall", "garbage"};
  bool known_fault = false;
  for (const char* f : kFaults) known_fault = known_fault || fault == f;
  if (!known_fault)
    throw UsageError("--fault: one of crc, unknown, empty, identity, nan, time-back, rename, oversize, stall, garbage");
  IgtlServer server(static_cast<int>(a.getInt("port", 18944)));
  std::fprintf(stderr, "igtl-serve: listening on 127.0.0.1:%d\n", server.port());
  const double start = nowS();
  unsigned long sent = 0, clients = 0;
  size_t k = 0;
  int pass = 0;
  const double spacing = rec.samples.size() > 1 ? rec.durationS() / (rec.samples.size() - 1) : 0.05;
  bool finished = false;
  while (!finished && (limit <= 0 || nowS() - start < limit)) {
    if (!server.connected()) {
      if (!server.waitForClient(wait)) break;
      ++clients;
    }
    const double t0 =
        nowS() - (rec.samples[k].t_s - rec.samples.front().t_s + pass * (rec.durationS() + spacing)) / speed;
    while (server.connected() && (limit <= 0 || nowS() - start < limit)) {
      TrackerSample s = rec.samples[k];
      s.t_s += pass * (rec.durationS() + spacing);
      const double due = t0 + (s.t_s - rec.samples.front().t_s) / speed;
      while (nowS() < due && server.idle())
        std::this_thread::sleep_for(
            std::chrono::microseconds(static_cast<long>(std::min(2000.0, std::max(0.0, (due - nowS()) * 1e6)))));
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
  j.set("seconds", nowS() - start);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

// Records an OpenIGTLink tracker stream into tracker.csv (every sample fsynced as it arrives).
int cmdIgtlRecord(int argc, char** argv) {
  Args a(argc, argv, 2, {"seconds", "out", "timeout-s"}, {"tdata", "until-closed"});
  if (a.positional().size() != 1) throw UsageError("igtl-record needs HOST:PORT");
  if (!a.has("out")) throw UsageError("igtl-record needs --out tracker.csv");
  const std::string hp = a.positional()[0];
  const size_t colon = hp.rfind(':');
  double port = 0;
  if (colon == std::string::npos || !parseNumber(hp.substr(colon + 1), &port) || port < 1 || port > 65535)
    throw UsageError("igtl-record: '" + hp + "' is not HOST:PORT");
  IgtlClientConfig cfg;
  cfg.host = hp.substr(0, colon);
  cfg.port = static_cast<int>(port);
  cfg.request_tdata = a.has("tdata");
  cfg.timeout_s = a.getDouble("timeout-s", 1.0);
  const double seconds = a.getDouble("seconds", 10.0);
  IgtlTracker tracker(cfg);
  TrackerCsvWriter writer(a.get("out"));
  std::vector<std::string> tools, problems;
  const double start = nowS();
  unsigned long out_of_view = 0;
  while (nowS() - start < seconds) {
    TrackerSamplePtr s = tracker.grabNow();
    if (!s) {
      const SourceStatus st = tracker.status();
      if (!st.message.empty() && (problems.empty() || problems.back() != st.message)) {
        std::fprintf(stderr, "igtl-record: %s\n", st.message.c_str());
        problems.push_back(st.message);
      }
      if (a.has("until-closed") && writer.samples() > 0 &&
          st.message.find("closed the connection") != std::string::npos)
        break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    writer.append(*s);
    for (const ToolPose& p : s->tools) {
      out_of_view += p.status == ToolStatus::OutOfView;
      appendIfNew(tools, p.tool);
    }
  }
  tracker.stop();
  Json j = Json::object();
  j.set("command", "igtl-record");
  j.set("source", hp);
  j.set("out", a.get("out"));
  j.set("samples", static_cast<unsigned long>(writer.samples()));
  Json jt = Json::array();
  for (auto& t : tools) jt.push(t);
  j.set("tools", jt);
  j.set("out_of_view_entries", out_of_view);
  j.set("igtl", countersJson(tracker.igtlCounters()));
  const MarkerSourceCounters mc = tracker.counters();
  j.set("invalid_poses", static_cast<unsigned long>(mc.invalid_poses));
  j.set("time_reversals", static_cast<unsigned long>(mc.time_reversals));
  Json jp = Json::array();
  for (auto& p : problems) jp.push(p);
  j.set("problems", jp);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

// ToF-tracker calibration from a recording with tracker.csv (issue 14 §6): the lag from the
// ROI signals, then camera_from_tracker from the marker sheets in the amplitude images.
int cmdCalibrate(int argc, char** argv) {
  Args a(argc, argv, 2, {"out", "fps", "head", "every"}, {});
  if (a.positional().size() != 1) throw UsageError("calibrate needs exactly one RECORDING (with tracker.csv)");
  if (!a.has("out")) throw UsageError("calibrate needs --out calibration.json");
  const std::string dir = a.positional()[0];
  CalibrateOptions opt;
  if (a.has("head") && !parseHeadDirection(a.get("head"), &opt.head))
    throw UsageError("--head must be up, down, left or right");
  opt.every = static_cast<int>(a.getInt("every", 5));
  if (opt.every < 1) throw UsageError("--every must be >= 1");
  opt.fps = a.getDouble("fps", 20.0);
  const CalibrateResult res = calibrateRecording(dir, opt);
  if (!res.lag_note.empty()) std::fprintf(stderr, "calibrate: %s\n", res.lag_note.c_str());
  writeTrackerCalibration(a.get("out"), res.calibration);
  Json j = Json::object();
  j.set("command", "calibrate");
  j.set("recording", dir);
  j.set("out", a.get("out"));
  j.set("fre_mm", res.spatial.fre_mm);
  j.set("tre_mm", res.spatial.tre_mm);
  j.set("lag_s", res.lag.lag_s);
  j.set("lag_sigma_ms", std::isfinite(res.lag.sigma_s) ? Json(1e3 * res.lag.sigma_s) : Json());
  j.set("lag_r", res.lag.r);
  j.set("lag_markers", res.lag.markers);
  j.set("lag_refined_by_roi", res.lag_refined_by_roi);
  j.set("markers_used", res.spatial.markers_used);
  j.set("pairs", static_cast<unsigned long>(res.spatial.pairs));
  j.set("frames_used", static_cast<unsigned long>(res.frames_used));
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace tofgate::cli
