// Workstation GUI tests (QTest, under xvfb-run): start-up on the simulated patient, the 3-D view
// and its presets, exports, shortcuts, the About box, the headless screenshot; main().
#include "gui_test.h"

#include <sys/stat.h>

void GuiTest::init() {
  QSettings().clear();  // every test starts from default settings
  w_ = std::make_unique<ui::MainWindow>(app::makeSourceFactory());
  w_->resize(1500, 950);
  w_->show();
  QVERIFY(QTest::qWaitForWindowExposed(w_.get()));
  // A wrong-phase registration pick asks the operator (a modal box): answered here.
  questions_.clear();
  answer_ = true;
  w_->setConfirmHandler([this](const QString& q) {
    questions_ << q;
    return answer_;
  });
}

void GuiTest::cleanup() { w_.reset(); }

void GuiTest::startsOnSimulatedPatientAndEveryCurveFills() {
  startSim();
  auto* plots = w_->findChild<ui::SignalPlots*>("signalPlots");
  QVERIFY(plots);
  QTRY_VERIFY_WITH_TIMEOUT(plots->curveCount() == 2 && plots->sampleCount(0) > 40 && plots->sampleCount(1) > 40, 30000);
  QVERIFY(w_->findChild<QtCharts::QChartView*>("curve_thorax"));
  QVERIFY(w_->findChild<QtCharts::QChartView*>("curve_abdomen"));
  auto* info = w_->findChild<ui::StatusText*>("curveInfo_thorax");
  QVERIFY(info);
  QTRY_VERIFY_WITH_TIMEOUT(info->text().contains(" mm"), 5000);
  auto* reg = w_->findChild<QAction*>("registerAction");
  QVERIFY(reg && !reg->isEnabled() && !reg->toolTip().isEmpty());  // visibly disabled, not fake
  // Live, the time axis is fixed at seconds before now and the newest sample sits at 0;
  // paused, it shows session time and scrolls back.
  auto* view = w_->findChild<QtCharts::QChartView*>("curve_thorax");
  auto* ax = qobject_cast<QtCharts::QValueAxis*>(view->chart()->axes(Qt::Horizontal).value(0));
  auto* series = qobject_cast<QtCharts::QLineSeries*>(view->chart()->series().last());
  QVERIFY(ax && series);
  QTRY_VERIFY_WITH_TIMEOUT(series->count() > 40, 5000);
  QCOMPARE(ax->max(), 0.0);
  QCOMPARE(ax->min(), -plots->windowSeconds());
  QCOMPARE(ax->titleText(), QString("t - now (s)"));
  QVERIFY(series->at(series->count() - 1).x() <= 0.0 && series->at(series->count() - 1).x() > -0.5);
  QVERIFY(series->at(0).x() < -1.0);
  plots->setWindowSeconds(5.0);
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->t_s > 7.0, 15000);
  QCOMPARE(ax->min(), -5.0);
  plots->setPaused(true);
  const double end_s = w_->engine().latest()->t_s;
  QVERIFY2(ax->titleText().startsWith("CURVES PAUSED - t (s)"), qPrintable(ax->titleText()));  // session time
  qInfo("paused: axis %.2f..%.2f, latest %.2f", ax->min(), ax->max(), end_s);
  QVERIFY(std::fabs(ax->max() - end_s) < 1.0 && end_s > 1.0);
  auto* scroll = plots->findChild<QScrollBar*>("signalScroll");
  QVERIFY(scroll && scroll->isEnabled());
  scroll->setValue(scroll->minimum());
  QVERIFY(ax->max() < end_s - 0.5);
  plots->setPaused(false);
  QCOMPARE(ax->max(), 0.0);
  QCOMPARE(ax->titleText(), QString("t - now (s)"));
}

