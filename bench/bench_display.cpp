// make bench, display part (issue 4 §2): the workstation following a 30 fps camera at 176x144,
// in one process, on the same frames: the baseline - the 3-D view as a QVTKOpenGLNativeWidget,
// so Qt composites the whole window through OpenGL on every repaint - and tofgate's default
// under software GL, the 3-D view in a native GL child window (QVTKOpenGLStereoWidget). Both
// run the same display loop (one pass per new frame, the same governor).
//
// The camera is a list of pre-rendered simulated frames paced at 30 fps (a real camera costs
// the host little CPU; the simulator's ray caster would be measured instead). Per backend: a
// 1500x950 window, 3 s to settle, then S seconds measured: display passes and 3-D refreshes per
// second, CPU of the GUI thread and of the GL rasteriser's threads (share of one core), the
// event loop's latency (how late a 5 ms timer fires: p50 / p99 / worst).
// Then, with tofgate's backend and the same camera, the event loop while a background job runs
// beside the live view (issue 13 §2, §8: measured here, not asserted in the GUI tests): the
// offline analysis of a 1200-frame recording, and registrations cancelled part-way (Cancel ->
// the job's end on the GUI thread).
//   tofgate_bench_display [--seconds S] [--fps F]      (under xvfb-run when there is no display)
#include <QVTKOpenGLNativeWidget.h>
#include <QApplication>
#include <QComboBox>
#include <QElapsedTimer>
#include <QEventLoop>
#include <QSettings>
#include <QSurfaceFormat>
#include <QTemporaryDir>
#include <QTimer>
#include <algorithm>
#include <climits>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "tofgate/devices/frame_list_source.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/recording.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/surface_view.h"

using namespace tofgate;

namespace {
void runFor(double seconds) {
  QEventLoop loop;
  QTimer::singleShot(static_cast<int>(seconds * 1000), &loop, &QEventLoop::quit);
  loop.exec();
}

// Quantile q of sorted latenesses (0 with none), never below 0.
double quantileOf(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0;
  return std::max(0.0, sorted[std::min(sorted.size() - 1, static_cast<size_t>(q * sorted.size()))]);
}

// How late a 5 ms timer fires, every time, between start() and stop() (ms beyond its 5 ms).
class LoopProbe {
 public:
  void start() {
    gaps_.clear();
    clock_.start();
    last_ = clock_.nsecsElapsed();
    tick_.setTimerType(Qt::PreciseTimer);
    QObject::connect(&tick_, &QTimer::timeout, [this] {
      const qint64 now = clock_.nsecsElapsed();
      gaps_.push_back(1e-6 * (now - last_) - 5.0);
      last_ = now;
    });
    tick_.start(5);
  }
  void stop() {
    tick_.stop();
    QObject::disconnect(&tick_, nullptr, nullptr, nullptr);
    std::sort(gaps_.begin(), gaps_.end());
  }
  double elapsedS() const { return 1e-9 * clock_.nsecsElapsed(); }
  double quantile(double q) const { return quantileOf(gaps_, q); }
  const std::vector<double>& gaps() const { return gaps_; }

 private:
  QElapsedTimer clock_;
  qint64 last_ = 0;
  std::vector<double> gaps_;
  QTimer tick_;
};

// Runs the event loop until the window's background job has finished (or timeout_s).
bool waitForJob(ui::MainWindow& w, double timeout_s) {
  if (!w.analysisRunning()) return true;
  QEventLoop loop;
  QObject::connect(&w, &ui::MainWindow::analysisFinished, &loop, &QEventLoop::quit, Qt::QueuedConnection);
  QTimer::singleShot(static_cast<int>(timeout_s * 1000), &loop, &QEventLoop::quit);
  loop.exec();
  return !w.analysisRunning();
}

struct JobRow {
  std::string name;
  int runs = 0;
  double duration_s_min = 1e9, duration_s_max = 0;
  std::vector<double> gaps;  // every run's lateness
};

void addRun(JobRow& row, const LoopProbe& probe, double duration_s) {
  ++row.runs;
  row.duration_s_min = std::min(row.duration_s_min, duration_s);
  row.duration_s_max = std::max(row.duration_s_max, duration_s);
  row.gaps.insert(row.gaps.end(), probe.gaps().begin(), probe.gaps().end());
}

// Part 2: background jobs beside the live view (the window already shows the camera).
std::vector<JobRow> measureJobs(ui::MainWindow& w) {
  std::vector<JobRow> rows;
  w.setConfirmHandler([](const QString&) { return true; });  // a picked phase question: go on
  // The frames carry no skin markers: the Euclidean correspondence (the marker strategies
  // need >= 3 markers).
  if (auto* strategy = w.findChild<QComboBox*>("regStrategy")) strategy->setCurrentText("euclidean");
  QTemporaryDir tmp;
  const QString rec = tmp.path() + "/rec";
  {
    SimulatedPatientConfig cfg;
    cfg.realtime = false;
    SimulatedPatientCamera cam(cfg);
    RecordingWriter wr(rec.toStdString(), {});
    for (int k = 0; k < 1200; ++k) wr.append(cam.render(k));
  }
  JobRow analysis{"offline analysis of a 1200-frame recording (the whole job)"};
  for (int run = 0; run < 2; ++run) {
    LoopProbe probe;
    w.startAnalysis(rec, tmp.path() + "/signals.csv");
    probe.start();
    const bool ended = waitForJob(w, 300);
    probe.stop();
    if (ended) addRun(analysis, probe, probe.elapsedS());
    std::fprintf(stderr, "analysis run %d: %s after %.2f s\n", run + 1, ended ? "ended" : "still running",
                 probe.elapsedS());
  }
  rows.push_back(analysis);

  JobRow cancelled{"registration, Cancel part-way (Cancel -> the job's end)"};
  for (int run = 0; run < 8; ++run) {
    runFor(0.2);
    const bool source = w.captureRegistrationFrame(false);
    runFor(1.8);  // another breathing phase
    if (!source || !w.captureRegistrationFrame(true)) {
      std::fprintf(stderr, "registration %d: no frame to capture\n", run + 1);
      continue;
    }
    w.startRegistration();
    runFor(0.15 + 0.15 * run);  // Cancels spread over a registration (1.2-1.5 s here)
    if (!w.analysisRunning()) {
      std::fprintf(stderr, "registration %d: %s before the Cancel\n", run + 1,
                   w.lastRegistration() ? "finished" : "not running");
      continue;
    }
    LoopProbe probe;
    probe.start();
    w.cancelAnalysis();
    const bool ended = waitForJob(w, 60);
    probe.stop();
    if (ended) addRun(cancelled, probe, probe.elapsedS());
    std::fprintf(stderr, "registration %d: cancelled, %s %.3f s after the Cancel\n", run + 1,
                 ended ? "ended" : "still running", probe.elapsedS());
  }
  rows.push_back(cancelled);
  return rows;
}

struct Row {
  const char* name;
  ui::MainWindow::DisplayStats st;
  double p50_ms, p99_ms, worst_ms;
  double fps_in;
};
}  // namespace

