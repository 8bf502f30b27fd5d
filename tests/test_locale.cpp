// Issue 13 §4: every file and stream tofgate writes is byte-identical under the C locale and
// under de_DE.UTF-8 (decimal comma, '.' as thousands separator), and reads back there. The
// workstation runs under the user's locale: QApplication sets LC_ALL from the environment. Here
// both the C locale (LC_ALL) and the C++ global locale are switched, so a writer or reader that
// went through printf/strtod or through a stream's default locale would differ.
#include <gtest/gtest.h>

#include <clocale>
#include <cstdlib>
#include <filesystem>
#include <locale>
#include <map>

#include "stereo_test_rig.h"
#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/engine/recording_analysis.h"
#include "tofgate/fs_util.h"
#include "tofgate/gating/gate_json.h"
#include "tofgate/gating/gate_output.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/pcd_io.h"
#include "tofgate/recording.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/signal/roi.h"
#include "tofgate/signal/vxp_export.h"
#include "tofgate/signals_csv.h"
#include "tofgate/stereo/camera_model.h"
#include "tofgate/stereo/rigid_json.h"
#include "tofgate/tracker/plus_sequence.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_csv.h"
#include "tofgate/vxp.h"

using namespace tofgate;
using namespace tofgate::stereo;
namespace fs = std::filesystem;

namespace {

// Switches the process to de_DE.UTF-8 (generated with localedef where missing); false when no
// German locale can be had here.
bool switchToGerman() {
  if (!test::ensureGermanLocale()) return false;
  for (const char* n : {"de_DE.UTF-8", "de_DE.utf8"}) {
    if (std::setlocale(LC_ALL, n) == nullptr) continue;
    try {
      std::locale::global(std::locale(n));
    } catch (const std::exception&) {
      continue;
    }
    return true;
  }
  std::setlocale(LC_ALL, "C");
  return false;
}

void switchToC() {
  std::setlocale(LC_ALL, "C");
  std::locale::global(std::locale::classic());
}

std::string fileText(const std::string& path) {
  std::string s, err;
  if (!readWholeFile(path, s, &err)) ADD_FAILURE() << path << ": " << err;
  return s;
}

// Everything tofgate writes, from one fixed input, as name -> bytes (files below dir by their
// relative path). Also reads each one back and records what it read (name "read:...") so the
// locale must not change a number on the way in either.
std::map<std::string, std::string> writeEverything(const std::string& dir) {
  std::map<std::string, std::string> out;
  // Recordings, both layouts: frames, timestamps.csv, tofgate.json.
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  SimulatedPatientCamera cam(cfg);
  for (const RecordingLayout layout : {RecordingLayout::Pcd, RecordingLayout::Depth16}) {
    RecordingWriterOptions wo;
    wo.fps = 12.5;
    wo.layout = layout;
    wo.source = "simulated";
    wo.recorded_unix_s = 1798165510;  // both runs the same date (tofgate.json's recorded_utc)
    wo.intrinsics = cam.intrinsics();
    RecordingWriter w(dir + "/rec_" + toString(layout), wo);
    for (int k = 0; k < 30; ++k) w.append(cam.render(k));
    w.close();
  }
  Frame f = cam.render(3);
  out["frame.ascii.pcd"] = serializePcd(f, PcdEncoding::Ascii);
  out["frame.binary.pcd"] = serializePcd(f, PcdEncoding::Binary);
  // The offline analysis (the signals CSV of `signals` and the workstation), and the table read back.
  RecordingAnalysisOptions ao;
  const RecordingAnalysis an = analyseRecording(dir + "/rec_depth16", ao);
  out["signals.csv"] = an.csv;
  std::string err;
  EXPECT_TRUE(writeWholeFile(dir + "/signals.csv", an.csv, &err)) << err;
  const SignalsTable tab = readSignalsCsv(dir + "/signals.csv");
  std::string read_back;
  for (size_t c = 0; c < tab.columns.size(); ++c)
    for (double v : tab.values[c]) read_back += formatGeneral(v, 17) + ";";
  out["read:signals.csv"] = read_back;
  // The VXP export of it and its read-back.
  const VxpExport vx = vxpFromSignal(tab.t(), tab.values[2], {}, "patient 1", "12-17-2026");
  out["abdomen.vxp"] = serializeVxp(vx.file);
  out["read:abdomen.vxp"] = serializeVxp(parseVxp(out["abdomen.vxp"], "abdomen.vxp"));
  // The gate stream line.
  GateSample g;
  g.t_s = 1234.5678;
  g.roi = "abdomen";
  g.value_mm = 173.3808;
  g.phase_rad = 4.56;
  g.beam_on = true;
  g.reason = GateReason::Open;
  out["gate line"] = formatGateLine(g);
  // Markers, ROI sets, gating settings (JSON), a JSON document with every kind of number.
  const std::vector<Marker> ms = {{3, Eigen::Vector3d(0.125, -0.5, 1.25)}, {1004, Eigen::Vector3d(-0.0625, 0.3, 1.1)}};
  out["markers.csv"] = markersCsv(ms);
  EXPECT_TRUE(writeWholeFile(dir + "/markers.csv", out["markers.csv"], &err)) << err;
  out["read:markers.csv"] = markersCsv(readMarkersCsv(dir + "/markers.csv"));
  const std::vector<Roi> rois = {Roi::rect("thorax", 40, 20, 100, 50), Roi::rect("sternum", 65.5, 45, 40, 30)};
  out["rois.json"] = roisToJson(rois).dump();
  out["read:rois.json"] = roisToJson(roisFromJson(Json::parse(out["rois.json"]))).dump();
  auto gates = defaultGateSettings();
  gates["abdomen"].hysteresis_percent = 8.5;
  gates["abdomen"].min_dwell_s = 0.45;
  out["gating.json"] = gateSettingsToJson(gates).dump();
  out["read:gating.json"] = gateSettingsToJson(gateSettingsFromJson(Json::parse(out["gating.json"]))).dump();
  out["numbers.json"] = Json::parse("{\"a\": 0.5, \"b\": -1.25e-3, \"c\": 12345678.875, \"d\": [1e300, -0]}").dump();
  // Tracker: tracker.csv, a PLUS sequence, a calibration.
  TrackerRecording tr;
  tr.tools = {"Marker1", "Stylus"};
  for (int k = 0; k < 5; ++k) {
    TrackerSample s;
    s.t_s = 100.0 + 0.05 * k;
    ToolPose a;
    a.tool = "Marker1";
    a.status = ToolStatus::Ok;
    a.p_mm = Eigen::Vector3d(12.25 + k, -340.5, 1234.125);
    a.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * k, Eigen::Vector3d::UnitZ()));
    ToolPose b;
    b.tool = "Stylus";
    b.status = k == 2 ? ToolStatus::OutOfView : ToolStatus::Ok;
    b.p_mm = Eigen::Vector3d(1.5, 2.5, 900.75);
    s.tools = {a, b};
    tr.samples.push_back(s);
  }
  writeTrackerCsv(dir + "/tracker.csv", tr);
  out["read:tracker.csv"] = [&] {
    std::string s;
    for (const TrackerSample& x : readTrackerCsv(dir + "/tracker.csv").samples) s += serializeTrackerSample(x);
    return s;
  }();
  out["tracker.igs.mha"] = serializePlusSequence(tr);
  TrackerCalibration cal;
  cal.camera_from_tracker.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  cal.camera_from_tracker.translation() = Eigen::Vector3d(0.125, -0.25, 1.5);
  cal.lag_s = 0.0375;
  cal.fre_mm = 0.61;
  cal.tre_mm = 0.93;
  cal.markers_used = 6;
  writeTrackerCalibration(dir + "/calibration.json", cal);
  const TrackerCalibration cal_back = readTrackerCalibration(dir + "/calibration.json");
  out["read:calibration.json"] = formatGeneral(cal_back.lag_s, 17) + " " + formatGeneral(cal_back.fre_mm, 17) + " " +
                                 formatGeneral(cal_back.camera_from_tracker.translation().x(), 17);
  // Stereo: the rig and a rigid transform.
  StereoRig rig = test::stereoRig();
  rig.left.cx = 511.5;  // fractions: every number below has a decimal point to get wrong
  rig.T = Eigen::Vector3d(-340.5, 4.25, 48.125);
  writeStereoRig(dir + "/stereo.json", rig);
  out["read:stereo.json"] = stereoRigJson(readStereoRig(dir + "/stereo.json"));
  writeRigidJson(dir + "/camera_from_stereo.json", "camera_from_stereo", cal.camera_from_tracker, "a test, 0.5 m");
  out["read:camera_from_stereo.json"] =
      formatGeneral(readRigidJson(dir + "/camera_from_stereo.json", "camera_from_stereo").translation().z(), 17);
  // Every file below dir.
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = fileText(e.path().string());
  return out;
}

}  // namespace

