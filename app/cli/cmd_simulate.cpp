#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include "cli_args.h"
#include "commands.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/simulated_tracker.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/recording.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_csv.h"

namespace tofgate::cli {

namespace {

/// The simulated patient of `simulate` (not real time: frames as fast as they render).
SimulatedPatientConfig patientOptions(const Args& a, double seconds) {
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  cfg.fps = a.getDouble("fps", 25.0);
  if (cfg.fps < 1 || cfg.fps > 120) throw UsageError("--fps must be within 1..120");
  cfg.breathing.seed = static_cast<std::uint64_t>(a.getInt("seed", 1));
  if (a.has("pattern") && !parseBreathingPattern(a.get("pattern"), &cfg.breathing.pattern))
    throw UsageError("--pattern must be abdominal, thoracic, mixed or switch");
  cfg.noise_mm = a.getDouble("noise-mm", 3.0);
  if (cfg.noise_mm < 0 || cfg.noise_mm > 50) throw UsageError("--noise-mm must be within 0..50");
  cfg.tilt_deg = a.getDouble("tilt-deg", 0.0);
  if (std::fabs(cfg.tilt_deg) > 30) throw UsageError("--tilt-deg must be within -30..30");
  cfg.camera_height_m = a.getDouble("height-m", 1.2);
  if (cfg.camera_height_m < 0.8 || cfg.camera_height_m > 2.0) throw UsageError("--height-m must be within 0.8..2.0");
  cfg.breathing.amplitude_scale = a.getDouble("breathing-scale", 1.0);
  if (!(cfg.breathing.amplitude_scale >= 0 && cfg.breathing.amplitude_scale <= 5))
    throw UsageError("--breathing-scale must be within 0..5");
  cfg.markers = a.has("markers");
  cfg.empty_table = a.has("empty-table");
  cfg.breathing.breathing = !a.has("static") && !cfg.empty_table;
  cfg.breathing.irregular = true;
  cfg.breathing.switch_time_s = seconds / 2;
  if (a.has("trace")) cfg.breathing.trace = std::make_shared<RespiratoryTrace>(loadTrace(a.get("trace")));

  return cfg;
}

/// The stereo tracker over the same patient (issue 14 §7): its samples (tracker.csv), their
/// truth (true marker poses at the same tracker times, same layout) and the calibration's
/// truth. Returns the number of samples.
unsigned long writeSimulatedTracker(const std::string& out, const SimulatedPatientConfig& cfg,
                                    const SimulatedTrackerConfig& tc, double seconds) {
  namespace fs = std::filesystem;
  SimulatedTracker tracker(cfg, tc);
  TrackerRecording meas, truth_rec;
  for (size_t m = 0; m < tracker.templates().size(); ++m) {
    meas.tools.push_back(tracker.templates().name(m));
    truth_rec.tools.push_back(tracker.templates().name(m));
  }
  TrackerSample s;
  TrackerTruth tt;
  for (;;) {
    tracker.next(&s, &tt);
    if (tt.t_sim_s >= seconds) break;
    meas.samples.push_back(s);
    TrackerSample ts;
    ts.t_s = s.t_s;
    for (size_t m = 0; m < tracker.templates().size(); ++m) ts.tools.push_back(tracker.truePose(m, tt.t_sim_s));
    truth_rec.samples.push_back(ts);
  }
  writeTrackerCsv((fs::path(out) / "tracker.csv").string(), meas);
  writeTrackerCsv((fs::path(out) / "tracker_truth.csv").string(), truth_rec);
  writeTrackerCalibration((fs::path(out) / "calibration_truth.json").string(), tracker.trueCalibration(), true);
  if (tracker.wrongIdentities() > 0)
    throw std::runtime_error("the simulated tracker identified a marker wrongly (a bug): " +
                             std::to_string(tracker.wrongIdentities()));
  return meas.samples.size();
}

}  // namespace

int cmdSimulate(int argc, char** argv) {
  Args a(
      argc, argv, 2,
      {"seconds", "fps", "seed", "pattern", "noise-mm", "tilt-deg", "height-m", "trace", "breathing-scale", "layout"},
      {"markers", "static", "empty-table", "tracker"});
  if (a.positional().size() != 1) throw UsageError("simulate needs exactly one OUT directory");
  const std::string out = a.positional()[0];
  const double seconds = a.getDouble("seconds", 20.0);
  if (seconds <= 0 || seconds > 3600) throw UsageError("--seconds must be within (0, 3600]");
  SimulatedPatientConfig cfg = patientOptions(a, seconds);
  SimulatedTrackerConfig tc;
  tc.seed = cfg.breathing.seed;
  tc.realtime = false;
  if (a.has("tracker")) cfg.marker_discs = SimulatedTracker(cfg, tc).markerDiscs();  // seen by the ToF too
  SimulatedPatientCamera cam(cfg);
  RecordingWriterOptions wo;
  wo.fps = cfg.fps;
  wo.source = std::string("tofgate-cli simulate (") + toString(cfg.breathing.pattern) + ")";
  wo.intrinsics = cam.intrinsics();
  // The PCD layout by default (DESIGN.md: opens in pcl_viewer/CloudCompare); depth16 on request.
  if (a.has("layout") && (!parseRecordingLayout(a.get("layout"), &wo.layout) || wo.layout == RecordingLayout::Auto))
    throw UsageError("--layout must be pcd or depth16");
  RecordingWriter writer(out, wo);
  const auto frames = static_cast<std::int64_t>(std::llround(seconds * cfg.fps));
  std::ostringstream truth, markers;
  truth << "frame,t,thorax_mm,abdomen_mm\n";
  if (cfg.markers) markers << "frame,t,id,x,y,z\n";
  truth.precision(6);
  markers.precision(7);
  for (std::int64_t k = 0; k < frames; ++k) {
    Frame f = cam.render(k, cfg.noise_mm > 0);
    writer.append(f);
    SimTruth t = cam.truth(k);
    truth << k << ',' << std::fixed << t.t_s << ',' << t.thorax_mm << ',' << t.abdomen_mm << '\n';
    for (auto& m : t.markers)
      markers << k << ',' << t.t_s << ',' << m.id << ',' << m.x << ',' << m.y << ',' << m.z << '\n';
    if (k % 100 == 0) std::fprintf(stderr, "simulate: frame %lld/%lld\n", (long long)k, (long long)frames);
  }
  writer.close();
  std::string err;
  namespace fs = std::filesystem;
  if (!writeFileAtomic((fs::path(out) / "truth.csv").string(), truth.str(), &err))
    throw std::runtime_error("truth.csv: " + err);
  if (cfg.markers) {
    if (!writeFileAtomic((fs::path(out) / "markers_truth.csv").string(), markers.str(), &err))
      throw std::runtime_error("markers_truth.csv: " + err);
    std::ostringstream m0;
    m0 << "id,x,y,z\n";
    m0.precision(7);
    for (auto& m : cam.truth(0).markers) m0 << m.id << ',' << m.x << ',' << m.y << ',' << m.z << '\n';
    if (!writeFileAtomic((fs::path(out) / "markers.csv").string(), m0.str(), &err))
      throw std::runtime_error("markers.csv: " + err);
  }
  // The stereo tracker over the same patient (issue 14 §7): its samples, their truth (true
  // marker poses at the same tracker times, same layout) and the calibration's truth.
  const unsigned long tracker_samples = a.has("tracker") ? writeSimulatedTracker(out, cfg, tc, seconds) : 0;
  Json j = Json::object();
  j.set("command", "simulate");
  j.set("out", out);
  j.set("frames", static_cast<long long>(frames));
  j.set("layout", toString(writer.layout()));
  j.set("frame_bytes_mean", frames > 0 ? static_cast<double>(writer.bytesWritten()) / frames : 0.0);
  j.set("width", cfg.width);
  j.set("height", cfg.height);
  j.set("fps", cfg.fps);
  j.set("seconds", seconds);
  j.set("pattern", toString(cfg.breathing.pattern));
  j.set("noise_mm", cfg.noise_mm);
  j.set("tilt_deg", cfg.tilt_deg);
  j.set("markers", cfg.markers);
  j.set("tracker", a.has("tracker"));
  if (a.has("tracker")) j.set("tracker_samples", tracker_samples);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace tofgate::cli