void GuiTest::exportsWriteValidPngSvgPdf() {
  startSim();
  QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->sampleCount(0) > 30, 30000);
  // The default gating (abdomen, amplitude-percent 0-30 %) has its window: open below.
  const auto names = w_->plots()->curveNames();
  const int ab = static_cast<int>(std::find(names.begin(), names.end(), "abdomen") - names.begin());
  double band_lo = NAN, band_hi = NAN;
  QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->gateBand(ab, &band_lo, &band_hi), 30000);
  const QString d = tmpDir("export");
  QString err;
  QVERIFY2(w_->exportPlots(d + "/p.png", QSize(1200, 600), &err), qPrintable(err));
  QVERIFY2(w_->exportPlots(d + "/p.svg", QSize(1200, 600), &err), qPrintable(err));
  QVERIFY2(w_->exportPlots(d + "/p.pdf", QSize(1200, 600), &err), qPrintable(err));
  QImage png(d + "/p.png");
  QCOMPARE(png.size(), QSize(1200, 600));
  QVERIFY(distinctColours(png) > 8);
  // The thorax curve's orange is in the image.
  bool orange = false;
  for (int y = 0; y < png.height() && !orange; ++y)
    for (int x = 0; x < png.width() && !orange; ++x) {
      const QColor c = png.pixelColor(x, y);
      orange = c.red() > 200 && c.green() > 90 && c.green() < 160 && c.blue() < 60;
    }
  QVERIFY(orange);
  QFile svg(d + "/p.svg");
  QVERIFY(svg.open(QIODevice::ReadOnly));
  const QByteArray s = svg.readAll();
  QVERIFY(s.startsWith("<?xml") && s.contains("<svg") && s.contains("</svg>"));
  QVERIFY(s.contains("#ff7f0e"));  // the thorax colour
  // Issue 17 §6: what the export says about itself - the session, the date, each ROI with
  // its gating state, the session-time axis title (not "t - now").
  QVERIFY2(s.contains("Simulated patient"), "no session in the SVG");
  QVERIFY(s.contains(QDate::currentDate().toString("yyyy-MM-dd").toUtf8()));
  QVERIFY(s.contains("thorax") && s.contains("abdomen"));
  QVERIFY(s.contains("not gated") || s.contains("gating window"));
  QVERIFY2(s.contains("now below") && !s.contains("inf .."),
           "the open end of the abdomen's gating window not in words");
  // Issue 30 §7: the window as configured, then where it is now; the height axis titled with
  // the ROI's name, and axis text readable at the export's size.
  QVERIFY2(s.contains("gating amplitude-percent 0-30 %, now below"), "the configured window is not in the legend");
  QVERIFY(s.contains("abdomen (mm)") && s.contains("thorax (mm)"));
  QVERIFY(s.contains("t (s)") && !s.contains("t - now"));
  // The PNG uses the whole canvas: its bottom fifth has the last chart's drawing in it.
  {
    QSet<QRgb> bottom;
    for (int y = png.height() * 4 / 5; y < png.height(); y += 2)
      for (int x = 0; x < png.width(); x += 3) bottom.insert(png.pixel(x, y) & 0xf0f0f0);
    QVERIFY2(bottom.size() > 3, qPrintable(QString("%1 colours in the bottom fifth").arg(bottom.size())));
  }
  png.save(tmpDir("export_look") + "/p.png");  // to look at
  QFile pdf(d + "/p.pdf");
  QVERIFY(pdf.open(QIODevice::ReadOnly));
  const QByteArray p = pdf.readAll();
  QVERIFY(p.startsWith("%PDF-"));
  QVERIFY(p.trimmed().endsWith("%%EOF"));
  QVERIFY(p.size() > 2000);
  QVERIFY(w_->plots()->exportCsv(d + "/s.csv", &err));
  QFile csv(d + "/s.csv");
  QVERIFY(csv.open(QIODevice::ReadOnly));
  QCOMPARE(csv.readLine().trimmed(), QByteArray("t,thorax_mm,abdomen_mm,gate"));
  // Issue 30 §7: the 3-D view's PNG says what it shows - the session, the date and the colour
  // legend in a strip above the view.
  QVERIFY2(w_->export3d(d + "/v.png", QSize(640, 480), &err), qPrintable(err));
  const QImage v(d + "/v.png");
  QCOMPARE(v.width(), 640);
  QVERIFY2(v.height() > 44 + 200, qPrintable(QString("%1 px high").arg(v.height())));  // the view under the strip
  int dark = 0;
  for (int y = 0; y < 44; ++y)
    for (int x = 0; x < v.width(); ++x) dark += qGray(v.pixel(x, y)) < 100;
  QVERIFY2(dark > 300, qPrintable(QString("%1 dark pixels of text above the view").arg(dark)));
  // Every export is patient data, owner-only as the recordings are, whatever the umask (they
  // were 0644).
  const mode_t before = ::umask(022);
  for (const char* f : {"p.png", "p.svg", "p.pdf", "s.csv", "v.png"}) QFile::remove(d + "/" + f);
  QVERIFY(w_->exportPlots(d + "/p.png", QSize(600, 300), &err));
  QVERIFY(w_->exportPlots(d + "/p.svg", QSize(600, 300), &err));
  QVERIFY(w_->exportPlots(d + "/p.pdf", QSize(600, 300), &err));
  QVERIFY(w_->plots()->exportCsv(d + "/s.csv", &err));
  QVERIFY(w_->export3d(d + "/v.png", QSize(320, 240), &err));
  ::umask(before);
  for (const char* f : {"p.png", "p.svg", "p.pdf", "s.csv", "v.png"}) {
    struct stat st {};
    QCOMPARE(::stat(qPrintable(d + "/" + f), &st), 0);
    QVERIFY2((st.st_mode & 0777) == 0600, qPrintable(QString("%1: %2").arg(f).arg(st.st_mode & 0777, 0, 8)));
  }
  QVERIFY(!QFile::exists(d + "/p.png.part"));
}

