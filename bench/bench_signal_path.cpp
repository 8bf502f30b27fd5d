// Benchmark (issue 3 §6): the whole per-frame path - normals -> histogram -> planes ->
// segmentation -> ROI signals - of tofgate against a baseline of the same steps built from PCL
// (IntegralImageNormalEstimation, OrganizedMultiPlaneSegmentation, the table as its largest
// plane, points above it, a least-squares plane per ROI), on the same simulated frames, one
// thread. Prints both medians and their ratio.
#include <benchmark/benchmark.h>
#include <pcl/common/centroid.h>
#include <pcl/common/eigen.h>
#include <pcl/features/integral_image_normal.h>
#include <pcl/features/normal_3d.h>
#include <pcl/point_types.h>
#include <pcl/segmentation/organized_multi_plane_segmentation.h>

#include <cstdio>
#include <map>
#include <memory>

#include <atomic>
#include <mutex>
#include <thread>
#include "tofgate/devices/frame_list_source.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/engine/engine.h"
#include "tofgate/engine/pipeline.h"
#include "tofgate/stats.h"

namespace {

using namespace tofgate;

struct Input {
  std::vector<FramePtr> frames;
  std::vector<pcl::PointCloud<pcl::PointXYZ>::Ptr> clouds;
  std::vector<Roi> rois;
};

const Input& input(int w, int h) {
  static std::map<int, Input> cache;
  auto it = cache.find(w);
  if (it != cache.end()) return it->second;
  Input in;
  SimulatedPatientConfig cfg;
  cfg.width = w;
  cfg.height = h;
  if (w == 640) {  // a Kinect-like RGB-D camera above the table
    cfg.hfov_deg = 57.0;
    cfg.vfov_deg = 43.0;
    cfg.noise_mm = 1.5;
  }
  cfg.realtime = false;
  SimulatedPatientCamera cam(cfg);
  for (int k = 0; k < 40; ++k) {
    auto f = std::make_shared<Frame>(cam.render(k * 3));
    auto c = pcl::PointCloud<pcl::PointXYZ>::Ptr(new pcl::PointCloud<pcl::PointXYZ>(f->width, f->height));
    for (size_t i = 0; i < f->size(); ++i) {
      const Point3f& p = f->points[i];
      (*c)[i] = pcl::PointXYZ(p.x, p.y, p.z);
    }
    c->is_dense = false;
    in.frames.push_back(f);
    in.clouds.push_back(c);
  }
  in.rois = {Roi::rect("thorax", 0, 0, w, h / 2.0), Roi::rect("abdomen", 0, h / 2.0, w, h / 2.0)};
  return cache[w] = in;
}

void BM_Tofgate(benchmark::State& st) {
  const Input& in = input(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)));
  PipelineConfig cfg;
  cfg.plane_detect_interval = static_cast<int>(st.range(2));  // 1: planes every frame, like the baseline
  SignalPipeline pipe(cfg);
  for (int k = 0; k < 15; ++k) pipe.process(in.frames[k]);  // settle the table lock
  size_t k = 0;
  double planes = 0, patient = 0, signals = 0;
  for (auto _ : st) {
    auto r = pipe.process(in.frames[k++ % in.frames.size()]);
    planes += r->timings.planes_ms;
    patient += r->timings.patient_ms;
    signals += r->timings.signals_ms;
    benchmark::DoNotOptimize(r->samples.data());
  }
  st.counters["planes_ms"] = planes / k;
  st.counters["patient_ms"] = patient / k;
  st.counters["signals_ms"] = signals / k;
}

struct PclPath {
  pcl::IntegralImageNormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  pcl::OrganizedMultiPlaneSegmentation<pcl::PointXYZ, pcl::Normal, pcl::Label> mps;
  std::vector<std::vector<std::uint8_t>> masks;
  PclPath(const Input& in, int w, int h) {
    ne.setNormalEstimationMethod(ne.AVERAGE_3D_GRADIENT);
    ne.setMaxDepthChangeFactor(0.05f);
    ne.setNormalSmoothingSize(6.0f);
    mps.setMinInliers(200);
    mps.setAngularThreshold(5.0 * M_PI / 180.0);
    mps.setDistanceThreshold(0.02);
    for (auto& r : in.rois) masks.push_back(r.rasterize(w, h));
  }
  /// The abdomen ROI's height above the table (mm) of one cloud.
  double run(const pcl::PointCloud<pcl::PointXYZ>::Ptr& cloud) {
    pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
    ne.setInputCloud(cloud);
    ne.compute(*normals);
    std::vector<pcl::ModelCoefficients> coeffs;
    std::vector<pcl::PointIndices> inliers;
    mps.setInputNormals(normals);
    mps.setInputCloud(cloud);
    mps.segment(coeffs, inliers);
    // Table: the largest plane; patient: points more than 30 mm above it.
    size_t best = 0;
    for (size_t i = 1; i < inliers.size(); ++i)
      if (inliers[i].indices.size() > inliers[best].indices.size()) best = i;
    Eigen::Vector4f t(0, 0, -1, 1.2f);
    if (!coeffs.empty())
      t = Eigen::Vector4f(coeffs[best].values[0], coeffs[best].values[1], coeffs[best].values[2],
                          coeffs[best].values[3]);
    if (t[3] < 0) t = -t;
    double signal = NAN;
    for (auto& m : masks) {
      pcl::Indices idx;
      for (size_t i = 0; i < cloud->size(); ++i) {
        const auto& p = (*cloud)[i];
        if (m[i] && std::isfinite(p.z) && t.head<3>().dot(p.getVector3fMap()) + t[3] > 0.03f)
          idx.push_back(static_cast<int>(i));
      }
      Eigen::Matrix3f cov;
      Eigen::Vector4f c;
      if (pcl::computeMeanAndCovarianceMatrix(*cloud, idx, cov, c) > 3) {
        float curv;
        Eigen::Vector4f plane;
        pcl::computePointNormal(*cloud, idx, plane, curv);
        signal = 1e3 * (t.head<3>().dot(c.head<3>()) + t[3]);
      }
    }
    return signal;
  }
};

