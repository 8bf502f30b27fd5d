// The devices behind the workstation's source panel (app/ wires devices/ into ui/).
#include "source_factory.h"

#include "tofgate/devices/openigtlink.h"
#include "tofgate/devices/recording_player.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/simulated_tracker.h"
#include "tofgate/devices/tracker_player.h"
#ifdef TOFGATE_HAVE_OPENNI2
#include "tofgate/devices/openni2_camera.h"
#endif
#include "tofgate/devices/usb_discovery.h"

#include <cstdio>
#include <memory>

namespace tofgate::app {

namespace {

/// The simulated patient camera (real time, its skin markers, the tracker's sheets on its skin).
ui::SourceHandle openSimulated(const ui::SimSettings& s, std::string* error) {
  ui::SourceHandle h;
  SimulatedPatientConfig cfg;
  cfg.realtime = true;
  cfg.noise_mm = s.noise_mm;
  cfg.fps = s.fps;
  cfg.markers = s.markers;
  cfg.breathing.seed = s.seed;
  if (!parseBreathingPattern(s.pattern, &cfg.breathing.pattern)) {
    if (error) *error = "unknown breathing pattern " + s.pattern;
    return h;
  }
  auto cam = std::make_unique<SimulatedPatientCamera>(cfg);
  SimulatedPatientCamera* raw = cam.get();
  h.kind = "sim";
  h.set_unplugged = [raw](bool u) { raw->setUnplugged(u); };
  h.markers = [raw](std::int64_t frame_index) {
    std::vector<Marker> m;
    for (auto& t : raw->truth(frame_index).markers) m.push_back(Marker{t.id, Eigen::Vector3d(t.x, t.y, t.z)});
    return m;
  };
  h.set_marker_sheets = [raw](const std::vector<Eigen::Vector3d>& sheets) {
    std::vector<SimulatedPatientConfig::MarkerDisc> d;
    for (auto& s : sheets) d.push_back({s.x(), s.y(), s.z()});
    raw->setMarkerDiscs(std::move(d));
  };
  h.source = std::move(cam);
  return h;
}

/// The tracker: simulated (on the simulated patient, its true calibration), a recording, or OpenIGTLink.
ui::TrackerHandle openTracker(const ui::TrackerChoice& c, const ui::SimSettings& s, std::string* error) {
  ui::TrackerHandle h;
  try {
    if (c.kind == "sim") {
      // The simulated patient's settings: the tracker's markers sit on that patient's skin.
      SimulatedPatientConfig cfg;
      cfg.fps = s.fps;
      cfg.breathing.seed = s.seed;
      parseBreathingPattern(s.pattern, &cfg.breathing.pattern);
      SimulatedTrackerConfig tc;
      tc.seed = s.seed;
      tc.realtime = true;
      tc.start_s = c.start_camera_s;
      auto t = std::make_unique<SimulatedTracker>(cfg, tc);
      h.calibration = t->trueCalibration();
      for (auto& d : t->markerDiscs()) h.sheets.emplace_back(d.X, d.Y, d.r);
      h.what = "Simulated MicronTracker (13 markers)";
      h.source = std::move(t);
    } else if (c.kind == "file") {
      h.source = std::make_unique<TrackerPlayer>(c.path, 1.0, true);
      h.what = "Tracker recording " + c.path;
    } else if (c.kind == "igtl") {
      IgtlClientConfig cfg;
      cfg.host = c.host;
      cfg.port = c.port;
      h.source = std::make_unique<IgtlTracker>(cfg);
      h.what = "OpenIGTLink " + c.host + ":" + std::to_string(c.port);
    } else if (error) {
      *error = "unknown tracker kind " + c.kind;
    }
  } catch (const std::exception& e) {
    if (error) *error = e.what();
    h.source.reset();
  }
  return h;
}

/// A recording played in a loop, with pause, seek and speed.
ui::SourceHandle openRecording(const std::string& dir, std::string* error) {
  ui::SourceHandle h;
  try {
    RecordingPlayerOptions o;
    o.loop = true;
    auto p = std::make_unique<RecordingPlayer>(dir, o);
    RecordingPlayer* raw = p.get();
    h.kind = "recording";
    h.set_paused = [raw](bool v) { raw->setPaused(v); };
    h.seek_fraction = [raw](double x) { raw->seek(static_cast<size_t>(x * (raw->info().files.size() - 1))); };
    h.position_fraction = [raw] {
      return raw->info().files.size() > 1 ? double(raw->position()) / (raw->info().files.size() - 1) : 0.0;
    };
    h.position_s = [raw] { return raw->positionS(); };
    h.duration_s = raw->durationS();
    h.recording_dir = dir;
    h.recorded_unix_s = raw->info().recorded_unix_s;
    h.set_speed = [raw](double s) { raw->setSpeed(s); };
    h.source = std::move(p);
  } catch (const std::exception& e) {
    if (error) *error = e.what();
  }
  return h;
}

/// The known depth cameras on USB (openable where the OpenNI2 backend is built).
bool listCameras(std::vector<ui::CameraEntry>* out, std::string* error) {
  std::vector<UsbCameraInfo> cams;
  if (!listUsbCameras(&cams, error)) return false;
  out->clear();
  for (const auto& c : cams) {
    char id[64];
    std::snprintf(id, sizeof id, " (%04x:%04x), bus %d address %d", c.vid, c.pid, c.bus, c.address);
    ui::CameraEntry e{c.name + id, c.backend, false, ""};
#ifdef TOFGATE_HAVE_OPENNI2
    if (c.backend == "openni2") {
      e.openable = true;
      e.id = openni2Uri(c.vid, c.pid, c.bus, c.address);
    }
#endif
    out->push_back(e);
  }
  return true;
}

}  // namespace

tofgate::ui::SourceFactory makeSourceFactory() {
  using namespace tofgate;
  ui::SourceFactory f;
  f.simulated = openSimulated;
  f.tracker = openTracker;
  f.recording = openRecording;
#ifdef TOFGATE_HAVE_OPENNI2
  f.camera = [](const ui::CameraEntry& c, std::string* error) {
    ui::SourceHandle h;
    if (c.backend != "openni2") {
      if (error) *error = "no " + c.backend + " backend in this build";
      return h;
    }
    OpenNI2Options o;
    o.device = c.id;
    h.kind = "camera";
    h.source = std::make_unique<OpenNI2Camera>(o);
    return h;
  };
#endif
  f.list_cameras = listCameras;
  // The watcher lives as long as the last copy of this function (the window's factory).
  auto watcher = std::make_shared<UsbHotplugWatcher>();
  f.watch_cameras = [watcher](std::function<void()> changed, std::string* error) {
    return watcher->start([changed](const UsbCameraInfo&, bool) { changed(); }, error);
  };
  return f;
}

}  // namespace tofgate::app
