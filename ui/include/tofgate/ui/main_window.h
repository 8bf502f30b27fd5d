#pragma once
// MainWindow: the operator workstation. Wires an Engine to the views; the GUI thread never
// waits on a device, the engine or a long job: results are pulled on a 30 Hz QTimer (the
// latest for the views, all of them queued by the engine thread's listener for the curves),
// long jobs run on worker threads with progress and cancel.
// ui/ links core only: sources are made by a SourceFactory that app/ fills with devices/.
#include <QList>
#include <QMainWindow>
#include <QSettings>
#include <QTimer>
#include <atomic>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "tofgate/background_job.h"
#include "tofgate/depth_source.h"
#include "tofgate/engine/calibrate_recording.h"
#include "tofgate/engine/engine.h"
#include "tofgate/engine/fault_injection.h"
#include "tofgate/planning/setup_session.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/session/gating_session.h"
#include "tofgate/session/registration_session.h"
#include "tofgate/session/source_session.h"
#include "tofgate/session/workstation_status.h"
#include "tofgate/stereo/corner_overlay.h"
#include "tofgate/ui/tracker_panel.h"
#include "tofgate/ui/workstation_settings.h"

class QLabel;
class QListWidget;
class QAction;
class QComboBox;
class QDoubleSpinBox;
class QProgressBar;
class QPushButton;
class QSlider;
class QDockWidget;
class QFormLayout;
class QGroupBox;
class QLayout;
class QMenu;

namespace tofgate::ui {

class SurfaceView;
class SignalPlots;
class AmplitudeView;

// The source lifecycle's types are core's (session/source_session.h).
using ::tofgate::CameraEntry;
using ::tofgate::SourceFactory;
using ::tofgate::SourceHandle;
using ::tofgate::TrackerHandle;

class MainWindow : public QMainWindow {
  Q_OBJECT
 public:
  explicit MainWindow(SourceFactory factory, QWidget* parent = nullptr);
  ~MainWindow() override;

  bool connectSimulated(const SimSettings& s);
  bool connectRecording(const QString& dir);
  /// A camera from the source panel's list (double-click there); its failure to open shows in
  /// the panel (no dialog).
  bool connectCamera(const CameraEntry& camera);
  /// The last session's source (QSettings source/kind): its recording or camera when still
  /// there, else the simulated patient (with the panel's saved pattern, noise and rate).
  bool connectLastSource();
  void disconnectSource();
  /// The stereo tracker beside the depth source (issue 14 §8); its failure shows in the panel.
  bool connectTracker(const TrackerChoice& c);
  void disconnectTracker();
  bool loadTrackerCalibration(const QString& path);
  /// Records the ToF stream and the tracker for `seconds`, then calibrates that recording on the
  /// background job (the panel shows progress and the result). False with the reason shown.
  bool startCalibrationCapture(int seconds);
  /// Puts the captured calibration in use / writes it (live time base). False without one.
  bool useCapturedCalibration();
  bool saveCapturedCalibration(const QString& path);
  bool calibrationCaptureRunning() const {
    return !calib_dir_.isEmpty() || (jobs_.running() && job_ == Job::Calibration);
  }
  class TrackerPanel* trackerPanel() const {
    return tracker_panel_;
  }
  bool startRecording(const QString& dir);
  void stopRecording();
  /// Offline analysis of a recording on a worker thread (progress bar, cancel): the signals CSV
  /// of analyseRecording (as `tofgate-cli signals`) with the operator's ROIs (the custom ones
  /// get their columns) and the recording's tracker channels when it has a calibration.
  void startAnalysis(const QString& recording_dir, const QString& out_csv);
  /// Asks the background job to stop and returns at once (the Cancel button).
  void cancelAnalysis();
  bool analysisRunning() const { return jobs_.running(); }
  void setUnplugged(bool u);
  /// The Debug menu's fault injection (issue 16 §1; `tofgate --fault-injection`, off by
  /// default): from the next source on, the source is wrapped in a FaultInjectingSource and
  /// Debug > Inject fault starts stall, nan, drop, clock-jump, burst or unplug at once.
  void enableFaultInjection();
  /// False when fault injection is off or no source runs.
  bool injectFault(FaultKind kind, double amount);
  const FaultInjectingSource* faultInjector() const { return sources_->injector(); }
  /// Registration (issue 5): the latest frame's patient points (and the source's markers, if
  /// it has any) become the exhale source or the inhale target; then NICP runs on a worker
  /// with progress and cancel (dynamic marker vectors with >= 3 markers, else Euclidean).
  bool captureRegistrationFrame(bool target);
  /// The same from the frame kept nearest session time t_s (picked on the curves; the curves'
  /// window of frames is kept). False with a status message when none is near.
  bool captureRegistrationAt(double t_s, bool target);
  /// Asks the operator a yes/no question (a picked instant in the wrong breathing phase);
  /// the default shows a QMessageBox. Tests replace it.
  void setConfirmHandler(std::function<bool(const QString& question)> h) { confirm_ = std::move(h); }
  class RegistrationPanel* registrationPanel() const {
    return reg_panel_;
  }
  /// The 3-D view shows the last registration's distance map (true) or the live surface.
  void showDistanceMap(bool on);
  bool showingDistanceMap() const { return show_map_; }
  /// Amberg NICP of the two frames with the panel's strategy, on a worker (progress, Cancel).
  void startRegistration();
  /// The last finished registration (nullptr if none); GUI thread only.
  const NicpResult* lastRegistration() const { return reg_result_.get(); }
  /// The captured frames (patient points only; empty frames before a capture).
  const Frame& registrationSource() const { return reg_session_.frame(false); }
  const Frame& registrationTarget() const { return reg_session_.frame(true); }
  /// The markers captured with the source (false) or target (true) frame.
  const std::vector<Marker>& registrationMarkers(bool target) const { return reg_session_.markers(target); }

