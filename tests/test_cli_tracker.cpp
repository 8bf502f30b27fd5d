// tofgate-cli end to end (issue 14): the tracker - PLUS recording info, OpenIGTLink serving
// and its faults, simulate with the tracker stream, marker channels, calibration, landmarks.
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>
#include "cli_test_util.h"
#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/pcd_io.h"
#include "tofgate/recording.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/signals_csv.h"
#include "tofgate/tracker/marker_channels.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_sample.h"
#include "tofgate/vxp.h"

namespace tofgate {
namespace {

using namespace clitest;

// Issue 14 §7: tracker-info on the real PLUS recording and on a tracker.csv; bad files fail
// with a one-line error.
TEST(CliTracker, TrackerInfoOnTheRealPlusRecording) {
  const std::string plus = test::dataDir() + "/plus/WaterTankBottomTranslationTrackerBuffer-trimmed.igs.mha";
  Result r = cli("tracker-info " + plus);
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = r.last();
  EXPECT_EQ(j.at("frames").number(), 801);
  ASSERT_EQ(j.at("tools").items().size(), 3u);
  EXPECT_EQ(j.at("tools").items()[0].string(), "Probe");
  EXPECT_NEAR(j.at("duration_s").number(), 20.705643, 1e-6);
  EXPECT_NEAR(j.at("rate_hz").number(), 38.64, 0.01);
  const Json& stylus = j.at("per_tool").at("Stylus");
  EXPECT_EQ(stylus.at("ok_frames").number(), 801);
  EXPECT_NEAR(stylus.at("mean_mm").items()[0].number(), 505.46, 0.01);
  for (const Json& s : stylus.at("std_mm").items()) EXPECT_LT(s.number(), 0.1);   // a tool standing still
  EXPECT_GT(j.at("per_tool").at("Probe").at("std_mm").items()[2].number(), 5.0);  // moved along z

  const std::string dir = test::freshDir("trk");
  std::string text, e;
  ASSERT_TRUE(readWholeFile(plus, text, &e));
  ASSERT_TRUE(writeWholeFile(dir + "/cut.igs.mha", text.substr(0, text.size() / 3), &e));
  ASSERT_TRUE(writeWholeFile(dir + "/tracker.csv",
                             "t,tool,status,x_mm,y_mm,z_mm,qw,qx,qy,qz\n0.000000,M1,OK,1,2,3,1,0,0,0\n"
                             "0.100000,M1,OK,3,2,3,1,0,0,0\n0.200000,M1,OUT_OF_VIEW,,,,,,,\n",
                             &e));
  r = cli("tracker-info " + dir + "/tracker.csv");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.last().at("frames").number(), 3);
  EXPECT_EQ(r.last().at("per_tool").at("M1").at("ok_frames").number(), 2);
  EXPECT_NEAR(r.last().at("per_tool").at("M1").at("mean_mm").items()[0].number(), 2.0, 1e-12);
  expectErrors(std::vector<ErrorCase>{{"tracker-info " + dir + "/cut.igs.mha", 1, "truncated"},
                                      {"tracker-info " + dir + "/nothing.csv", 1, "nothing.csv"},
                                      {"tracker-info " + dir + "/x.txt", 1, "not a tracker recording"},
                                      {"tracker-info", 2, "FILE is required"}});
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

struct ServeRecord {
  Json serve, record;
  std::string csv;
};

// igtl-serve (a real process, loopback) -> igtl-record -> tracker.csv.
ServeRecord serveAndRecord(const std::string& file, const std::string& serve_args, const std::string& record_args,
                           const std::string& leaf) {
  const std::string dir = test::freshDir(leaf);
  const int port = freeLoopbackPort();
  const std::string serve_out = dir + "/serve.json";
  const std::string cmd = std::string(TOFGATE_CLI) + " igtl-serve " + file + " --port " + std::to_string(port) +
                          " --wait-s 10 " + serve_args + " >" + serve_out + " 2>" + dir + "/serve.err &";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  ServeRecord out;
  out.csv = dir + "/tracker.csv";
  Result r;
  for (int attempt = 0; attempt < 20; ++attempt) {  // the server needs a moment to listen
    r = cli("igtl-record 127.0.0.1:" + std::to_string(port) + " --out " + out.csv + " --seconds 20 --until-closed " +
            record_args);
    if (r.code == 0 && r.last().at("samples").number() > 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(r.code, 0) << r.err;
  out.record = r.last();
  std::string text, e;
  for (int i = 0; i < 100 && (text.empty() || text.back() != '\n'); ++i) {
    readWholeFile(serve_out, text, &e);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  Result s;
  s.out = text;
  out.serve = s.last();
  return out;
}

// Issue 14 §3: the real PLUS recording through igtl-serve and igtl-record over loopback, as
// TRANSFORMs and as TDATA: every sample arrives, poses equal the file to float precision.
TEST(CliTracker, OpenIgtLinkCarriesTheRealRecording) {
  const std::string plus = test::dataDir() + "/plus/WaterTankBottomTranslationTrackerBuffer-trimmed.igs.mha";
  const TrackerRecording truth = readTrackerFile(plus);
  for (const std::string& mode : {std::string(), std::string("--tdata")}) {
    const ServeRecord sr = serveAndRecord(plus, "--speed 10", mode, mode.empty() ? "transform" : "tdata");
    EXPECT_EQ(sr.serve.at("samples_sent").number(), 801) << mode;
    EXPECT_EQ(sr.record.at("samples").number(), 801) << mode;
    const Json& ig = sr.record.at("igtl");
    if (mode.empty()) {
      EXPECT_EQ(ig.at("transforms").number(), 2403);
    } else {  // the first sample may go out as TRANSFORMs before the server reads STT_TDATA
      EXPECT_GE(ig.at("tdata").number(), 799);
      EXPECT_EQ(ig.at("tdata").number() * 3 + ig.at("transforms").number(), 2403);
    }
    EXPECT_GT(ig.at("status").number(), 0) << "keep-alives";
    for (const char* k : {"crc_errors", "malformed", "unknown_types"}) EXPECT_EQ(ig.at(k).number(), 0) << k;
    const TrackerRecording rec = readTrackerFile(sr.csv);
    ASSERT_EQ(rec.samples.size(), truth.samples.size());
    double worst_mm = 0, worst_t = 0;
    for (size_t f = 0; f < rec.samples.size(); ++f) {
      worst_t = std::max(worst_t, std::fabs(rec.samples[f].t_s - truth.samples[f].t_s));
      for (const ToolPose& p : truth.samples[f].tools) {
        const ToolPose* q = rec.samples[f].find(p.tool);
        ASSERT_NE(q, nullptr);
        ASSERT_TRUE(q->ok());
        worst_mm = std::max(worst_mm, (q->p_mm - p.p_mm).norm());
      }
    }
    EXPECT_LT(worst_mm, 1e-3) << mode;  // float32 on the wire
    EXPECT_LT(worst_t, 1e-6) << mode;   // tracker clock in the message header
  }
}

// Issue 14 bad input: each fault from a real server process is a counted, visible event; the
// stream goes on (reconnecting where the framing is lost); nothing crashes or hangs.
TEST(CliTracker, OpenIgtLinkFaultsAreCountedAndSurvived) {
  const std::string plus = test::dataDir() + "/plus/WaterTankBottomTranslationTrackerBuffer-trimmed.igs.mha";
  struct Case {
    std::string fault, counter;
    double min_count;
    double min_samples;
    int connections;
    std::string problem;
  };
  const std::vector<Case> cases = {
      {"crc", "crc_errors", 80, 801, 1, ""},
      {"unknown", "unknown_types", 801, 801, 1, ""},
      {"empty", "malformed", 80, 801, 1, ""},
      {"identity", "identity_poses", 80, 801, 1, ""},
      {"nan", "malformed", 80, 801, 1, ""},
      // Reconnecting: the sample consumed by the fault and what the server sent while the
      // client closed the broken stream and reconnected are lost; the rest arrives. The loss is
      // the reconnect time at 10x the recording's rate (about 100 samples/s): 2-11 samples
      // alone, 22 with the GUI tests and the fuzzers beside it - bounded at 5 %.
      {"oversize", "", 0, 760, 2, "1099511627776 bytes"},
      {"stall", "", 0, 760, 2, "timeout in the middle of a message"},
      {"garbage", "", 0, 760, 2, "bad OpenIGTLink header"},
  };
  for (const Case& c : cases) {
    const ServeRecord sr = serveAndRecord(plus, "--speed 10 --fault " + c.fault, "", c.fault);
    const Json& ig = sr.record.at("igtl");
    if (c.connections == 1) EXPECT_EQ(sr.record.at("samples").number(), c.min_samples) << c.fault;
    else EXPECT_GE(sr.record.at("samples").number(), c.min_samples) << c.fault;
    EXPECT_LE(sr.record.at("samples").number(), 801) << c.fault;
    if (!c.counter.empty()) EXPECT_GE(ig.at(c.counter).number(), c.min_count) << c.fault;
    EXPECT_EQ(ig.at("connections").number(), c.connections) << c.fault;
    if (!c.problem.empty()) {
      bool found = false;
      for (const Json& p : sr.record.at("problems").items())
        found = found || p.string().find(c.problem) != std::string::npos;
      EXPECT_TRUE(found) << c.fault << ": " << sr.record.dump();
    }
    // Whatever arrived is valid: the recording reads, every OK pose is a real one.
    const TrackerRecording rec = readTrackerFile(sr.csv);
    EXPECT_EQ(rec.report.invalid_poses, 0u) << c.fault;
  }
  // Time going back: dropped and counted; a renamed tool: the old name OUT_OF_VIEW (watchdog).
  ServeRecord sr = serveAndRecord(plus, "--speed 10 --fault time-back", "", "time-back");
  EXPECT_EQ(sr.record.at("time_reversals").number(), 16);
  sr = serveAndRecord(plus, "--speed 10 --fault rename", "", "rename");
  ASSERT_EQ(sr.record.at("tools").items().size(), 4u);
  EXPECT_EQ(sr.record.at("tools").items()[3].string(), "Pointer");
  const TrackerRecording rec = readTrackerFile(sr.csv);
  EXPECT_TRUE(rec.samples.back().find("Stylus")->status == ToolStatus::OutOfView);
  EXPECT_TRUE(rec.samples.back().find("Pointer")->ok());
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// Issue 14 §7: simulate --tracker writes tracker.csv, its truth and the calibration's truth;
// the ToF frames and the tracker agree (a marker's true position, taken into the camera frame
// by camera_from_tracker, lies on the ToF surface at that pixel).
TEST(CliTracker, SimulateWritesTheTrackerStreamAndItsTruth) {
  const std::string dir = test::freshDir("sim");
  Result r = cli("simulate " + dir + " --seconds 8 --noise-mm 0 --tracker --seed 4 --layout pcd");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.last().at("tracker").boolean());
  const TrackerRecording meas = readTrackerFile(dir + "/tracker.csv");
  const TrackerRecording truth = readTrackerFile(dir + "/tracker_truth.csv");
  ASSERT_EQ(meas.samples.size(), truth.samples.size());
  EXPECT_EQ(r.last().at("tracker_samples").number(), double(meas.samples.size()));
  EXPECT_NEAR((meas.samples.size() - 1) / meas.durationS(), 5.4, 0.6) << "13 markers in view";
  ASSERT_EQ(meas.tools.size(), 13u);
  double e2 = 0;
  size_t n = 0;
  for (size_t f = 0; f < meas.samples.size(); ++f)
    for (const ToolPose& p : meas.samples[f].tools)
      if (p.ok()) {
        e2 += (p.p_mm - truth.samples[f].find(p.tool)->p_mm).squaredNorm();
        ++n;
      }
  EXPECT_GT(n, meas.samples.size() * 10);
  EXPECT_NEAR(std::sqrt(e2 / n), 0.2, 0.04) << "0.2 mm RMS";
  const TrackerCalibration cal = readTrackerCalibration(dir + "/calibration_truth.json");
  EXPECT_NEAR(cal.lag_s, -1234.5, 1e-9);
  // The first tracker sample is at simulation time ~0 (+- 1 ms of jitter): frame 0.
  const Frame f0 = readPcd(dir + "/frame_000000.pcd");
  const CameraIntrinsics& K = f0.intrinsics;
  size_t checked = 0;
  for (const ToolPose& p : truth.samples.front().tools) {
    const Eigen::Vector3d c = cal.camera_from_tracker * (1e-3 * p.p_mm);
    const int u = static_cast<int>(std::lround(K.fx * c.x() / c.z() + K.cx));
    const int v = static_cast<int>(std::lround(K.fy * c.y() / c.z() + K.cy));
    if (u < 0 || v < 0 || u >= f0.width || v >= f0.height) continue;
    const Point3f& q = f0.points[static_cast<size_t>(v) * f0.width + u];
    ASSERT_TRUE(q.valid()) << p.tool;
    EXPECT_NEAR(q.z, c.z(), 0.006) << p.tool << " (a pixel is 6 mm wide here; the sheet 0.5 mm above the skin)";
    ++checked;
  }
  EXPECT_GE(checked, 12u);
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// Issue 14 §5: signals REC --calibration adds the marker channels; against tracker_truth.csv in
// the same table frame they are within 0.25 mm RMS per channel (the table estimate's own error
// against the simulator's table is checked beside); a marker out of view leaves a gap, never a
// stale or invented value.
TEST(CliTracker, MarkerChannelsAgainstTheTruth) {
  const std::string dir = test::freshDir("channels");
  Result r = cli("simulate " + dir + " --seconds 20 --tracker --seed 2");
  ASSERT_EQ(r.code, 0) << r.err;
  r = cli("signals " + dir + " --out " + dir + "/signals.csv --fps 25 --calibration " + dir +
          "/calibration_truth.json");
  ASSERT_EQ(r.code, 0) << r.err;
  const SignalsTable sig = readSignalsCsv(dir + "/signals.csv");
  const TrackerRecording truth = readTrackerFile(dir + "/tracker_truth.csv");
  const TrackerRecording meas = readTrackerFile(dir + "/tracker.csv");
  const TrackerCalibration cal = readTrackerCalibration(dir + "/calibration_truth.json");
  // The table frame the signals used (the pipeline's table, in the summary) against the
  // simulator's true table: the ToF's part of the error, reported separately.
  SimulatedPatientConfig pc;
  pc.breathing.seed = 2;
  const SimulatedPatientCamera cam(pc);
  double n[3], c;
  cam.tablePlane(n, &c);
  const Json summary = r.last();
  const Json& jt = summary.at("table");
  Plane table;
  for (int k = 0; k < 3; ++k) table.normal[k] = jt.at("normal").items()[k].number();
  table.distance_m = jt.at("distance_m").number();
  const double tilt_deg = 180 / M_PI * std::acos(std::min(1.0, table.normal.dot(Eigen::Vector3d(n[0], n[1], n[2]))));
  std::printf("[ channels ] table: normal %.3f deg off, offset %.2f mm off the truth\n", tilt_deg,
              1e3 * (table.distance_m - c));
  EXPECT_LT(tilt_deg, 0.2);
  EXPECT_LT(std::fabs(table.distance_m - c), 0.002);
  const TableFrame tf = TableFrame::from(table, HeadDirection::Up);
  const TrackerSync ts(truth, cal.lag_s), ms(meas, cal.lag_s);
  double worst = 0;
  std::string worst_col;
  size_t gaps_ok = 0;
  for (const std::string& tool : truth.tools) {
    const auto cols = markerChannelColumns(tool);
    double e2[3] = {0, 0, 0};
    size_t cnt = 0;
    for (size_t row = 0; row < sig.rows(); ++row) {
      const double t = sig.t()[row];
      const double ap = sig.values[sig.column(cols[0])][row];
      Eigen::Vector3d p;
      if (!std::isfinite(ap)) {
        // A gap: the measured stream had no OK sample around this time for this tool (or the
        // table was not locked yet).
        gaps_ok += !ms.at(tool, t, &p) || t < 2.0;
        continue;
      }
      ASSERT_TRUE(ts.at(tool, t, &p)) << tool << " at " << t;
      const Eigen::Vector3d v = tf.apSiRlMm(cal.camera_from_tracker * (1e-3 * p));
      for (int k = 0; k < 3; ++k) e2[k] += std::pow(sig.values[sig.column(cols[k])][row] - v[k], 2);
      ++cnt;
    }
    ASSERT_GT(cnt, sig.rows() / 2) << tool;
    for (int k = 0; k < 3; ++k) {
      const double rms = std::sqrt(e2[k] / cnt);
      if (rms > worst) worst = rms, worst_col = cols[k];
      EXPECT_LE(rms, 0.25) << cols[k];
    }
  }
  std::printf("[ channels ] worst channel %s: %.3f mm RMS against the truth\n", worst_col.c_str(), worst);
  EXPECT_GT(gaps_ok, 0u);
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// Issue 14 §6: calibrate on simulated recordings against calibration_truth.json - rotation
// <= 0.2 deg, translation <= 1 mm, lag within 5 ms; per seed, the worst asserted; and with
// shallow breathing (2 mm peak-to-peak), where PLUS's temporal calibration refuses.
TEST(CliTracker, CalibrateRecoversTheTruth) {
  struct Case {
    std::uint64_t seed;
    std::string extra;
    double lag_limit_ms;
  };
  std::vector<Case> cases = {{1, "--seconds 20", 5.0},
                             {2, "--seconds 20", 5.0},
                             {3, "--seconds 20", 5.0},
                             {2, "--seconds 60 --breathing-scale 0.2", 8.0}};
  if (test::quick()) cases.resize(1);
  for (const Case& c : cases) {
    const std::string dir = test::freshDir("cal" + std::to_string(c.seed) + (c.extra.size() > 13 ? "s" : ""));
    Result r = cli("simulate " + dir + " --tracker --seed " + std::to_string(c.seed) + " " + c.extra);
    ASSERT_EQ(r.code, 0) << r.err;
    r = cli("calibrate " + dir + " --fps 25 --out " + dir + "/calibration.json");
    ASSERT_EQ(r.code, 0) << r.err;
    const Json j = r.last();
    const TrackerCalibration est = readTrackerCalibration(dir + "/calibration.json");
    const TrackerCalibration truth = readTrackerCalibration(dir + "/calibration_truth.json");
    const Eigen::Isometry3d d = truth.camera_from_tracker.inverse() * est.camera_from_tracker;
    const double rot_deg = 180 / M_PI * Eigen::AngleAxisd(d.linear()).angle();
    const double trans_mm =
        1e3 * (est.camera_from_tracker.translation() - truth.camera_from_tracker.translation()).norm();
    const double lag_ms = 1e3 * (est.lag_s - truth.lag_s);
    std::printf(
        "[ calibrate ] seed %llu %s: rotation %.3f deg, translation %.2f mm, lag %+.2f ms, FRE %.2f mm, "
        "TRE %.2f mm, %d markers, %g pairs\n",
        (unsigned long long)c.seed, c.extra.c_str(), rot_deg, trans_mm, lag_ms, est.fre_mm, est.tre_mm,
        est.markers_used, j.at("pairs").number());
    EXPECT_LE(rot_deg, 0.2) << c.seed;
    EXPECT_LE(trans_mm, 1.0) << c.seed;
    EXPECT_LE(std::fabs(lag_ms), c.lag_limit_ms) << c.seed << " " << c.extra;
    // The lag's stated precision is honest: the error within 3 sigma; and it says when the lag
    // is uncertain (2 mm breathing: about 4 ms for 60 s, the tracker's noise; 5x the breathing
    // over 20 s: under 2.5 ms).
    const double sigma_ms = j.at("lag_sigma_ms").number();
    std::printf("[ calibrate ]   lag sigma %.2f ms\n", sigma_ms);
    EXPECT_LE(std::fabs(lag_ms), 3 * sigma_ms) << c.seed << " " << c.extra;
    if (c.extra.find("breathing-scale") != std::string::npos) EXPECT_GT(sigma_ms, 2.5);
    else EXPECT_LT(sigma_ms, 2.5);
    EXPECT_GE(est.markers_used, 6);
    EXPECT_GT(est.tre_mm, est.fre_mm * 0.9);
    EXPECT_LT(est.tre_mm, 1.0);
    EXPECT_NEAR(j.at("fre_mm").number(), est.fre_mm, 1e-6);
  }
  // Nothing to calibrate: a clear error.
  const std::string plain = test::freshDir("plain");
  ASSERT_EQ(cli("simulate " + plain + " --seconds 2").code, 0);
  expectErrors(std::vector<ErrorCase>{{"calibrate " + plain + " --out " + plain + "/c.json", 1, "no tracker.csv"}});
}

}  // namespace
}  // namespace tofgate

namespace tofgate {
namespace {

// Issue 14 §6: the tracker's markers, taken into the camera frame by the calibration at each
// cloud's time, are the registration's landmarks.
TEST(CliTracker, RegisterWithTrackerLandmarks) {
  const std::string dir = test::freshDir("reglm");
  Result r = cli("simulate " + dir + " --seconds 12 --tracker --seed 2 --layout pcd");
  ASSERT_EQ(r.code, 0) << r.err;
  // Exhale and inhale frames from the truth (abdomen minimum and maximum after 3 s).
  const auto truth = readCsv(dir + "/truth.csv");
  int lo = -1, hi = -1;
  double vlo = INFINITY, vhi = -INFINITY;
  for (size_t i = 1; i < truth.size(); ++i) {
    const double t = std::stod(truth[i][1]), v = std::stod(truth[i][3]);
    if (t < 3) continue;
    if (v < vlo) vlo = v, lo = std::stoi(truth[i][0]);
    if (v > vhi) vhi = v, hi = std::stoi(truth[i][0]);
  }
  ASSERT_GT(vhi - vlo, 5.0);
  char a[64], b[64];
  std::snprintf(a, sizeof a, "/frame_%06d.pcd", lo);
  std::snprintf(b, sizeof b, "/frame_%06d.pcd", hi);
  r = cli("register " + dir + a + " " + dir + b + " --out " + dir + "/reg.pcd --tracker " + dir +
          "/tracker.csv --calibration " + dir + "/calibration_truth.json");
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = r.last();
  EXPECT_EQ(j.at("correspondence").string(), "dynamic-markers");
  EXPECT_GE(j.at("markers_used").number(), 10);
  EXPECT_LT(j.at("marker_error_mm").number(), 1.0);
  expectErrors(std::vector<ErrorCase>{
      {"register " + dir + a + " " + dir + b + " --out x.pcd --tracker " + dir + "/tracker.csv", 2, "--calibration"}});
}

}  // namespace
}  // namespace tofgate
