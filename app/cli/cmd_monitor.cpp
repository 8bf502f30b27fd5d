// tofgate-cli monitor: the engine and gating without a window (issue 16 §1). The
// source's frames go through the same Engine as in the workstation; every gate decision is a
// line on stdout in the gate stream's format (and on 127.0.0.1:N with --gate-port); --record
// writes the session with the recorder's default layout (compact depth16 for a pinhole
// camera). --inject FAULT@T[:D] (repeatable) wraps the source in a FaultInjectingSource and the
// summary reports, per fault, how long the gate took to hold with the fault's reason. The JSON
// summary is the last stdout line. SIGINT / SIGTERM end the run cleanly (the recording is
// finalised).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "command.h"
#include "commands.h"
#include "monitor_options.h"
#include "tofgate/devices/igtl_monitor_stream.h"
#include "tofgate/devices/recording_player.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/simulated_setup_scene.h"
#include "tofgate/devices/tcp_gate_stream.h"
#include "tofgate/engine/engine.h"
#include "tofgate/engine/fault_injection.h"
#include "tofgate/gating/gate_json.h"
#include "tofgate/gating/gate_output.h"
#include "tofgate/json.h"
#include "tofgate/planning/dicom_rt.h"
#include "tofgate/stats.h"

namespace tofgate::cli {

namespace {

std::atomic<bool> g_stop{false};
extern "C" void onStopSignal(int) { g_stop = true; }

// Every decision as a stream line on stdout, and the figures of the summary.
class MonitorLog : public GateOutput {
 public:
  std::string name() const override { return "stdout"; }
  void publish(const GateSample& s) override {
    const std::string line = formatGateLine(s);
    std::fwrite(line.data(), 1, line.size(), stdout);
    std::fflush(stdout);  // a reader sees each decision as it is made
    std::lock_guard<std::mutex> lk(mu_);
    ++decisions_;
    ++reasons_[toString(s.reason)];
    if (have_last_ && s.beam_on != last_on_) ++transitions_;
    if (have_last_ && last_on_ && s.t_s > last_t_) open_s_ += s.t_s - last_t_;
    if (have_last_ && s.t_s > last_t_ && s.reason != GateReason::SourcePaused) span_s_ += s.t_s - last_t_;
    have_last_ = true;
    last_on_ = s.beam_on;
    last_t_ = s.t_s;
  }
  void noteLatency(double ms) {
    std::lock_guard<std::mutex> lk(mu_);
    if (std::isfinite(ms)) latency_ms_.push_back(ms);
  }
  void summarise(Json& j) const {
    std::lock_guard<std::mutex> lk(mu_);
    j.set("decisions", static_cast<unsigned long>(decisions_));
    j.set("transitions", static_cast<unsigned long>(transitions_));
    j.set("duty_cycle", span_s_ > 0 ? open_s_ / span_s_ : NAN);
    Json r = Json::object();
    for (auto& [k, n] : reasons_) r.set(k, static_cast<unsigned long>(n));
    j.set("reasons", r);
    std::vector<double> lat = latency_ms_;
    j.set("gate_latency_ms_p50", lat.empty() ? NAN : percentileOf(lat, 0.50));
    j.set("gate_latency_ms_p99", lat.empty() ? NAN : percentileOf(lat, 0.99));
  }

