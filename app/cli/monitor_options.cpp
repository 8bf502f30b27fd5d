#include "monitor_options.h"

#include <cmath>
#include <stdexcept>

#include "tofgate/planning/dicom_rt.h"
#include "tofgate/setup/setup_files.h"

namespace tofgate::cli {

void addMonitorOptions(Command& c) {
  c.option("--reference", "RTSS.dcm[:ROI]|MESH",
           "monitor the patient against this planning reference (an RT Structure Set's external contour, or a mesh "
           "in room coordinates): dev_lat_mm ... dev_mag_mm, and the position tolerances gate the beam")
      .option("--plan", "RTPLAN.dcm", "with --reference RTSS.dcm: the RT Plan (isocentre, patient position)")
      .option("--region", "ROI", "with --reference: register only within 30 mm of this structure (e.g. Breast)")
      .option("--room", "ROOM.json", "with --reference: the room calibration (camera_from_room)")
      .option("--setup", "SETUP.json", "with --reference: start from this setup's patient_from_reference")
      .option("--site", "NAME",
              "with --reference: the tolerance preset: default, thorax, cranial-srs, head-neck, breast, "
              "abdomen-pelvis, extremity",
              "default")
      .option("--tolerance-mm", "T", "with --reference: the translation tolerance per axis and on the magnitude, mm")
      .option("--tolerance-deg", "R", "with --reference: the rotation tolerance per axis, degrees")
      .option("--dwell-s", "S", "with --reference: inside every tolerance this long before the beam comes back", "0.5")
      .option("--dibh", "LOW,HIGH",
              "with --reference: deep-inspiration breath hold - the vertical deviation must lie within LOW..HIGH mm "
              "of the (breath-hold) reference; breathing is not taken out")
      .flag("--no-tolerances", "with --reference: report the deviation, do not gate on it");
}

std::optional<MonitorOptions> monitorOptions(const Command& a) {
  if (!a.has("reference")) {
    for (const char* k : {"room", "region", "setup", "tolerance-mm", "tolerance-deg", "dibh"})
      if (a.has(k)) throw UsageError(std::string("--") + k + " needs --reference");
    return std::nullopt;
  }
  if (!a.has("room")) throw UsageError("--reference needs --room ROOM.json (the room calibration)");
  MonitorOptions o;
  try {
    o.tolerances = tolerancePreset(a.get("site"));
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--site: ") + e.what());
  }
  if (a.has("tolerance-mm")) {
    const double t = a.getDouble("tolerance-mm");
    if (!(t > 0 && t <= 50)) throw UsageError("--tolerance-mm must be within (0, 50] mm");
    o.tolerances.lat_mm = o.tolerances.long_mm = o.tolerances.vert_mm = o.tolerances.mag_mm = t;
  }
  if (a.has("tolerance-deg")) {
    const double r = a.getDouble("tolerance-deg");
    if (!(r > 0 && r <= 20)) throw UsageError("--tolerance-deg must be within (0, 20] degrees");
    o.tolerances.pitch_deg = o.tolerances.roll_deg = o.tolerances.yaw_deg = r;
  }
  o.tolerances.dwell_s = a.getDouble("dwell-s");
  if (!(o.tolerances.dwell_s >= 0 && o.tolerances.dwell_s <= 10)) throw UsageError("--dwell-s must be within 0..10 s");
  auto ms = std::make_shared<setup::MonitorSetup>();
  if (a.has("dibh")) {
    const std::vector<double> w = numberList(a.get("dibh"), 2, "--dibh", "-3,3 (low,high mm)");
    if (!(w[0] < w[1])) throw UsageError("--dibh LOW,HIGH needs LOW < HIGH");
    o.tolerances.dibh = true;
    o.tolerances.dibh_low_mm = w[0];
    o.tolerances.dibh_high_mm = w[1];
    ms->params.remove_breathing = false;
  }
  o.tolerances.enabled = !a.has("no-tolerances");
  const setup::RoomCalibration room = setup::readRoomJson(a.get("room"));
  planning::Plan plan;
  if (a.has("plan")) plan = planning::readPlan(a.get("plan"));
  const planning::Reference ref = planning::loadReference(a.get("reference"), a.has("plan") ? &plan : nullptr);
  ms->reference = std::make_shared<const setup::SetupReference>(planning::setupReference(ref, a.get("region")));
  ms->camera_from_room_m = room.camera_from_room_m;
  if (a.has("setup")) ms->start = setup::readSetupJson(a.get("setup"));
  ms->description = ref.description + (a.has("region") ? " region " + a.get("region") : "") + ", room " + a.get("room");
  o.setup = ms;
  return o;
}

void summariseTolerances(const MonitorOptions& mon, double duty_cycle, const BreathHoldStats& holds, Json& m) {
  auto num = [](double v) { return std::isfinite(v) ? Json(v) : Json(); };
  m.set("site", mon.tolerances.site);
  m.set("gating", mon.tolerances.enabled);
  m.set("dibh", mon.tolerances.dibh);
  m.set("duty_cycle", num(duty_cycle));
  if (mon.tolerances.dibh) {
    Json h = Json::object();
    h.set("count", holds.holds);
    h.set("total_s", holds.total_s);
    h.set("longest_s", num(holds.longest_s));
    h.set("shortest_s", num(holds.shortest_s));
    h.set("mean_s", holds.holds > 0 ? Json(holds.total_s / holds.holds) : Json());
    h.set("in_progress_s", num(holds.current_s));
    h.set("min_hold_s", mon.tolerances.min_hold_s);
    m.set("breath_holds", h);
  }
}

}  // namespace tofgate::cli