void GuiTest::surfaceViewIsNotBlankAndShowsRoiColours() {
  startSim();
  auto* sv = w_->findChild<ui::SurfaceView*>("surfaceView");
  QVERIFY(sv);
  // Under Xvfb (Mesa llvmpipe) the window picks the native-window backend; the composited
  // widget must draw the same scene: both are checked on the same frame.
  QCOMPARE(sv->backend(),
           ui::SurfaceView::softwareGl() ? ui::SurfaceView::Backend::Window : ui::SurfaceView::Backend::Widget);
  QTRY_VERIFY_WITH_TIMEOUT(
      w_->engine().latest() && w_->engine().latest()->samples.size() == 2 && w_->engine().latest()->samples[0].m.valid,
      20000);
  const QString d = tmpDir("surface");
  w_->engine().stop();  // freeze the last result
  auto r = w_->engine().latest();
  ui::SurfaceView other(nullptr, sv->backend() == ui::SurfaceView::Backend::Window ? ui::SurfaceView::Backend::Widget
                                                                                   : ui::SurfaceView::Backend::Window);
  other.resize(sv->size());
  other.show();
  QVERIFY(QTest::qWaitForWindowExposed(&other));
  for (ui::SurfaceView* v : {sv, &other}) {
    const QString name = ui::SurfaceView::backendName(v->backend());
    // With the ROI planes and without them (same frame): the planes tint thorax orange and
    // abdomen blue.
    v->setShowRoiPlanes(true);
    v->showResult(*r);
    QImage with = v->snapshot();
    v->setShowRoiPlanes(false);
    v->showResult(*r);
    QImage without = v->snapshot();
    QVERIFY(!with.isNull());
    with.save(d + "/with_planes_" + name + ".png");
    without.save(d + "/without_planes_" + name + ".png");
    QVERIFY2(distinctColours(with) > 50, qPrintable("3-D view looks blank: " + name));
    QCOMPARE(with.size(), without.size());
    double dr_top = 0, db_top = 0, dr_bot = 0, db_bot = 0;
    int n_top = 0, n_bot = 0;
    for (int y = 0; y < with.height(); ++y)
      for (int x = 0; x < with.width(); ++x) {
        const QColor a = with.pixelColor(x, y), b = without.pixelColor(x, y);
        if (a == b) continue;
        const double dr = a.red() - b.red(), db = a.blue() - b.blue();
        if (y < with.height() / 2) {
          dr_top += dr;
          db_top += db;
          ++n_top;
        } else {
          dr_bot += dr;
          db_bot += db;
          ++n_bot;
        }
      }
    QVERIFY2(n_top > 500 && n_bot > 500, qPrintable(name));
    QVERIFY2(dr_top / n_top - db_top / n_top > 20, qPrintable("thorax plane not orange: " + name));  // head at the top
    QVERIFY2(db_bot / n_bot - dr_bot / n_bot > 20, qPrintable("abdomen plane not blue: " + name));
    // A click in pick mode picks the surface (not a camera rotation), whichever widget
    // receives the mouse.
    QSignalSpy picked(v, &ui::SurfaceView::surfacePicked);
    v->setPickMode(true);
    clickSurface(v, v->vtkWidget()->rect().center());
    QTRY_COMPARE_WITH_TIMEOUT(picked.count(), 1, 5000);
    const auto p = picked.at(0).at(0).value<Eigen::Vector3d>();
    QVERIFY2(p.z() > 0.8 && p.z() < 1.3, qPrintable(name));
    v->setPickMode(false);
  }
}

