// igtl-record: an OpenIGTLink tracker stream into tracker.csv, every sample fsynced as it
// arrives (devices/openigtlink.h, core/tracker/tracker_csv.h).
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "command.h"
#include "commands.h"
#include "tofgate/devices/openigtlink.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/tracker/tracker_csv.h"
#include "tofgate/tracker/tracker_sample.h"

namespace tofgate::cli {

namespace {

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

// Records an OpenIGTLink tracker stream into tracker.csv (every sample fsynced as it arrives).
int runIgtlRecord(const Command& a) {
  const std::string hp = a.positional()[0];
  const size_t colon = hp.rfind(':');
  double port = 0;
  if (colon == std::string::npos || !parseNumber(hp.substr(colon + 1), &port) || port < 1 || port > 65535)
    throw UsageError("igtl-record: '" + hp + "' is not HOST:PORT");
  IgtlClientConfig cfg;
  cfg.host = hp.substr(0, colon);
  cfg.port = static_cast<int>(port);
  cfg.request_tdata = a.has("tdata");
  cfg.timeout_s = a.getDouble("timeout-s");
  const double seconds = a.getDouble("seconds");
  IgtlTracker tracker(cfg);
  TrackerCsvWriter writer(a.get("out"));
  std::vector<std::string> tools, problems;
  const double start = steadyNowS();
  unsigned long out_of_view = 0;
  while (steadyNowS() - start < seconds) {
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

}  // namespace

void addIgtlRecord(Commands& cli) {
  const IgtlClientConfig d;
  cli.add("igtl-record", "Record an OpenIGTLink tracker stream (PlusServer, igtl-serve) into tracker.csv",
          runIgtlRecord)
      .positional("HOST:PORT", "the server")
      .required("--out", "tracker.csv", "the recording (every sample fsynced as it arrives)")
      .option("--seconds", "S", "record this long, s", "10")
      .flag("--tdata", "ask for TDATA (STT_TDATA) instead of TRANSFORM messages")
      .option("--timeout-s", "T", "no message for this long is a lost connection, s", formatGeneral(d.timeout_s, 6))
      .flag("--until-closed", "stop when the server closes the connection");
}

}  // namespace tofgate::cli