  Engine& engine() { return *engine_; }
  SignalPlots* plots() const { return plots_; }
  SurfaceView* surface() const { return surface_; }
  AmplitudeView* amplitudeView() const { return amp_; }
  QString sourceStateText() const;
  /// Re-reads the USB cameras into the source panel (also run on every hot-plug event).
  void refreshCameras();
  /// Display performance since the window was built: the GUI thread's CPU time as a share of
  /// one core (getrusage RUSAGE_THREAD), the software GL rasteriser's threads' share (0 with a
  /// GPU), display passes per second, the 3-D view's refresh rate (Hz), its mean mesh build and
  /// GL draw costs (ms) per refresh, and the 3-D backend in use ("widget" / "window").
  struct DisplayStats {
    double gui_cpu_share = 0, gl_cpu_share = 0, display_hz = 0, view3d_hz = 0, build_ms = 0, draw_ms = 0, seconds = 0;
    const char* backend3d = "";
  };
  DisplayStats displayStats() const;
  /// Starts a new measurement window for displayStats().
  void resetDisplayStats();
  /// The whole window as shown, the 3-D view included (QWidget::grab() cannot read a native
  /// GL child window: its snapshot is painted in).
  QImage screenshot();
  /// The About box's text: version and git commit (tofgate/version.h), methods, libraries.
  QString aboutText() const;
  class BeamIndicator* beamIndicator() const;
  /// Gating settings of one ROI (applied to the engine at once; remembered per ROI).
  void setGateConfig(const std::string& roi, const GateConfig& cfg);
  std::map<std::string, GateConfig> gateSettings() const { return gating_.settings(); }
  /// Triangulated stereo corners (markers CSV, stereo left-camera frame) over the 3-D view,
  /// moved into the ToF camera frame by transform_json's camera_from_stereo (empty: the
  /// corners are taken as already in the camera frame), each coloured by its distance to the
  /// live surface along the camera ray (issue 15 §5). False with *error on a bad file.
  bool loadStereoCorners(const QString& corners_csv, const QString& transform_json, QString* error);
  void clearStereoCorners();
  /// "54 stereo corners: median +1.2 mm beyond the ToF surface (52 on it)", empty if none.
  QString stereoCornerSummary() const { return stereo_summary_; }
  /// Patient setup (issue 33 §5, the Plan panel). The reference: "rtss.dcm[:ROI]" with its
  /// plan, or a mesh file (plan empty); loaded on the background job (progress, Cancel), then
  /// shown in the 3-D view and the live surface coloured by its distance to it. False (the
  /// reason in the status bar) when a job runs.
  bool loadSetupReference(const QString& spec, const QString& plan, const QString& region = QString());
  /// The live surface (kept frames averaged, the patient mask) as the reference.
  bool captureSetupReference();
  /// room.json in use; false with *error.
  bool loadRoomCalibration(const QString& path, QString* error = nullptr);
  /// The chessboard at the isocentre in the last frames (8x5, 50 mm, first corner at
  /// -175,-100,0 mm); the result is in use and kept beside the settings. False with *error.
  bool calibrateRoomFromBoard(QString* error = nullptr);
  /// "Compute setup" on the background job; false with the reason when it cannot start.
  bool startSetup();
  /// Intrafraction monitoring (issue 34 §6): the engine's motion monitor against the setup's
  /// reference and room, from the last setup's pose, the site's tolerances gating the beam
  /// (the beam indicator names the axis). False with the reason when it cannot start.
  bool setMonitoring(bool on, const QString& site = "default");
  /// The patient-facing display (View > Patient display; issue 34 §5): opened on a second screen
  /// when there is one. nullptr until opened.
  class CoachingWindow* showCoaching();
  class CoachingWindow* coaching() const {
    return coaching_;
  }
  const planning::SetupSession& setupSession() const { return setup_; }
  class PlanPanel* planPanel() const {
    return plan_panel_;
  }
  bool exportPlots(const QString& path, QSize size, QString* error);
  bool export3d(const QString& path, QSize size, QString* error);

