// make bench (issue 14 targets): the OpenIGTLink decoder's throughput (>= 10,000 TRANSFORM
// messages per second decoded) beside the library's canonical receive path (one MessageHeader
// and one TransformMessage per message, as in OpenIGTLink's examples, without our framing
// checks); and a loopback stream at 40 Hz with 12 tools, IgtlServer -> IgtlTracker, for
// TOFGATE_BENCH_IGTL_S seconds (default 60): samples lost must be 0.
#include <benchmark/benchmark.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <thread>

#include <igtlMessageHeader.h>
#include <igtlTransformMessage.h>

#include <algorithm>
#include "tofgate/devices/openigtlink.h"
#include "tofgate/devices/simulated_tracker.h"
#include "tofgate/engine/engine.h"

namespace {
using namespace tofgate;

std::vector<std::uint8_t> stream(int messages) {
  std::vector<std::uint8_t> s;
  for (int i = 0; i < messages; ++i) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.01 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    m(0, 3) = i;
    auto b = igtlTransformMessage("Marker" + std::to_string(i % 12) + "ToTracker", m, 0.025 * (i / 12));
    s.insert(s.end(), b.begin(), b.end());
  }
  return s;
}

void BM_IgtlDecoder(benchmark::State& st) {
  const auto s = stream(10000);
  std::vector<IgtlDecoder::Pose> out;
  out.reserve(10000);
  for (auto _ : st) {
    IgtlDecoder d;
    out.clear();
    for (std::size_t off = 0; off < s.size(); off += 65536)
      d.feed(s.data() + off, std::min<std::size_t>(65536, s.size() - off), &out);
    benchmark::DoNotOptimize(out.data());
  }
  st.counters["messages_per_s"] = benchmark::Counter(10000.0 * st.iterations(), benchmark::Counter::kIsRate);
}

void BM_IgtlLibraryCanonical(benchmark::State& st) {
  const auto s = stream(10000);
  for (auto _ : st) {
    std::size_t off = 0, n = 0;
    while (off < s.size()) {
      igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
      h->InitPack();
      std::memcpy(h->GetPackPointer(), s.data() + off, h->GetPackSize());
      h->Unpack();
      off += h->GetPackSize();
      igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
      m->SetMessageHeader(h);
      m->AllocatePack();
      std::memcpy(m->GetPackBodyPointer(), s.data() + off, m->GetPackBodySize());
      off += m->GetPackBodySize();
      n += (m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY) != 0;
    }
    benchmark::DoNotOptimize(n);
  }
  st.counters["messages_per_s"] = benchmark::Counter(10000.0 * st.iterations(), benchmark::Counter::kIsRate);
}

void BM_IgtlLoopback40Hz(benchmark::State& st) {
  const char* env = std::getenv("TOFGATE_BENCH_IGTL_S");
  const double seconds = env ? std::atof(env) : 60.0;
  for (auto _ : st) {
    IgtlServer server(0);
    const int frames = static_cast<int>(seconds * 40);
    std::thread tx([&] {
      if (!server.waitForClient(5)) return;
      const auto t0 = std::chrono::steady_clock::now();
      for (int f = 0; f < frames; ++f) {
        std::this_thread::sleep_until(t0 + std::chrono::microseconds(25000 * f));
        TrackerSample s;
        s.t_s = 1000.0 + 0.025 * f;
        for (int k = 0; k < 12; ++k) {
          ToolPose p;
          p.tool = "Marker" + std::to_string(k);
          p.status = ToolStatus::Ok;
          p.p_mm = Eigen::Vector3d(k, f, 1000);
          s.tools.push_back(p);
        }
        if (!server.send(s)) return;
      }
    });
    IgtlClientConfig cfg;
    cfg.port = server.port();
    IgtlTracker client(cfg);
    std::atomic<int> got{0}, complete{0};
    client.start([&](TrackerSamplePtr s) {
      ++got;
      complete += s->tools.size() == 12;
    });
    tx.join();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    client.stop();
    st.counters["frames_sent"] = frames;
    st.counters["samples_received"] = got.load();
    st.counters["complete_samples"] = complete.load();
    st.counters["lost"] = frames - got.load();
    st.counters["crc_errors"] = static_cast<double>(client.igtlCounters().crc_errors);
  }
}

// Tracker sample delivered by the source -> its engine result published (the TrackerStage on
// the tracker thread), with the ToF engine running beside it: 10 s of both simulated streams.
void BM_TrackerToEngineResultLatency(benchmark::State& st) {
  for (auto _ : st) {
    SimulatedPatientConfig pc;
    pc.realtime = true;
    SimulatedTrackerConfig tc;
    tc.realtime = true;
    SimulatedTracker tracker(pc, tc);
    SimulatedPatientCamera cam(pc);
    Engine engine;
    engine.setTrackerCalibration(tracker.trueCalibration());
    engine.start(&cam);
    engine.attachTracker(&tracker);
    std::vector<double> lat;
    TrackerResultPtr last;
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      TrackerResultPtr r = engine.latestTracker();
      if (r && r != last) lat.push_back(r->latency_ms), last = r;
    }
    engine.stop();
    std::sort(lat.begin(), lat.end());
    st.counters["samples"] = static_cast<double>(lat.size());
    st.counters["p50_ms"] = lat.empty() ? -1 : lat[lat.size() / 2];
    st.counters["p99_ms"] = lat.empty() ? -1 : lat[static_cast<size_t>(0.99 * (lat.size() - 1))];
    st.counters["max_ms"] = lat.empty() ? -1 : lat.back();
  }
}

BENCHMARK(BM_IgtlDecoder)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TrackerToEngineResultLatency)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(BM_IgtlLibraryCanonical)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_IgtlLoopback40Hz)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
}  // namespace

BENCHMARK_MAIN();