void GuiTest::displayShowsEveryFrameWhenTheLoopKeepsUp() {
  // Issue 4 §2: the views follow the camera - one display pass per new frame - as long as the
  // event loop keeps up (8 fps here; the 30 fps figures are in docs/benchmarks.md). Before,
  // the 3-D view refreshed at most every 100 ms. At 12 fps the CI machine (software GL under
  // Xvfb, a display pass of ~40 ms: the governor keeps passes 2 costs apart) showed 40 of 48.
  const QString d = tmpDir("cadence");
  writeSimRecording(d + "/rec", 400, 8.0);
  QVERIFY(w_->connectRecording(d + "/rec"));
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK - TRACKING"), 30000);
  QVERIFY(waitRendersShown(5));  // the first draws (shader set-up) are done
  auto* sv = w_->surface();
  const auto frames0 = w_->engine().status().frames_processed;
  const auto shown0 = sv->rendersShown();
  w_->resetDisplayStats();
  QVERIFY(waitFramesProcessed(32));  // 4 s of the recording's 8 fps
  const double frames = double(w_->engine().status().frames_processed - frames0);
  const double shown = double(sv->rendersShown() - shown0);
  const auto st = w_->displayStats();
  qInfo("%.0f frames, %.0f shown in 3-D; display %.1f Hz, GUI thread %.0f %%, GL threads %.0f %% (%s)", frames, shown,
        st.display_hz, 100 * st.gui_cpu_share, 100 * st.gl_cpu_share, st.backend3d);
  QVERIFY(frames > 20);
  QVERIFY2(shown >= 0.85 * frames, qPrintable(QString("3-D view showed %1 of %2 frames").arg(shown).arg(frames)));
  QVERIFY(st.view3d_hz > 0 && st.display_hz >= st.view3d_hz);
}

void GuiTest::cameraPresetsFrameThePatient() {
  // Issue 17 §6: each preset frames the patient (the side and feet views showed it small):
  // its bounding box lies inside the view and fills at least 45 % of it one way.
  startSim();
  auto* sv = w_->surface();
  QTRY_VERIFY_WITH_TIMEOUT(!sv->patientInView().isEmpty(), 10000);
  for (auto p : {ui::SurfaceView::Preset::Sensor, ui::SurfaceView::Preset::Side, ui::SurfaceView::Preset::Feet}) {
    sv->setCameraPreset(p);
    const QRectF r = sv->patientInView();
    qInfo("preset %d: patient at x %.2f..%.2f, y %.2f..%.2f of the view", int(p), r.left(), r.right(), r.top(),
          r.bottom());
    QVERIFY(r.left() > -0.03 && r.right() < 1.03 && r.top() > -0.03 && r.bottom() < 1.03);
    QVERIFY(std::max(r.width(), r.height()) > 0.45);
  }
  sv->snapshot().save(tmpDir("presets") + "/feet.png");  // to look at
}

