#pragma once
// The workstation's source lifecycle, without Qt (issue 13 §1): which depth source feeds the
// engine (the simulated patient, a recording, a USB camera), the optional fault injector
// between them (Debug menu, issue 16 §1), the stereo tracker beside it (issue 14), the simulated
// patient's settings in use, and which source a new session starts with. The window's source
// panel shows this and asks for changes; the device code behind SourceFactory lives in app/ and
// devices/ (core never links it).
//
// Threads: one (the GUI thread); the engine runs its own (engine.h).

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tofgate/depth_source.h"
#include "tofgate/engine/engine.h"
#include "tofgate/engine/fault_injection.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/tracker/marker_source.h"
#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate {

/// The simulated patient's settings.
struct SimSettings {
  std::string pattern = "mixed";  ///< abdominal | thoracic | mixed | switch
  double noise_mm = 3.0;          ///< depth noise sigma along the ray, skin at 1 m
  double fps = 25.0;              ///< frame rate (frames per second, paced in wall time)
  bool markers = true;
  std::uint64_t seed = 1;
};
/// Whether `shown` would run another simulated patient than `running`: another pattern, noise
/// more than 0.05 mm or rate more than 0.5 fps apart (the panel's rounding).
bool simSettingsDiffer(const SimSettings& shown, const SimSettings& running);

struct TrackerChoice {
  std::string kind;  ///< "sim", "file" (tracker.csv or .igs.mha), "igtl"
  std::string path;  ///< file
  std::string host = "127.0.0.1";
  int port = 18944;
  double start_camera_s = 0;  ///< simulated: the camera's time now (the tracker joins it)
};

/// A source plus the controls its kind offers (empty functions: not offered).
struct SourceHandle {
  std::unique_ptr<DepthSource> source;
  std::string kind;                         ///< "sim", "recording" or "camera"
  std::function<void(bool)> set_unplugged;  ///< simulated cable pull
  std::function<void(bool)> set_paused;     ///< players
  std::function<void(double)> seek_fraction;
  std::function<double()> position_fraction;
  std::function<double()> position_s;  ///< recording time of the next frame (s from its start)
  double duration_s = 0;               ///< recording length (s)
  std::string recording_dir;           ///< a recording: its directory (shown while it plays)
  std::int64_t recorded_unix_s = 0;    ///< a recording: when it was recorded (0: unknown)
  std::function<void(double)> set_speed;
  /// The source's own markers (tracker / simulated skin markers) at a frame of its stream:
  /// ids and positions (m, camera frame). Empty function: the source has none.
  std::function<std::vector<Marker>(std::int64_t frame_index)> markers;
  /// Simulated patient: sticks printed marker sheets on its skin (world X, Y, radius; m).
  std::function<void(const std::vector<Eigen::Vector3d>&)> set_marker_sheets;
};

/// A depth camera found on USB (shown in the source panel; opened only by a built backend).
struct CameraEntry {
  std::string label;      ///< "ASUS Xtion PRO LIVE (1d27:0601), bus 1 address 4"
  std::string backend;    ///< the driver it needs ("openni2", "realsense", ...)
  bool openable = false;  ///< a backend for it is built into this binary
  std::string id;         ///< what the backend opens it by (OpenNI2: the device URI)
};

/// A tracker (issue 14): the source and, for the simulated one, its true calibration.
struct TrackerHandle {
  std::unique_ptr<MarkerSource> source;
  std::string what;  ///< for the panel: "Simulated MicronTracker", the file, host:port
  std::optional<TrackerCalibration> calibration;
  /// Simulated tracker: its markers' printed sheets (world X, Y, radius; m) for the simulated
  /// patient's amplitude image - what a ToF-tracker calibration detects.
  std::vector<Eigen::Vector3d> sheets;
};

