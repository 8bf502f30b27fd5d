// Benchmark (issue 5 §5): the default NICP schedule on a simulated 176x144 pair (about 9,000
// patient points), one thread: tofgate's solver (fixed sparsity pattern, symbolic analysis
// once, refactorisation per iteration) against the plain baseline (triplet assembly and a
// fresh SimplicialLDLT factorisation every iteration), same input, same correspondences.
#include <benchmark/benchmark.h>

#include <cstdio>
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

std::map<bool, double> g_seconds;  // fixed_pattern -> mean seconds per registration

void run(benchmark::State& st, bool fixed) {
  const Pair& p = pair();
  NicpParams prm;
  prm.correspondence = Correspondence::DynamicMarkers;
  prm.fixed_pattern = fixed;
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
  g_seconds[fixed] = total / n;
}

void BM_NicpTofgate(benchmark::State& st) { run(st, true); }
void BM_NicpBaselineFreshLDLT(benchmark::State& st) { run(st, false); }

}  // namespace

BENCHMARK(BM_NicpTofgate)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_NicpBaselineFreshLDLT)->Unit(benchmark::kMillisecond)->Iterations(3);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (g_seconds.count(true) && g_seconds.count(false))
    std::printf("\nNICP, default schedule, %zu x %zu pair, one thread: tofgate %.3f s   baseline (fresh SimplicialLDLT) %.3f s"
                "   ratio %.2fx\n", static_cast<size_t>(pair().source.width), static_cast<size_t>(pair().source.height),
                g_seconds[true], g_seconds[false], g_seconds[false] / g_seconds[true]);
  return 0;
}
