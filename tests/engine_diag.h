#pragma once
// Test helper: wait for a condition on the engine's latest result and, when it does not come,
// say why - the beam reasons seen meanwhile (one count per published result) and the engine's
// status. A failure on a slow CI machine then names its cause (frames dropped, late, not settled).
#include <cstdio>
#include <map>
#include <string>

#include "test_util.h"  // waitFor
#include "tofgate/engine/engine.h"
#include "tofgate/gating/gate.h"

namespace tofgate::test {

struct EngineWait {
  bool ok = false;
  std::string why;  ///< reasons seen and the engine status (for the failure message)
};

template <typename Pred>
EngineWait waitForResult(const Engine& engine, Pred p, double seconds) {
  EngineWait w;
  std::map<std::string, unsigned> seen;
  const EngineResult* last = nullptr;
  w.ok = waitFor(
      [&] {
        ResultPtr r = engine.latest();
        if (r && r.get() != last) {
          last = r.get();
          ++seen[toString(r->beam.reason)];
        }
        return r && p(*r);
      },
      seconds);
  if (w.ok) return w;
  const EngineStatus s = engine.status();
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "; status: %llu frames processed, %llu dropped by the ring, %.1f fps, latency %.1f ms, "
                "processing %.1f ms, stall timeout %.1f ms",
                static_cast<unsigned long long>(s.frames_processed), static_cast<unsigned long long>(s.frames_dropped),
                s.fps_measured, s.latency_ms_last, s.processing_ms_last, s.stall_timeout_ms);
  w.why = "beam reasons seen:";
  for (const auto& [k, n] : seen) w.why += " " + k + " x" + std::to_string(n);
  w.why += buf;
  return w;
}

inline EngineWait waitForBeamOn(const Engine& engine, double seconds) {
  return waitForResult(
      engine, [](const EngineResult& r) { return r.beam.on; }, seconds);
}

}  // namespace tofgate::test