struct SourceFactory {
  std::function<SourceHandle(const SimSettings&, std::string* error)> simulated;
  /// The tracker for a TrackerChoice (the simulated one matches the simulated patient's
  /// settings); empty handle with *error if not.
  std::function<TrackerHandle(const TrackerChoice&, const SimSettings&, std::string* error)> tracker;
  std::function<SourceHandle(const std::string& dir, std::string* error)> recording;
  /// Opens a listed camera (only entries marked openable); empty handle with *error if not.
  std::function<SourceHandle(const CameraEntry&, std::string* error)> camera;
  /// The connected known cameras; false with *error when USB cannot be accessed.
  std::function<bool(std::vector<CameraEntry>*, std::string* error)> list_cameras;
  /// Calls changed() from any thread when a known camera is plugged in or removed; false with
  /// *error when hot-plug is not available (the panel then offers a manual refresh only).
  std::function<bool(std::function<void()> changed, std::string* error)> watch_cameras;
};

/// Which source a new session starts with: the last session's recording if it still exists,
/// its camera if it is still plugged in and openable, else the simulated patient.
struct StartPlan {
  enum class Kind { Recording, Camera, Simulated } kind = Kind::Simulated;
  std::string recording_dir;  ///< Recording
  CameraEntry camera;         ///< Camera
  /// Simulated instead of the last source: why, for the operator ("The last recording (...)
  /// is gone: ...", "the last camera (...) is not connected"); empty otherwise.
  std::string note;
  bool camera_missing = false;  ///< the note is about the camera (the camera row shows it)
};
StartPlan planStart(const std::string& last_kind, const std::string& last_recording_dir,
                    const std::string& last_camera_id, const std::vector<CameraEntry>& cameras);

class SourceSession {
 public:
  /// engine and factory outlive the session.
  SourceSession(Engine& engine, const SourceFactory& factory) : engine_(engine), factory_(factory) {}
  ~SourceSession();
  SourceSession(const SourceSession&) = delete;
  SourceSession& operator=(const SourceSession&) = delete;

  /// Opens a source through the factory (empty handle with *error when it cannot).
  SourceHandle openSimulated(const SimSettings& s, std::string* error) const;
  SourceHandle openRecording(const std::string& dir, std::string* error) const;
  SourceHandle openCamera(const CameraEntry& c, std::string* error) const;

  /// Stops what runs and starts the engine on h: the tracker's marker sheets stuck on a
  /// simulated patient, the fault injector between source and engine when enabled, the
  /// tracker attached again. false with *error (the source's status message) when the engine
  /// cannot start it; nothing runs then. sim: the settings a simulated patient runs with.
  bool start(SourceHandle h, std::string* error, std::optional<SimSettings> sim = std::nullopt);
  /// Stops the engine (and its recording) and closes the source.
  void stop();

  const SourceHandle& source() const { return source_; }
  bool hasSource() const { return static_cast<bool>(source_.source); }
  /// The simulated patient's settings in use (none: no simulator running).
  const std::optional<SimSettings>& simulatorRunning() const { return sim_running_; }

  /// From now on every source started goes through a FaultInjectingSource. True when the
  /// running source must be restarted for it (it is not wrapped yet).
  bool enableFaultInjection();
  bool faultInjection() const { return fault_injection_; }
  /// Starts a fault now; false when there is no injector (not enabled, or no source).
  bool inject(FaultKind kind, double amount);
  /// The injector between the running source and the engine (nullptr: none).
  const FaultInjectingSource* injector() const { return injector_.get(); }

  /// Connects a tracker beside the source (the previous one disconnected first): its true
  /// calibration (simulated) given to the engine, its sheets to the simulated patient. false
  /// with *error ("no tracker backend", the factory's reason or the tracker's status); *what:
  /// the tracker's description once the factory made one (empty: the factory could not).
  bool connectTracker(TrackerChoice choice, const SimSettings& sim, std::string* error, std::string* what = nullptr);
  void disconnectTracker();
  MarkerSource* tracker() const { return tracker_.get(); }

 private:
  Engine& engine_;
  const SourceFactory& factory_;
  SourceHandle source_;
  std::optional<SimSettings> sim_running_;
  bool fault_injection_ = false;
  std::unique_ptr<FaultInjectingSource> injector_;  ///< between source_ and the engine
  std::unique_ptr<MarkerSource> tracker_;
  std::vector<Eigen::Vector3d> tracker_sheets_;  ///< the connected tracker's sheets (simulated)
};

}  // namespace tofgate