 private:
  mutable std::mutex mu_;
  std::uint64_t decisions_ = 0, transitions_ = 0;
  std::map<std::string, std::uint64_t> reasons_;
  bool have_last_ = false, last_on_ = false;
  double last_t_ = NAN, open_s_ = 0, span_s_ = 0;
  std::vector<double> latency_ms_;
};

/// --inject FAULT@T[:D], repeatable and comma-separated.
std::vector<FaultSpec> parseFaults(const Command& a) {
  std::vector<FaultSpec> faults;
  for (const std::string& list : a.getAll("inject")) {
    size_t from = 0;
    while (from <= list.size()) {
      const size_t comma = std::min(list.find(',', from), list.size());
      FaultSpec f;
      std::string why;
      if (!parseFaultSpec(list.substr(from, comma - from), &f, &why)) throw UsageError("--inject: " + why);
      faults.push_back(f);
      from = comma + 1;
    }
  }
  return faults;
}

/// SOURCE: the simulated patient (real time; --fps, --noise-mm, --seed, --pattern) or a
/// recording directory played in real time.
std::unique_ptr<DepthSource> openMonitorSource(const Command& a, const std::string& source_arg,
                                               const setup::MonitorSetup* monitor) {
  std::unique_ptr<DepthSource> source;
  if (source_arg == "sim" && monitor) {
    // The patient of patient setup at the plan's position, breathing, seen from the room's
    // camera (room.json), in real time.
    SetupSceneConfig sc;
    sc.fps = a.getDouble("fps");
    if (sc.fps < 1 || sc.fps > 60) throw UsageError("--fps must be within 1..60 with --reference");
    sc.noise_mm = a.getDouble("noise-mm");
    sc.seed = static_cast<std::uint64_t>(a.getInt("seed"));
    sc.camera_given = true;
    sc.camera_from_room_m = monitor->camera_from_room_m;
    sc.patient_from_reference = monitor->start;
    planning::Plan plan;
    if (a.has("plan")) plan = planning::readPlan(a.get("plan"));
    source = std::make_unique<SimulatedSetupCamera>(
        planning::loadReference(a.get("reference"), a.has("plan") ? &plan : nullptr).mesh, sc);
  } else if (source_arg == "sim") {
    SimulatedPatientConfig sc;
    sc.realtime = true;
    sc.fps = a.getDouble("fps");
    if (sc.fps < 1 || sc.fps > 120) throw UsageError("--fps must be within 1..120");
    sc.noise_mm = a.getDouble("noise-mm");
    sc.breathing.seed = static_cast<std::uint64_t>(a.getInt("seed"));
    if (!parseBreathingPattern(a.get("pattern"), &sc.breathing.pattern))
      throw UsageError("--pattern must be abdominal, thoracic, mixed or switch");
    source = std::make_unique<SimulatedPatientCamera>(sc);
  } else {
    RecordingPlayerOptions o;
    o.realtime = true;
    source = std::make_unique<RecordingPlayer>(source_arg, o);  // throws RecordingError: exit 1
  }
  return source;
}

/// The summary's "faults": per injected fault whether and how fast the gate held with its
/// reason; returns how many did not (never began counts as not held).
int summariseFaults(const FaultHoldProbe& probe, const FaultInjectingSource& injector, size_t scheduled, Json& j) {
  int not_held = 0;
  {
    Json fj = Json::array();
    for (const FaultHoldProbe::Result& r : probe.results(injector.events())) {
      Json e = Json::object();
      e.set("fault", toString(r.event.spec.kind));
      e.set("at_s", r.event.spec.at_s);
      e.set("amount", r.event.spec.amount);
      e.set("held", r.held);
      e.set("reason", r.held ? toString(r.reason) : "");
      e.set("hold_ms", r.hold_ms);
      fj.push(e);
      if (!r.held) ++not_held;
    }
    for (size_t k = injector.events().size(); k < scheduled; ++k) ++not_held;  // never began
    j.set("faults", fj);
    if (not_held)
      std::fprintf(stderr, "monitor: %d injected fault(s) did not close the gate with their reason\n", not_held);
  }
  return not_held;
}

int runMonitor(const Command& a) {
  const std::string source_arg = a.positional()[0];
  const double seconds = a.getDouble("seconds", source_arg == "sim" ? 30.0 : 0.0);
  if (!(seconds >= 0 && seconds <= 24 * 3600)) throw UsageError("--seconds must be within 0..86400 (0: to the end)");
  if (source_arg == "sim" && seconds <= 0) throw UsageError("monitor sim needs --seconds S > 0");
  PipelineConfig cfg;
  if (a.has("head") && !parseHeadDirection(a.get("head"), &cfg.head))
    throw UsageError("--head must be up, down, left or right");
  if (a.has("table")) cfg.table_calibration = tableFromEmptyRecording(a.get("table"), 20.0, cfg, "monitor");
  // Motion monitoring against a planning reference (issue 34): its tolerances gate by default.
  const std::optional<MonitorOptions> mon = monitorOptions(a);
  if (mon) cfg.monitor = mon->setup;
  // Gating: the file's settings, else the workstation's first-start default (the abdomen,
  // amplitude 0-30 % of the breathing range) - with a reference the tolerances alone unless
  // --gate is given.
  const std::map<std::string, GateConfig> gating = a.has("gate") ? loadGateSettingsFile(a.get("gate"))
                                                   : mon         ? std::map<std::string, GateConfig>{}
                                                                 : defaultGateSettings();
  std::vector<Roi> rois;
  if (a.has("rois")) {
    rois = loadRoisFile(a.get("rois"));
    if (rois.empty()) throw UsageError("--rois file has no ROIs");
  }

  const std::vector<FaultSpec> faults = parseFaults(a);

  const long long port = a.getInt("gate-port", -1);
  if (a.has("gate-port") && (port < 0 || port > 65535))
    throw UsageError("--gate-port needs a port number 1..65535 (0: any free port, named on stderr)");
  std::unique_ptr<DepthSource> source = openMonitorSource(a, source_arg, mon ? mon->setup.get() : nullptr);

  std::unique_ptr<FaultInjectingSource> injector;
  if (!faults.empty()) injector = std::make_unique<FaultInjectingSource>(*source, faults);
  DepthSource* feed = injector ? static_cast<DepthSource*>(injector.get()) : source.get();
  auto probe = std::make_shared<FaultHoldProbe>();

  Engine engine(cfg);
  if (!rois.empty()) engine.setRois(rois);
  engine.setGating(gating);
  if (mon) engine.setTolerances(mon->tolerances);
  const double beam_latency_ms = a.getDouble("beam-latency-ms");
  if (!(beam_latency_ms >= 0 && beam_latency_ms <= 2000)) throw UsageError("--beam-latency-ms must be in [0, 2000]");
  engine.setBeamLatency(beam_latency_ms);
  auto log = std::make_shared<MonitorLog>();
  bool predicting = false;
  for (const auto& [roi, g] : gating) predicting = predicting || (g.predict && g.mode != GateMode::Off);
  std::fputs(gateLineHeader(predicting), stdout);
  engine.addGateOutput(log);
  if (injector) engine.addGateOutput(probe);
  std::shared_ptr<TcpGateStream> stream;
  if (a.has("gate-port")) {
    stream = std::make_shared<TcpGateStream>(static_cast<int>(port));
    engine.addGateOutput(stream);
    std::fprintf(stderr, "monitor: gate stream on 127.0.0.1:%d (loopback only)\n", stream->port());
  }
  // The patient out to 3D Slicer (issue 34 §7): PatientToReference and the live surface.
  std::shared_ptr<IgtlMonitorStream> igtl;
  if (a.has("igtl-port")) {
    const long long igtl_port = a.getInt("igtl-port");
    if (!mon) throw UsageError("--igtl-port needs --reference (it sends the monitored patient's pose)");
    if (igtl_port < 0 || igtl_port > 65535) throw UsageError("--igtl-port needs a port number 0..65535");
    IgtlMonitorConfig ic;
    ic.port = static_cast<int>(igtl_port);
    ic.surface_hz = a.getDouble("igtl-surface-hz");
    if (!(ic.surface_hz >= 0 && ic.surface_hz <= 30)) throw UsageError("--igtl-surface-hz must be within 0..30");
    igtl = std::make_shared<IgtlMonitorStream>(ic);
    std::fprintf(stderr, "monitor: OpenIGTLink on 127.0.0.1:%d (loopback only): TRANSFORM %s, POLYDATA %s\n",
                 igtl->port(), ic.transform_device.c_str(), ic.surface_device.c_str());
  }
  if (igtl) engine.addResultOutput(igtl);
  auto last_tolerance = std::make_shared<std::pair<std::mutex, ToleranceDecision>>();
  engine.setResultListener([log, last_tolerance](const ResultPtr& r) {
    if (!r->frameless) log->noteLatency(r->gate_latency_ms);
    if (r->tolerance) {
      std::lock_guard<std::mutex> lk(last_tolerance->first);
      last_tolerance->second = *r->tolerance;
    }
  });
  std::signal(SIGINT, onStopSignal);
  std::signal(SIGTERM, onStopSignal);
  if (!engine.start(feed)) throw std::runtime_error("monitor: the source did not start: " + feed->status().message);
  std::string rec_error;
  if (a.has("record") && !engine.startRecording(a.get("record"), &rec_error))
    throw std::runtime_error("monitor: cannot record to " + a.get("record") + ": " + rec_error);
  std::fprintf(stderr, "monitor: %s%s\n", source->name().c_str(),
               a.has("record") ? (", recording to " + a.get("record")).c_str() : "");

  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  while (!g_stop) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const double el = std::chrono::duration<double>(clock::now() - t0).count();
    if (seconds > 0 && el >= seconds) break;
    const SourceState st = engine.status().source.state;
    if (st == SourceState::Finished || st == SourceState::Error) {
      std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the last frames through the engine
      break;
    }
  }
  const EngineStatus before_stop = engine.status();
  std::this_thread::sleep_for(std::chrono::milliseconds(injector ? 50 : 0));  // the last hold published
  engine.stopRecording();
  const EngineStatus st = engine.status();
  engine.stop();
  const std::string rec_err = st.recording_error.empty() ? before_stop.recording_error : st.recording_error;
  Json j = Json::object();
  j.set("command", "monitor");
  j.set("source", source_arg);
  j.set("seconds", std::chrono::duration<double>(clock::now() - t0).count());
  j.set("frames", static_cast<unsigned long>(st.frames_processed));
  j.set("dropped", static_cast<unsigned long>(st.frames_dropped));
  j.set("source_state", toString(before_stop.source.state));
  j.set("stall_timeout_ms", before_stop.stall_timeout_ms);
  j.set("beam_latency_ms", beam_latency_ms);
  j.set("prediction", predicting);
  j.set("prediction_horizon_ms", predicting ? before_stop.prediction_horizon_ms : NAN);
  log->summarise(j);
  if (mon) {
    Json m = Json::object();
    m.set("reference", mon->setup->description);
    std::lock_guard<std::mutex> lk(last_tolerance->first);
    const ToleranceDecision& g = last_tolerance->second;
    summariseTolerances(*mon, g.duty_cycle, g.breath_holds, m);
    j.set("monitor", m);
  }
  const int not_held = injector ? summariseFaults(*probe, *injector, faults.size(), j) : 0;
  if (a.has("record")) {
    Json rj = Json::object();
    rj.set("dir", a.get("record"));
    rj.set("frames", static_cast<unsigned long>(std::max(before_stop.recorded_frames, st.recorded_frames)));
    rj.set("dropped_frames",
           static_cast<unsigned long>(std::max(before_stop.recording_dropped_frames, st.recording_dropped_frames)));
    rj.set("error", rec_err);
    j.set("recording", rj);
  }
  if (stream) j.set("gate_port", stream->port());
  if (igtl) {
    const IgtlMonitorCounters c = igtl->counters();
    Json ij = Json::object();
    ij.set("port", igtl->port());
    ij.set("clients", static_cast<unsigned long>(c.clients_accepted));
    ij.set("transforms", static_cast<unsigned long>(c.transforms));
    ij.set("surfaces", static_cast<unsigned long>(c.surfaces));
    ij.set("statuses", static_cast<unsigned long>(c.statuses));
    ij.set("slow_clients_dropped", static_cast<unsigned long>(c.clients_dropped_slow));
    j.set("igtl", ij);
  }
  std::printf("%s\n", j.dump().c_str());
  return rec_err.empty() && not_held == 0 ? 0 : 1;
}

}  // namespace

