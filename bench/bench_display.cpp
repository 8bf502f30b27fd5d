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
//   tofgate_bench_display [--seconds S] [--fps F]      (under xvfb-run when there is no display)
#include <QVTKOpenGLNativeWidget.h>
#include <QApplication>
#include <QElapsedTimer>
#include <QEventLoop>
#include <QSettings>
#include <QSurfaceFormat>
#include <QTimer>
#include <algorithm>
#include <climits>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "tofgate/devices/frame_list_source.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/surface_view.h"

using namespace tofgate;

namespace {
void runFor(double seconds) {
  QEventLoop loop;
  QTimer::singleShot(static_cast<int>(seconds * 1000), &loop, &QEventLoop::quit);
  loop.exec();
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
    QElapsedTimer clock;
    clock.start();
    qint64 last = clock.nsecsElapsed();
    std::vector<double> gaps;
    QTimer tick;
    tick.setTimerType(Qt::PreciseTimer);
    QObject::connect(&tick, &QTimer::timeout, [&] {
      const qint64 now = clock.nsecsElapsed();
      gaps.push_back(1e-6 * (now - last) - 5.0);
      last = now;
    });
    tick.start(5);
    runFor(seconds);
    tick.stop();
    Row r;
    r.st = w.displayStats();
    r.name = backend == ui::SurfaceView::Backend::Widget ? "baseline: QVTKOpenGLNativeWidget (composited)"
                                                         : "tofgate: native GL child window";
    r.fps_in = (w.engine().status().frames_processed - f0) / r.st.seconds;
    std::sort(gaps.begin(), gaps.end());
    r.p50_ms = gaps.empty() ? 0 : std::max(0.0, gaps[gaps.size() / 2]);
    r.p99_ms = gaps.empty() ? 0 : std::max(0.0, gaps[gaps.size() * 99 / 100]);
    r.worst_ms = gaps.empty() ? 0 : std::max(0.0, gaps.back());
    rows.push_back(r);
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
  return 0;
}
