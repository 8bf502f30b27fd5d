#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "cli_args.h"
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
}  // namespace

int cmdInfo(int argc, char** argv) {
  Args a(argc, argv, 2, {"fps"}, {});
  if (a.positional().size() != 1) throw UsageError("info needs exactly one PATH");
  const std::string path = a.positional()[0];
  Json j = Json::object();
  j.set("command", "info");
  j.set("path", path);
  Stats st;
  if (isDirectory(path)) {
    RecordingReader rec(path, a.getDouble("fps", 20.0));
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

// The compact layout back into the PCD layout of DESIGN.md (organized x y z intensity floats,
// the same names and timestamps) that pcl_viewer and CloudCompare read; files beside the frames
// (tracker.csv, calibration.json, truth, markers) are copied. A PCD recording converts too.
int cmdExportPcd(int argc, char** argv) {
  Args a(argc, argv, 2, {"encoding", "fps"}, {});
  if (a.positional().size() != 2) throw UsageError("export-pcd needs REC and OUT");
  const std::string in = a.positional()[0], out = a.positional()[1];
  PcdEncoding enc = PcdEncoding::BinaryCompressed;
  if (a.has("encoding")) {
    const std::string e = a.get("encoding");
    if (e == "ascii") enc = PcdEncoding::Ascii;
    else if (e == "binary") enc = PcdEncoding::Binary;
    else if (e == "binary_compressed") enc = PcdEncoding::BinaryCompressed;
    else throw UsageError("--encoding must be ascii, binary or binary_compressed");
  }
  RecordingReader rec(in, a.getDouble("fps", 20.0));
  RecordingWriterOptions wo;
  wo.layout = RecordingLayout::Pcd;
  wo.encoding = enc;
  wo.fps = rec.info().fps;
  wo.intrinsics = rec.info().intrinsics;
  wo.source = rec.info().source.empty() ? std::string("export-pcd of ") + in : rec.info().source;
  RecordingWriter w(out, wo);
  for (size_t k = 0; k < rec.size(); ++k) {
    Frame f = rec.read(k);
    w.append(f);
    if (k % 250 == 0) std::fprintf(stderr, "export-pcd: frame %zu/%zu\n", k, rec.size());
  }
  w.close();
  namespace fs = std::filesystem;
  unsigned long copied = 0;
  for (auto& e : fs::directory_iterator(in)) {
    const std::string name = e.path().filename().string();
    if (!e.is_regular_file() || name == "tofgate.json" || name == "timestamps.csv") continue;
    if (name.size() > 4 && name.compare(name.size() - 4, 4, ".pcd") == 0) continue;
    std::string bytes, err;
    if (!readWholeFile(e.path().string(), bytes, &err) ||
        !writeFileAtomic((fs::path(out) / name).string(), bytes, &err))
      throw std::runtime_error(name + ": " + err);
    ++copied;
  }
  Json j = Json::object();
  j.set("command", "export-pcd");
  j.set("in", in);
  j.set("in_layout", toString(rec.info().layout));
  j.set("out", out);
  j.set("frames", static_cast<unsigned long>(w.framesWritten()));
  j.set("encoding", toString(enc));
  j.set("bytes", static_cast<unsigned long>(w.bytesWritten()));
  j.set("files_copied", copied);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace tofgate::cli
