// setup: patient setup against the planning CT (issue 33 §3) - a recording's surface, averaged
// over N frames (by default the N nearest end-exhale), registered rigidly onto the reference
// (an RT Structure Set's ROI or a mesh in room coordinates); the displacement and the couch
// correction in IEC 61217 couch coordinates (DESIGN.md "Room and plan").
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "command.h"
#include "commands.h"
#include "tofgate/planning/dicom_rt.h"
#include "tofgate/recording.h"
#include "tofgate/setup/reference_surface.h"
#include "tofgate/setup/setup_files.h"
#include "tofgate/setup/setup_registration.h"

namespace tofgate::cli {

namespace {

int runSetup(const Command& a) {
  const std::string rec_dir = a.positional()[0];
  const long long n = a.getInt("frames");
  if (n < 1 || n > 200) throw UsageError("--frames must be within 1..200");
  const std::string phase = a.get("phase");
  if (phase != "exhale" && phase != "all") throw UsageError("--phase must be exhale or all");
  const double window_s = a.getDouble("window-s");
  if (!(window_s > 0 && window_s <= 60)) throw UsageError("--window-s must be within (0, 60]");

  const setup::RoomCalibration room = setup::readRoomJson(a.get("room"));
  planning::Plan plan;
  const bool have_plan = a.has("plan");
  if (have_plan) plan = planning::readPlan(a.get("plan"));
  const planning::Reference ref = planning::loadReference(a.get("reference"), have_plan ? &plan : nullptr);
  const setup::SetupReference sref = planning::setupReference(ref, a.get("region"));

  // The frames: the first window_s of the recording; exhale: the n of them nearest end-exhale,
  // all: the first n.
  RecordingReader reader(rec_dir);
  if (reader.size() == 0) throw std::runtime_error(rec_dir + ": the recording has no frames");
  std::vector<Frame> window;
  const double t0 = reader.read(0).timestamp_s;
  for (size_t k = 0; k < reader.size(); ++k) {
    Frame f = reader.read(k);
    if (f.timestamp_s - t0 > window_s) break;
    window.push_back(std::move(f));
    if (phase == "all" && window.size() == static_cast<size_t>(n)) break;
  }
  std::vector<Frame> chosen;
  std::vector<size_t> idx;
  if (phase == "exhale") {
    idx = setup::exhaleFrames(window, room.camera_from_room_m, static_cast<size_t>(n));
  } else {
    for (size_t k = 0; k < window.size(); ++k) idx.push_back(k);
  }
  for (size_t k : idx) chosen.push_back(window[k]);
  const Frame averaged = setup::averageFrames(chosen);
  const setup::LiveSurface live = setup::liveSurface(averaged, room.camera_from_room_m);
  const setup::SetupResult r = setup::registerSetup(live, sref);

  Json j = setup::setupToJson(r, ref.description, have_plan ? a.get("plan") : "");
  j.set("recording", rec_dir);
  j.set("room", a.get("room"));
  j.set("region", a.get("region"));
  j.set("phase", phase);
  Json frames = Json::array();
  for (size_t k : idx) frames.push(static_cast<unsigned long>(window[k].index));
  j.set("frames_averaged", frames);
  if (a.has("capture-reference")) {
    // The live surface where it lies within 5 mm of the registered reference's skin (the
    // patient: not the couch beside the body, not the staff), as a captured reference for the
    // next fractions.
    if (!r.converged) throw std::runtime_error("not converged: no reference captured");
    const setup::ReferenceDistanceField field(sref);
    const Eigen::Isometry3d room_from_cam = room.camera_from_room_m.inverse();
    const Eigen::Isometry3d ref_from_patient = r.patient_from_reference.inverse();
    std::vector<std::uint8_t> mask(averaged.size(), 0);
    for (size_t i = 0; i < averaged.size(); ++i) {
      const Point3f& p = averaged.points[i];
      if (!p.valid()) continue;
      const float d = field.at(ref_from_patient * (1e3 * (room_from_cam * Eigen::Vector3d(p.x, p.y, p.z))));
      mask[i] = std::isfinite(d) && std::fabs(d) < 5.f;
    }
    const setup::TriangleMesh captured = setup::surfaceMesh(averaged, room.camera_from_room_m, &mask);
    planning::writeStlFile(a.get("capture-reference"), captured, true);
    j.set("captured_reference", a.get("capture-reference"));
    j.set("captured_vertices", static_cast<unsigned long>(captured.vertices.size()));
  }
  if (a.has("out")) {
    setup::writeSetupJson(a.get("out"), j);
    j.set("out", a.get("out"));
  }
  std::printf("%s\n", j.dump().c_str());
  std::fprintf(stderr, "setup: couch correction (IEC 61217):\n%s",
               setup::couchCorrectionText(r.couch_correction).c_str());
  if (!r.converged) {
    std::fprintf(stderr, "setup: the registration did not converge in %d iterations - do not apply this correction\n",
                 r.iterations);
    return 1;
  }
  return 0;
}

}  // namespace

void addSetup(Commands& cli) {
  cli.add("setup",
          "Patient setup: register the recording's surface rigidly onto the planning reference and give the "
          "6-DoF couch correction (IEC 61217, mm and degrees)",
          runSetup)
      .positional("REC", "the recording of the patient on the couch")
      .required("--reference", "FILE[:ROI]",
                "rtss.dcm (its external contour, or :ROI) or a mesh in room coordinates (STL, PLY, OBJ, VTK; mm)")
      .option("--plan", "FILE", "rtplan.dcm: the isocentre and the patient position (needed with a structure set)")
      .required("--room", "FILE", "room.json: camera_from_room (metres)")
      .option("--frames", "N", "frames averaged (1..200)", "10")
      .option("--phase", "exhale|all", "exhale: the N frames nearest end-exhale of the window; all: the first N",
              "exhale")
      .option("--window-s", "S", "the part of the recording searched for end-exhale, s (0..60]", "8")
      .option("--region", "ROI", "register on this structure of the structure set only (e.g. Breast)")
      .option("--out", "FILE", "setup.json to write (the summary line's content, indented)")
      .option("--capture-reference", "FILE.stl",
              "after the setup, write the live surface (within 5 mm of the registered reference) as a captured "
              "reference for later fractions (binary STL, room mm)");
}

}  // namespace tofgate::cli
