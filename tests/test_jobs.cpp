// Background work (issue 13 §1-§3): the job runner's Cancel never waits for the worker; NICP and
// the offline analysis stop when cancelled part-way; the analysis is the one implementation of
// the signals CSV (custom ROI columns, the contract's empty thorax/abdomen columns).
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <future>
#include <mutex>
#include <thread>

#include "test_util.h"
#include "tofgate/background_job.h"
#include "tofgate/devices/simulated_pair.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/engine/recording_analysis.h"
#include "tofgate/fs_util.h"
#include "tofgate/recording.h"
#include "tofgate/signals_csv.h"

namespace tofgate {
namespace {

// A gate the test opens: work that blocks until released.
struct Latch {
  std::mutex mu;
  std::condition_variable cv;
  bool open = false;
  void release() {
    std::lock_guard<std::mutex> lk(mu);
    open = true;
    cv.notify_all();
  }
  void wait() {
    std::unique_lock<std::mutex> lk(mu);
    cv.wait(lk, [&] { return open; });
  }
};

TEST(BackgroundJob, CancelAsksAndReturnsWhileTheWorkGoesOn) {
  BackgroundJob job;
  Latch inside, release;
  std::promise<BackgroundJob::Outcome> finished;
  ASSERT_TRUE(job.start(
      "Work",
      [&](BackgroundJob& j) {
        j.setProgress(0.25);
        inside.release();
        release.wait();  // a step that cannot stop (a factorisation)
        BackgroundJob::Outcome o;
        o.ok = !j.cancelRequested();
        o.message = j.cancelRequested() ? "Work cancelled" : "done";
        return o;
      },
      [&](const BackgroundJob::Outcome& o) { finished.set_value(o); }));
  inside.wait();
  EXPECT_TRUE(job.running());
  EXPECT_DOUBLE_EQ(job.progress(), 0.25);
  EXPECT_FALSE(job.start("Second",
                         [](BackgroundJob&) {
                           return BackgroundJob::Outcome{true, ""};
                         },
                         {}))
      << "one job at a time";
  // cancel() on another thread: it must return although the work is blocked (a Cancel that
  // joined the worker would never return here).
  auto cancelled = std::async(std::launch::async, [&] { job.cancel(); });
  ASSERT_EQ(cancelled.wait_for(std::chrono::seconds(10)), std::future_status::ready)
      << "cancel() waited for the worker";
  EXPECT_TRUE(job.cancelRequested());
  EXPECT_TRUE(job.running()) << "the work has not returned yet";
  EXPECT_TRUE(*job.cancelFlag());
  release.release();
  auto f = finished.get_future();
  ASSERT_EQ(f.wait_for(std::chrono::seconds(10)), std::future_status::ready);
  const auto o = f.get();
  EXPECT_FALSE(o.ok);
  EXPECT_EQ(o.message, "Work cancelled");
  job.wait();
  EXPECT_FALSE(job.running());
  // The next job starts afresh: no cancel, progress 0; a throw is its failure with the reason.
  std::promise<BackgroundJob::Outcome> second;
  ASSERT_TRUE(job.start(
      "Analysis",
      [](BackgroundJob& j) -> BackgroundJob::Outcome {
        if (j.cancelRequested() || j.progress() != 0) return {true, "stale state"};
        throw std::runtime_error("disk full");
      },
      [&](const BackgroundJob::Outcome& x) { second.set_value(x); }));
  const auto o2 = second.get_future().get();
  EXPECT_FALSE(o2.ok);
  EXPECT_EQ(o2.message, "Analysis failed: disk full");
}

TEST(BackgroundJob, TheDestructorCancelsAndWaits) {
  std::atomic<bool> saw_cancel{false};
  std::atomic<bool> done_called{false};
  Latch inside;
  {
    BackgroundJob job;
    ASSERT_TRUE(job.start(
        "Loop",
        [&](BackgroundJob& j) {
          inside.release();
          while (!j.cancelRequested()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
          saw_cancel = true;
          return BackgroundJob::Outcome{false, "Loop cancelled"};
        },
        [&](const BackgroundJob::Outcome&) { done_called = true; }));
    inside.wait();
  }
  EXPECT_TRUE(saw_cancel);
  EXPECT_TRUE(done_called);
}

// NICP stops part-way when the flag is set during the run (checked between the stages of an
// iteration and within the correspondence search), and reports it.
TEST(BackgroundJob, RegistrationStopsPartWayWhenCancelled) {
  PairConfig pc;
  pc.seed = 1;
  const SimulatedPair sp = simulatePair(pc);
  NicpParams p;
  p.correspondence = Correspondence::DynamicMarkers;
  std::atomic<bool> cancel{false};
  int reports = 0;
  const NicpResult r = registerNonRigid(
      sp.source, sp.target, sp.markers_source, sp.markers_target, p, nullptr,
      [&](const NicpProgress& pr) {
        if (++reports == 2) cancel = true;  // after two iterations
        (void)pr;
      },
      &cancel);
  EXPECT_TRUE(r.cancelled);
  EXPECT_LE(r.iterations, 2);
  EXPECT_EQ(reports, 2) << "no iteration after the cancel";
  EXPECT_TRUE(r.metrics.distance_map_mm.empty()) << "a cancelled run computes no result";
}

std::string simRecording(const std::string& leaf, int frames) {
  const std::string dir = test::freshDir(leaf) + "/rec";
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  cfg.fps = 25;
  SimulatedPatientCamera cam(cfg);
  RecordingWriter wr(dir, {});
  for (int k = 0; k < frames; ++k) wr.append(cam.render(k));
  return dir;
}

TEST(RecordingAnalysis, CustomRoiColumnsAndCancel) {
  const std::string dir = simRecording("analysis", 150);  // 6 s: the ROI references learn in 1-3 s
  RecordingAnalysisOptions opt;
  opt.rois = {Roi::rect("thorax", 40, 20, 100, 50), Roi::rect("sternum", 65, 45, 40, 30)};
  double last_progress = 0;
  int calls = 0;
  opt.progress = [&](double f) {
    EXPECT_GE(f, last_progress);
    last_progress = f;
    ++calls;
  };
  const RecordingAnalysis a = analyseRecording(dir, opt);
  EXPECT_FALSE(a.cancelled);
  EXPECT_EQ(a.columns, (std::vector<std::string>{"thorax_mm", "abdomen_mm", "sternum_mm"}));
  EXPECT_DOUBLE_EQ(last_progress, 1.0);
  EXPECT_EQ(static_cast<size_t>(calls), a.frames);
  // The CSV reads back through the contract's reader: the ROI columns, no abdomen in the set.
  const std::string csv = test::freshDir("analysis_csv") + "/signals.csv";
  std::string err;
  ASSERT_TRUE(writeFileAtomic(csv, a.csv, &err)) << err;
  const SignalsTable t = readSignalsCsv(csv);
  EXPECT_EQ(t.header_line, "t,thorax_mm,abdomen_mm,sternum_mm");
  ASSERT_EQ(t.rows(), a.frames);
  size_t sternum = 0, abdomen = 0;
  for (size_t i = 0; i < t.rows(); ++i) {
    sternum += std::isfinite(t.values[3][i]);
    abdomen += std::isfinite(t.values[2][i]);
  }
  EXPECT_GT(sternum, 40u);
  EXPECT_EQ(abdomen, 0u);
  EXPECT_GE(a.valid_frames, sternum);
  // Cancelled after 10 frames: flagged, no more frames read.
  std::atomic<bool> cancel{false};
  opt.cancel = &cancel;
  calls = 0;
  opt.progress = [&](double) {
    if (++calls == 10) cancel = true;
  };
  const RecordingAnalysis c = analyseRecording(dir, opt);
  EXPECT_TRUE(c.cancelled);
  EXPECT_EQ(calls, 10);
}

TEST(SignalsCsvWriter, ContractFormatting) {
  SignalsCsvWriter w({{"thorax_mm", 4}, {"abdomen_mm", 4}, {"gate", 0}});
  w.row(1.5, {183.123456, NAN, 1});
  w.row(1.54, {-0.00001, 2});
  EXPECT_EQ(w.text(), "t,thorax_mm,abdomen_mm,gate\n1.500000,183.1235,,1\n1.540000,-0.0000,2.0000,\n");
  EXPECT_EQ(w.rows(), 2u);
}

}  // namespace
}  // namespace tofgate