void GuiTest::shortcutsWorkWhileThe3dViewHasFocus() {
  // After a click into the 3-D view (to rotate it) the keyboard still drives the window:
  // camera presets, pausing the curves.
  startSim();
  w_->activateWindow();
  QVERIFY(QTest::qWaitForWindowActive(w_.get()));
  auto* sv = w_->surface();
  clickSurface(sv, sv->vtkWidget()->rect().center());
  // A real click on a native child window moves the keyboard focus into it (QTest's
  // synthetic click does not): do it explicitly.
  if (auto* st = qobject_cast<QVTKOpenGLStereoWidget*>(sv->vtkWidget())) {
    st->embeddedOpenGLWindow()->requestActivate();
    QTRY_VERIFY_WITH_TIMEOUT(QGuiApplication::focusWindow() == st->embeddedOpenGLWindow(), 3000);
  } else {
    sv->vtkWidget()->setFocus();
  }
  QWindow* focus = QGuiApplication::focusWindow();
  QVERIFY(focus);
  QTest::keyClick(focus, Qt::Key_2);
  QTRY_COMPARE_WITH_TIMEOUT(sv->cameraPreset(), ui::SurfaceView::Preset::Side, 2000);
  QTest::keyClick(QGuiApplication::focusWindow(), Qt::Key_3);
  QTRY_COMPARE_WITH_TIMEOUT(sv->cameraPreset(), ui::SurfaceView::Preset::Feet, 2000);
  QVERIFY(!w_->plots()->paused());
  QTest::keyClick(QGuiApplication::focusWindow(), Qt::Key_Space);
  QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->paused(), 2000);
}

void GuiTest::aboutBoxNamesTheVersionAndTheGitCommit() {
  // Issue 16 §8: Help > About, as the operator opens it, shows the release and the commit.
  QAction* about = nullptr;
  for (QAction* a : w_->findChildren<QAction*>())
    if (a->text() == "&About tofgate") about = a;
  QVERIFY(about);
  QString shown;
  QTimer poll;  // until the box is up (then read and close it)
  connect(&poll, &QTimer::timeout, [&] {
    if (auto* box = qobject_cast<QMessageBox*>(QApplication::activeModalWidget())) {
      shown = box->text();
      poll.stop();
      box->accept();
    }
  });
  poll.start(50);
  about->trigger();  // modal: returns when the box is closed
  QVERIFY2(shown.contains(QString::fromStdString(versionString())), qPrintable(shown));
  QVERIFY(shown.contains(QString("git ") + gitCommit()));
  QVERIFY(shown.contains(TOFGATE_VERSION));
}

void GuiTest::headlessScreenshotIsNotBlank() {
  const QString d = tmpDir("shot");
  QProcess p;
  p.start(TOFGATE_GUI_BIN, {"--source", "sim", "--screenshot", d + "/main.png", "--quit-after", "6"});
  QVERIFY(p.waitForFinished(60000));
  QCOMPARE(p.exitCode(), 0);
  QImage img(d + "/main.png");
  QVERIFY(!img.isNull());
  QVERIFY(img.width() >= 800);
  QVERIFY2(distinctColours(img) > 100, "screenshot looks blank");
  // The 3-D view (top left) is in it, whichever backend draws it: the colour-mapped surface.
  const QImage view = img.copy(0, img.height() / 10, img.width() / 2, img.height() * 4 / 10);
  QVERIFY2(distinctColours(view) > 50, "3-D view missing from the screenshot");
}

// Reports events that keep the GUI thread busy for long (TOFGATE_DEBUG_EVENTS=1).
class TimingApp : public QApplication {
 public:
  using QApplication::QApplication;
  bool notify(QObject* o, QEvent* e) override {
    static const bool on = qEnvironmentVariableIsSet("TOFGATE_DEBUG_EVENTS");
    if (!on) return QApplication::notify(o, e);
    QElapsedTimer t;
    t.start();
    const int type = e->type();
    const bool r = QApplication::notify(o, e);
    if (t.elapsed() > 12)
      qInfo("slow event %d to %s '%s': %lld ms", type, o->metaObject()->className(), qPrintable(o->objectName()),
            t.elapsed());
    return r;
  }
};