void BM_PclBaseline(benchmark::State& st) {
  const Input& in = input(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)));
  PclPath path(in, static_cast<int>(st.range(0)), static_cast<int>(st.range(1)));
  size_t k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(path.run(in.clouds[k++ % in.clouds.size()]));
}

// Issue 6 §2: latency from a frame's capture time stamp to its gate decision, in the
// threaded engine (ring buffer, engine thread, pipeline, gating stage), frames replayed at
// 25 fps. Baseline: the PCL path plus the same gate, called synchronously per frame (no
// queue at all, so its latency is its processing time - a lower bound for a threaded one).
GateConfig benchGate() { return GateConfig::window(GateMode::Amplitude, 0, 1000); }

void BM_GateLatencyEngine(benchmark::State& st) {
  const Input& in = input(176, 144);
  std::vector<double> lat;
  for (auto _ : st) {
    FrameListSource src(in.frames, 500, 25.0, /*paced=*/true);
    Engine engine;
    engine.setGating({{"abdomen", benchGate()}});
    std::mutex mu;
    engine.setResultListener([&](const ResultPtr& r) {
      if (r->frameless || !std::isfinite(r->gate_latency_ms) || r->frame_index < 15) return;
      std::lock_guard<std::mutex> lk(mu);
      lat.push_back(r->gate_latency_ms);
    });
    engine.start(&src);
    while (src.status().state != SourceState::Finished && src.status().state != SourceState::Error)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    engine.stop();
  }
  st.counters["frames"] = lat.size();
  st.counters["p50_ms"] = percentileOf(lat, 0.5);
  st.counters["p99_ms"] = percentileOf(lat, 0.99);
  st.counters["max_ms"] = percentileOf(lat, 1.0);
  std::printf(
      "Gate decision latency (capture -> decision), threaded engine, 176x144 at 25 fps, %zu frames:"
      " p50 %.3f ms  p99 %.3f ms  max %.3f ms\n",
      lat.size(), percentileOf(lat, 0.5), percentileOf(lat, 0.99), percentileOf(lat, 1.0));
}

void BM_GateLatencyPclBaseline(benchmark::State& st) {
  const Input& in = input(176, 144);
  PclPath path(in, 176, 144);
  std::vector<double> lat;
  for (auto _ : st) {
    GatingChannel ch(benchGate());
    for (int k = 0; k < 500; ++k) {
      const double t0 = steadyNowS();
      GateInput g;
      g.t_s = k / 25.0;
      g.value_mm = path.run(in.clouds[k % in.clouds.size()]);
      benchmark::DoNotOptimize(ch.update(g));
      if (k >= 15) lat.push_back((steadyNowS() - t0) * 1e3);
    }
  }
  st.counters["p50_ms"] = percentileOf(lat, 0.5);
  st.counters["p99_ms"] = percentileOf(lat, 0.99);
  std::printf("Gate decision latency, PCL path + gate, synchronous, 176x144, %zu frames: p50 %.3f ms  p99 %.3f ms\n",
              lat.size(), percentileOf(lat, 0.5), percentileOf(lat, 0.99));
}

class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (auto& r : runs)
      if (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median")
        medians_[r.run_name.function_name + "/" + r.run_name.args] = r.GetAdjustedRealTime();
  }
  void Finalize() override {
    ConsoleReporter::Finalize();
    std::printf("\nPer-frame path, median ms (one thread):\n");
    for (const char* size : {"176/144", "640/480"}) {
      auto b = medians_.find(std::string("BM_PclBaseline/") + size);
      if (b == medians_.end()) continue;
      for (const char* every : {"1", "10"}) {
        auto a = medians_.find(std::string("BM_Tofgate/") + size + "/" + every);
        if (a == medians_.end()) continue;
        std::printf("  %-8s tofgate (planes every %s. frame) %8.3f ms   PCL baseline %8.3f ms   ratio %.1fx\n", size,
                    every, a->second, b->second, b->second / a->second);
      }
    }
    std::printf(
        "  (each figure: median over 5 repetitions of the mean time per frame; with planes every 10th\n"
        "   frame that mean includes the detection frames)\n");
  }

 private:
  std::map<std::string, double> medians_;
};

}  // namespace

BENCHMARK(BM_Tofgate)
    ->Args({176, 144, 1})
    ->Args({640, 480, 1})
    ->Args({176, 144, 10})
    ->Args({640, 480, 10})
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(5)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_PclBaseline)
    ->Args({176, 144})
    ->Args({640, 480})
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(5)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_GateLatencyEngine)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GateLatencyPclBaseline)->Iterations(1)->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  RatioReporter rep;
  benchmark::RunSpecifiedBenchmarks(&rep);
  benchmark::Shutdown();
  return 0;
}
