// tracker-info: what a tracker recording holds (tracker.csv or a PLUS .igs.mha sequence).
#include <cmath>
#include <cstdio>

#include "command.h"
#include "commands.h"
#include "tofgate/json.h"
#include "tofgate/tracker/tracker_csv.h"
#include "tofgate/tracker/tracker_sample.h"

namespace tofgate::cli {

namespace {

int runTrackerInfo(const Command& a) {
  const std::string path = a.positional()[0];
  const TrackerRecording rec = readTrackerFile(path);
  for (const std::string& w : rec.report.warnings) std::fprintf(stderr, "tracker-info: %s\n", w.c_str());
  Json j = Json::object();
  j.set("command", "tracker-info");
  j.set("file", path);
  j.set("frames", static_cast<unsigned long>(rec.samples.size()));
  Json tools = Json::array();
  for (auto& t : rec.tools) tools.push(t);
  j.set("tools", tools);
  const double dur = rec.durationS();
  j.set("duration_s", dur);
  j.set("rate_hz", dur > 0 ? Json(static_cast<double>(rec.samples.size() - 1) / dur) : Json());
  Json per = Json::object();
  for (const std::string& tool : rec.tools) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sq = Eigen::Vector3d::Zero();
    unsigned long n = 0;
    for (const TrackerSample& s : rec.samples) {
      const ToolPose* p = s.find(tool);
      if (!p || !p->ok()) continue;
      sum += p->p_mm;
      ++n;
    }
    const Eigen::Vector3d mean = n ? Eigen::Vector3d(sum / static_cast<double>(n)) : Eigen::Vector3d::Constant(NAN);
    for (const TrackerSample& s : rec.samples) {
      const ToolPose* p = s.find(tool);
      if (p && p->ok()) sq += (p->p_mm - mean).cwiseAbs2();
    }
    Json t = Json::object();
    t.set("ok_frames", n);
    Json jm = Json::array(), js = Json::array();
    for (int k = 0; k < 3; ++k) {
      jm.push(n ? Json(mean[k]) : Json());
      js.push(n > 1 ? Json(std::sqrt(sq[k] / static_cast<double>(n - 1))) : Json());
    }
    t.set("mean_mm", jm);
    t.set("std_mm", js);
    per.set(tool, t);
  }
  j.set("per_tool", per);
  j.set("truncated_lines", static_cast<unsigned long>(rec.report.truncated_lines));
  j.set("time_reversals", static_cast<unsigned long>(rec.report.time_reversals));
  j.set("invalid_poses", static_cast<unsigned long>(rec.report.invalid_poses));
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addTrackerInfo(Commands& cli) {
  cli.add("tracker-info",
          "What a tracker recording holds: frames, tools, rate, per-tool mean and standard deviation (mm, tracker "
          "frame), the reader's warnings",
          runTrackerInfo)
      .positional("FILE", "tracker.csv or a PLUS sequence (.igs.mha)");
}

}  // namespace tofgate::cli