 signals:
  void analysisFinished(bool ok, const QString& message);

 protected:
  void closeEvent(QCloseEvent*) override;

 private:
  void buildUi();
  void buildViews();
  QWidget* buildSourcePanel(QWidget* parent);
  QGroupBox* buildGatingPanel(QWidget* parent, QString* gating_note);
  void buildMenus();
  QList<QAction*> buildFileMenu();
  void buildAcquisitionMenu();
  QList<QAction*> buildRoiMenu();
  void buildViewMenu();
  void buildRegistrationMenu();
  void poll();
  void updateStatus(const EngineStatus& st, const ResultPtr& r);
  void onRoisEdited(const std::vector<Roi>& rois);
  void saveSettings();
  void exportPlotsDialog();
  void export3dDialog();
  void exportCsvDialog();
  void toggleRecording();
  void about();

  SourceFactory factory_;
  std::unique_ptr<Engine> engine_;
  std::unique_ptr<SourceSession> sources_;     ///< the depth source, fault injector and tracker feeding engine_
  class SourcePanel* source_panel_ = nullptr;  ///< shows sources_ (simulator, playback, cameras)
  QMenu* debug_menu_ = nullptr;
  WorkstationSettings settings_;  ///< every setting kept between sessions
  QTimer timer_;
  std::mutex queue_mu_;
  std::deque<ResultPtr> queue_;
  std::int64_t shown_index_ = -1;
  double last_result_wall_ = 0;

  SurfaceView* surface_ = nullptr;
  SignalPlots* plots_ = nullptr;
  AmplitudeView* amp_ = nullptr;
  class StatusText* stats_label_ = nullptr;
  class StatusText* ratio_label_ = nullptr;
  class StatusText* display_label_ = nullptr;
  QAction* record_action_ = nullptr;
  QAction* unplug_action_ = nullptr;
  QAction* register_action_ = nullptr;
  QAction* pause_action_ = nullptr;
  class StatusPanel* status_panel_ = nullptr;  ///< banner, beam, recording, job row
  GatingSession gating_;                       ///< the gating settings and channels (core)
  class GatingPanel* gating_panel_ = nullptr;  ///< shows and edits gating_
  /// Starts the engine on a new source (the saved ROIs applied); false with the reason in
  /// last_start_error_ and the status bar.
  /// The save dialog of an export, starting in the last export's folder.
  QString exportPath(const QString& title, const QString& file_name, const QString& filter);
  /// After an export: its path in the status bar and the folder kept, or the error in a box.
  void exported(bool ok, const QString& path, const QString& err);
  bool startSource(SourceHandle h, const QString& connected_message, std::optional<SimSettings> sim = std::nullopt);
  QString last_start_error_;
  std::vector<CameraEntry> cameras_;  ///< as listed in the panel, row by row
  double rec_started_wall_ = 0;
  /// The recording that plays (issue 30 §1: banner, title and beam indicator say so); none: live.
  std::optional<PlaybackInfo> playback_;
  /// Quit (File > Quit, Ctrl+Q) and the window's close button ask first when gating or
  /// recording (quitQuestion); a programmatic close() does not.
  bool operator_close_ = false;
  double last_poll_end_wall_ = 0;
  double last_display_wall_ = 0;
  double display_interval_s_ = 1.0 / 60.0;  ///< governor: time between display passes
  double display_cost_s_ = 0.01;            ///< mean cost of one pass (GUI thread)
  std::uint64_t display_passes_ = 0, passes_t0_ = 0;
  double stats_t0_wall_ = 0, stats_t0_cpu_ = 0, stats_t0_gl_cpu_ = 0, build_ms_sum_ = 0, draw_ms_sum_ = 0;
  std::uint64_t renders_t0_ = 0;
  double view_rate_hz_ = 0, view_rate_t0_ = 0;
  std::uint64_t view_rate_n0_ = 0;
  std::vector<Eigen::Vector2d> operator_markers_px_;  ///< placed in the amplitude image (column, row)