int main(int argc, char** argv) {
  QSurfaceFormat::setDefaultFormat(QVTKOpenGLNativeWidget::defaultFormat());
  TimingApp app(argc, argv);
  QApplication::setOrganizationName("tofgate-tests");
  qRegisterMetaType<Eigen::Vector3d>();
  GuiTest t;
  return QTest::qExec(&t, argc, argv);
}

// Issue 30 §9: paused curves say so - the charts tinted, the time axis titled "CURVES PAUSED" on
// every chart, the readouts beside them marked live (they froze while the numbers went on).
void GuiTest::pausedCurvesSayTheyArePaused() {
  startSim();
  QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->curveCount() == 2 && w_->plots()->sampleCount(0) > 30, 30000);
  auto* view = w_->findChild<QtCharts::QChartView*>("curve_thorax");
  auto* info = w_->findChild<ui::StatusText*>("curveInfo_thorax");
  auto axisTitle = [&] {
    for (QtCharts::QAbstractAxis* a : view->chart()->axes(Qt::Horizontal))
      if (a->isTitleVisible()) return a->titleText();
    return QString();
  };
  QCOMPARE(view->chart()->backgroundBrush().color(), QColor(Qt::white));
  QAction* pause = nullptr;
  for (QAction* a : w_->findChildren<QAction*>())
    if (a->text() == "&Pause curves") pause = a;
  QVERIFY(pause);
  pause->trigger();
  QTRY_VERIFY_WITH_TIMEOUT(view->chart()->backgroundBrush().color() == QColor("#fff3cd"), 3000);
  QVERIFY2(axisTitle().startsWith("CURVES PAUSED"), qPrintable(axisTitle()));  // the upper chart too
  QTRY_VERIFY_WITH_TIMEOUT(QString(info->text()).startsWith("thorax (live)"), 3000);
  w_->screenshot().save(tmpDir("paused_curves") + "/paused.png");  // to look at
  pause->trigger();
  QTRY_VERIFY_WITH_TIMEOUT(view->chart()->backgroundBrush().color() == QColor(Qt::white), 3000);
  QVERIFY(!axisTitle().contains("PAUSED"));
  QTRY_VERIFY_WITH_TIMEOUT(!QString(info->text()).contains("(live)"), 3000);
}

// Issue 30 §5: the rate counts from the stream's last break (a seek, a loop): after a drag the
// rate read 12.1 /min instead of 15.5 - the break and the phase jump were counted as breathing.
// Until the newest stretch holds two breaths the rate says "--", then the true one.
void GuiTest::theRateCountsFromTheLastSeek() {
  ui::SignalPlots plots;
  plots.resize(900, 400);
  plots.show();
  QVERIFY(QTest::qWaitForWindowExposed(&plots));
  const double f_hz = 15.0 / 60.0;
  auto feed = [&](double t0, double t1, double phase) {
    for (double t = t0; t < t1; t += 0.04) {
      EngineResult r;
      r.t_s = t;
      r.state = PipelineState::Tracking;
      RoiSample s{"abdomen", 0x1f77b4, {}};
      s.m.valid = true;
      s.m.height_mm = 170 + 5 * std::sin(2 * M_PI * f_hz * t + phase);
      r.samples.push_back(s);
      plots.addResult(r);
    }
    plots.refresh();
  };
  auto rate = [&] {
    const QString text = plots.findChild<ui::StatusText*>("curveInfo_abdomen")->text();
    const QRegularExpressionMatch m = QRegularExpression("rate (\\S+) /min").match(text);
    return m.hasMatch() ? m.captured(1) : QString("?");
  };
  feed(0, 20, 0);
  QCOMPARE(rate(), QString("15.0"));
  // Three seeks, 1.5 s of stream time each, landing at other phases (as a drag does).
  feed(21.5, 23, 2.0);
  feed(24.5, 27, 4.1);
  feed(28.5, 33, 1.3);  // 4.5 s since the last break: one breath
  QCOMPARE(rate(), QString("--"));
  feed(33, 40, 1.3);  // 11.5 s since it
  QCOMPARE(rate(), QString("15.0"));
}