int main(int argc, char** argv) {
  double seconds = 15, fps = 30;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--seconds")) seconds = std::atof(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--fps")) fps = std::atof(argv[i + 1]);
  }
  QSurfaceFormat::setDefaultFormat(QVTKOpenGLNativeWidget::defaultFormat());
  QApplication app(argc, argv);
  QApplication::setOrganizationName("tofgate-bench");  // never the operator's settings
  QApplication::setApplicationName("display");
  QSettings().clear();

  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  cfg.fps = fps;
  SimulatedPatientCamera cam(cfg);
  std::vector<FramePtr> frames;
  for (int k = 0; k < 10 * static_cast<int>(fps); ++k) frames.push_back(std::make_shared<const Frame>(cam.render(k)));

  ui::SourceFactory factory;
  factory.simulated = [&](const ui::SimSettings&, std::string*) {
    ui::SourceHandle h;
    h.kind = "sim";
    h.source = std::make_unique<FrameListSource>(frames, INT_MAX, fps, true);
    return h;
  };
  QString renderer;
  const bool sw = ui::SurfaceView::softwareGl(&renderer);
  std::printf("display benchmark: %dx%d frames at %.0f fps, window 1500x950, %.0f s per backend; GL: %s (%s)\n",
              frames[0]->width, frames[0]->height, fps, seconds, qPrintable(renderer), sw ? "software" : "hardware");

  std::vector<Row> rows;
  std::vector<JobRow> jobs;
  for (auto backend : {ui::SurfaceView::Backend::Widget, ui::SurfaceView::Backend::Window}) {
    ui::SurfaceView::setDefaultBackend(backend);
    ui::MainWindow w(factory);
    w.resize(1500, 950);
    w.show();
    if (!w.connectSimulated(ui::SimSettings{})) {
      std::fprintf(stderr, "cannot start the frame source\n");
      return 1;
    }
    runFor(3.0);
    const auto f0 = w.engine().status().frames_processed;
    w.resetDisplayStats();
    LoopProbe probe;
    probe.start();
    runFor(seconds);
    probe.stop();
    Row r;
    r.st = w.displayStats();
    r.name = backend == ui::SurfaceView::Backend::Widget ? "baseline: QVTKOpenGLNativeWidget (composited)"
                                                         : "tofgate: native GL child window";
    r.fps_in = (w.engine().status().frames_processed - f0) / r.st.seconds;
    r.p50_ms = probe.quantile(0.5);
    r.p99_ms = probe.quantile(0.99);
    r.worst_ms = probe.quantile(1.0);
    rows.push_back(r);
    if (backend == ui::SurfaceView::Backend::Window) jobs = measureJobs(w);
    w.disconnectSource();
  }
  std::printf(
      "\n| 3-D view | camera fps | 3-D view Hz | display passes/s | GUI thread %% | GL threads %% | "
      "GUI+GL %% of one core | loop latency p50 / p99 / worst ms | mesh build ms | GL draw ms |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows)
    std::printf("| %s | %.1f | %.1f | %.1f | %.0f | %.0f | %.0f | %.1f / %.1f / %.1f | %.2f | %.1f |\n", r.name,
                r.fps_in, r.st.view3d_hz, r.st.display_hz, 100 * r.st.gui_cpu_share, 100 * r.st.gl_cpu_share,
                100 * (r.st.gui_cpu_share + r.st.gl_cpu_share), r.p50_ms, r.p99_ms, r.worst_ms, r.st.build_ms,
                r.st.draw_ms);
  std::printf(
      "\n| background job beside the live view (tofgate's backend) | runs | duration s | "
      "loop latency p50 / p99 / worst ms | ticks |\n|---|---|---|---|---|\n");
  for (JobRow& j : jobs) {
    std::sort(j.gaps.begin(), j.gaps.end());
    auto q = [&](double f) { return quantileOf(j.gaps, f); };
    std::printf("| %s | %d | %.2f-%.2f | %.1f / %.1f / %.1f | %zu |\n", j.name.c_str(), j.runs,
                j.runs ? j.duration_s_min : 0.0, j.duration_s_max, q(0.5), q(0.99), q(1.0), j.gaps.size());
  }
  return 0;
}