  RegistrationSession reg_session_;  ///< the captured source / target frames and markers
  std::unique_ptr<NicpResult> reg_result_;
  stereo::StereoCornerOverlay stereo_corners_;
  std::int64_t last_frame_index_seen_ = -1;
  double last_frame_t_s_ = NAN;  ///< the time of the newest frame (s; the lost-source curves go on from it)
  QString stereo_summary_;
  std::unique_ptr<NicpResult> reg_pending_;  ///< written by the worker before it signals
  bool captureFrom(const ResultPtr& r, bool target);
  void clearRegistrationPicks();
  std::function<bool(const QString&)> confirm_;
  bool pick_paused_before_ = false;
  enum class Job { Analysis, Registration, Calibration, Reference, Setup };
  Job job_ = Job::Analysis;  ///< what the background job is
  // The calibration capture (issue 14 §6, §8): recording into calib_dir_ until calib_until_wall_,
  // then calibrateRecording() as the background job.
  QString calib_dir_;
  double calib_until_wall_ = 0, calib_probe_wall_ = 0;
  std::unique_ptr<CalibrateResult> calib_pending_;  // from the job (queue_mu_)
  /// The calibration this tracker had in the last session (same tracker), if kept.
  std::optional<TrackerCalibration> keptTrackerCalibration(const TrackerChoice& c) const;
  /// Writes the calibration put in use beside the settings, for the next session.
  void keepTrackerCalibration(const TrackerCalibration& c, std::int64_t made_utc);
  std::int64_t calib_in_use_utc_ = 0;              ///< when the calibration in use was made (0: a truth, or unknown)
  std::optional<TrackerCalibration> calib_found_;  // live time base, not yet in use
  /// The background job (one at a time, BackgroundJob): progress and Cancel in the job row, the
  /// worker below the GUI's priority; work returns ok and sets the message (a throw: "<name>
  /// failed: ...", or "<name> cancelled" after Cancel); analysisFinished follows on the GUI thread.
  /// Cancel only asks: the job row says "cancelling" until the worker has stopped.
  /// False (nothing started) while a job runs.
  bool startJob(Job kind, const QString& progress_format, const QString& name,
                std::function<bool(QString* message)> work);
  void onJobFinished(bool ok, const QString& msg);  // analysisFinished, on the GUI thread
  void captureProbe(const EngineResult* r);         // each display pass; r: a new frame
  void onCalibrationFinished(bool ok, const QString& msg);
  void updateRegistrationReadiness();
  void onRegistrationFinished(const QString& summary);
  void buildRegistrationPanel();
  void buildTrackerPanel();
  void updateTrackerCalibrationText();
  class TrackerPanel* tracker_panel_ = nullptr;
  QDockWidget* tracker_dock_ = nullptr;
  std::map<std::string, Eigen::Vector3d> tracker_last_seen_m_;  // camera frame, for the greyed markers
  std::uint64_t tracker_results_seen_ = 0;                      // TrackerStage results drawn so far
  void keepForPicking(const ResultPtr& r);
  class RegistrationPanel* reg_panel_ = nullptr;
  QDockWidget* reg_dock_ = nullptr;
  PickHistory picks_;   ///< frames of the curves' window, for picking (frozen while picking)
  int pick_stage_ = 0;  ///< 1: next curve click = source, 2: = target
  bool show_map_ = false;
  QAction* capture_src_action_ = nullptr;
  QAction* capture_tgt_action_ = nullptr;
  // Patient setup (main_window_plan.cpp).
  void buildPlanPanel(QMenu* menu);
  void updateSetupReadiness();
  void applySetupReference();  ///< the reference and the distance colouring on the 3-D view
  void onPlanJobFinished(bool ok, const QString& msg);
  void showDeviation(const ResultPtr& r);
  /// The site's tolerances with the Plan panel's DIBH window.
  ToleranceConfig monitorTolerances(const QString& site) const;
  void updateCoaching(const ResultPtr& r);
  class CoachingWindow* coaching_ = nullptr;
  ToleranceConfig monitor_tolerances_;
  QString monitor_why_shown_ = "?";
  planning::SetupSession setup_;
  class PlanPanel* plan_panel_ = nullptr;
  QDockWidget* plan_dock_ = nullptr;
  planning::LoadedReferencePtr plan_pending_ref_;    ///< from the job (queue_mu_)
  std::optional<setup::SetupResult> setup_pending_;  ///< from the job (queue_mu_)
  QString plan_spec_, plan_plan_;                    ///< the structure set / plan in use (region reloads)
  QString setup_blocker_shown_ = "-";
  BackgroundJob jobs_;  ///< the background job's worker (last member: it stops first)
};

}  // namespace tofgate::ui
