// tofgate: the operator workstation. Wires devices/ into the ui/ MainWindow.
//   tofgate [--source sim|RECORDING_DIR] [--pattern P] [--fps F] [--view3d auto|widget|window]
//           [--gate-port N] [--screenshot FILE] [--quit-after SECONDS] [--fault-injection] [--version]
#include <QVTKOpenGLNativeWidget.h>
#include <QApplication>
#include <QCommandLineParser>
#include <QDir>
#include <QSurfaceFormat>
#include <QTimer>
#include <cstdio>

#include "source_factory.h"
#include "tofgate/devices/tcp_gate_stream.h"
#include "tofgate/gating/gate_log.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/surface_view.h"
#include "tofgate/version.h"

int main(int argc, char** argv) {
  QSurfaceFormat::setDefaultFormat(QVTKOpenGLNativeWidget::defaultFormat());
  QApplication app(argc, argv);
  QApplication::setApplicationName("tofgate");
  QApplication::setOrganizationName("tofgate");
  QApplication::setApplicationVersion(QString::fromStdString(tofgate::versionString()));
  QCommandLineParser cl;
  cl.setApplicationDescription("tofgate operator workstation");
  cl.addHelpOption();
  cl.addVersionOption();
  QCommandLineOption source({"s", "source"}, "sim or a recording directory (default: the last session's source)",
                            "SOURCE", "sim");
  QCommandLineOption pattern("pattern", "simulated breathing: abdominal|thoracic|mixed|switch", "P", "mixed");
  QCommandLineOption shot("screenshot", "save a screenshot of the window to FILE (PNG), then quit", "FILE");
  QCommandLineOption quit_after("quit-after", "quit after SECONDS (with --screenshot: take it then)", "SECONDS");
  QCommandLineOption fps("fps", "simulated camera frame rate, frames per second (default 25)", "F", "25");
  QCommandLineOption view3d("view3d",
                            "3-D view on screen: widget (QVTKOpenGLNativeWidget, composited), window (native GL "
                            "child window), auto (window with software GL; default)",
                            "MODE", "auto");
  QCommandLineOption gate_port("gate-port", "stream gate decisions on 127.0.0.1:PORT (off by default)", "PORT");
  QCommandLineOption faults("fault-injection",
                            "commissioning/QA: a Debug menu that injects source faults (stall, NaN frames, drop, "
                            "clock jump, burst, unplug); the beam must hold with each fault's reason");
  cl.addOptions({source, pattern, fps, view3d, shot, quit_after, gate_port, faults});
  cl.process(app);
  tofgate::ui::SurfaceView::Backend backend;
  if (!tofgate::ui::SurfaceView::parseBackend(cl.value(view3d), &backend)) {
    std::fprintf(stderr, "tofgate: --view3d takes auto, widget or window\n");
    return 2;
  }
  tofgate::ui::SurfaceView::setDefaultBackend(backend);
  bool fps_ok = false;
  const double sim_fps = cl.value(fps).toDouble(&fps_ok);
  if (!fps_ok || !(sim_fps >= 1 && sim_fps <= 120)) {
    std::fprintf(stderr, "tofgate: --fps needs a frame rate 1..120\n");
    return 2;
  }

  tofgate::ui::MainWindow w(tofgate::app::makeSourceFactory());
  // Every beam transition and its reason goes to stderr (the session's audit trail).
  w.engine().addGateOutput(std::make_shared<tofgate::GateTransitionLog>(stderr));
  if (cl.isSet(gate_port)) {
    bool num = false;
    const int port = cl.value(gate_port).toInt(&num);
    if (!num || port <= 0 || port > 65535) {
      std::fprintf(stderr, "tofgate: --gate-port needs a port number 1..65535\n");
      return 2;
    }
    try {
      auto stream = std::make_shared<tofgate::TcpGateStream>(port);
      w.engine().addGateOutput(stream);
      std::printf("tofgate: gate stream on %s\n", stream->name().c_str());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "tofgate: %s\n", e.what());
      return 1;
    }
  }
  if (cl.isSet(faults)) w.enableFaultInjection();
  w.show();
  bool ok = true;
  if (!cl.isSet(source) && !cl.isSet(pattern) && !cl.isSet(fps)) {
    ok = w.connectLastSource();  // no source named: the last session's
  } else if (cl.value(source) == "sim") {
    tofgate::ui::SimSettings s;
    s.pattern = cl.value(pattern).toStdString();
    s.fps = sim_fps;
    ok = w.connectSimulated(s);
  } else {
    ok = w.connectRecording(cl.value(source));
  }
  if (!ok) std::fprintf(stderr, "tofgate: could not open the source '%s'\n", qPrintable(cl.value(source)));
  if (cl.isSet(quit_after) || cl.isSet(shot)) {
    const double secs = cl.isSet(quit_after) ? cl.value(quit_after).toDouble() : 5.0;
    const QString file = cl.value(shot);
    QTimer::singleShot(static_cast<int>(secs * 1000), &w, [&w, file] {
      if (!file.isEmpty()) {
        const QImage img = w.screenshot();
        if (!img.save(file)) {
          std::fprintf(stderr, "tofgate: cannot write %s\n", qPrintable(file));
          QApplication::exit(1);
          return;
        }
        std::printf("tofgate: screenshot saved to %s (%dx%d)\n", qPrintable(file), img.width(), img.height());
      }
      const auto d = w.displayStats();
      std::printf(
          "tofgate: display over %.1f s: GUI thread %.0f %% of one core, GL rasteriser threads %.0f %%, "
          "3-D view %.1f Hz (%s; mesh build %.2f ms, GL draw %.1f ms per refresh)\n",
          d.seconds, 100 * d.gui_cpu_share, 100 * d.gl_cpu_share, d.view3d_hz, d.backend3d, d.build_ms, d.draw_ms);
      w.close();
      QApplication::exit(0);
    });
  }
  return app.exec() == 0 && ok ? 0 : 1;
}
