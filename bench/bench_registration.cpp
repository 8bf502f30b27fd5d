// Benchmark (issue 5 §5, issue 12): the default NICP schedule on a simulated 176x144 pair
// (`simulate-pair --seed 1`: about 8,500 patient points), one thread: tofgate's solver (fixed
// sparsity pattern, symbolic analysis once, refactorisation per iteration) against the plain
// baseline (triplet assembly and a fresh SimplicialLDLT factorisation every iteration), and the
// whole method against the same without the marker field, same input.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <map>

#include "tofgate/registration/nicp.h"
#include "tofgate/pcd_io.h"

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

std::map<std::string, double> g_seconds, g_error;  // solver -> mean seconds / truth error

void run(benchmark::State& st, bool fixed, NicpSolver solver = NicpSolver::SimplicialLDLT, int c2f = 0,
         bool marker_field = true) {
  const Pair& p = pair();
  NicpParams prm;
  prm.correspondence = Correspondence::DynamicMarkers;
  prm.marker_field = marker_field;
  prm.fixed_pattern = fixed;
  prm.solver = solver;
  prm.coarse_to_fine = c2f > 0;
  prm.fine_stages = c2f;
  const std::string key = !marker_field ? "no-marker-field"
                          : !fixed     ? "baseline"
                          : c2f        ? std::string(toString(solver)) + "+c2f" + std::to_string(c2f)
                                       : toString(solver);
  double err = 0, solve = 0, total = 0;
  int it = 0, n = 0;
  for (auto _ : st) {
    NicpResult r = registerNonRigid(p.source, p.target, p.ms, p.mt, prm, &p.truth);
    total += r.seconds;
    err += r.metrics.truth_mean_mm;
    solve += r.solve_seconds;
    it = r.iterations;
    ++n;
  }
  st.counters["truth_mean_mm"] = err / n;
  st.counters["solve_s"] = solve / n;
  st.counters["iterations"] = it;
  g_seconds[key] = total / n;
  g_error[key] = err / n;
}

void BM_NicpTofgate(benchmark::State& st) { run(st, true); }
void BM_NicpCholmod(benchmark::State& st) {
  if (!cholmodAvailable()) {
    st.SkipWithError("built without CHOLMOD");
    return;
  }
  run(st, true, NicpSolver::Cholmod);
}
void BM_NicpWarmCG(benchmark::State& st) { run(st, true, NicpSolver::WarmCG); }
void BM_NicpCoarseToFine(benchmark::State& st) { run(st, true, NicpSolver::SimplicialLDLT, static_cast<int>(st.range(0))); }
void BM_NicpBaselineFreshLDLT(benchmark::State& st) { run(st, false); }
// Without the marker field (issue 5's start from identity): the baseline of issue 12's 2 s target.
void BM_NicpNoMarkerField(benchmark::State& st) { run(st, true, NicpSolver::SimplicialLDLT, 0, false); }

}  // namespace

BENCHMARK(BM_NicpTofgate)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpCholmod)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpWarmCG)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpCoarseToFine)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpBaselineFreshLDLT)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpNoMarkerField)->Unit(benchmark::kMillisecond)->Iterations(3);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::printf("\nNICP, default schedule, dynamic markers, %d x %d pair, one thread (whole registration):\n",
              pair().source.width, pair().source.height);
  for (auto& [k, sec] : g_seconds)
    std::printf("  %-10s %.3f s   truth error %.3f mm   baseline/this %.2fx\n", k.c_str(), sec, g_error[k],
                g_seconds.count("baseline") ? g_seconds["baseline"] / sec : NAN);
  return 0;
}
