// room-calibrate: camera_from_room (issue 33 §2, DESIGN.md "Room and plan") from a chessboard at
// the isocentre aligned with the lasers, seen in a recording's ToF amplitude image and depth,
// or from a tracked tool at the isocentre through the ToF-tracker calibration; room.json.
#include <cstdio>

#include "command.h"
#include "commands.h"
#include "tofgate/numbers.h"
#include "tofgate/recording.h"
#include "tofgate/setup/room_calibration.h"
#include "tofgate/setup/setup_files.h"
#include "tofgate/stereo/amplitude_board.h"
#include "tofgate/stereo/rigid_json.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_csv.h"

namespace tofgate::cli {

namespace {

Eigen::Vector3d parseTriple(const std::string& s, const char* option) {
  const std::vector<double> v = numberList(s, 3, option, "-175,-100,0 (X,Y,Z mm)");
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

int runRoomCalibrate(const Command& a) {
  const std::string out = a.get("out");
  Json j = Json::object();
  j.set("command", "room-calibrate");
  setup::RoomCalibration room;
  if (a.has("tracker")) {
    if (!a.has("calibration") || !a.has("tool"))
      throw UsageError("--tracker needs --calibration (the ToF-tracker calibration) and --tool");
    const TrackerCalibration cal = readTrackerCalibration(a.get("calibration"));
    const TrackerRecording rec = readTrackerCsv(a.get("tracker"));
    std::vector<Eigen::Isometry3d> poses;
    for (auto& s : rec.samples) {
      const ToolPose* p = s.find(a.get("tool"));
      if (!p || !p->ok()) continue;
      Eigen::Isometry3d T(p->matrix());
      T.translation() *= 1e-3;
      poses.push_back(T);
    }
    if (poses.empty())
      throw std::runtime_error(a.get("tracker") + ": the tool '" + a.get("tool") + "' is never seen (status OK)");
    room = setup::roomFromTrackedTool(
        cal.camera_from_tracker, poses,
        a.has("origin-mm") ? parseTriple(a.get("origin-mm"), "--origin-mm") : Eigen::Vector3d::Zero());
    j.set("samples", static_cast<unsigned long>(poses.size()));
  } else {
    if (a.positional().empty()) throw UsageError("room-calibrate needs REC (the board recording) or --tracker");
    stereo::BoardSpec spec;
    if (!stereo::parseBoardSpec(a.get("board"), &spec)) throw UsageError("--board must be COLSxROWS, e.g. 8x5");
    setup::BoardPlacement b;
    b.cols = spec.cols;
    b.rows = spec.rows;
    b.square_mm = a.getDouble("square-mm");
    if (!(b.square_mm > 5 && b.square_mm < 500)) throw UsageError("--square-mm must be within (5, 500)");
    b.origin_room_mm = parseTriple(a.get("origin-mm", "-175,-100,0"), "--origin-mm");
    const long long n = a.getInt("frames");
    if (n < 1 || n > 200) throw UsageError("--frames must be within 1..200");
    RecordingReader reader(a.positional()[0]);
    std::vector<Frame> frames;
    for (size_t k = 0; k < reader.size() && frames.size() < static_cast<size_t>(n); ++k)
      frames.push_back(reader.read(k));
    if (frames.empty()) throw std::runtime_error(a.positional()[0] + ": the recording has no frames");
    const Frame f = setup::averageFrames(frames);
    const stereo::BoardDetection d = stereo::detectBoardInAmplitude(f, spec);
    if (!d.found)
      throw std::runtime_error(a.positional()[0] + ": no " + a.get("board") +
                               " chessboard (inner corners) found in the amplitude image - every corner must be seen");
    const setup::BoardRoomFit fit = setup::roomFromBoard(f, d.corners, b);
    room = fit.room;
    j.set("frames_averaged", static_cast<unsigned long>(frames.size()));
    j.set("corners", static_cast<unsigned long>(d.corners.size()));
    j.set("max_corner_residual_mm", fit.max_corner_residual_mm);
    j.set("plane_rms_mm", fit.plane_rms_mm);
    j.set("plane_pixels", static_cast<unsigned long>(fit.plane_pixels));
  }
  setup::writeRoomJson(out, room);
  j.set("out", out);
  j.set("method", room.method);
  j.set("residual_mm", room.residual_mm);
  j.set("camera_from_room", stereo::rigidToJsonArray(room.camera_from_room_m));
  const Eigen::Vector3d cam = room.camera_from_room_m.inverse().translation() * 1e3;
  Json c = Json::object();
  c.set("x", cam.x());
  c.set("y", cam.y());
  c.set("z", cam.z());
  j.set("camera_in_room_mm", c);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addRoomCalibrate(Commands& cli) {
  cli.add("room-calibrate",
          "Room calibration: camera_from_room (IEC 61217 fixed, origin at the isocentre) from a chessboard at the "
          "isocentre or a tracked tool; room.json",
          runRoomCalibrate)
      .optionalPositional("REC", "a recording of the board lying at the isocentre, aligned with the lasers")
      .option("--board", "COLSxROWS", "inner corners: cols along room X, rows along room Y (cols + rows odd)", "8x5")
      .option("--square-mm", "S", "the board's square size, mm", "50")
      .option("--origin-mm", "X,Y,Z",
              "the room position of the board's first corner (or of the tracked tool's origin), mm; default "
              "-175,-100,0 for the board, 0,0,0 for a tool")
      .option("--frames", "N", "frames averaged (1..200)", "20")
      .option("--tracker", "FILE", "tracker.csv with a tool at the isocentre instead of the board")
      .option("--tool", "NAME", "that tool's name in tracker.csv")
      .option("--calibration", "FILE", "the ToF-tracker calibration (calibration.json)")
      .required("--out", "FILE", "room.json to write");
}

}  // namespace tofgate::cli
