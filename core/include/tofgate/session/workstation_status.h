#pragma once
// What the workstation's status block says, without Qt (issue 13 §1): the source-state banner,
// the beam indicator's detail line and the recording indicator, each decided from the engine's
// status and latest result. The status panel only paints these; a test checks every state
// without a window - a state that lies is the bug class the operator hit (issue 17).

#include <map>
#include <string>

#include "tofgate/engine/engine.h"
#include "tofgate/gating/gate.h"
#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate {

/// The banner over the views: its text and background colour ("#rrggbb").
struct SourceBanner {
  std::string text;
  std::string color;
};
/// A recording played back instead of the patient on the couch (issue 30 §1).
struct PlaybackInfo {
  std::string name;      ///< the recording's directory name
  std::string recorded;  ///< when it was recorded, as the operator reads it ("2026-12-24 14:03"); may be empty
};
/// In this order: "NO SOURCE" (engine stopped or no source), "PLAYBACK PAUSED", "SOURCE LOST -
/// no frames for X.X s" (lost, or streaming without a new frame for over 1 s), "END OF
/// RECORDING", "SOURCE ERROR: <message>", "SETTLING - <why>" (the latest result not tracking),
/// "TRACKING". stale_s: seconds since the last new frame.
/// With `playback` (a recording plays) every state but NO SOURCE reads "PLAYBACK - <state> -
/// <name>, recorded <date>" ("PLAYBACK PAUSED - <name>, ..." when paused) in the playback
/// colour (purple, kPlaybackColor), errors in red: a recording never passes for the patient.
SourceBanner sourceBanner(bool running, bool has_source, bool playback_paused, const SourceStatus& source,
                          double stale_s, const EngineResult* latest, const PlaybackInfo* playback = nullptr);
/// The playback banner's colour: no live state uses it.
inline constexpr const char* kPlaybackColor = "#6a1b9a";
/// The window title: "tofgate - respiratory surface monitoring", or "tofgate - PLAYBACK of
/// <name> (recorded <date>) - not a live patient" while a recording plays.
std::string workstationTitle(const PlaybackInfo* playback);
/// What a beam decision on a recording means, for the beam indicator's detail: "PLAYBACK - the
/// beam decision of the recording, no beam is controlled"... prefixed to `detail`.
std::string playbackBeamDetail(const std::string& detail);

/// The tracker calibration as the operator reads it (issue 30 §8: "the simulator's true
/// calibration (lag -1234.5000 s)" meant nothing): "not calibrated"; "the simulated tracker's
/// exact calibration (no capture needed)" for a truth (fre_mm < 0); else "FRE 0.42 mm, TRE
/// 0.61 mm, 12 markers", then ", calibrated <made> (<age> ago)" when its date is known and
/// " - OLDER THAN A DAY: capture again" past 24 h. made: the date as the operator reads it.
std::string trackerCalibrationText(const TrackerCalibration* c, const std::string& made, double age_s);
/// "40 s", "12 min", "3 h", "2 days" (whole units, rounded down).
std::string ageText(double seconds);

/// What quitting would end, as a question for the operator (issue 30 §3): empty when nothing
/// runs that matters (no live gating - a beam channel gated on a live source - and no
/// recording); else "Quit tofgate? This stops gating on <roi> (beam ON now) and the recording
/// (N frames in DIR, closed intact)."
std::string quitQuestion(const EngineStatus& st, const EngineResult* latest, bool live_source);

/// The beam indicator's detail: "<channel> - <mode> <window> - duty N % - BASELINE DRIFT X mm -
/// also gated: <others> (holding)"; empty when no channel decided.
std::string beamDetail(const EngineResult& r, const std::map<std::string, GateConfig>& settings);

/// The recording indicator: its text and whether it is shown in the alarm colour (recording).
struct RecordingIndicator {
  std::string text;
  bool recording = false;
};
/// "not recording"; "● REC mm:ss  N frames" with ", N LOST (disk too slow)" once frames were
/// dropped, or ", disk behind: N frames queued" while at least a second of frames (the measured
/// rate, at least 5 frames) waits for the disk; "■ REC STOPPED - <reason> (press Record to close
/// it)" after a write error. elapsed_s: since the recording started.
RecordingIndicator recordingIndicator(const EngineStatus& st, double elapsed_s);

/// Frames queued for the disk from which the indicator says "disk behind": one second at the
/// measured rate, at least 5.
std::uint64_t diskBehindFrames(double fps_measured);

}  // namespace tofgate
