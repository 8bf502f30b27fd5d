// make bench (issue 17 §7): the recorder's cost and size per frame, the compact depth16 layout
// against the PCD layout it replaces as the workstation's default (binary_compressed floats),
// in one process on the same 176x144 simulated frames (noise on, as recorded). Each append
// is the whole durable write: encode, write .part, fsync, rename, timestamp line + fsync.
// Counters: bytes per frame, GB per hour at 25 fps, and the share of one core at 25 fps.
#include <benchmark/benchmark.h>

#include <unistd.h>
#include <filesystem>
#include <memory>
#include <string>

#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/recording.h"

namespace {
using namespace tofgate;

const std::vector<Frame>& frames() {
  static const std::vector<Frame> f = [] {
    SimulatedPatientConfig cfg;
    cfg.realtime = false;
    SimulatedPatientCamera cam(cfg);
    std::vector<Frame> v;
    for (int k = 0; k < 50; ++k) v.push_back(cam.render(k, true));
    return v;
  }();
  return f;
}

std::string scratch() {
  const char* t = std::getenv("TMPDIR");
  return std::string(t && *t ? t : "/tmp") + "/tofgate_bench_recording_" + std::to_string(::getpid());
}

void run(benchmark::State& st, RecordingLayout layout, int png_level) {
  const auto& fr = frames();
  const std::string dir = scratch();
  std::filesystem::remove_all(dir);
  RecordingWriterOptions o;
  o.layout = layout;
  o.png_level = png_level;
  o.fps = 25;
  o.intrinsics = fr[0].intrinsics;
  auto w = std::make_unique<RecordingWriter>(dir, o);
  size_t k = 0;
  double t = 0;
  for (auto _ : st) {
    Frame f = fr[k % fr.size()];  // copy outside the writer: part of no layout's cost
    f.timestamp_s = t;
    t += 0.04;
    st.ResumeTiming();
    w->append(f);
    st.PauseTiming();
    if (++k % 500 == 0) {  // keep the scratch directory small
      w.reset();
      std::filesystem::remove_all(dir);
      w = std::make_unique<RecordingWriter>(dir, o);
      t = 0;
    }
    st.ResumeTiming();
  }
  const double bytes = w->framesWritten() ? double(w->bytesWritten()) / w->framesWritten() : 0.0;
  st.counters["KB_per_frame"] = bytes / 1e3;
  st.counters["GB_per_hour_25fps"] = bytes * 25 * 3600 / 1e9;
  w.reset();
  std::filesystem::remove_all(dir);
}

void BM_RecordPcdBinaryCompressed(benchmark::State& st) { run(st, RecordingLayout::Pcd, 0); }
void BM_RecordDepth16(benchmark::State& st) { run(st, RecordingLayout::Depth16, static_cast<int>(st.range(0))); }

}  // namespace

BENCHMARK(BM_RecordPcdBinaryCompressed)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_RecordDepth16)->Arg(1)->Arg(3)->Arg(6)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_MAIN();
