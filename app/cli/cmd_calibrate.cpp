// calibrate: the ToF-tracker calibration of a recording with tracker.csv (issue 14 §6; core/
// engine/calibrate_recording.h).
#include <cmath>
#include <cstdio>

#include "command.h"
#include "commands.h"
#include "tofgate/engine/calibrate_recording.h"
#include "tofgate/json.h"
#include "tofgate/tracker/tracker_calibration.h"

namespace tofgate::cli {

namespace {

// ToF-tracker calibration from a recording with tracker.csv (issue 14 §6): the lag from the
// ROI signals, then camera_from_tracker from the marker sheets in the amplitude images.
int runCalibrate(const Command& a) {
  const std::string dir = a.positional()[0];
  CalibrateOptions opt;
  if (!parseHeadDirection(a.get("head"), &opt.head)) throw UsageError("--head must be up, down, left or right");
  opt.every = static_cast<int>(a.getInt("every"));
  if (opt.every < 1) throw UsageError("--every must be >= 1");
  opt.fps = a.getDouble("fps");
  const CalibrateResult res = calibrateRecording(dir, opt);
  if (!res.lag_note.empty()) std::fprintf(stderr, "calibrate: %s\n", res.lag_note.c_str());
  writeTrackerCalibration(a.get("out"), res.calibration);
  Json j = Json::object();
  j.set("command", "calibrate");
  j.set("recording", dir);
  j.set("out", a.get("out"));
  j.set("fre_mm", res.spatial.fre_mm);
  j.set("tre_mm", res.spatial.tre_mm);
  j.set("lag_s", res.lag.lag_s);
  j.set("lag_sigma_ms", std::isfinite(res.lag.sigma_s) ? Json(1e3 * res.lag.sigma_s) : Json());
  j.set("lag_r", res.lag.r);
  j.set("lag_markers", res.lag.markers);
  j.set("lag_refined_by_roi", res.lag_refined_by_roi);
  j.set("markers_used", res.spatial.markers_used);
  j.set("pairs", static_cast<unsigned long>(res.spatial.pairs));
  j.set("frames_used", static_cast<unsigned long>(res.frames_used));
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addCalibrate(Commands& cli) {
  cli.add("calibrate",
          "The ToF-tracker calibration of a recording with tracker.csv: the lag from the ROI signals, "
          "camera_from_tracker from the marker sheets in the amplitude images (Horn), FRE and leave-one-out TRE",
          runCalibrate)
      .positional("REC", "a recording directory with tracker.csv")
      .required("--out", "calibration.json", "the calibration")
      .option("--every", "N", "use every Nth frame", "5")
      .option("--head", "up|down|left|right", "where the patient's head is in the image", "up")
      .option("--fps", "F", "the frame rate of a recording that does not state one, Hz", "20");
}

}  // namespace tofgate::cli
