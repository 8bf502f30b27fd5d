// tofgate: the operator workstation. Wires devices/ into the ui/ MainWindow.
//   tofgate [--source sim|RECORDING_DIR] [--pattern P] [--screenshot FILE] [--quit-after SECONDS]
#include <QApplication>
#include <QCommandLineParser>
#include <QDir>
#include <QSurfaceFormat>
#include <QTimer>
#include <QVTKOpenGLNativeWidget.h>
#include <cstdio>

#include "tofgate/devices/recording_player.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/ui/main_window.h"

namespace {

tofgate::ui::SourceFactory makeFactory() {
  using namespace tofgate;
  ui::SourceFactory f;
  f.simulated = [](const ui::SimSettings& s, std::string* error) {
    ui::SourceHandle h;
    SimulatedPatientConfig cfg;
    cfg.realtime = true;
    cfg.noise_mm = s.noise_mm;
    cfg.markers = s.markers;
    cfg.breathing.seed = s.seed;
    if (!parseBreathingPattern(s.pattern, &cfg.breathing.pattern)) {
      if (error) *error = "unknown breathing pattern " + s.pattern;
      return h;
    }
    auto cam = std::make_unique<SimulatedPatientCamera>(cfg);
    SimulatedPatientCamera* raw = cam.get();
    h.kind = "sim";
    h.set_unplugged = [raw](bool u) { raw->setUnplugged(u); };
    h.markers = [raw] {
      std::vector<Eigen::Vector3d> m;
      const auto st = raw->status();
      for (auto& t : raw->truth(static_cast<std::int64_t>(st.frames_delivered)).markers) m.emplace_back(t.x, t.y, t.z);
      return m;
    };
    h.source = std::move(cam);
    return h;
  };
  f.recording = [](const std::string& dir, std::string* error) {
    ui::SourceHandle h;
    try {
      RecordingPlayerOptions o;
      o.loop = true;
      auto p = std::make_unique<RecordingPlayer>(dir, o);
      RecordingPlayer* raw = p.get();
      h.kind = "recording";
      h.set_paused = [raw](bool v) { raw->setPaused(v); };
      h.seek_fraction = [raw](double x) { raw->seek(static_cast<size_t>(x * (raw->info().files.size() - 1))); };
      h.position_fraction = [raw] { return raw->info().files.size() > 1 ? double(raw->position()) / (raw->info().files.size() - 1) : 0.0; };
      h.set_speed = [raw](double s) { raw->setSpeed(s); };
      h.source = std::move(p);
    } catch (const std::exception& e) {
      if (error) *error = e.what();
    }
    return h;
  };
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  QSurfaceFormat::setDefaultFormat(QVTKOpenGLNativeWidget::defaultFormat());
  QApplication app(argc, argv);
  QApplication::setApplicationName("tofgate");
  QApplication::setOrganizationName("tofgate");
  QApplication::setApplicationVersion(TOFGATE_VERSION);
  QCommandLineParser cl;
  cl.setApplicationDescription("tofgate operator workstation");
  cl.addHelpOption();
  cl.addVersionOption();
  QCommandLineOption source({"s", "source"}, "sim (default) or a recording directory", "SOURCE", "sim");
  QCommandLineOption pattern("pattern", "simulated breathing: abdominal|thoracic|mixed|switch", "P", "mixed");
  QCommandLineOption shot("screenshot", "save a screenshot of the window to FILE (PNG), then quit", "FILE");
  QCommandLineOption quit_after("quit-after", "quit after SECONDS (with --screenshot: take it then)", "SECONDS");
  cl.addOptions({source, pattern, shot, quit_after});
  cl.process(app);

  tofgate::ui::MainWindow w(makeFactory());
  w.show();
  bool ok = true;
  if (cl.value(source) == "sim") {
    tofgate::ui::SimSettings s;
    s.pattern = cl.value(pattern).toStdString();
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
        const QImage img = w.grab().toImage();
        if (!img.save(file)) {
          std::fprintf(stderr, "tofgate: cannot write %s\n", qPrintable(file));
          QApplication::exit(1);
          return;
        }
        std::printf("tofgate: screenshot saved to %s (%dx%d)\n", qPrintable(file), img.width(), img.height());
      }
      w.close();
      QApplication::exit(0);
    });
  }
  return app.exec() == 0 && ok ? 0 : 1;
}
