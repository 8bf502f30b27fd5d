// export-pcd: any recording into the PCD layout.
#include <cstdio>
#include <filesystem>

#include "command.h"
#include "commands.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/pcd_io.h"
#include "tofgate/recording.h"

namespace tofgate::cli {

namespace {

// The compact layout back into the PCD layout of DESIGN.md (organized x y z intensity floats,
// the same names and timestamps) that pcl_viewer and CloudCompare read; files beside the frames
// (tracker.csv, calibration.json, truth, markers) are copied. A PCD recording converts too.
int runExportPcd(const Command& a) {
  const std::string in = a.positional()[0], out = a.positional()[1];
  PcdEncoding enc = PcdEncoding::BinaryCompressed;
  if (!parsePcdEncoding(a.get("encoding"), &enc))
    throw UsageError("--encoding must be ascii, binary or binary_compressed");
  RecordingReader rec(in, a.getDouble("fps"));
  RecordingWriterOptions wo;
  wo.layout = RecordingLayout::Pcd;
  wo.encoding = enc;
  wo.fps = rec.info().fps;
  wo.intrinsics = rec.info().intrinsics;
  wo.recorded_unix_s = rec.info().recorded_unix_s;  // the export is the same session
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

}  // namespace

void addExportPcd(Commands& cli) {
  cli.add("export-pcd",
          "Any recording into the PCD layout (pcl_viewer, CloudCompare); the files beside the frames are copied",
          runExportPcd)
      .positional("REC", "the recording directory to read")
      .positional("OUT", "the PCD recording directory to write")
      .option("--encoding", "ascii|binary|binary_compressed", "the PCD data encoding", "binary_compressed")
      .option("--fps", "F", "the frame rate of a recording that does not state one, Hz", "20");
}

}  // namespace tofgate::cli
