// make bench (issue 16 §2): fault -> beam HOLD on the gate stream, p50 / p99 / worst over 50
// injected faults of each kind, through the whole engine (simulated SR4000 at 25 fps, real
// time, a FaultInjectingSource between camera and engine, the decisions timestamped where a
// beam-control client would receive them: a GateOutput on the engine thread).
// Side by side in one process: tofgate's stall timeout from the measured frame interval
// (StallWatch: 2 x 40 ms) against the baseline of the previous release, a fixed 250 ms.
// Target: a stall held within max(2.5 frame periods, 60 ms) = 100 ms of the last frame
// (AlignRT: 131-149 ms; TG-142: 100 ms); every other fault in the frame that shows it.
// Hold time: from the moment the fault became detectable (see fault_injection.h) to the
// first decision with the fault's reason. About 3.5 minutes of real time.
#include <algorithm>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/engine/engine.h"
#include "tofgate/engine/fault_injection.h"
#include "tofgate/stats.h"

namespace {
using namespace tofgate;

struct Row {
  std::string name;
  std::vector<double> hold_ms;
  int missed = 0;
};

std::map<FaultKind, Row> runFaults(const std::vector<FaultKind>& kinds, double fixed_timeout_s, int per_kind,
                                   double* timeout_ms) {
  SimulatedPatientConfig sc;
  sc.realtime = true;
  sc.fps = 25;
  SimulatedPatientCamera cam(sc);
  std::vector<FaultSpec> schedule;
  double t = 8.0;  // after the analysis settled
  for (int i = 0; i < per_kind; ++i)
    for (FaultKind k : kinds) {
      FaultSpec f;
      f.kind = k;
      f.at_s = t;
      f.amount = k == FaultKind::Stall       ? 0.15
                 : k == FaultKind::Nan       ? 0.1
                 : k == FaultKind::Unplug    ? 0.25
                 : k == FaultKind::ClockJump ? (i % 2 ? -1.0 : 1.0)
                 : k == FaultKind::Drop      ? 2
                                             : 6;
      schedule.push_back(f);
      t += 0.45;
    }
  FaultInjectingSource src(cam, schedule);
  Engine engine;
  engine.setGating({{"abdomen", GateConfig::window(GateMode::Amplitude, 0, 1000)}});
  engine.setStallTimeout(fixed_timeout_s);
  auto probe = std::make_shared<FaultHoldProbe>();
  engine.addGateOutput(probe);
  engine.start(&src);
  while (src.events().size() < schedule.size()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  *timeout_ms = engine.status().stall_timeout_ms;
  engine.stop();
  std::map<FaultKind, Row> rows;
  for (const auto& r : probe->results(src.events(), 2.0)) {
    Row& row = rows[r.event.spec.kind];
    row.name = toString(r.event.spec.kind);
    if (r.held) row.hold_ms.push_back(r.hold_ms);
    else ++row.missed;
  }
  return rows;
}

void print(const char* who, double timeout_ms, const std::map<FaultKind, Row>& rows) {
  for (const auto& [k, row] : rows) {
    std::vector<double> v = row.hold_ms;
    const double worst = v.empty() ? NAN : *std::max_element(v.begin(), v.end());
    std::printf("%-28s %-10s %6.1f %4zu %6d %8.1f %8.1f %8.1f\n", who, row.name.c_str(), timeout_ms, v.size(),
                row.missed, v.empty() ? NAN : percentileOf(v, 0.5), v.empty() ? NAN : percentileOf(v, 0.99), worst);
  }
}
}  // namespace

int main() {
  const int n = 50;
  std::printf("fault -> HOLD (ms), 25 fps, %d faults per kind; target stall <= 100 ms (AlignRT 131-149 ms)\n", n);
  std::printf("%-28s %-10s %6s %4s %6s %8s %8s %8s\n", "stall timeout", "fault", "T(ms)", "held", "missed", "p50",
              "p99", "worst");
  double tm = NAN;
  auto ours = runFaults(
      {FaultKind::Stall, FaultKind::Nan, FaultKind::Drop, FaultKind::ClockJump, FaultKind::Burst, FaultKind::Unplug}, 0,
      n, &tm);
  print("measured (tofgate)", tm, ours);
  double tb = NAN;
  auto base = runFaults({FaultKind::Stall, FaultKind::Burst, FaultKind::Unplug}, 0.25, n, &tb);
  print("fixed 250 ms (baseline)", tb, base);
  int missed = 0;
  for (auto& [k, r] : ours) missed += r.missed;
  return missed == 0 ? 0 : 1;
}