TEST(Locale, EveryFileAndStreamIsByteIdenticalUnderAGermanLocaleAndReadsBack) {
  switchToC();
  const auto in_c = writeEverything(test::freshDir("locale_c"));
  if (!switchToGerman())
    GTEST_SKIP() << "no de_DE.UTF-8 locale here and localedef could not make one: locale check not run";
  char probe[16];
  std::snprintf(probe, sizeof probe, "%.1f", 0.5);
  const bool german = std::string(probe) == "0,5";
  std::map<std::string, std::string> in_de;
  try {
    in_de = writeEverything(test::freshDir("locale_de"));
  } catch (...) {
    switchToC();
    throw;
  }
  switchToC();
  ASSERT_TRUE(german) << "the German locale was not in force (printf gave " << probe << ")";
  ASSERT_GT(in_c.size(), 80u);  // two recordings of 30 frames, their metadata, and the rest
  for (const auto& [name, bytes] : in_c) {
    auto it = in_de.find(name);
    ASSERT_NE(it, in_de.end()) << name << " was not written under de_DE";
    EXPECT_TRUE(it->second == bytes) << name << " differs under de_DE (" << bytes.size() << " vs " << it->second.size()
                                     << " bytes)";
  }
  EXPECT_EQ(in_de.size(), in_c.size());
  // The check is not vacuous: the numbers are there to be misread.
  EXPECT_NE(in_c.at("gate line").find("1234.567800,abdomen,173.3808"), std::string::npos) << in_c.at("gate line");
  EXPECT_NE(in_c.at("rec_pcd/timestamps.csv").find(".0800"), std::string::npos) << in_c.at("rec_pcd/timestamps.csv");
}
