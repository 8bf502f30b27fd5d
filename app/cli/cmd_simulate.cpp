#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include "command.h"
#include "commands.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/simulated_tracker.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/recording.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_csv.h"

namespace tofgate::cli {

namespace {

/// The simulated patient of `simulate` (not real time: frames as fast as they render).
SimulatedPatientConfig patientOptions(const Command& a, double seconds) {
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  cfg.fps = a.getDouble("fps");
  if (cfg.fps < 1 || cfg.fps > 120) throw UsageError("--fps must be within 1..120");
  cfg.breathing.seed = static_cast<std::uint64_t>(a.getInt("seed"));
  if (!parseBreathingPattern(a.get("pattern"), &cfg.breathing.pattern))
    throw UsageError("--pattern must be abdominal, thoracic, mixed or switch");
  cfg.noise_mm = a.getDouble("noise-mm");
  if (cfg.noise_mm < 0 || cfg.noise_mm > 50) throw UsageError("--noise-mm must be within 0..50");
  cfg.tilt_deg = a.getDouble("tilt-deg");
  if (std::fabs(cfg.tilt_deg) > 30) throw UsageError("--tilt-deg must be within -30..30");
  cfg.camera_height_m = a.getDouble("height-m");
  if (cfg.camera_height_m < 0.8 || cfg.camera_height_m > 2.0) throw UsageError("--height-m must be within 0.8..2.0");
  cfg.breathing.amplitude_scale = a.getDouble("breathing-scale");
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

int runSimulate(const Command& a) {
  if (a.has("structure") || a.has("board")) return runSimulateSetup(a);
  const std::string out = a.positional()[0];
  const double seconds = a.getDouble("seconds");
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
  // The compact layout by default, as every recording tofgate writes (DESIGN.md); `--layout pcd`
  // for pcl_viewer and CloudCompare (or `export-pcd` afterwards).
  if (!parseRecordingLayout(a.get("layout"), &wo.layout) || wo.layout == RecordingLayout::Auto)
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
  namespace fs = std::filesystem;
  writeTextOrThrow((fs::path(out) / "truth.csv").string(), truth.str());
  if (cfg.markers) {
    writeTextOrThrow((fs::path(out) / "markers_truth.csv").string(), markers.str());
    std::vector<Marker> first;  // frame 0's markers in the markers CSV of register (one writer)
    for (auto& m : cam.truth(0).markers) first.push_back(Marker{m.id, Eigen::Vector3d(m.x, m.y, m.z)});
    writeTextOrThrow((fs::path(out) / "markers.csv").string(), markersCsv(first));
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

}  // namespace

void addSimulate(Commands& cli) {
  cli.add("simulate", "Record the simulated patient: a depth recording with its breathing truth", runSimulate)
      .positional("OUT", "the recording directory to write")
      .option("--seconds", "S", "length, s (0..3600]", "20")
      .option("--fps", "F", "frame rate, Hz (1..120)", "25")
      .option("--seed", "N", "random seed of the breathing and the noise", "1")
      .option("--pattern", "abdominal|thoracic|mixed|switch",
              "breathing pattern (switch: thoracic to abdominal half-way)", "mixed")
      .option("--noise-mm", "SIGMA", "depth noise at the reference range, mm (0..50)", "3")
      .option("--tilt-deg", "A", "camera tilt about the patient's left-right axis, degrees (-30..30)", "0")
      .option("--height-m", "H", "camera height above the table, m (0.8..2.0)", "1.2")
      .option("--breathing-scale", "S", "breathing amplitude factor (0..5)", "1")
      .option("--trace", "FILE", "breathe this t,value trace (CSV, s and mm) instead of the model")
      .option("--layout", "pcd|depth16", "depth16: 16-bit depth and amplitude PNGs (compact); pcd: one PCD per frame",
              "depth16")
      .flag("--markers", "skin markers: markers.csv (frame 0) and markers_truth.csv (every frame)")
      .flag("--static", "no breathing")
      .flag("--empty-table", "the table without the patient (for --table of signals and monitor)")
      .flag("--tracker", "the stereo tracker too: tracker.csv, tracker_truth.csv, calibration_truth.json")
      .option("--structure", "FILE",
              "patient setup (issue 33): this RT Structure Set's external contour on the couch (with --plan); "
              "writes room.json and setup_truth.json")
      .option("--plan", "FILE", "the RT Plan: isocentre and patient position (with --structure)")
      .option("--shift-mm", "X,Y,Z", "with --structure: the patient's displacement lat,long,vert, mm (IEC 61217)",
              "0,0,0")
      .option("--rotate-deg", "P,R,Y", "with --structure: pitch,roll,yaw about the isocentre, degrees", "0,0,0")
      .option(
          "--drift-mm", "X,Y,Z",
          "with --structure: intrafraction drift lat,long,vert reached linearly at --drift-s (writes motion_truth.csv)")
      .option("--drift-deg", "P,R,Y", "with --structure: the drift's pitch,roll,yaw, degrees")
      .option("--drift-s", "S", "with --structure: the drift's duration, s (default: the recording's)")
      .option("--step-mm", "X,Y,Z", "with --structure: a sudden shift lat,long,vert at --step-at over --step-s")
      .option("--step-deg", "P,R,Y", "with --structure: the sudden shift's rotation, degrees")
      .option("--step-at", "S", "with --structure: when the sudden shift starts, s", "5")
      .option("--step-s", "S", "with --structure: how long the sudden shift takes, s (raised cosine)", "0.2")
      .option("--hold-at", "S",
              "with --structure: deep-inspiration breath hold - the reference is the breath-hold surface; free "
              "breathing --free-offset-mm below it, a breath hold from S for --hold-s sagging by --hold-sag-mm")
      .option("--hold-s", "S", "with --hold-at: the breath hold's length, s", "30")
      .option("--hold-sag-mm", "MM", "with --hold-at: the chest's sag over the hold, mm", "3")
      .option("--free-offset-mm", "MM", "with --hold-at: the free-breathing surface below the breath hold's, mm", "-12")
      .flag("--board",
            "the room calibration's 8x5 chessboard (50 mm squares, first corner at -175,-100,0 mm) at the isocentre: a "
            "recording and its true room.json");
}

}  // namespace tofgate::cli
