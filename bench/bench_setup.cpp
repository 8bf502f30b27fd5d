// Benchmark (issue 33, targets): patient setup from 10 frames on one core - averaging, the live
// surface and the robust point-to-plane registration onto the real BODY contour (306,208
// vertices) - against PCL's IterativeClosestPointWithNormals (point-to-plane, the same live
// points and reference normals, the same 60 mm first gate), same input, same process. Input:
// simulated patients (SimulatedSetupScene) displaced within +-20 mm and +-3 degrees, sigma
// 3 mm noise and flying pixels, seeds 1..6. The table at the end: time per setup and the
// error of the recovered displacement at the isocentre (mm) and of its rotation (degrees).
#include <benchmark/benchmark.h>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "tofgate/devices/simulated_setup_scene.h"
#include "tofgate/planning/dicom_rt.h"
#include "tofgate/setup/motion_monitor.h"
#include "tofgate/setup/room_frame.h"
#include "tofgate/setup/setup_registration.h"
#include "tofgate/stats.h"

namespace {

using namespace tofgate;
using namespace tofgate::setup;

struct Case {
  std::vector<Frame> frames;
  Eigen::Isometry3d camera_from_room, truth;
};

pcl::PointNormal pointNormal(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
  pcl::PointNormal pn;
  pn.x = static_cast<float>(p.x());
  pn.y = static_cast<float>(p.y());
  pn.z = static_cast<float>(p.z());
  pn.normal_x = static_cast<float>(n.x());
  pn.normal_y = static_cast<float>(n.y());
  pn.normal_z = static_cast<float>(n.z());
  return pn;
}

struct Input {
  planning::Reference body;
  SetupReference ref;
  std::vector<Case> cases;
  // Monitoring (issue 34): 20 s at 20 frames/s of a breathing patient drifting 2 mm and rolling
  // 0.5 degrees, seed 1, with the truth of each frame.
  std::vector<Frame> stream;
  std::vector<Eigen::Isometry3d> stream_truth;
  Eigen::Isometry3d stream_camera;
  pcl::PointCloud<pcl::PointNormal>::Ptr target;
};

const Input& input() {
  static const Input in = [] {
    Input q;
    const std::string dir = std::string(TOFGATE_BENCH_DATA) + "/dicom";
    const planning::Plan plan = planning::readPlan(dir + "/rtplan.dcm");
    q.body = planning::loadReference(dir + "/rtss.dcm", &plan);
    q.ref = planning::setupReference(q.body);
    planning::ContourMeshOptions o;
    o.spacing_mm = 0.8;
    o.origin_shift_mm = 0.37;
    const TriangleMesh scene_body = planning::loadReference(dir + "/rtss.dcm", &plan, o).mesh;
    for (std::uint64_t seed = 1; seed <= 6; ++seed) {
      std::mt19937_64 rng(seed * 31 + 5);
      std::uniform_real_distribution<double> U(-1, 1);
      Pose6 p;
      p.lat_mm = 20 * U(rng);
      p.long_mm = 20 * U(rng);
      p.vert_mm = 20 * U(rng);
      p.pitch_deg = 3 * U(rng);
      p.roll_deg = 3 * U(rng);
      p.yaw_deg = 3 * U(rng);
      SetupSceneConfig cfg;
      cfg.seed = seed;
      cfg.breathing = false;
      cfg.patient_from_reference = fromPose6(p);
      SimulatedSetupScene scene(scene_body, cfg);
      Case c;
      for (int k = 0; k < 10; ++k) c.frames.push_back(scene.render(k));
      c.camera_from_room = scene.cameraFromRoom();
      c.truth = cfg.patient_from_reference;
      q.cases.push_back(std::move(c));
    }
    {
      SetupSceneConfig cfg;
      cfg.seed = 1;
      cfg.fps = 20;
      cfg.patient_from_reference = fromPose6(Pose6{1.0, -1.5, 0.5, 0.3, -0.2, 0.4});
      SetupMotion m;
      m.drift = Pose6{0.8, 1.6, -0.8, 0, 0.5, 0};
      m.drift_s = 20;
      cfg.motion = [m](double t) { return m.transform(t); };
      SimulatedSetupScene scene(scene_body, cfg);
      for (int k = 0; k < 400; ++k) {
        q.stream.push_back(scene.render(k));
        q.stream_truth.push_back(scene.truthAt(q.stream.back().timestamp_s));
      }
      q.stream_camera = scene.cameraFromRoom();
    }
    // PCL's target: the usable reference vertices with their normals (the same rule).
    q.target.reset(new pcl::PointCloud<pcl::PointNormal>);
    for (size_t i = 0; i < q.ref.points.size(); ++i)
      if (q.ref.usable[i]) q.target->push_back(pointNormal(q.ref.points[i], q.ref.normals[i]));
    return q;
  }();
  return in;
}

struct Tally {
  double seconds = 0, worst_mm = 0, worst_deg = 0, sum_mm = 0;
  int runs = 0;
};
std::map<std::string, Tally> g_tally;

void record(const std::string& key, double s, const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth) {
  const Eigen::Isometry3d E = estimate.inverse() * truth;
  Tally& t = g_tally[key];
  t.seconds += s;
  t.worst_mm = std::max(t.worst_mm, E.translation().norm());
  t.worst_deg = std::max(t.worst_deg, rotationAngleDeg(E));
  t.sum_mm += E.translation().norm();
  ++t.runs;
}

// tofgate: the whole setup from the 10 frames (average, live surface, registration).
void BM_SetupTofgate(benchmark::State& st) {
  const Input& in = input();
  size_t k = 0;
  for (auto _ : st) {
    const Case& c = in.cases[k++ % in.cases.size()];
    const auto t0 = std::chrono::steady_clock::now();
    const LiveSurface live = liveSurface(averageFrames(c.frames), c.camera_from_room);
    const SetupResult r = registerSetup(live, in.ref);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    record("tofgate (robust point-to-plane)", s, r.patient_from_reference, c.truth);
    benchmark::DoNotOptimize(r.rms_mm);
  }
}

// PCL: the same averaged live surface, subsampled to the same 6,000 points, with its normals;
// IterativeClosestPointWithNormals (point-to-plane LLS), 60 mm correspondence distance (the
// start tofgate's gate has), 50 iterations, transformation epsilon 1e-8. The target's k-d tree
// is built in every run (as tofgate builds its own). prefilter: only the live points within 60
// mm of the reference at the start take part (tofgate's candidate rule, with PCL's k-d tree) -
// what plain ICP needs to keep the couch and the floor out.
void runPcl(benchmark::State& st, bool prefilter) {
  const Input& in = input();
  size_t k = 0;
  for (auto _ : st) {
    const Case& c = in.cases[k++ % in.cases.size()];
    const auto t0 = std::chrono::steady_clock::now();
    const LiveSurface live = liveSurface(averageFrames(c.frames), c.camera_from_room);
    pcl::PointCloud<pcl::PointNormal>::Ptr all(new pcl::PointCloud<pcl::PointNormal>);
    for (size_t i = 0; i < live.points.size(); ++i) all->push_back(pointNormal(live.points[i], live.normals[i]));
    pcl::PointCloud<pcl::PointNormal>::Ptr cand(new pcl::PointCloud<pcl::PointNormal>);
    if (prefilter) {
      pcl::KdTreeFLANN<pcl::PointNormal> kd;
      kd.setInputCloud(in.target);
      pcl::Indices idx(1);
      std::vector<float> d2(1);
      for (auto& p : *all)
        if (kd.nearestKSearch(p, 1, idx, d2) == 1 && d2[0] < 60.f * 60.f) cand->push_back(p);
    } else {
      cand = all;
    }
    pcl::PointCloud<pcl::PointNormal>::Ptr src(new pcl::PointCloud<pcl::PointNormal>);
    const size_t step = std::max<size_t>(1, (cand->size() + 5999) / 6000);
    for (size_t i = 0; i < cand->size(); i += step) src->push_back((*cand)[i]);
    pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;
    icp.setInputSource(src);
    icp.setInputTarget(in.target);
    icp.setMaxCorrespondenceDistance(60.0);
    icp.setMaximumIterations(50);
    icp.setTransformationEpsilon(1e-8);
    pcl::PointCloud<pcl::PointNormal> aligned;
    icp.align(aligned);
    // PCL's result takes the live surface onto the reference: reference_from_patient.
    Eigen::Isometry3d ref_from_live(icp.getFinalTransformation().cast<double>());
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    record(prefilter ? "PCL ICPWithNormals, tofgate's candidates" : "PCL IterativeClosestPointWithNormals", s,
           ref_from_live.inverse(), c.truth);
    benchmark::DoNotOptimize(aligned.size());
  }
}

void BM_SetupPclPointToPlane(benchmark::State& st) { runPcl(st, false); }
void BM_SetupPclPointToPlanePrefiltered(benchmark::State& st) { runPcl(st, true); }

// Monitoring: the motion monitor on every frame of the stream (warm-started; the first frame
// cold) against the setup registration cold-started on each single frame (the baseline: what a
// per-frame setup would cost). Per-frame times are gathered for the median and p99.
std::vector<double> g_monitor_ms, g_cold_ms;
double g_monitor_worst_mm = 0, g_monitor_worst_deg = 0, g_cold_worst_mm = 0;
size_t g_monitor_valid = 0;

void BM_MonitorPerFrame(benchmark::State& st) {
  const Input& in = input();
  for (auto _ : st) {
    MonitorSetup ms;
    ms.reference = std::shared_ptr<const SetupReference>(&in.ref, [](const SetupReference*) {});
    ms.camera_from_room_m = in.stream_camera;
    MotionMonitor mon(ms);
    for (size_t k = 0; k < in.stream.size(); ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const DeviationSample d = mon.process(in.stream[k]);
      g_monitor_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      if (!d.valid) continue;
      const Eigen::Isometry3d E = d.patient_from_reference.inverse() * in.stream_truth[k];
      g_monitor_worst_mm = std::max(g_monitor_worst_mm, E.translation().norm());
      g_monitor_worst_deg = std::max(g_monitor_worst_deg, rotationAngleDeg(E));
      ++g_monitor_valid;
    }
  }
}

void BM_SetupColdPerFrame(benchmark::State& st) {
  const Input& in = input();
  size_t k = 0;
  for (auto _ : st) {
    const Frame& f = in.stream[(k * 37) % in.stream.size()];
    const auto t0 = std::chrono::steady_clock::now();
    const SetupResult r = registerSetup(liveSurface(f, in.stream_camera), in.ref);
    g_cold_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    const Eigen::Isometry3d E = r.patient_from_reference.inverse() * in.stream_truth[(k * 37) % in.stream.size()];
    g_cold_worst_mm = std::max(g_cold_worst_mm, E.translation().norm());
    ++k;
  }
}

BENCHMARK(BM_SetupTofgate)->Unit(benchmark::kMillisecond)->Iterations(12);
BENCHMARK(BM_MonitorPerFrame)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_SetupColdPerFrame)->Unit(benchmark::kMillisecond)->Iterations(20);
BENCHMARK(BM_SetupPclPointToPlane)->Unit(benchmark::kMillisecond)->Iterations(6);
BENCHMARK(BM_SetupPclPointToPlanePrefiltered)->Unit(benchmark::kMillisecond)->Iterations(6);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  input();  // the reference and the scenes outside the timing
  benchmark::RunSpecifiedBenchmarks();
  std::printf(
      "\npatient setup from 10 frames, 176x144, real BODY (%zu vertices), +-20 mm / +-3 deg, sigma 3 mm, one core\n",
      input().ref.points.size());
  std::printf("%-42s %10s %12s %12s %12s\n", "method", "s/setup", "mean mm", "worst mm", "worst deg");
  for (auto& [key, t] : g_tally)
    std::printf("%-42s %10.3f %12.3f %12.3f %12.3f\n", key.c_str(), t.seconds / t.runs, t.sum_mm / t.runs, t.worst_mm,
                t.worst_deg);
  std::printf("\nmonitoring per frame, 176x144 at 20 frames/s, the real BODY, breathing, one core (%zu frames)\n",
              g_monitor_ms.size());
  std::printf("%-42s %10s %10s %10s %12s\n", "method", "median ms", "p99 ms", "max ms", "worst mm");
  std::printf("%-42s %10.2f %10.2f %10.2f %12.3f (%.3f deg, %zu valid)\n", "tofgate motion monitor (warm)",
              percentileOf(g_monitor_ms, 0.5), percentileOf(g_monitor_ms, 0.99),
              *std::max_element(g_monitor_ms.begin(), g_monitor_ms.end()), g_monitor_worst_mm, g_monitor_worst_deg,
              g_monitor_valid);
  std::printf("%-42s %10.2f %10.2f %10.2f %12.3f\n", "setup registration, cold, single frame",
              percentileOf(g_cold_ms, 0.5), percentileOf(g_cold_ms, 0.99),
              *std::max_element(g_cold_ms.begin(), g_cold_ms.end()), g_cold_worst_mm);
  benchmark::Shutdown();
  return 0;
}
