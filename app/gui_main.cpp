// tofgate: the operator workstation. Wires devices/ into the ui/ MainWindow.
//   tofgate [--source sim|RECORDING_DIR] [--pattern P] [--fps F] [--view3d auto|widget|window]
//           [--gate-port N] [--igtl-port N] [--screenshot FILE] [--quit-after SECONDS] [--fault-injection] [--version]
// --help and --version answer anywhere (over ssh, in a script: no display needed); a start
// without a display says so in one line and exits 1; a second start on the same login raises
// the first workstation's window (ui/instance_guard.h).
#include <QVTKOpenGLNativeWidget.h>
#include <QApplication>
#include <QCommandLineParser>
#include <QCoreApplication>
#include <QDir>
#include <QMessageBox>
#include <QStatusBar>
#include <QSurfaceFormat>
#include <QTimer>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "source_factory.h"
#include "tofgate/devices/igtl_monitor_stream.h"
#include "tofgate/devices/tcp_gate_stream.h"
#include "tofgate/gating/gate_log.h"
#include "tofgate/ui/instance_guard.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/surface_view.h"
#include "tofgate/version.h"

namespace {

void nameApplication() {
  QCoreApplication::setApplicationName("tofgate");
  QCoreApplication::setOrganizationName("tofgate");
  QCoreApplication::setApplicationVersion(QString::fromStdString(tofgate::versionString()));
}

struct GuiOptions {
  QCommandLineOption source{
      {"s", "source"}, "sim or a recording directory (default: the last session's source)", "SOURCE", "sim"};
  QCommandLineOption pattern{"pattern", "simulated breathing: abdominal|thoracic|mixed|switch", "P", "mixed"};
  QCommandLineOption shot{"screenshot", "save a screenshot of the window to FILE (PNG), then quit", "FILE"};
  QCommandLineOption quit_after{"quit-after", "quit after SECONDS (with --screenshot: take it then)", "SECONDS"};
  QCommandLineOption fps{"fps", "simulated camera frame rate, frames per second (default 25)", "F", "25"};
  QCommandLineOption view3d{"view3d",
                            "3-D view on screen: widget (QVTKOpenGLNativeWidget, composited), window (native GL "
                            "child window), auto (window with software GL; default)",
                            "MODE", "auto"};
  QCommandLineOption gate_port{"gate-port", "stream gate decisions on 127.0.0.1:PORT (off by default)", "PORT"};
  QCommandLineOption igtl_port{
      "igtl-port",
      "while the patient is monitored, serve it to 3D Slicer on OpenIGTLink at 127.0.0.1:PORT: "
      "TRANSFORM PatientToReference (room frame, mm), STATUS, POLYDATA LiveSurface at 2 Hz",
      "PORT"};
  QCommandLineOption faults{"fault-injection",
                            "commissioning/QA: a Debug menu that injects source faults (stall, NaN frames, drop, "
                            "clock jump, burst, unplug); the beam must hold with each fault's reason"};
  void addTo(QCommandLineParser& cl) const {
    cl.setApplicationDescription("tofgate operator workstation");
    cl.addHelpOption();
    cl.addVersionOption();
    cl.addOptions({source, pattern, fps, view3d, shot, quit_after, gate_port, igtl_port, faults});
  }
};

bool hasArg(int argc, char** argv, std::initializer_list<const char*> names) {
  for (int i = 1; i < argc; ++i)
    for (const char* n : names)
      if (std::strcmp(argv[i], n) == 0) return true;
  return false;
}

/// Whether Qt can open a window: a display, or a platform chosen explicitly (offscreen, vnc...).
bool displayAvailable(int argc, char** argv) {
  auto set = [](const char* v) { return v && *v; };
  return set(std::getenv("DISPLAY")) || set(std::getenv("WAYLAND_DISPLAY")) || set(std::getenv("QT_QPA_PLATFORM")) ||
         hasArg(argc, argv, {"-platform", "--platform"});
}

}  // namespace