void addMonitor(Commands& cli) {
  Command& c =
      cli.add("monitor",
              "The engine and gating without a window: each decision a gate-stream line on stdout "
              "(t_s,roi,value_mm,phase_rad,gate,reason), the JSON summary last; exit 1 when an injected fault did not "
              "close the gate with its reason",
              runMonitor)
          .positional("SOURCE", "sim (the simulated patient, real time) or a recording directory (played in real time)")
          .option("--seconds", "S", "run this long, s (default 30 for sim; 0: to the end of a recording)")
          .option("--gate", "GATE.json", "the gating settings (default: the abdomen, amplitude 0-30 % of the range)")
          .option("--rois", "ROIS.json", "the ROI set (default: thorax and abdomen found on the patient)")
          .option("--table", "EMPTY_TABLE_REC", "calibrate the table plane from an empty-table recording")
          .option("--gate-port", "N", "also serve the gate stream on 127.0.0.1:N (0: any free port, named on stderr)")
          .option(
              "--igtl-port", "N",
              "with --reference: serve the patient on OpenIGTLink at 127.0.0.1:N for 3D Slicer - TRANSFORM "
              "PatientToReference (room frame, mm), STATUS, POLYDATA LiveSurface (0: any free port, named on stderr)")
          .option("--igtl-surface-hz", "F", "the live surface's rate on OpenIGTLink, Hz (0: none)", "2")
          .option("--record", "DIR", "record the session (depth16 layout for a pinhole camera), finalised on exit")
          .option("--head", "up|down|left|right", "where the patient's head is in the image", "up")
          .option("--beam-latency-ms", "MS",
                  "the linac's beam latency, ms: with the measured frame-to-gate latency the horizon of a ROI gated on "
                  "its predicted signal (\"predict\": true in GATE.json)",
                  "100")
          .option("--fps", "F", "sim: frame rate, Hz (1..120)", "25")
          .option("--seed", "N", "sim: random seed", "1")
          .option("--pattern", "abdominal|thoracic|mixed|switch", "sim: breathing pattern", "mixed")
          .option("--noise-mm", "S", "sim: depth noise at the reference range, mm", "3")
          .repeated(
              "--inject", "FAULT@T[:D]",
              "inject a fault (stall nan drop clock-jump burst unplug) T s after the first frame, for D s (frames "
              "for drop and burst, s of jump); repeatable, or comma-separated: the summary reports each hold");
  addMonitorOptions(c);
}

}  // namespace tofgate::cli
