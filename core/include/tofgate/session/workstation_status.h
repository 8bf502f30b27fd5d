#pragma once
// What the workstation's status block says, without Qt (issue 13 §1): the source-state banner,
// the beam indicator's detail line and the recording indicator, each decided from the engine's
// status and latest result. The status panel only paints these; a test checks every state
// without a window - a state that lies is the bug class the operator hit (issue 17).

#include <map>
#include <string>

#include "tofgate/engine/engine.h"
#include "tofgate/gating/gate.h"

namespace tofgate {

/// The banner over the views: its text and background colour ("#rrggbb").
struct SourceBanner {
  std::string text;
  std::string color;
};
/// In this order: "NO SOURCE" (engine stopped or no source), "PLAYBACK PAUSED", "SOURCE LOST -
/// no frames for X.X s" (lost, or streaming without a new frame for over 1 s), "END OF
/// RECORDING", "SOURCE ERROR: <message>", "SETTLING - <why>" (the latest result not tracking),
/// "TRACKING". stale_s: seconds since the last new frame.
SourceBanner sourceBanner(bool running, bool has_source, bool playback_paused, const SourceStatus& source,
                          double stale_s, const EngineResult* latest);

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