int main(int argc, char** argv) {
  if (hasArg(argc, argv, {"-h", "--help", "-?", "--help-all", "-v", "--version"})) {
    // No window system for these: a plain QCoreApplication prints and exits (cl.process below).
    QCoreApplication core(argc, argv);
    nameApplication();
    QCommandLineParser cl;
    GuiOptions().addTo(cl);
    cl.process(core);
    return 0;
  }
  if (!displayAvailable(argc, argv)) {
    std::fprintf(stderr,
                 "tofgate: no display (DISPLAY is not set), so the workstation cannot open; headless: xvfb-run -a "
                 "tofgate --source sim --screenshot FILE, or tofgate-cli monitor for gating without a window\n");
    return 1;
  }
  QSurfaceFormat::setDefaultFormat(QVTKOpenGLNativeWidget::defaultFormat());
  QApplication app(argc, argv);
  nameApplication();
  QCommandLineParser cl;
  GuiOptions o;
  o.addTo(cl);
  cl.process(app);
  tofgate::ui::SurfaceView::Backend backend;
  if (!tofgate::ui::SurfaceView::parseBackend(cl.value(o.view3d), &backend)) {
    std::fprintf(stderr, "tofgate: --view3d takes auto, widget or window\n");
    return 2;
  }
  tofgate::ui::SurfaceView::setDefaultBackend(backend);
  bool fps_ok = false;
  const double sim_fps = cl.value(o.fps).toDouble(&fps_ok);
  if (!fps_ok || !(sim_fps >= 1 && sim_fps <= 120)) {
    std::fprintf(stderr, "tofgate: --fps needs a frame rate 1..120\n");
    return 2;
  }

  // One workstation per login (ui/instance_guard.h): a second start raises the first and exits.
  tofgate::ui::InstanceGuard guard;
  QString why;
  const auto outcome = guard.acquire(&why);
  if (outcome != tofgate::ui::InstanceGuard::Outcome::First) {
    std::fprintf(stderr, "tofgate: %s\n", qPrintable(why));
    // Started from the desktop there is no terminal: a refusal is said in a box too.
    if (outcome == tofgate::ui::InstanceGuard::Outcome::Refused && !cl.isSet(o.shot) && !cl.isSet(o.quit_after))
      QMessageBox::critical(nullptr, "tofgate", why);
    return outcome == tofgate::ui::InstanceGuard::Outcome::RaisedOther ? 0 : 1;
  }

  tofgate::ui::MainWindow w(tofgate::app::makeSourceFactory());
  QObject::connect(&guard, &tofgate::ui::InstanceGuard::raiseRequested, &w, [&w] {
    w.setWindowState((w.windowState() & ~Qt::WindowMinimized) | Qt::WindowActive);
    w.show();
    w.raise();
    w.activateWindow();
    w.statusBar()->showMessage("A second start of tofgate raised this window (one workstation per login)", 10000);
    std::fprintf(stderr, "tofgate: a second start raised this window\n");
  });
  // Every beam transition and its reason goes to stderr (the session's audit trail).
  w.engine().addGateOutput(std::make_shared<tofgate::GateTransitionLog>(stderr));
  // A port option's value, 0 when it is not a port number 1..65535 (said on stderr).
  auto portOption = [&cl](const QCommandLineOption& opt) {
    bool num = false;
    const int port = cl.value(opt).toInt(&num);
    if (num && port > 0 && port <= 65535) return port;
    std::fprintf(stderr, "tofgate: --%s needs a port number 1..65535\n", qPrintable(opt.names().first()));
    return 0;
  };
  if (cl.isSet(o.gate_port)) {
    const int port = portOption(o.gate_port);
    if (port == 0) return 2;
    try {
      auto stream = std::make_shared<tofgate::TcpGateStream>(port);
      w.engine().addGateOutput(stream);
      std::printf("tofgate: gate stream on %s\n", stream->name().c_str());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "tofgate: %s\n", e.what());
      return 1;
    }
  }
  if (cl.isSet(o.igtl_port)) {
    const int port = portOption(o.igtl_port);
    if (port == 0) return 2;
    try {
      tofgate::IgtlMonitorConfig ic;
      ic.port = port;
      auto igtl = std::make_shared<tofgate::IgtlMonitorStream>(ic);
      w.engine().addResultOutput(igtl);
      std::printf("tofgate: OpenIGTLink on %s (PatientToReference, LiveSurface while monitoring)\n",
                  igtl->name().c_str());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "tofgate: %s\n", e.what());
      return 1;
    }
  }
  if (cl.isSet(o.faults)) w.enableFaultInjection();
  w.show();
  bool ok = true;
  if (!cl.isSet(o.source) && !cl.isSet(o.pattern) && !cl.isSet(o.fps)) {
    ok = w.connectLastSource();  // no source named: the last session's
  } else if (cl.value(o.source) == "sim") {
    tofgate::ui::SimSettings s;
    s.pattern = cl.value(o.pattern).toStdString();
    s.fps = sim_fps;
    ok = w.connectSimulated(s);
  } else {
    ok = w.connectRecording(cl.value(o.source));
  }
  if (!ok) std::fprintf(stderr, "tofgate: could not open the source '%s'\n", qPrintable(cl.value(o.source)));
  if (cl.isSet(o.quit_after) || cl.isSet(o.shot)) {
    const double secs = cl.isSet(o.quit_after) ? cl.value(o.quit_after).toDouble() : 5.0;
    const QString file = cl.value(o.shot);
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
