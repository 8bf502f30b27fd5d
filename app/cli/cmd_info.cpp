// info: what a recording directory or one PCD holds (frames, size, rate, layout, depth range).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "command.h"
#include "commands.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/pcd_io.h"
#include "tofgate/recording.h"

namespace tofgate::cli {

namespace {
struct Stats {
  double valid_sum = 0;
  size_t frames = 0;
  double zmin = std::numeric_limits<double>::infinity(), zmax = -zmin;
  void add(const Frame& f) {
    size_t v = 0;
    for (auto& p : f.points)
      if (p.valid()) {
        ++v;
        zmin = std::min<double>(zmin, p.z);
        zmax = std::max<double>(zmax, p.z);
      }
    valid_sum += f.size() ? double(v) / f.size() : 0.0;
    ++frames;
  }
};

int runInfo(const Command& a) {
  const std::string path = a.positional()[0];
  Json j = Json::object();
  j.set("command", "info");
  j.set("path", path);
  Stats st;
  if (isDirectory(path)) {
    RecordingReader rec(path, a.getDouble("fps"));
    const auto& info = rec.info();
    for (size_t k = 0; k < rec.size(); ++k) st.add(rec.read(k));
    j.set("kind", "recording");
    j.set("frames", static_cast<unsigned long>(rec.size()));
    j.set("width", info.width);
    j.set("height", info.height);
    j.set("fps", info.fps);
    j.set("duration_s", info.durationS());
    j.set("timestamps", info.has_timestamps);
    j.set("layout", toString(info.layout));
  } else {
    Frame f = readPcd(path);
    PcdInfo pi = readPcdInfo(path);
    st.add(f);
    j.set("kind", "pcd");
    j.set("frames", 1);
    j.set("width", f.width);
    j.set("height", f.height);
    j.set("encoding", toString(pi.encoding));
    j.set("fields", pi.fields);
  }
  j.set("valid_fraction", st.frames ? st.valid_sum / st.frames : 0.0);
  Json range = Json::array();
  range.push(std::isfinite(st.zmin) ? Json(st.zmin) : Json());
  range.push(std::isfinite(st.zmax) ? Json(st.zmax) : Json());
  j.set("depth_range_m", range);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addInfo(Commands& cli) {
  cli.add("info", "What a recording directory or one PCD holds: frames, size, rate, layout, depth range", runInfo)
      .positional("PATH", "a recording directory or one .pcd file")
      .option("--fps", "F", "the frame rate of a recording that does not state one, Hz", "20");
}

}  // namespace tofgate::cli
