// Benchmark (issue 5 §5, issue 12): the default NICP schedule on a simulated 176x144 pair
// (`simulate-pair`, the directory in TOFGATE_BENCH_PAIR; the Makefile runs seed 1, about 8,500
// patient points, and seed 3, the largest torso, 11,232), one thread: tofgate's default
// (CHOLMOD, the stage's factorisation reused by preconditioned CG within a stage) against the
// previous default (SimplicialLDLT refactorised every iteration) and the other solver options,
// same input, same process.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "tofgate/pcd_io.h"
#include "tofgate/registration/nicp.h"

namespace {

using namespace tofgate;

struct Pair {
  Frame source, target, truth;
  std::vector<Marker> ms, mt;
};

const Pair& pair() {
  static Pair p = [] {
    // Written by `tofgate-cli simulate-pair` in the bench's working directory (see Makefile).
    const char* dir = std::getenv("TOFGATE_BENCH_PAIR");
    const std::string d = dir ? dir : "bench_pair";
    Pair q;
    q.source = readPcd(d + "/source.pcd");
    q.target = readPcd(d + "/target.pcd");
    q.truth = readPcd(d + "/source_truth.pcd");
    q.ms = readMarkersCsv(d + "/markers_source.csv");
    q.mt = readMarkersCsv(d + "/markers_target.csv");
    return q;
  }();
  return p;
}

std::map<std::string, double> g_seconds, g_error;  // configuration -> mean seconds / truth error
std::map<std::string, int> g_factorisations;

// One configuration: the default NicpParams (dynamic markers) changed by `edit`.
void run(benchmark::State& st, const std::string& key, void (*edit)(NicpParams&)) {
  const Pair& p = pair();
  NicpParams prm;
  prm.correspondence = Correspondence::DynamicMarkers;
  edit(prm);
  if (prm.solver == NicpSolver::Cholmod && !cholmodAvailable()) {
    st.SkipWithError("built without CHOLMOD");
    return;
  }
  double err = 0, solve = 0, total = 0;
  int it = 0, n = 0, fact = 0;
  for (auto _ : st) {
    NicpResult r = registerNonRigid(p.source, p.target, p.ms, p.mt, prm, &p.truth);
    total += r.seconds;
    err += r.metrics.truth_mean_mm;
    solve += r.solve_seconds;
    it = r.iterations;
    fact = r.factorisations;
    ++n;
  }
  st.counters["truth_mean_mm"] = err / n;
  st.counters["solve_s"] = solve / n;
  st.counters["iterations"] = it;
  st.counters["factorisations"] = fact;
  g_seconds[key] = total / n;
  g_error[key] = err / n;
  g_factorisations[key] = fact;
}

// The baseline of issue 12's wall-time target: the default before it (Eigen SimplicialLDLT,
// fixed pattern, a numeric factorisation every iteration).
void previousDefault(NicpParams& p) {
  p.solver = NicpSolver::SimplicialLDLT;
  p.reuse_factorisation = false;
}
void BM_NicpTofgate(benchmark::State& st) {
  run(st, "default", [](NicpParams&) {});
}
void BM_NicpPreviousDefault(benchmark::State& st) { run(st, "previous default", previousDefault); }
void BM_NicpLdltReuse(benchmark::State& st) {
  run(st, "ldlt+reuse", [](NicpParams& p) { p.solver = NicpSolver::SimplicialLDLT; });
}
void BM_NicpCholmodNoReuse(benchmark::State& st) {
  run(st, "cholmod, no reuse", [](NicpParams& p) {
    p.solver = NicpSolver::Cholmod;
    p.reuse_factorisation = false;
  });
}
// Triplet assembly and a fresh SimplicialLDLT factorisation every iteration (issue 5's baseline).
void BM_NicpBaselineFreshLDLT(benchmark::State& st) {
  run(st, "fresh ldlt", [](NicpParams& p) {
    previousDefault(p);
    p.fixed_pattern = false;
  });
}
void BM_NicpCoarseToFine(benchmark::State& st) {
  run(st, "c2f1", [](NicpParams& p) {
    p.coarse_to_fine = true;
    p.fine_stages = 1;
  });
}
// Without the marker field (issue 5's start from identity).
void BM_NicpNoMarkerField(benchmark::State& st) {
  run(st, "no marker field", [](NicpParams& p) { p.marker_field = false; });
}

}  // namespace

BENCHMARK(BM_NicpTofgate)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpPreviousDefault)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpLdltReuse)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpCholmodNoReuse)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpBaselineFreshLDLT)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpCoarseToFine)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpNoMarkerField)->Unit(benchmark::kMillisecond)->Iterations(3);

// Issue 13 §2: Cancel -> registerNonRigid returns, for Cancels spread over the run (a twelfth
// of the default's duration apart), per solver. The GUI's Cancel only sets the flag; this is how
// long the worker keeps computing afterwards.
void cancelLatency(const char* name, void (*edit)(NicpParams&), double run_s) {
  const Pair& p = pair();
  NicpParams prm;
  prm.correspondence = Correspondence::DynamicMarkers;
  edit(prm);
  std::vector<double> ms;
  for (int k = 1; k <= 11; ++k) {
    std::atomic<bool> cancel{false};
    auto job = std::async(std::launch::async,
                          [&] { return registerNonRigid(p.source, p.target, p.ms, p.mt, prm, nullptr, {}, &cancel); });
    std::this_thread::sleep_for(std::chrono::duration<double>(run_s * k / 12.0));
    const auto t = std::chrono::steady_clock::now();
    cancel = true;
    const NicpResult r = job.get();
    if (!r.cancelled) continue;  // it had finished
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count());
  }
  std::sort(ms.begin(), ms.end());
  if (ms.empty()) return;
  std::printf("  cancel -> return, %-16s %zu cancels: median %.1f ms, max %.1f ms\n", name, ms.size(),
              ms[ms.size() / 2], ms.back());
}

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::printf("\nNICP, default schedule, dynamic markers, %d x %d pair, one thread (whole registration):\n",
              pair().source.width, pair().source.height);
  const double base = g_seconds.count("previous default") ? g_seconds["previous default"] : NAN;
  for (auto& [k, sec] : g_seconds)
    std::printf("  %-18s %.3f s  %d factorisations  truth error %.3f mm  previous default/this %.2fx\n", k.c_str(), sec,
                g_factorisations[k], g_error[k], base / sec);
  if (g_seconds.count("default")) {
    cancelLatency(
        "default", [](NicpParams&) {}, g_seconds["default"]);
    cancelLatency("previous default", previousDefault, g_seconds["default"]);
  }
  return 0;
}
