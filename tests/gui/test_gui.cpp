// Workstation GUI tests (issue 2 §5, issue 4 §3), QTest under xvfb-run. Widgets are found by
// objectName; waits are conditions with a timeout (QTRY_*), never fixed sleeps.
#include <QAction>
#include <QMenu>
#include <QApplication>
#include <algorithm>
#include <atomic>
#include <mutex>
#include <thread>
#include <QDir>
#include <QDockWidget>
#include <QFileInfo>
#include <QComboBox>
#include <QElapsedTimer>
#include <QFile>
#include <QLabel>
#include <QLineEdit>
#include <QScrollArea>
#include <QWheelEvent>
#include <QListWidget>
#include <QProcess>
#include <QProgressBar>
#include <QPushButton>
#include <QRegularExpression>
#include <QSpinBox>
#include <QSet>
#include <QSettings>
#include <QSlider>
#include <QStyle>
#include <QStyleOptionSlider>
#include <QSurfaceFormat>
#include <QTimer>
#include <QVTKOpenGLNativeWidget.h>
#include <QVTKOpenGLStereoWidget.h>
#include <QVTKOpenGLWindow.h>
#include <QtCharts/QChartView>
#include <QtCharts/QLineSeries>
#include <QtCharts/QValueAxis>
#include <QScrollBar>
#include <QWindow>
#include <QCheckBox>
#include <QMessageBox>
#include <QStatusBar>
#include <QtTest/QtTest>
#include <QSignalSpy>

#include "../file_size_limit.h"
#include "source_factory.h"
#include "tofgate/version.h"
#include "tofgate/devices/frame_list_source.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/simulated_stereo_rig.h"
#include "tofgate/fs_util.h"
#include "tofgate/stereo/rigid_json.h"
#include "tofgate/recording.h"
#include "tofgate/signals_csv.h"
#include "tofgate/ui/amplitude_view.h"
#include "tofgate/ui/beam_indicator.h"
#include "tofgate/ui/registration_panel.h"
#include <QComboBox>
#include <QDoubleSpinBox>
#include "tofgate/ui/signal_plots.h"
#include "tofgate/ui/status_text.h"
#include "tofgate/ui/surface_view.h"
#include "tofgate/ui/tracker_panel.h"
#include "tofgate/tracker/tracker_calibration.h"

using namespace tofgate;
Q_DECLARE_METATYPE(Eigen::Vector3d)

namespace {
QString tmpDir(const QString& leaf) {
  const QString base = qEnvironmentVariable("TOFGATE_TEST_TMP", QDir::tempPath() + "/tofgate_gui");
  QDir d(base + "/" + leaf);
  d.removeRecursively();
  QDir().mkpath(d.path());
  return d.path();
}

/// A recording of the simulated patient (no markers), written as fast as it renders.
void writeSimRecording(const QString& dir, int frames, double fps = 25.0) {
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  cfg.fps = fps;
  SimulatedPatientCamera cam(cfg);
  RecordingWriter wr(dir.toStdString(), {});
  for (int k = 0; k < frames; ++k) wr.append(cam.render(k));
}

/// A left click on the 3-D view: on the native widget, or on the QWindow the window backend
/// embeds (its container widget never sees the mouse).
void clickSurface(ui::SurfaceView* sv, QPoint pos) {
  if (auto* st = qobject_cast<QVTKOpenGLStereoWidget*>(sv->vtkWidget()))
    QTest::mouseClick(st->embeddedOpenGLWindow(), Qt::LeftButton, Qt::NoModifier, pos);
  else
    QTest::mouseClick(sv->vtkWidget(), Qt::LeftButton, Qt::NoModifier, pos);
}

int distinctColours(const QImage& img) {
  QSet<QRgb> s;
  for (int y = 0; y < img.height(); y += 3)
    for (int x = 0; x < img.width(); x += 3) s.insert(img.pixel(x, y) & 0xf0f0f0);
  return s.size();
}
}  // namespace

class GuiTest : public QObject {
  Q_OBJECT
 private:
  std::unique_ptr<ui::MainWindow> w_;
  QStringList questions_;
  bool answer_ = true;

  void startSim() {
    ui::SimSettings s;
    s.pattern = "mixed";
    QVERIFY(w_->connectSimulated(s));
    // The new session's own result (the state bar may still show the source it replaced, and
    // the engine has no result until the first frame of this one).
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest() && w_->engine().latest()->state == PipelineState::Tracking &&
                                 w_->sourceStateText() == "TRACKING",
                             60000);
  }

 private slots:
  void init() {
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
  void cleanup() { w_.reset(); }

  void startsOnSimulatedPatientAndEveryCurveFills() {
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
    QCOMPARE(ax->titleText(), QString("t (s)"));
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

  void drawingAnRoiChangesTheEngineRoiSet() {
    startSim();
    auto* amp = w_->findChild<ui::AmplitudeView*>("amplitudeView");
    QVERIFY(amp);
    QTRY_VERIFY_WITH_TIMEOUT(amp->rois().size() == 2, 10000);
    amp->setMode(ui::AmplitudeView::Mode::DrawRect);
    const QPoint a = amp->toWidget(QPointF(30, 30)).toPoint(), b = amp->toWidget(QPointF(80, 70)).toPoint();
    QTest::mousePress(amp, Qt::LeftButton, Qt::NoModifier, a);
    QTest::mouseMove(amp, (a + b) / 2);
    QTest::mouseMove(amp, b);
    QTest::mouseRelease(amp, Qt::LeftButton, Qt::NoModifier, b);
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest() && w_->engine().latest()->rois.size() == 3, 10000);
    auto r = w_->engine().latest();
    QCOMPARE(QString::fromStdString(r->rois[2].name), QString("roi1"));
    QVERIFY(std::fabs(r->rois[2].polygon[0].x() - 30) < 1.5);
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->samples.size() == 3 && w_->engine().latest()->samples[2].m.valid, 10000);
    // Issue 17 §6: three curves (and five) keep their axes readable - tick labels under each,
    // the time axis titled under the lowest; more than fit scroll instead of being squeezed.
    auto* plots = w_->findChild<ui::SignalPlots*>("signalPlots");
    QString why;
    QTRY_VERIFY_WITH_TIMEOUT(plots->curveCount() == 3, 5000);
    QTRY_VERIFY2_WITH_TIMEOUT(plots->axesReadable(&why), qPrintable(why), 5000);
    {
      // Equal shares: no curve is squeezed while another has room to spare.
      int hmin = 1 << 20, hmax = 0;
      for (auto* v : plots->findChildren<QtCharts::QChartView*>()) {
        hmin = std::min(hmin, v->height());
        hmax = std::max(hmax, v->height());
      }
      QVERIFY2(hmax - hmin <= 2, qPrintable(QString("curve heights %1..%2 px").arg(hmin).arg(hmax)));
    }
    const QString shots = tmpDir("curves");
    w_->screenshot().save(shots + "/three_curves.png");
    auto drawRect = [&](QPointF p0, QPointF p1) {
      const QPoint u = amp->toWidget(p0).toPoint(), v = amp->toWidget(p1).toPoint();
      QTest::mousePress(amp, Qt::LeftButton, Qt::NoModifier, u);
      QTest::mouseMove(amp, (u + v) / 2);
      QTest::mouseMove(amp, v);
      QTest::mouseRelease(amp, Qt::LeftButton, Qt::NoModifier, v);
    };
    drawRect(QPointF(135, 20), QPointF(170, 60));  // beside the torso: clear of thorax and abdomen
    drawRect(QPointF(135, 80), QPointF(170, 120));
    QTRY_VERIFY_WITH_TIMEOUT(plots->curveCount() == 5, 10000);
    QTRY_VERIFY2_WITH_TIMEOUT(plots->axesReadable(&why), qPrintable(why), 5000);
    auto* rows = w_->findChild<QScrollArea*>("curveRows");
    QVERIFY(rows);
    QTRY_VERIFY(rows->verticalScrollBar()->isVisible());  // five do not fit 470 px: they scroll
    w_->screenshot().save(shots + "/five_curves.png");
    {
      // The state bar with five ROIs settling: elided at its end, never cut at both edges.
      auto* state = w_->findChild<QLabel*>("sourceState");
      QVERIFY(state);
      QVERIFY2(state->fontMetrics().horizontalAdvance(state->text()) <= state->width(), qPrintable(state->text()));
    }
    amp->setMode(ui::AmplitudeView::Mode::Select);
    for (QPointF c : {QPointF(152, 40), QPointF(152, 100)}) {
      QTest::mouseClick(amp, Qt::LeftButton, Qt::NoModifier, amp->toWidget(c).toPoint());
      QTest::keyClick(amp, Qt::Key_Delete);
    }
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->rois.size() == 3, 10000);
    // Select and delete it: back to two.
    amp->setMode(ui::AmplitudeView::Mode::Select);
    QTest::mouseClick(amp, Qt::LeftButton, Qt::NoModifier, (a + b) / 2);
    QTest::keyClick(amp, Qt::Key_Delete);
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->rois.size() == 2, 10000);
  }

  void movingAnRoiStartsANewSegmentAndRestartsItsAnalysis() {
    // Issue 17 §6: an ROI moved by mouse is another signal (another mean height): its curve
    // starts a new segment (no step drawn inside one line), the rate/amplitude shown are the
    // new segment's, and its breathing analysis restarts (no step taken as a breath or drift).
    startSim();
    auto* amp = w_->findChild<ui::AmplitudeView*>("amplitudeView");
    QVERIFY(amp);
    QTRY_VERIFY_WITH_TIMEOUT(amp->rois().size() == 2, 10000);
    const auto names = w_->plots()->curveNames();
    const int k = static_cast<int>(std::find(names.begin(), names.end(), "abdomen") - names.begin());
    QVERIFY(k < static_cast<int>(names.size()));
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->gatingFor("abdomen")->analysis.settled, 40000);
    QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->segmentCount(k) == 1, 5000);
    Roi abd;
    for (const Roi& r : w_->engine().latest()->rois)
      if (r.name == "abdomen") abd = r;
    QVERIFY(abd.polygon.size() == 4);
    QPointF c(0, 0);
    for (auto& p : abd.polygon) c += QPointF(p.x(), p.y()) / 4.0;
    amp->setMode(ui::AmplitudeView::Mode::Select);
    const QPoint a = amp->toWidget(c).toPoint(), b = amp->toWidget(c + QPointF(0, -12)).toPoint();
    QTest::mousePress(amp, Qt::LeftButton, Qt::NoModifier, a);
    for (const QPoint& p : {(a + b) / 2, b}) {  // moves with the button held (QTest's move carries none)
      QMouseEvent move(QEvent::MouseMove, p, amp->mapToGlobal(p), Qt::NoButton, Qt::LeftButton, Qt::NoModifier);
      QApplication::sendEvent(amp, &move);
    }
    QTest::mouseRelease(amp, Qt::LeftButton, Qt::NoModifier, b);
    QTRY_VERIFY_WITH_TIMEOUT(
        [&] {
          for (const Roi& r : w_->engine().latest()->rois)
            if (r.name == "abdomen") return std::fabs(r.polygon[0].y() - (abd.polygon[0].y() - 12)) < 1.5;
          return false;
        }(),
        5000);
    QTRY_VERIFY_WITH_TIMEOUT(!w_->engine().latest()->gatingFor("abdomen")->analysis.settled, 3000);
    QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->segmentCount(k) == 2, 5000);
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->gatingFor("abdomen")->analysis.settled, 40000);
    QVERIFY(!w_->engine().latest()->gatingFor("abdomen")->analysis.baseline_alarm);
    QCOMPARE(w_->plots()->segmentCount(k), 2);
    w_->plots()->grab().save(tmpDir("roi_segment") + "/plots.png");  // to look at
  }

  void markersPlacedInTheImageAndPickedOnTheSurface() {
    // A recording without simulated markers, so every marker seen is the operator's.
    const QString d = tmpDir("markers");
    writeSimRecording(d + "/rec", 100);
    QVERIFY(w_->connectRecording(d + "/rec"));
    QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText() == "TRACKING", 30000);
    auto* amp = w_->findChild<ui::AmplitudeView*>("amplitudeView");
    auto* sv = w_->findChild<ui::SurfaceView*>("surfaceView");
    QTRY_VERIFY_WITH_TIMEOUT(sv->markerCount() == 0, 5000);
    amp->setMode(ui::AmplitudeView::Mode::PlaceMarker);
    QTest::mouseClick(amp, Qt::LeftButton, Qt::NoModifier, amp->toWidget(QPointF(88, 40)).toPoint());
    QCOMPARE(amp->markersPx().size(), size_t(1));
    QTRY_VERIFY_WITH_TIMEOUT(sv->markerCount() == 1, 10000);  // shown in 3-D on the surface
    // Pick on the 3-D surface at the view centre (the sensor preset looks at the chest).
    sv->setPickMode(true);
    QWidget* vtk = sv->findChild<QWidget*>("surfaceVtk");
    QVERIFY(vtk && vtk == sv->vtkWidget());
    Eigen::Vector3d picked;
    QVERIFY(sv->pickAt(vtk->rect().center(), &picked));
    QVERIFY(picked.z() > 0.8 && picked.z() < 1.3);  // on the patient, metres from the sensor
    clickSurface(sv, vtk->rect().center());
    QTRY_VERIFY_WITH_TIMEOUT(amp->markersPx().size() == 2, 5000);
    QTRY_VERIFY_WITH_TIMEOUT(sv->markerCount() == 2, 10000);
  }

  void exportsWriteValidPngSvgPdf() {
    startSim();
    QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->sampleCount(0) > 30, 30000);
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
  }

  void surfaceViewIsNotBlankAndShowsRoiColours() {
    startSim();
    auto* sv = w_->findChild<ui::SurfaceView*>("surfaceView");
    QVERIFY(sv);
    // Under Xvfb (Mesa llvmpipe) the window picks the native-window backend; the composited
    // widget must draw the same scene: both are checked on the same frame.
    QCOMPARE(sv->backend(), ui::SurfaceView::softwareGl() ? ui::SurfaceView::Backend::Window
                                                          : ui::SurfaceView::Backend::Widget);
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest() && w_->engine().latest()->samples.size() == 2 &&
                                 w_->engine().latest()->samples[0].m.valid, 20000);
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
          if (y < with.height() / 2) { dr_top += dr; db_top += db; ++n_top; }
          else { dr_bot += dr; db_bot += db; ++n_bot; }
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

  void displayShowsEveryFrameWhenTheLoopKeepsUp() {
    // Issue 4 §2: the views follow the camera - one display pass per new frame - as long as the
    // event loop keeps up (8 fps here; the 30 fps figures are in docs/benchmarks.md). Before,
    // the 3-D view refreshed at most every 100 ms. At 12 fps the CI machine (software GL under
    // Xvfb, a display pass of ~40 ms: the governor keeps passes 2 costs apart) showed 40 of 48.
    const QString d = tmpDir("cadence");
    writeSimRecording(d + "/rec", 400, 8.0);
    QVERIFY(w_->connectRecording(d + "/rec"));
    QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText() == "TRACKING", 30000);
    QTest::qWait(1000);  // the first draws (shader set-up) are done
    auto* sv = w_->surface();
    const auto frames0 = w_->engine().status().frames_processed;
    const auto shown0 = sv->rendersShown();
    w_->resetDisplayStats();
    QTest::qWait(4000);
    const double frames = double(w_->engine().status().frames_processed - frames0);
    const double shown = double(sv->rendersShown() - shown0);
    const auto st = w_->displayStats();
    qInfo("%.0f frames, %.0f shown in 3-D; display %.1f Hz, GUI thread %.0f %%, GL threads %.0f %% (%s)", frames, shown,
          st.display_hz, 100 * st.gui_cpu_share, 100 * st.gl_cpu_share, st.backend3d);
    QVERIFY(frames > 20);
    QVERIFY2(shown >= 0.85 * frames, qPrintable(QString("3-D view showed %1 of %2 frames").arg(shown).arg(frames)));
    QVERIFY(st.view3d_hz > 0 && st.display_hz >= st.view3d_hz);
  }

  void staysResponsiveWhileALongJobRuns() {
    // A recording to analyse on the worker.
    const QString d = tmpDir("job");
    writeSimRecording(d + "/rec", 1200);
    // Live source: the recording played back in real time. A real camera costs the host little
    // CPU; the simulator's ray caster (~20 % of a core here) would measure the test bed instead.
    QVERIFY(w_->connectRecording(d + "/rec"));
    QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText() == "TRACKING", 30000);
    QTest::qWait(1500);  // steady state: the 3-D view's first draws (shader set-up) are done
    w_->startAnalysis(d + "/rec", d + "/signals.csv");
    QVERIFY(w_->analysisRunning());
    // Event-loop latency: how late a 5 ms timer fires, every time, while the job runs and the
    // live views keep updating.
    QElapsedTimer clock;
    clock.start();
    qint64 last = clock.elapsed();
    std::vector<qint64> gaps;
    QTimer tick;
    connect(&tick, &QTimer::timeout, [&] {
      const qint64 now = clock.elapsed();
      gaps.push_back(now - last);
      last = now;
    });
    tick.start(5);
    // A real event loop (QTRY/qWait sleep 10 ms between event batches and would add to the
    // measured latency), quit by the job's own finished signal.
    QEventLoop loop;
    connect(w_.get(), &ui::MainWindow::analysisFinished, &loop, &QEventLoop::quit);
    QTimer::singleShot(120000, &loop, &QEventLoop::quit);
    if (w_->analysisRunning()) loop.exec();
    tick.stop();
    QVERIFY(!w_->analysisRunning());
    QVERIFY(gaps.size() > 20);
    std::sort(gaps.begin(), gaps.end());
    const qint64 p95 = gaps[gaps.size() * 95 / 100], worst = gaps.back();
    qInfo("event loop during the job: median %lld ms, p95 %lld ms, worst %lld ms over %lld ms (%zu ticks)",
          gaps[gaps.size() / 2], p95, worst, clock.elapsed(), gaps.size());
    // A late tick is one display pass (the 3-D surface through Mesa's llvmpipe, 25-40 ms here):
    // with the test alone p95 38-45 ms, worst 56-76 ms (four runs, 2026-12-16); with cli_tests
    // beside it in clean-clone rehearsals p95 40-59 ms, worst 64-148 ms (the worst: two display
    // passes back to back on a loaded machine). A freeze (the Cancel that joined the worker)
    // is seconds.
    QVERIFY2(p95 < 75, qPrintable(QString("event loop p95 latency %1 ms").arg(p95)));
    QVERIFY2(worst < 250, qPrintable(QString("event loop stalled %1 ms").arg(worst)));
    QFile out(d + "/signals.csv");
    QVERIFY(out.open(QIODevice::ReadOnly));
    QCOMPARE(out.readAll().count(QByteArray("\n")), 1201);
  }

  void analysisOfARecordingUsesTheOperatorsRois() {
    // Issue 13 §1/§3: File > Analyse a recording runs the CLI's analysis (analyseRecording) with
    // the operator's ROI set: a custom ROI gets its column (it wrote thorax and abdomen only).
    const QString d = tmpDir("analysis_rois");
    writeSimRecording(d + "/rec", 150);  // 6 s: the ROI references learn in 1-3 s
    const std::vector<Roi> rois = {Roi::rect("thorax", 40, 20, 100, 50), Roi::rect("sternum", 65, 45, 40, 30)};
    QSettings().setValue("rois/json", QString::fromStdString(roisToJson(rois).dump()));
    QSignalSpy done(w_.get(), &ui::MainWindow::analysisFinished);
    w_->startAnalysis(d + "/rec", d + "/signals.csv");
    QVERIFY(done.wait(60000));
    QVERIFY2(done.at(0).at(0).toBool(), qPrintable(done.at(0).at(1).toString()));
    const SignalsTable t = readSignalsCsv((d + "/signals.csv").toStdString());
    QCOMPARE(QString::fromStdString(t.header_line), QString("t,thorax_mm,abdomen_mm,sternum_mm"));
    QCOMPARE(t.rows(), size_t(150));
    size_t sternum = 0, thorax = 0, abdomen = 0;
    for (size_t i = 0; i < t.rows(); ++i) {
      sternum += std::isfinite(t.values[3][i]);
      thorax += std::isfinite(t.values[1][i]);
      abdomen += std::isfinite(t.values[2][i]);
    }
    QVERIFY2(sternum > 40 && thorax > 40, qPrintable(QString("%1 / %2 valid rows").arg(sternum).arg(thorax)));
    QCOMPARE(abdomen, size_t(0));  // not in the set: an empty column, as the contract says
  }

  void settingsKeepEveryKeyInOneClass() {
    // Issue 13 §1: WorkstationSettings owns the keys. An older version's gating list is read
    // (mode, window, breath-hold limit); the next save writes the JSON with every member and
    // drops the list; unreadable JSON is reported, not used; ROIs, simulator and tracker round-trip.
    w_.reset();  // (no window writing at the same time)
    QSettings().clear();
    QSettings().setValue("gating/rois", "abdomen|amplitude|170.5|175.25|12;thorax|phase|1|2|0;bad|nomode|1|2|3");
    ui::WorkstationSettings s;
    auto g = s.gating();
    QCOMPARE(g.size(), size_t(2));
    QVERIFY(g.at("abdomen").mode == GateMode::Amplitude);
    QCOMPARE(g.at("abdomen").low, 170.5);
    QCOMPARE(g.at("abdomen").high, 175.25);
    QCOMPARE(g.at("abdomen").max_hold_s, 12.0);
    QCOMPARE(g.at("thorax").max_hold_s, GateConfig{}.max_hold_s);  // 0: the default
    g.at("abdomen").hysteresis_mm = 0.8;
    g.at("abdomen").min_dwell_s = 0.35;
    s.setGating(g);
    QVERIFY(!QSettings().contains("gating/rois"));
    QVERIFY(QSettings().contains("gating/json"));
    const auto back = ui::WorkstationSettings().gating();
    QCOMPARE(back.at("abdomen").hysteresis_mm, 0.8);  // the old list lost these
    QCOMPARE(back.at("abdomen").min_dwell_s, 0.35);
    QSettings().setValue("gating/json", "{\"abdomen\": {\"mode\": ");
    QString note;
    QVERIFY(s.gating(&note).empty());
    QVERIFY2(note.contains("unreadable"), qPrintable(note));
    // ROIs; an unreadable set gives the automatic ROIs.
    QVERIFY(s.rois().empty());
    s.setRois({Roi::rect("sternum", 60, 40, 30, 20)});
    QCOMPARE(ui::WorkstationSettings().rois().size(), size_t(1));
    QCOMPARE(QString::fromStdString(ui::WorkstationSettings().rois()[0].name), QString("sternum"));
    QSettings().setValue("rois/json", "not json");
    QVERIFY(s.rois().empty());
    // Simulator and tracker.
    QCOMPARE(QString::fromStdString(s.simulator().pattern), QString("mixed"));
    ui::SimSettings sim;
    sim.pattern = "thoracic";
    sim.noise_mm = 4.5;
    sim.fps = 30;
    s.setSimulator(sim);
    QCOMPARE(s.sourceKind(), QString("sim"));
    QCOMPARE(QString::fromStdString(ui::WorkstationSettings().simulator().pattern), QString("thoracic"));
    QCOMPARE(ui::WorkstationSettings().simulator().noise_mm, 4.5);
    ui::TrackerChoice tc;
    tc.kind = "igtl";
    tc.host = "10.0.0.7";
    tc.port = 18945;
    s.setTracker(tc);
    QCOMPARE(QString::fromStdString(ui::WorkstationSettings().tracker().host), QString("10.0.0.7"));
    QCOMPARE(ui::WorkstationSettings().tracker().port, 18945);
    s.setRecordingSource("/data/rec1");
    QCOMPARE(s.sourceKind(), QString("recording"));
    QCOMPARE(ui::WorkstationSettings().recordingSource(), QString("/data/rec1"));
    QVERIFY(ui::WorkstationSettings().registrationStrategy() == Correspondence::DynamicMarkers);
    s.setRegistrationStrategy(Correspondence::Euclidean);
    QVERIFY(ui::WorkstationSettings().registrationStrategy() == Correspondence::Euclidean);
    QSettings().clear();
  }

  // Issue 6 §5: the beam indicator, the gating window on the curve, settings per ROI, and the
  // fail-safe hold with its reason when the camera is unplugged.
  void beamIndicatorGatingBandAndFailSafeHold() {
    auto* beam = w_->findChild<ui::BeamIndicator*>("beamIndicator");
    QVERIFY(beam);
    QVERIFY(!beam->beamOn());  // no source: hold
    startSim();
    auto* plots = w_->findChild<ui::SignalPlots*>("signalPlots");
    // Default gating: abdomen, amplitude 0..30 %: the beam opens at end-exhale once settled.
    QTRY_VERIFY_WITH_TIMEOUT(beam->beamOn(), 60000);
    const auto names = plots->curveNames();
    const int ab = static_cast<int>(std::find(names.begin(), names.end(), "abdomen") - names.begin());
    QVERIFY(ab < plots->curveCount());
    double lo = 0, hi = 0;
    QTRY_VERIFY_WITH_TIMEOUT(plots->gateBand(ab, &lo, &hi), 5000);
    QVERIFY(hi > lo);
    const int th = 1 - ab;
    QVERIFY(!plots->gateBand(th, &lo, &hi));  // the thorax is not gated
    // The beam decision is drawn along the abdomen's curve: stretches of "on", within the
    // window, where the CSV's gate column says 1; none on the thorax.
    QTRY_VERIFY_WITH_TIMEOUT(!plots->beamOnSpans(ab).empty(), 5000);
    QVERIFY(plots->beamOnSpans(th).empty());
    const double now_s = w_->engine().latest()->t_s;
    for (auto& [a, b] : plots->beamOnSpans(ab)) QVERIFY(a <= b && a >= now_s - plots->windowSeconds() - 1 && b <= now_s + 1);
    const QString bd = tmpDir("beam");
    w_->screenshot().save(bd + "/beam_on.png");
    // The session's signals CSV carries the beam decision as its gate column.
    QString err;
    QVERIFY(plots->exportCsv(bd + "/s.csv", &err));
    const SignalsTable tab = readSignalsCsv((bd + "/s.csv").toStdString());
    const int gc = tab.column("gate");
    QVERIFY(gc > 0);
    QVERIFY(std::count(tab.values[gc].begin(), tab.values[gc].end(), 1.0) > 0);
    QVERIFY(std::count(tab.values[gc].begin(), tab.values[gc].end(), 0.0) > 0);
    {
      const int tc = tab.column("t");
      const auto spans = plots->beamOnSpans(ab);
      for (size_t i = 0; i < tab.values[tc].size(); ++i) {
        const double t = tab.values[tc][i];
        bool in = false;
        for (auto& [a, b] : spans) in |= t >= a && t <= b;
        if (t >= spans.front().first && t <= spans.back().second) QCOMPARE(in, tab.values[gc][i] == 1.0);
      }
    }
    // Settings per ROI from the panel: an amplitude window that the thorax never reaches, yet
    // near enough to its signal for Apply to accept it (3-4.5 mm below its end-exhale level; a
    // window far off, like 900-950 mm, is refused - applyRefusesAnUnreachableWindow...).
    const ResultPtr th_last = w_->engine().latest();
    const RoiGating* thg = th_last ? th_last->gatingFor("thorax") : nullptr;
    QVERIFY(thg && std::isfinite(thg->analysis.end_exhale_mm));
    const double th_ex = thg->analysis.end_exhale_mm;
    auto* roi = w_->findChild<QComboBox*>("gateRoi");
    auto* mode = w_->findChild<QComboBox*>("gateMode");
    auto* low = w_->findChild<QDoubleSpinBox*>("gateLow");
    auto* high = w_->findChild<QDoubleSpinBox*>("gateHigh");
    auto* apply = w_->findChild<QPushButton*>("gateApply");
    QVERIFY(roi && mode && low && high && apply);
    roi->setCurrentText("thorax");
    QCOMPARE(mode->currentText(), QString("off"));
    mode->setCurrentText("amplitude");
    low->setValue(th_ex - 4.5);
    high->setValue(th_ex - 3.0);
    apply->click();
    QVERIFY(w_->gateSettings().at("thorax").mode == GateMode::Amplitude);
    QVERIFY(w_->gateSettings().at("abdomen").mode == GateMode::AmplitudePercent);  // kept
    QTRY_VERIFY_WITH_TIMEOUT(!beam->beamOn() && beam->reason() == describe(GateReason::OutsideWindow), 5000);
    QTRY_VERIFY_WITH_TIMEOUT(plots->gateBand(th, &lo, &hi), 5000);
    roi->setCurrentText("abdomen");
    QCOMPARE(mode->currentText(), QString("amplitude-percent"));  // its own settings load back
    roi->setCurrentText("thorax");
    mode->setCurrentText("off");
    apply->click();
    QTRY_VERIFY_WITH_TIMEOUT(beam->beamOn(), 30000);
    // The settings persist: a new window starts with them - all of them (the gating JSON; the
    // old "roi|mode|low|high|hold" list lost hysteresis and dwell).
    {
      GateConfig ab = w_->gateSettings().at("abdomen");
      ab.hysteresis_percent = 8.5;
      ab.min_dwell_s = 0.45;
      w_->setGateConfig("abdomen", ab);
    }
    {
      ui::MainWindow w2(app::makeSourceFactory());
      QCOMPARE(w2.gateSettings().at("abdomen").hysteresis_percent, 8.5);
      QCOMPARE(w2.gateSettings().at("abdomen").min_dwell_s, 0.45);
      QVERIFY(w2.gateSettings().at("thorax").mode == GateMode::Off);
      QVERIFY(w2.gateSettings().at("abdomen").mode == GateMode::AmplitudePercent);
      QCOMPARE(w2.gateSettings().at("abdomen").high, 30.0);
    }
    // Unplugged: hold at once, with the reason.
    w_->setUnplugged(true);
    QElapsedTimer t;
    t.start();
    QTRY_VERIFY_WITH_TIMEOUT(!beam->beamOn(), 2000);
    QVERIFY2(t.elapsed() < 1000, "beam hold took longer than 1 s after the unplug");
    QTRY_VERIFY_WITH_TIMEOUT(beam->reason() == describe(GateReason::SourceLost) ||
                                 beam->reason() == describe(GateReason::SourceStalled), 3000);
    w_->screenshot().save(bd + "/beam_hold.png");
    w_->setUnplugged(false);
  }

  // Issue 4 §1: cameras on USB are listed in the source panel and the list follows hot-plug
  // events (a scripted discovery: this machine has no camera); no USB access is a visible state.
  void cameraPanelFollowsHotplugEvents() {
    auto cams = std::make_shared<std::vector<ui::CameraEntry>>();
    auto usb_ok = std::make_shared<std::atomic<bool>>(true);
    auto changed = std::make_shared<std::function<void()>>();
    ui::SourceFactory f = app::makeSourceFactory();
    auto mu = std::make_shared<std::mutex>();
    f.list_cameras = [cams, usb_ok, mu](std::vector<ui::CameraEntry>* out, std::string* err) {
      if (!*usb_ok) {
        *err = "no /dev/bus/usb";
        return false;
      }
      std::lock_guard<std::mutex> lk(*mu);
      *out = *cams;
      return true;
    };
    f.watch_cameras = [changed](std::function<void()> fn, std::string*) {
      *changed = std::move(fn);
      return true;
    };
    ui::MainWindow w(std::move(f));
    auto* list = w.findChild<QListWidget*>("cameraList");
    auto* status = w.findChild<QLabel*>("cameraStatus");
    QVERIFY(list && status);
    QCOMPARE(list->count(), 0);
    QVERIFY(status->text().contains("no known depth camera"));
    QVERIFY(*changed);
    {
      std::lock_guard<std::mutex> lk(*mu);
      cams->push_back(ui::CameraEntry{"ASUS Xtion PRO LIVE (1d27:0601), bus 1 address 4", "openni2", false});
    }
    std::thread([changed] { (*changed)(); }).join();  // the event arrives on the watcher's thread
    QTRY_COMPARE_WITH_TIMEOUT(list->count(), 1, 5000);
    QVERIFY(list->item(0)->text().contains("1d27:0601"));
    QVERIFY(list->item(0)->text().contains("openni2 backend, not built"));
    QVERIFY(!(list->item(0)->flags() & Qt::ItemIsEnabled));  // cannot be opened: not offered
    {
      std::lock_guard<std::mutex> lk(*mu);
      cams->clear();
    }
    std::thread([changed] { (*changed)(); }).join();  // unplugged
    QTRY_COMPARE_WITH_TIMEOUT(list->count(), 0, 5000);
    *usb_ok = false;
    w.findChild<QPushButton*>("rescanCameras")->click();
    QVERIFY(status->text().contains("USB not accessible: no /dev/bus/usb"));
  }

  void reopensTheLastSessionsSource() {
    // A recording last session: the next window plays it again; once it is gone, the simulated
    // patient (and the recording is tried again the time after).
    const QString d = tmpDir("last");
    writeSimRecording(d + "/rec", 60);
    QVERIFY(w_->connectRecording(d + "/rec"));
    w_.reset();
    {
      ui::MainWindow w(app::makeSourceFactory());
      QVERIFY(w.connectLastSource());
      QTRY_VERIFY_WITH_TIMEOUT(w.engine().status().frames_processed > 5, 20000);
      QVERIFY(w.engine().status().source.state == SourceState::Streaming ||
              w.engine().status().source.state == SourceState::Finished);
      QCOMPARE(QSettings().value("source/kind").toString(), QString("recording"));
    }
    QDir(d + "/rec").removeRecursively();
    {
      ui::MainWindow w(app::makeSourceFactory());
      QVERIFY(w.connectLastSource());
      QTRY_VERIFY_WITH_TIMEOUT(w.sourceStateText() == "TRACKING" || w.sourceStateText().startsWith("SETTLING"), 30000);
      QVERIFY(w.statusBar()->currentMessage().contains("is gone"));
      QCOMPARE(QSettings().value("source/kind").toString(), QString("recording"));
    }
    init();  // the fixture's window for cleanup()
  }

  void aListedCameraConnectsByDoubleClick() {
    // A camera whose backend is built: double-clicking its entry opens it through the
    // factory (here a scripted camera delivering simulated frames at 25 fps) and the engine
    // streams from it; one that cannot be opened says why in the panel, without a dialog.
    SimulatedPatientConfig cfg;
    cfg.realtime = false;
    SimulatedPatientCamera sim(cfg);
    std::vector<FramePtr> frames;
    for (int k = 0; k < 50; ++k) frames.push_back(std::make_shared<const Frame>(sim.render(k)));
    auto opened = std::make_shared<std::vector<std::string>>();
    ui::SourceFactory f = app::makeSourceFactory();
    f.list_cameras = [](std::vector<ui::CameraEntry>* out, std::string*) {
      *out = {ui::CameraEntry{"Orbbec Astra (2bc5:0401), bus 2 address 7", "openni2", true, "2bc5/0401@2/7"},
              ui::CameraEntry{"Broken camera (1d27:0600), bus 2 address 8", "openni2", true, "1d27/0600@2/8"}};
      return true;
    };
    f.watch_cameras = nullptr;
    f.camera = [frames, opened](const ui::CameraEntry& c, std::string* err) {
      opened->push_back(c.id);
      ui::SourceHandle h;
      if (c.id == "1d27/0600@2/8") {
        *err = "OpenNI2: device open failed";
        return h;
      }
      h.kind = "camera";
      h.source = std::make_unique<FrameListSource>(frames, 100000, 25.0, true);
      return h;
    };
    ui::MainWindow w(std::move(f));
    w.show();
    auto* list = w.findChild<QListWidget*>("cameraList");
    auto* status = w.findChild<QLabel*>("cameraStatus");
    QCOMPARE(list->count(), 2);
    QVERIFY(list->item(0)->flags() & Qt::ItemIsEnabled);
    emit list->itemActivated(list->item(1));  // what a double-click does
    QCOMPARE(opened->size(), size_t(1));
    QVERIFY2(status->text().contains("cannot open Broken camera") && status->text().contains("device open failed"),
             qPrintable(status->text()));
    QVERIFY(!w.engine().running());
    emit list->itemActivated(list->item(0));
    QCOMPARE(opened->back(), std::string("2bc5/0401@2/7"));
    QTRY_VERIFY_WITH_TIMEOUT(w.sourceStateText() == "TRACKING", 30000);
    QVERIFY(status->text().contains("streaming from Orbbec Astra"));
    QTRY_VERIFY_WITH_TIMEOUT(w.plots()->sampleCount(0) > 10, 10000);
#ifdef TOFGATE_HAVE_OPENNI2
    // The built OpenNI2 backend, end to end, on a camera that is not there: the panel says
    // why (OpenNI's own reason), the engine does not run, nothing crashes.
    w.disconnectSource();
    ui::SourceFactory g = app::makeSourceFactory();
    QVERIFY(g.camera);
    g.list_cameras = [](std::vector<ui::CameraEntry>* out, std::string*) {
      *out = {ui::CameraEntry{"ASUS Xtion (1d27:0601), bus 250 address 127", "openni2", true, "1d27/0601@250/127"}};
      return true;
    };
    g.watch_cameras = nullptr;
    ui::MainWindow w2(std::move(g));
    auto* list2 = w2.findChild<QListWidget*>("cameraList");
    auto* status2 = w2.findChild<QLabel*>("cameraStatus");
    QCOMPARE(list2->count(), 1);
    emit list2->itemActivated(list2->item(0));
    QVERIFY2(status2->text().contains("cannot open ASUS Xtion") && status2->text().contains("OpenNI2"),
             qPrintable(status2->text()));
    QVERIFY(!w2.engine().running());
    QCOMPARE(w2.sourceStateText(), QString("NO SOURCE"));
#endif
  }

  // Issue 5 / issue 4: registration launched from the GUI runs on a worker with progress.
  void registrationOfTwoCapturedFramesRunsOnAWorker() {
    startSim();
    auto* reg = w_->findChild<QAction*>("registerAction");
    QVERIFY(reg);
    QVERIFY(!reg->isEnabled());
    // (A capture is refused while the latest result has no fresh frame, e.g. a stall under load.)
    QTRY_VERIFY_WITH_TIMEOUT(w_->captureRegistrationFrame(false), 10000);
    QVERIFY(!reg->isEnabled());
    const double t0 = w_->engine().latest()->t_s;
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->t_s > t0 + 1.8, 10000);  // another breathing phase
    QTRY_VERIFY_WITH_TIMEOUT(w_->captureRegistrationFrame(true), 10000);
    QVERIFY(reg->isEnabled());  // dynamic markers (the default): the simulator's 6 markers in both
    QSignalSpy done(w_.get(), &ui::MainWindow::analysisFinished);
    reg->trigger();
    QVERIFY(w_->analysisRunning());
    QVERIFY(done.wait(120000));
    QVERIFY2(done.at(0).at(0).toBool(), qPrintable(done.at(0).at(1).toString()));
    const NicpResult* r = w_->lastRegistration();
    QVERIFY(r);
    QCOMPARE(r->registered.width, 176);
    QVERIFY(r->metrics.points > 3000);
    QVERIFY(r->metrics.distance_mean_mm < 5.0);
    QVERIFY(done.at(0).at(1).toString().contains("dynamic-markers"));
    QVERIFY(reg->isEnabled());
    // The result: the distance map on the surface (the live view paused) and the
    // correspondence histogram, whose bars count every target point once.
    auto* panel = w_->registrationPanel();
    QVERIFY(panel && panel->isVisible());
    QVERIFY(w_->showingDistanceMap() && w_->surface()->showingDistanceMap());
    auto* map_box = panel->findChild<QCheckBox*>("showDistanceMap");
    QVERIFY(map_box && map_box->isChecked());
    const auto bars = panel->histogramBars();
    double total = 0;
    for (double b : bars) total += b;
    QCOMPARE(total, double(w_->registrationTarget().validCount()));
    QVERIFY(bars[1] > bars[0]);  // most target points are chosen once
    const auto shown = w_->surface()->rendersShown();
    QTest::qWait(500);
    QCOMPARE(w_->surface()->rendersShown(), shown);  // paused on the map
    w_->surface()->snapshot().save(tmpDir("registration") + "/distance_map.png");
    map_box->setChecked(false);
    QTRY_VERIFY_WITH_TIMEOUT(w_->surface()->rendersShown() > shown + 2, 5000);  // live again
    QVERIFY(!w_->surface()->showingDistanceMap());
  }

  void cameraPresetsFrameThePatient() {
    // Issue 17 §6: each preset frames the patient (the side and feet views showed it small):
    // its bounding box lies inside the view and fills at least 45 % of it one way.
    startSim();
    auto* sv = w_->surface();
    QTRY_VERIFY_WITH_TIMEOUT(!sv->patientInView().isEmpty(), 10000);
    for (auto p : {ui::SurfaceView::Preset::Sensor, ui::SurfaceView::Preset::Side, ui::SurfaceView::Preset::Feet}) {
      sv->setCameraPreset(p);
      const QRectF r = sv->patientInView();
      qInfo("preset %d: patient at x %.2f..%.2f, y %.2f..%.2f of the view", int(p), r.left(), r.right(), r.top(), r.bottom());
      QVERIFY(r.left() > -0.03 && r.right() < 1.03 && r.top() > -0.03 && r.bottom() < 1.03);
      QVERIFY(std::max(r.width(), r.height()) > 0.45);
    }
    sv->snapshot().save(tmpDir("presets") + "/feet.png");  // to look at
  }

  void shortcutsWorkWhileThe3dViewHasFocus() {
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

  void registrationFramesPickedOnTheCurves() {
    startSim();
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->t_s > 4.0, 20000);
    auto* panel = w_->registrationPanel();
    auto* pick = panel->findChild<QPushButton*>("regPickOnCurves");
    auto* src_info = panel->findChild<QLabel*>("regSourceInfo");
    auto* tgt_info = panel->findChild<QLabel*>("regTargetInfo");
    QVERIFY(pick && src_info && tgt_info);
    w_->plots()->setPaused(true);  // a still axis to click on
    const double now_s = w_->engine().latest()->t_s;
    pick->click();
    QVERIFY(w_->plots()->pickMode());
    auto* view = w_->findChild<QtCharts::QChartView*>("curve_abdomen");
    const int ab = w_->plots()->curveNames()[0] == "abdomen" ? 0 : 1;
    const double ts = now_s - 3.0, tt = now_s - 1.2;
    QTest::mouseClick(view->viewport(), Qt::LeftButton, Qt::NoModifier, w_->plots()->viewportPosOfTime(ab, ts));
    QVERIFY2(src_info->text().startsWith("t = "), qPrintable(src_info->text()));
    const double got_s = src_info->text().mid(4).section(' ', 0, 0).toDouble();
    QVERIFY2(std::fabs(got_s - ts) < 0.2, qPrintable(src_info->text()));  // the kept frame nearest the click
    QVERIFY(w_->plots()->pickMode());  // now the target
    QTest::mouseClick(view->viewport(), Qt::LeftButton, Qt::NoModifier, w_->plots()->viewportPosOfTime(ab, tt));
    const double got_t = tgt_info->text().mid(4).section(' ', 0, 0).toDouble();
    QVERIFY2(std::fabs(got_t - tt) < 0.2, qPrintable(tgt_info->text()));
    QVERIFY(!w_->plots()->pickMode() && !pick->isChecked());
    QCOMPARE(w_->registrationSource().validCount() > 1000, true);
    // Euclidean needs no markers; marker strategies say what they lack.
    auto* strategy = panel->findChild<QComboBox*>("regStrategy");
    strategy->setCurrentText("euclidean");
    auto* start = panel->findChild<QPushButton*>("regStart");
    QVERIFY(start->isEnabled());
    w_->plots()->setPaused(false);
  }

  void pickingScrollsBackOnlyOverKeptFrames() {
    // Issue 17 §5: picking works on any instant the paused curves can show. Frames are kept for
    // two windows; while picking, the view scrolls back only that far (it reached the session's
    // start, where picks failed), and the kept frames stand still while the operator scrolls.
    w_->plots()->setWindowSeconds(4);  // kept: 8 s
    startSim();
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->t_s > 16, 30000);
    auto* panel = w_->registrationPanel();
    auto* pick = panel->findChild<QPushButton*>("regPickOnCurves");
    auto* src_info = panel->findChild<QLabel*>("regSourceInfo");
    QVERIFY(pick && src_info);
    const double now_s = w_->engine().latest()->t_s;
    pick->click();
    QVERIFY(w_->plots()->paused() && w_->plots()->pickMode());
    const auto [lo, hi] = w_->plots()->scrollRangeS();
    QVERIFY2(lo - 4 > now_s - 8 - 2.5, qPrintable(QString("the view reaches back to %1 s at %2 s").arg(lo - 4).arg(now_s)));
    QVERIFY(hi >= lo);
    // Scroll to the oldest view by keyboard (Home on the focused scroll bar) and wait: live
    // frames keep coming, the kept ones must not move.
    auto* scroll = w_->findChild<QScrollBar*>("signalScroll");
    QVERIFY(scroll && scroll->isEnabled());
    scroll->setFocus();
    QTest::keyClick(scroll, Qt::Key_Home);
    QTRY_VERIFY(std::fabs(w_->plots()->viewEnd() - lo) < 0.11);
    QTest::qWait(3000);
    // The oldest instant drawn, picked by mouse: a frame is there (no "no frame kept").
    auto* view = w_->findChild<QtCharts::QChartView*>("curve_abdomen");
    const auto names = w_->plots()->curveNames();
    const int ab = static_cast<int>(std::find(names.begin(), names.end(), "abdomen") - names.begin());
    const double t_pick = w_->plots()->viewEnd() - 4 + 0.15;
    const QPoint p = w_->plots()->viewportPosOfTime(ab, t_pick);
    QVERIFY(p.x() >= 0);
    answer_ = true;  // wherever that lies in the breath: take it
    QTest::mouseClick(view->viewport(), Qt::LeftButton, Qt::NoModifier, p);
    QVERIFY2(src_info->text().startsWith("t = "), qPrintable(src_info->text()));
    QVERIFY(std::fabs(w_->plots()->mark(0) - t_pick) < 0.3);
    pick->click();  // done picking
    w_->plots()->setWindowSeconds(30);
  }

  void registrationPickingPausesMarksChecksThePhaseAndClears() {
    // Issue 17 §5: picking holds the curves still and marks the picked instants; a source must
    // lie near an end-exhale and a target near an end-inhale (else the operator is asked);
    // Cancel clears the previous result; another source clears the picks.
    startSim();
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->gatingFor("abdomen") &&
                                 w_->engine().latest()->gatingFor("abdomen")->analysis.settled,
                             40000);
    // Watch the abdomen for two breaths: instants near its end-exhale and end-inhale levels.
    std::vector<std::pair<double, double>> seen;  // (t, height)
    QElapsedTimer watch;
    watch.start();
    while (watch.elapsed() < 9000) {
      auto r = w_->engine().latest();
      const RoiSample* smp = r->sample("abdomen");
      if (smp && smp->m.valid && (seen.empty() || r->t_s > seen.back().first)) seen.emplace_back(r->t_s, smp->m.height_mm);
      QTest::qWait(20);
    }
    const BreathingState an = w_->engine().latest()->gatingFor("abdomen")->analysis;
    double t_ex = NAN, t_in = NAN;
    for (auto& [t, v] : seen) {
      const double f = (v - an.end_exhale_mm) / (an.end_inhale_mm - an.end_exhale_mm);
      if (f < 0.1 && std::isnan(t_ex)) t_ex = t;
      if (f > 0.9 && std::isnan(t_in)) t_in = t;
    }
    QVERIFY2(std::isfinite(t_ex) && std::isfinite(t_in), "no end-exhale / end-inhale instant seen");
    auto* panel = w_->registrationPanel();
    auto* pick = panel->findChild<QPushButton*>("regPickOnCurves");
    auto* src_info = panel->findChild<QLabel*>("regSourceInfo");
    auto* tgt_info = panel->findChild<QLabel*>("regTargetInfo");
    QVERIFY(!w_->plots()->paused());
    pick->click();
    QVERIFY(w_->plots()->paused());  // the curves stand still while picking
    auto* view = w_->findChild<QtCharts::QChartView*>("curve_abdomen");
    const auto names = w_->plots()->curveNames();
    const int ab = static_cast<int>(std::find(names.begin(), names.end(), "abdomen") - names.begin());
    auto clickAt = [&](double t) {
      const QPoint p = w_->plots()->viewportPosOfTime(ab, t);
      QVERIFY2(p.x() >= 0, "instant outside the window");
      QTest::mouseClick(view->viewport(), Qt::LeftButton, Qt::NoModifier, p);
    };
    // The inhale instant as the source: asked, refused, not taken; still picking the source.
    answer_ = false;
    clickAt(t_in);
    QCOMPARE(questions_.size(), 1);
    QVERIFY2(questions_[0].contains("not an end-exhale"), qPrintable(questions_[0]));
    QVERIFY2(src_info->text().startsWith("not taken"), qPrintable(src_info->text()));
    QVERIFY(std::isnan(w_->plots()->mark(0)));
    // The exhale instant: taken without a question, and marked on the curves.
    clickAt(t_ex);
    QCOMPARE(questions_.size(), 1);
    QVERIFY2(src_info->text().startsWith("t = "), qPrintable(src_info->text()));
    QVERIFY(std::fabs(w_->plots()->mark(0) - t_ex) < 0.2);
    QVERIFY(w_->plots()->markShown(ab, 0));
    // The target at the inhale instant: taken, marked; picking ends and the curves run again.
    clickAt(t_in);
    QCOMPARE(questions_.size(), 1);
    QVERIFY2(tgt_info->text().startsWith("t = "), qPrintable(tgt_info->text()));
    QVERIFY(w_->plots()->markShown(ab, 1));
    QVERIFY(!w_->plots()->pickMode() && !pick->isChecked());
    QVERIFY(!w_->plots()->paused());
    // A result, then a second registration cancelled: the first result is cleared with its map.
    panel->findChild<QComboBox*>("regStrategy")->setCurrentText("euclidean");
    QSignalSpy done(w_.get(), &ui::MainWindow::analysisFinished);
    w_->startRegistration();
    QVERIFY(done.wait(120000));
    QVERIFY(w_->lastRegistration() && w_->showingDistanceMap());
    w_->startRegistration();
    QVERIFY(w_->analysisRunning());
    // Issue 13 §2: Cancel by mouse in the middle of it. Cancel only asks (the worker stops at
    // its next check): the row says "cancelling..." and the event loop keeps running - a 5 ms
    // timer's lateness is measured until the job has ended.
    auto* cancel = w_->findChild<QPushButton*>("jobCancel");
    auto* job_row = w_->findChild<QProgressBar*>("jobProgress");
    QVERIFY(cancel && job_row && cancel->isEnabled());
    QTRY_VERIFY_WITH_TIMEOUT(job_row->value() > 0 || !w_->analysisRunning(), 60000);
    const bool asked = w_->analysisRunning();
    QTest::mouseClick(cancel, Qt::LeftButton);
    if (asked && done.size() == 1) {  // (not finished before the click)
      QCOMPARE(job_row->format(), QString("cancelling..."));
      QVERIFY(!cancel->isEnabled());
    }
    QElapsedTimer clock;
    clock.start();
    qint64 last = 0;
    std::vector<qint64> gaps;
    QTimer tick;
    connect(&tick, &QTimer::timeout, [&] {
      gaps.push_back(clock.elapsed() - last);
      last = clock.elapsed();
    });
    tick.start(5);
    QEventLoop loop;  // (a real loop: QTRY's 10 ms sleeps would add to the lateness)
    connect(w_.get(), &ui::MainWindow::analysisFinished, &loop, &QEventLoop::quit, Qt::QueuedConnection);
    QTimer::singleShot(30000, &loop, &QEventLoop::quit);
    if (done.size() < 2) loop.exec();
    tick.stop();
    QTRY_VERIFY_WITH_TIMEOUT(done.size() == 2, 30000);
    std::sort(gaps.begin(), gaps.end());
    if (!gaps.empty())
      qInfo("cancel -> end of the job %lld ms; event loop meanwhile: median %lld ms, worst %lld ms (%zu ticks)",
            clock.elapsed(), gaps[gaps.size() / 2], gaps.back(), gaps.size());
    // A Cancel that waited for the worker would have frozen the loop for the rest of the
    // iteration (seconds); one display pass is the expected worst (see the job test above).
    QVERIFY2(gaps.empty() || gaps.back() < 250, qPrintable(QString("event loop stalled %1 ms").arg(gaps.back())));
    QTRY_COMPARE_WITH_TIMEOUT(job_row->format(), QString("no background job"), 5000);
    qInfo("second registration: %s", qPrintable(done.at(1).at(1).toString()));
    if (!done.at(1).at(0).toBool()) {  // (a registration may finish before the cancel lands)
      // (the spy hears the worker's signal at once; the window handles it queued)
      QTRY_VERIFY_WITH_TIMEOUT(!w_->lastRegistration(), 5000);
      QVERIFY(!w_->showingDistanceMap());
      QVERIFY(panel->findChild<QCheckBox*>("showDistanceMap") && !panel->findChild<QCheckBox*>("showDistanceMap")->isEnabled());
    }
    // Another source: the picks of this one are gone.
    ui::SimSettings s2;
    s2.seed = 2;
    QVERIFY(w_->connectSimulated(s2));
    QCOMPARE(src_info->text(), QString("not captured"));
    QCOMPARE(tgt_info->text(), QString("not captured"));
    QVERIFY(std::isnan(w_->plots()->mark(0)) && std::isnan(w_->plots()->mark(1)));
    QCOMPARE(w_->registrationSource().validCount(), size_t(0));
  }

  void seekWhilePlayingByMouseAndKeys() {
    // Issue 17 §3: seeking works while playing - a drag of the handle (it snapped back on
    // release), a click on the track, Home/End - with a time readout; the stream time never
    // runs backwards (the engine and the curves see a new segment after a gap).
    const QString d = tmpDir("seek");
    writeSimRecording(d + "/rec", 500);  // 20 s
    QVERIFY(w_->connectRecording(d + "/rec"));
    QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText() == "TRACKING", 30000);
    auto* slider = w_->findChild<QSlider*>("seekSlider");
    auto* readout = w_->findChild<QLabel*>("seekTime");
    QVERIFY(slider && readout && slider->isEnabled());
    QTRY_VERIFY_WITH_TIMEOUT(readout->text().endsWith("/ 0:20.0") || readout->text().endsWith("/ 0:19.9"), 3000);
    QTRY_VERIFY_WITH_TIMEOUT(slider->value() > 60, 10000);
    slider->window()->activateWindow();
    // Drag the handle to 75 % and release, with the button held during the move.
    QStyleOptionSlider opt;
    opt.initFrom(slider);
    opt.orientation = Qt::Horizontal;
    opt.minimum = slider->minimum();
    opt.maximum = slider->maximum();
    opt.sliderPosition = slider->sliderPosition();
    opt.sliderValue = slider->value();
    const QRect handle = slider->style()->subControlRect(QStyle::CC_Slider, &opt, QStyle::SC_SliderHandle, slider);
    const QPoint from = handle.center();
    const int groove = slider->width() - handle.width();
    const QPoint to(handle.width() / 2 + static_cast<int>(0.75 * groove), from.y());
    QTest::mousePress(slider, Qt::LeftButton, Qt::NoModifier, from);
    for (int i = 1; i <= 10; ++i) {
      const QPoint p = from + (to - from) * i / 10;
      QMouseEvent move(QEvent::MouseMove, p, slider->mapToGlobal(p), Qt::NoButton, Qt::LeftButton, Qt::NoModifier);
      QApplication::sendEvent(slider, &move);
    }
    QTest::mouseRelease(slider, Qt::LeftButton, Qt::NoModifier, to);
    QTRY_VERIFY_WITH_TIMEOUT(slider->value() >= 720 && slider->value() <= 800, 1000);
    const double t_before = w_->engine().latest()->t_s;
    QTest::qWait(1500);  // playing on from there, not snapping back
    QVERIFY2(slider->value() >= 750, qPrintable(QString::number(slider->value())));
    QVERIFY2(readout->text().startsWith("0:1"), qPrintable(readout->text()));
    auto after = w_->engine().latest();
    QVERIFY2(after->t_s > t_before, "the stream time ran backwards after a seek");
    // Keys with focus: Home goes to the start, while playing.
    slider->setFocus();
    QTest::keyClick(slider, Qt::Key_Home);
    QTRY_VERIFY_WITH_TIMEOUT(readout->text().startsWith("0:0"), 1000);
    QTest::qWait(300);
    QVERIFY2(slider->value() < 60, qPrintable(QString::number(slider->value())));
    const double t_home = w_->engine().latest()->t_s;
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->t_s > t_home + 0.5, 5000);
    // A click on the track to the right of the handle pages forward (5 %).
    const int v0 = slider->value();
    QTest::mouseClick(slider, Qt::LeftButton, Qt::NoModifier, QPoint(slider->width() - 5, slider->height() / 2));
    QTRY_VERIFY_WITH_TIMEOUT(slider->value() >= v0 + 45, 1000);
    QTest::qWait(600);
    QVERIFY2(slider->value() >= v0 + 45, qPrintable(QString::number(slider->value())));
    // The analysis starts a new segment after the seek and settles again.
    QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText() == "TRACKING", 10000);
  }

  void debugMenuInjectsFaultsAndTheBeamHoldsWithTheirReason() {
    // Issue 16 §1: the workstation uses the monitor's fault injection from a Debug menu, which
    // exists only when asked for (tofgate --fault-injection).
    QVERIFY(!w_->findChild<QMenu*>("debugMenu"));
    QVERIFY(!w_->injectFault(FaultKind::Stall, 1.0));
    w_->enableFaultInjection();
    startSim();
    auto* menu = w_->findChild<QMenu*>("debugMenu");
    auto* stall = w_->findChild<QAction*>("inject_stall");
    auto* unplug = w_->findChild<QAction*>("inject_unplug");
    auto* nan = w_->findChild<QAction*>("inject_nan");
    QVERIFY(menu && stall && unplug && nan);
    QVERIFY(w_->faultInjector());
    auto* beam = w_->findChild<ui::BeamIndicator*>("beamIndicator");
    stall->trigger();
    QVERIFY(w_->statusBar()->currentMessage().contains("Injected fault: stall"));
    QTRY_COMPARE_WITH_TIMEOUT(beam->reason(), QString(describe(GateReason::SourceStalled)), 3000);
    QVERIFY(beam->headline() == "BEAM HOLD");
    w_->screenshot().save(tmpDir("faults") + "/stall.png");
    // After the second, frames come again.
    QTRY_VERIFY_WITH_TIMEOUT(!w_->engine().latest()->frameless, 5000);
    unplug->trigger();
    QTRY_COMPARE_WITH_TIMEOUT(beam->reason(), QString(describe(GateReason::SourceLost)), 3000);
    QTRY_VERIFY_WITH_TIMEOUT(!w_->engine().latest()->frameless, 8000);
    nan->trigger();
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->beam.reason == GateReason::RoiMissing ||
                                 w_->engine().latest()->beam.reason == GateReason::RoiEmpty ||
                                 w_->engine().latest()->beam.reason == GateReason::InvalidSample,
                             3000);
    const auto events = w_->faultInjector()->events();
    QCOMPARE(events.size(), size_t{3});
    QVERIFY(events[0].spec.kind == FaultKind::Stall && events[1].spec.kind == FaultKind::Unplug);
  }

  void pausedPlaybackFreezesTheCurvesAndResumesDrawing() {
    // Issue 17 §3: while playback is paused the curves stand still (they scrolled empty), and
    // after resuming they draw the new frames at once (after a 35 s pause nothing new was
    // drawn for 15 s: the engine's frameless results had run ahead of the frames' time).
    const QString d = tmpDir("pause");
    writeSimRecording(d + "/rec", 400);
    QVERIFY(w_->connectRecording(d + "/rec"));
    QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText() == "TRACKING", 30000);
    auto* play = w_->findChild<QPushButton*>("playPause");
    QVERIFY(play && play->isEnabled());
    QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->sampleCount(0) > 50, 10000);
    QTest::mouseClick(play, Qt::LeftButton);
    QVERIFY(play->isChecked());
    QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText() == "PLAYBACK PAUSED", 2000);
    QTest::qWait(300);
    const double end0 = w_->plots()->viewEnd();
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->frameless, 3000);  // the engine holds
    // ... and says why: paused on purpose, not a stalled camera (a pause is not counted in the
    // duty cycle either - Gate.DutyCycleExcludesPausesAndRestartsOnNewSettings).
    auto* beam = w_->findChild<ui::BeamIndicator*>("beamIndicator");
    QTRY_COMPARE_WITH_TIMEOUT(beam->reason(), QString(describe(GateReason::SourcePaused)), 3000);
    QVERIFY(w_->engine().latest()->beam.reason == GateReason::SourcePaused);
    QTest::qWait(3000);
    QVERIFY2(w_->plots()->viewEnd() < end0 + 0.05, qPrintable(QString("%1 -> %2").arg(end0).arg(w_->plots()->viewEnd())));
    QTest::mouseClick(play, Qt::LeftButton);
    QVERIFY(!play->isChecked());
    // New frames are drawn within a second or two (under load the first redraw may bring
    // several seconds at once: no upper bound on how far it got).
    QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->lastDrawnTime(0) > end0 + 1.0, 5000);
  }

  void unpluggingShowsLostAndRecovers() {
    startSim();
    auto* state = w_->findChild<QLabel*>("sourceState");
    QVERIFY(state);
    w_->setUnplugged(true);
    QTRY_VERIFY_WITH_TIMEOUT(state->text().contains("LOST"), 5000);
    QVERIFY(state->styleSheet().contains("#c62828"));
    // Issue 17 §4: the counter counts while the camera is gone, and the rates say "-".
    QTRY_VERIFY_WITH_TIMEOUT(state->text().contains("no frames for 2.") || state->text().contains("no frames for 3."), 8000);
    auto* stats = w_->findChild<ui::StatusText*>("sourceStats");
    QVERIFY(stats);
    auto plain = [&] { return QString(stats->text()).replace(QChar(0xA0), ' '); };
    QTRY_VERIFY_WITH_TIMEOUT(plain().startsWith("fps -"), 3000);
    QVERIFY2(plain().contains("latency - ms"), qPrintable(plain()));
    w_->setUnplugged(false);
    QTRY_VERIFY_WITH_TIMEOUT(state->text() == "TRACKING", 10000);
    // Issue 17 §6: opening the registration dock narrows the side panel; the stats line wraps
    // between its items instead of being cut.
    QVERIFY(stats->fits());
    auto* dock = w_->findChild<QDockWidget*>("registrationDock");
    QVERIFY(dock);
    dock->show();
    QTRY_VERIFY(dock->isVisible());
    QTest::qWait(300);  // the dock's layout pass
    QVERIFY2(stats->fits(), qPrintable(QString("stats line cut at %1 px: %2").arg(stats->width()).arg(plain())));
    QVERIFY(plain().contains("valid"));
    w_->screenshot().save(tmpDir("dock") + "/registration_dock.png");
    dock->hide();
  }

  void aFullDiskStopsTheRecordingVisiblyAndTheBeamGoesOn() {
    // Issue 16 §6: the disk fills while recording (RLIMIT_FSIZE: no file may grow past 4 KB;
    // SIGXFSZ ignored, so writes fail with EFBIG). The REC indicator says it stopped and why,
    // until the operator presses Record; the curves and the beam go on.
    startSim();
    const QString top = tmpDir("disk_full");
    const QString d = top + "/session";
    QVERIFY(w_->startRecording(d));
    auto* ind = w_->findChild<ui::StatusText*>("recordingIndicator");
    auto* record = w_->findChild<QAction*>("recordAction");
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().status().recorded_frames >= 10, 20000);
    test::FileSizeLimit full(4096);
    QVERIFY(full.active());
    const bool failed = QTest::qWaitFor([&] { return !w_->engine().status().recording_error.empty(); }, 10000);
    full.release();
    QVERIFY(failed);
    QTRY_VERIFY_WITH_TIMEOUT(ind->text().contains("REC STOPPED"), 3000);
    QVERIFY2(ind->text().contains("File too large"), qPrintable(ind->text()));
    const auto kept = w_->engine().status().recorded_frames;
    const auto processed = w_->engine().status().frames_processed;
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().status().frames_processed > processed + 25, 10000);
    QTRY_VERIFY_WITH_TIMEOUT(!w_->engine().latest()->frameless, 3000);  // (not a stall decision)
    QVERIFY(ind->text().contains("REC STOPPED"));  // stays in view
    w_->screenshot().save(top + "/rec_stopped.png");
    QVERIFY(record && record->isChecked());
    record->trigger();  // the operator acknowledges: the recording is closed
    QTRY_VERIFY_WITH_TIMEOUT(ind->text() == "not recording", 3000);
    try {
      RecordingReader rec(d.toStdString());
      QVERIFY2(rec.size() >= kept && rec.size() <= kept + 1, qPrintable(QString("%1 frames, %2 kept").arg(rec.size()).arg(kept)));
      for (size_t k = 0; k < rec.size(); ++k) rec.read(k);  // every kept frame reads
    } catch (const std::exception& e) {
      QFAIL(e.what());
    }
  }

  void recordsTheSession() {
    startSim();
    const QString d = tmpDir("record") + "/session";
    QVERIFY(w_->startRecording(d));
    auto* ind = w_->findChild<ui::StatusText*>("recordingIndicator");
    QTRY_VERIFY_WITH_TIMEOUT(ind->text().contains("REC"), 5000);
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().status().recorded_frames >= 25, 20000);
    w_->stopRecording();
    QTRY_VERIFY_WITH_TIMEOUT(!ind->text().contains("REC"), 5000);
    RecordingReader rec(d.toStdString());
    QVERIFY(rec.size() >= 25);
    // And it plays back in the workstation.
    QVERIFY(w_->connectRecording(d));
    QTRY_VERIFY2_WITH_TIMEOUT(w_->plots()->sampleCount(0) > 5,
                              qPrintable(QString("state '%1', frames processed %2, curves %3")
                                             .arg(w_->sourceStateText())
                                             .arg(w_->engine().status().frames_processed)
                                             .arg(w_->plots()->curveCount())),
                              30000);
    // Pause: the player stops delivering (no new frames processed); resume: it goes on.
    auto* play = w_->findChild<QPushButton*>("playPause");
    QVERIFY(play && play->isEnabled());
    play->click();
    QTest::qWait(300);  // let a frame already in flight through
    const auto frozen = w_->engine().status().frames_processed;
    QTest::qWait(500);
    QCOMPARE(w_->engine().status().frames_processed, frozen);
    QTRY_COMPARE_WITH_TIMEOUT(w_->sourceStateText(), QString("PLAYBACK PAUSED"), 2000);  // not "lost"
    play->click();
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().status().frames_processed > frozen + 3, 10000);
  }

  void stereoCornersOverTheToFSurface() {
    // Issue 15 §5: triangulated corners (here the simulated rig's true exhale corners) over the
    // live simulated patient, moved by camera_from_stereo, coloured by their distance to it.
    const QString d = tmpDir("stereo");
    SimulatedStereoRig rig;
    std::string err;
    QVERIFY(writeWholeFile((d + "/corners.csv").toStdString(), markersCsv(rig.projectedCornersTruth()), &err));
    stereo::writeRigidJson((d + "/camera_from_stereo.json").toStdString(), "camera_from_stereo", rig.tofCameraFromLeft(), "test");
    QVERIFY(writeWholeFile((d + "/bad.json").toStdString(), "{\"camera_from_stereo\": [1, 2]}", &err));
    startSim();
    QString error;
    QVERIFY(!w_->loadStereoCorners(d + "/corners.csv", d + "/bad.json", &error));
    QVERIFY2(error.contains("bad.json"), qPrintable(error));
    QVERIFY(!w_->loadStereoCorners(d + "/missing.csv", "", &error));
    QVERIFY2(error.contains("missing.csv"), qPrintable(error));
    QCOMPARE(w_->surface()->overlayCount(), size_t(0));
    QVERIFY2(w_->loadStereoCorners(d + "/corners.csv", d + "/camera_from_stereo.json", &error), qPrintable(error));
    auto* sv = w_->surface();
    QTRY_VERIFY_WITH_TIMEOUT(sv->overlayCount() == 54 && w_->stereoCornerSummary().contains("median"), 10000);
    // The corners lie on the exhale surface; the live patient breathes (0-15 mm anterior) and
    // the ToF noise is 3 mm per pixel: every corner has a surface under it, within that range.
    std::vector<double> v;
    for (double x : sv->overlayValues())
      if (std::isfinite(x)) v.push_back(x);
    QVERIFY2(v.size() >= 50, qPrintable(w_->stereoCornerSummary()));
    std::sort(v.begin(), v.end());
    const double median = v[v.size() / 2];
    qInfo("%s", qPrintable(w_->stereoCornerSummary()));
    QVERIFY2(median > -6.0 && median < 20.0, qPrintable(w_->stereoCornerSummary()));
    const auto shown = sv->rendersShown();
    QTRY_VERIFY_WITH_TIMEOUT(sv->rendersShown() > shown + 30, 20000);  // a settled view to look at
    QImage shot = w_->screenshot();
    shot.save(d + "/window_with_corners.png");
    w_->clearStereoCorners();
    QTRY_COMPARE_WITH_TIMEOUT(sv->overlayCount(), size_t(0), 5000);
  }

  void gatingModeSwitchKeepsEachModesLimits() {
    // Issue 17 §2: 0-30 % must not become 0-30 mm when the mode changes to amplitude.
    startSim();
    auto* mode = w_->findChild<QComboBox*>("gateMode");
    auto* low = w_->findChild<QDoubleSpinBox*>("gateLow");
    auto* high = w_->findChild<QDoubleSpinBox*>("gateHigh");
    QVERIFY(mode && low && high);
    QCOMPARE(mode->currentText(), QString("amplitude-percent"));
    QCOMPARE(low->value(), 0.0);
    QCOMPARE(high->value(), 30.0);
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest() && w_->engine().latest()->sample("abdomen") &&
                                 w_->engine().latest()->sample("abdomen")->m.valid,
                             20000);
    const double v = w_->engine().latest()->sample("abdomen")->m.height_mm;
    mode->setCurrentText("amplitude");
    QCOMPARE(low->suffix(), QString(" mm"));
    qInfo("amplitude window offered: %.2f .. %.2f mm (signal %.2f mm)", low->value(), high->value(), v);
    QVERIFY2(low->value() > v - 20 && high->value() < v + 20 && high->value() > low->value(),
             "the amplitude window is not in the signal's millimetres");
    low->setValue(v - 1);
    high->setValue(v + 0.5);
    mode->setCurrentText("phase");
    QCOMPARE(low->suffix(), QString(" rad"));
    QVERIFY(low->value() >= 0 && high->value() <= 2 * M_PI && high->value() > low->value());
    mode->setCurrentText("amplitude-percent");
    QCOMPARE(low->value(), 0.0);
    QCOMPARE(high->value(), 30.0);
    mode->setCurrentText("amplitude");
    QCOMPARE(low->value(), std::round((v - 1) * 100) / 100);  // the numbers typed for this mode
    QCOMPARE(high->value(), std::round((v + 0.5) * 100) / 100);
  }

  void applyRefusesAnUnreachableWindowAndTheBeamShowsIt() {
    // Issue 17 §2: an amplitude window the signal never reaches (0-30 "mm" against a 165-176 mm
    // signal) is refused and the engine keeps its window; a reachable one applies, and the beam
    // indicator shows the window in its units.
    startSim();
    auto* mode = w_->findChild<QComboBox*>("gateMode");
    auto* low = w_->findChild<QDoubleSpinBox*>("gateLow");
    auto* high = w_->findChild<QDoubleSpinBox*>("gateHigh");
    auto* apply = w_->findChild<QPushButton*>("gateApply");
    auto* beam = w_->findChild<ui::BeamIndicator*>("beamIndicator");
    QVERIFY(mode && low && high && apply && beam);
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest() && w_->engine().latest()->sample("abdomen") &&
                                 w_->engine().latest()->sample("abdomen")->m.valid,
                             20000);
    const GateConfig before = w_->gateSettings()["abdomen"];
    QVERIFY(before.mode == GateMode::AmplitudePercent);
    QTRY_VERIFY_WITH_TIMEOUT(beam->detail().contains("0-30 %"), 5000);
    const double v = w_->engine().latest()->sample("abdomen")->m.height_mm;
    mode->setCurrentText("amplitude");
    low->setValue(0.0);
    high->setValue(30.0);
    QTest::mouseClick(apply, Qt::LeftButton);
    const GateConfig kept = w_->gateSettings()["abdomen"];
    QVERIFY(kept.mode == GateMode::AmplitudePercent);
    QCOMPARE(kept.high, before.high);
    QVERIFY2(w_->statusBar()->currentMessage().contains("out of reach"),
             qPrintable(w_->statusBar()->currentMessage()));
    // high <= low: refused as well.
    low->setValue(v + 1);
    high->setValue(v - 1);
    QTest::mouseClick(apply, Qt::LeftButton);
    QVERIFY(w_->gateSettings()["abdomen"].mode == GateMode::AmplitudePercent);
    QVERIFY(w_->statusBar()->currentMessage().contains("must be above"));
    // Reachable: applied, and the beam shows it in mm.
    low->setValue(v - 1.0);
    high->setValue(v + 0.5);
    QTest::mouseClick(apply, Qt::LeftButton);
    const GateConfig now = w_->gateSettings()["abdomen"];
    QVERIFY(now.mode == GateMode::Amplitude);
    QCOMPARE(now.low, low->value());
    const QString expect = QString("%1-%2 mm").arg(now.low, 0, 'f', 1).arg(now.high, 0, 'f', 1);
    QTRY_VERIFY2_WITH_TIMEOUT(beam->detail().contains(expect), qPrintable(beam->detail() + " / " + expect), 5000);
    w_->screenshot().save(tmpDir("gate_window") + "/beam_window.png");
  }

  void simulatorSettingsShowEditsUntilAppliedOrReverted() {
    // Issue 17 §1: every settings group says when its values differ from what runs. The
    // simulator's apply when it (re)starts: edited by keyboard, the Source group says so with
    // the values in use; Revert restores them; Apply restarts the simulator with the new ones.
    startSim();
    auto* fps = w_->findChild<QDoubleSpinBox*>("simFps");
    auto* pattern = w_->findChild<QComboBox*>("simPattern");
    auto* edited = w_->findChild<QLabel*>("simEdited");
    auto* revert = w_->findChild<QPushButton*>("simRevert");
    auto* apply = w_->findChild<QPushButton*>("simApply");
    QVERIFY(fps && pattern && edited && revert && apply);
    QVERIFY(!edited->isVisible() && !apply->isEnabled() && !revert->isEnabled());
    const double applied = fps->value();
    fps->setFocus();
    fps->selectAll();
    QTest::keyClicks(fps, "15");
    QCOMPARE(fps->value(), 15.0);
    QTRY_VERIFY_WITH_TIMEOUT(edited->isVisible(), 2000);
    QVERIFY2(edited->text().contains("not applied") && edited->text().contains(QString("%1 fps").arg(applied, 0, 'f', 0)),
             qPrintable(edited->text()));
    QVERIFY(apply->isEnabled() && revert->isEnabled());
    QTest::mouseClick(revert, Qt::LeftButton);
    QCOMPARE(fps->value(), applied);
    QVERIFY(!edited->isVisible() && !revert->isEnabled());
    // Edited and applied: the simulator restarts at the new rate, and nothing differs.
    fps->setFocus();
    fps->selectAll();
    QTest::keyClicks(fps, "15");
    QTRY_VERIFY_WITH_TIMEOUT(edited->isVisible(), 2000);
    QTest::mouseClick(apply, Qt::LeftButton);
    QVERIFY2(!edited->isVisible(), qPrintable(edited->text()));
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().status().fps_measured > 12 && w_->engine().status().fps_measured < 18, 15000);
    // Disconnected, nothing runs: nothing to differ from.
    pattern->setCurrentText(pattern->currentText() == "switch" ? "mixed" : "switch");
    QVERIFY(edited->isVisible());
    w_->disconnectSource();
    QVERIFY(!edited->isVisible());
  }

  void gatingPanelShowsEditsUntilAppliedOrReverted() {
    // Issue 17 §1: the gating group says when its controls differ from what the engine gates
    // with, and Revert brings back the applied values.
    startSim();
    auto* high = w_->findChild<QDoubleSpinBox*>("gateHigh");
    auto* edited = w_->findChild<QLabel*>("gateEdited");
    auto* revert = w_->findChild<QPushButton*>("gateRevert");
    auto* apply = w_->findChild<QPushButton*>("gateApply");
    QVERIFY(high && edited && revert && apply);
    w_->findChild<QComboBox*>("gateRoi")->setCurrentText("abdomen");
    QVERIFY(!edited->isVisible() && !revert->isEnabled());
    const double applied = high->value();
    high->setFocus();
    high->selectAll();
    QTest::keyClicks(high, QString::number(applied > 20 ? 20 : 25));
    QVERIFY(std::fabs(high->value() - applied) > 1);
    QTRY_VERIFY_WITH_TIMEOUT(edited->isVisible(), 2000);
    QVERIFY2(edited->text().contains("not applied") && edited->text().contains("abdomen"), qPrintable(edited->text()));
    QVERIFY(revert->isEnabled());
    w_->grab().save(tmpDir("gate_edited") + "/window.png");  // to look at
    QTest::mouseClick(revert, Qt::LeftButton);
    QCOMPARE(high->value(), applied);
    QVERIFY(!edited->isVisible() && !revert->isEnabled());
    // Edited again and applied: nothing differs any more.
    high->setFocus();
    high->selectAll();
    QTest::keyClicks(high, QString::number(applied > 20 ? 20 : 25));
    QTRY_VERIFY_WITH_TIMEOUT(edited->isVisible(), 2000);
    QTest::mouseClick(apply, Qt::LeftButton);
    QVERIFY2(!edited->isVisible(), qPrintable(edited->text()));
    QVERIFY(!revert->isEnabled());
    // Issue 17 §2: an amplitude window relative to the end-exhale baseline, in mm; the beam
    // indicator says so.
    auto* mode = w_->findChild<QComboBox*>("gateMode");
    mode->setCurrentText("amplitude-baseline");
    QCOMPARE(high->suffix(), QString(" mm"));
    QVERIFY(w_->findChild<QDoubleSpinBox*>("gateLow")->value() < 0 && high->value() > 0);  // about end-exhale
    QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->gatingFor("abdomen")->analysis.settled, 40000);
    QTest::mouseClick(apply, Qt::LeftButton);
    QVERIFY2(!edited->isVisible(), qPrintable(edited->text()));
    auto* beam = w_->findChild<ui::BeamIndicator*>("beamIndicator");
    QTRY_VERIFY_WITH_TIMEOUT(beam->detail().contains("from end-exhale"), 3000);
  }

  void wheelOverTheSidePanelChangesNoSetting() {
    // Issue 17 §1: the wheel over an unfocused control scrolls the panel; the control keeps its
    // value. Events go through QApplication::notify as a real wheel does (focus policy first).
    startSim();
    w_->resize(1500, 600);  // short enough for the side panel to scroll
    auto* mode = w_->findChild<QComboBox*>("gateMode");
    auto* high = w_->findChild<QDoubleSpinBox*>("gateHigh");
    auto* panel = w_->findChild<QScrollArea*>("sidePanel");
    QVERIFY(mode && high && panel);
    QTRY_VERIFY_WITH_TIMEOUT(panel->verticalScrollBar()->maximum() > 0, 5000);
    QVERIFY(mode->focusPolicy() == Qt::StrongFocus && high->focusPolicy() == Qt::StrongFocus);
    w_->activateWindow();
    w_->surface()->setFocus();
    const int mode0 = mode->currentIndex();
    const double high0 = high->value();
    auto wheel = [](QWidget* target, int delta) {
      const QPoint local = target->rect().center();
      QWheelEvent ev(QPointF(local), QPointF(target->mapToGlobal(local)), QPoint(), QPoint(0, delta), Qt::NoButton,
                     Qt::NoModifier, Qt::NoScrollPhase, false);
      QApplication::sendEvent(target, &ev);
    };
    panel->verticalScrollBar()->setValue(0);
    for (int i = 0; i < 3; ++i) {
      wheel(mode, -120);
      wheel(high, -120);
      wheel(high->findChild<QLineEdit*>(), -120);  // the spin box's own editor
    }
    QCOMPARE(mode->currentIndex(), mode0);
    QCOMPARE(high->value(), high0);
    QVERIFY2(!mode->hasFocus() && !high->hasFocus(), "the wheel gave a control the focus");
    QVERIFY2(panel->verticalScrollBar()->value() > 0, "the wheel did not scroll the panel");
    // Focused (clicked or tabbed into), the control takes the wheel as usual.
    high->setFocus();
    QTRY_VERIFY(high->hasFocus());
    wheel(high, 120);
    QVERIFY(high->value() > high0);
  }

  void statusStaysInViewWhileThePanelScrolls() {
    // Issue 17 §1: scrolling the side panel to reach Source or Gating must not take the source
    // state, the beam, the REC indicator or the job's Cancel out of view.
    startSim();
    w_->resize(1500, 600);  // short enough for the side panel to scroll
    auto* panel = w_->findChild<QScrollArea*>("sidePanel");
    QVERIFY(panel);
    QTRY_VERIFY_WITH_TIMEOUT(panel->verticalScrollBar()->maximum() > 0, 5000);
    const char* names[] = {"sourceState", "beamIndicator", "recordingIndicator", "jobCancel", "jobProgress"};
    for (int pos : {0, panel->verticalScrollBar()->maximum()}) {
      panel->verticalScrollBar()->setValue(pos);
      QApplication::processEvents();
      for (const char* n : names) {
        auto* wdg = w_->findChild<QWidget*>(n);
        QVERIFY2(wdg, n);
        QVERIFY2(!panel->isAncestorOf(wdg), n);  // not inside what scrolls
        QVERIFY2(wdg->isVisible() && !wdg->visibleRegion().isEmpty(), n);
        const QRect r(wdg->mapTo(w_.get(), QPoint(0, 0)), wdg->size());
        QVERIFY2(w_->rect().contains(r), n);
      }
    }
    // The settings further down are still reachable by scrolling.
    auto* mode = w_->findChild<QComboBox*>("gateMode");
    QVERIFY(mode && panel->isAncestorOf(mode));
    w_->screenshot().save(tmpDir("status") + "/status_fixed_panel_scrolled.png");
  }

  // Issue 14 §8: the tracker beside the simulated patient, by mouse on the panel: its state,
  // the trajectory plot filling, the export in three formats, disconnect back to NO TRACKER.
  void trackerPanelConnectsPlotsAndExports() {
    startSim();
    auto* dock = w_->findChild<QDockWidget*>("trackerDock");
    QVERIFY(dock);
    auto* panel = w_->trackerPanel();
    QVERIFY(panel);
    auto* kind = w_->findChild<QComboBox*>("trackerKind");
    QVERIFY(kind && kind->currentData().toString() == "sim");
    auto* connect_btn = w_->findChild<QPushButton*>("trackerConnect");
    QVERIFY(connect_btn);
    // The tracker is chosen in the Source panel beside the depth source, dock closed.
    QVERIFY(!dock->isVisible() && !dock->isAncestorOf(connect_btn));
    auto* source_box = w_->findChild<QWidget*>("trackerSourceBox");
    QVERIFY(source_box && source_box->isVisible() && source_box->isAncestorOf(connect_btn));
    QVERIFY(w_->findChild<QPushButton*>("connectSim")->parentWidget() == source_box->parentWidget());
    dock->show();
    QTest::mouseClick(connect_btn, Qt::LeftButton);
    QTRY_VERIFY_WITH_TIMEOUT(panel->stateText().startsWith("TRACKING") || panel->stateText().startsWith("MARKER OUT OF VIEW"),
                             15000);
    QVERIFY2(!panel->stateText().startsWith("TRACKING: 0"), qPrintable(panel->stateText()));
    // The dock repeats the state the Source panel shows.
    auto* dock_state = w_->findChild<QLabel*>("trackerDockState");
    QVERIFY(dock_state && dock->isAncestorOf(dock_state));
    QTRY_COMPARE(dock_state->text(), panel->stateText());
    QVERIFY2(panel->calibrationText().contains("true calibration"), qPrintable(panel->calibrationText()));
    QTRY_VERIFY_WITH_TIMEOUT(panel->selectMarker("Marker10"), 10000);
    // > 8 s of the marker at 5 Hz: more than one breath, each point a tracker sample at its own
    // time (not the value held over the ToF frames between samples: no staircase).
    QTRY_VERIFY_WITH_TIMEOUT(panel->plottedPoints() > 40, 30000);
    QCOMPARE(panel->plottedMarker(), QString("Marker10"));
    {
      const std::vector<double> t = panel->plottedTimes();
      double min_dt = 1e9;
      for (size_t i = 1; i < t.size(); ++i) min_dt = std::min(min_dt, t[i] - t[i - 1]);
      QVERIFY2(min_dt > 0.05, qPrintable(QString("two points %1 s apart: frame times, not sample times").arg(min_dt)));
      QVERIFY2(t.back() > -1.0 && t.front() < -7.0, qPrintable(QString("%1 .. %2 s").arg(t.front()).arg(t.back())));
    }
    // The AP channel breathes (a few mm), in the table frame.
    auto* view = w_->findChild<QtCharts::QChartView*>("trackerPlot");
    QVERIFY(view);
    auto* ap = qobject_cast<QtCharts::QLineSeries*>(view->chart()->series().value(0));
    QVERIFY(ap && ap->name() == "AP");
    double lo = 1e9, hi = -1e9;
    for (const QPointF& p : ap->points()) lo = std::min(lo, p.y()), hi = std::max(hi, p.y());
    QVERIFY2(hi - lo > 1.0 && hi - lo < 40.0, qPrintable(QString("AP range %1 mm").arg(hi - lo)));
    const QString d = tmpDir("tracker");
    for (const char* ext : {"png", "svg", "pdf"}) {
      QString err;
      const QString f = d + "/trajectory." + ext;
      QVERIFY2(panel->exportImage(f, QSize(1200, 500), &err), qPrintable(err));
      QVERIFY(QFileInfo(f).size() > 1000);
    }
    w_->screenshot().save(d + "/tracker_panel.png");
    // A captured registration frame carries the tracker's markers (ids 2001...) as landmarks.
    QVERIFY(w_->captureRegistrationFrame(false));
    int tracker_markers = 0;
    for (const Marker& m : w_->registrationMarkers(false)) tracker_markers += m.id >= 2001 && m.id < 3000;
    QVERIFY2(tracker_markers >= 10, qPrintable(QString("%1 tracker markers").arg(tracker_markers)));
    QTest::mouseClick(w_->findChild<QPushButton*>("trackerDisconnect"), Qt::LeftButton);
    QCOMPARE(panel->stateText(), QString("NO TRACKER"));
    QVERIFY(!w_->engine().status().has_tracker);
    // The ToF stream goes on.
    QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText() == "TRACKING", 5000);
  }

  // Issue 14 §5, §6, §8: the calibration captured live on the simulated patient and tracker,
  // by mouse, against the simulator's truth; the markers' AP channels in the gating panel, gated
  // like an ROI; markers out of view greyed with their reason in the 3-D view.
  void trackerCalibrationCaptureGatingAndGreyedMarkers() {
    const QString d = tmpDir("calibration");
    QSettings().setValue("recording/dir", d);
    startSim();
    auto* dock = w_->findChild<QDockWidget*>("trackerDock");
    QVERIFY(dock);
    dock->show();
    auto* panel = w_->trackerPanel();
    QTest::mouseClick(w_->findChild<QPushButton*>("trackerConnect"), Qt::LeftButton);
    QTRY_VERIFY_WITH_TIMEOUT(panel->stateText().startsWith("TRACKING") || panel->stateText().startsWith("MARKER OUT OF VIEW"),
                             15000);
    const auto truth = w_->engine().trackerCalibration();  // the simulator's, in use until Use
    QVERIFY(truth.has_value());
    auto* use = w_->findChild<QPushButton*>("trackerCaptureUse");
    QVERIFY(use && !use->isEnabled());  // nothing captured yet
    // 20 s of breathing, typed into the box.
    auto* secs = w_->findChild<QSpinBox*>("trackerCaptureSeconds");
    QVERIFY(secs);
    secs->setFocus();
    secs->selectAll();
    QTest::keyClicks(secs, "20");
    QCOMPARE(secs->value(), 20);
    QTest::mouseClick(w_->findChild<QPushButton*>("trackerCapture"), Qt::LeftButton);
    QVERIFY2(w_->calibrationCaptureRunning(), qPrintable(panel->captureText()));
    // While capturing: the sheets the ToF image shows, the markers the tracker sees.
    QTRY_VERIFY_WITH_TIMEOUT(panel->captureText().startsWith("Capturing:"), 5000);
    QRegularExpression sheets_re("(\\d+) marker sheets in the ToF image, (\\d+) tracker markers seen");
    QTRY_VERIFY_WITH_TIMEOUT(sheets_re.match(panel->captureText()).hasMatch() &&
                                 sheets_re.match(panel->captureText()).captured(1).toInt() >= 6,
                             10000);
    w_->screenshot().save(d + "/capturing.png");
    // Meanwhile the gating panel lists the markers' AP channels; gate on one (amplitude, the
    // window proposed from its own breathing: a millimetre window of the marker's AP).
    auto* roi = w_->findChild<QComboBox*>("gateRoi");
    QVERIFY(roi);
    QTRY_VERIFY_WITH_TIMEOUT(roi->findText("Marker10_ap") >= 0, 10000);
    roi->setCurrentIndex(roi->findText("Marker10_ap"));
    auto* mode = w_->findChild<QComboBox*>("gateMode");
    mode->setCurrentText("amplitude");
    QTest::qWait(300);
    QTest::mouseClick(w_->findChild<QPushButton*>("gateApply"), Qt::LeftButton);
    QVERIFY(w_->gateSettings().count("Marker10_ap") && w_->gateSettings().at("Marker10_ap").mode == GateMode::Amplitude);
    const double lo = w_->gateSettings().at("Marker10_ap").low, hi = w_->gateSettings().at("Marker10_ap").high;
    bool gated = false;
    QTRY_VERIFY_WITH_TIMEOUT(([&] {
                               const ResultPtr r = w_->engine().latest();
                               const RoiGating* g = r ? r->gatingFor("Marker10_ap") : nullptr;
                               gated = g && g->gated;
                               return gated;
                             }()),
                             5000);
    // Markers the tracker does not see now are grey, labelled with the reason (the simulated
    // tracker loses a marker now and then: field of view, tilt, occlusion).
    auto* sv = w_->surface();
    QTRY_VERIFY_WITH_TIMEOUT(sv->greyedMarkerCount() > 0, 60000);
    const QString label = QString::fromStdString(sv->greyedLabels().front());
    QVERIFY2(label.startsWith("Marker") && (label.contains("out of view") || label.contains("missing")), qPrintable(label));
    w_->screenshot().save(d + "/greyed_marker.png");
    // The capture ends by itself and calibrates on the background job.
    QTRY_VERIFY_WITH_TIMEOUT(panel->captureText().startsWith("Calibrated") || panel->captureText().startsWith("Calibration failed"),
                             120000);
    QVERIFY2(panel->captureText().startsWith("Calibrated"), qPrintable(panel->captureText()));
    QVERIFY(use->isEnabled());
    QVERIFY(w_->engine().trackerCalibration()->lag_s == truth->lag_s);  // not in use before Use
    QTest::mouseClick(use, Qt::LeftButton);
    const auto found = w_->engine().trackerCalibration();
    QVERIFY(found && found->fre_mm >= 0);
    const Eigen::Isometry3d delta = truth->camera_from_tracker.inverse() * found->camera_from_tracker;
    const double rot_deg = Eigen::AngleAxisd(delta.linear()).angle() * 180.0 / M_PI;
    const double trans_mm = 1e3 * (found->camera_from_tracker.translation() - truth->camera_from_tracker.translation()).norm();
    const double lag_ms = 1e3 * (found->lag_s - truth->lag_s);
    std::fprintf(stderr, "live calibration capture: rotation %.3f deg, translation %.2f mm, lag %+.2f ms, FRE %.2f TRE %.2f\n",
                 rot_deg, trans_mm, lag_ms, found->fre_mm, found->tre_mm);
    QVERIFY2(rot_deg <= 0.2, qPrintable(QString::number(rot_deg)));
    QVERIFY2(trans_mm <= 1.0, qPrintable(QString::number(trans_mm)));
    QVERIFY2(std::abs(lag_ms) <= 5.0, qPrintable(QString::number(lag_ms)));  // the live time base, not the recording's
    // The patient's own skin markers come off when the tracker's sheets go on: merged with them
    // they gave FRE 2.07 mm, TRE 2.45 mm.
    QVERIFY2(found->fre_mm < 0.6 && found->tre_mm < 1.0, qPrintable(QString("FRE %1 TRE %2").arg(found->fre_mm).arg(found->tre_mm)));
    QVERIFY2(w_->trackerPanel()->calibrationText().startsWith("FRE"), qPrintable(w_->trackerPanel()->calibrationText()));
    QVERIFY(QFileInfo::exists(d) && !QDir(d).entryList({"calibration-*"}, QDir::Dirs).isEmpty());
    const QString rec = d + "/" + QDir(d).entryList({"calibration-*"}, QDir::Dirs).front();
    QVERIFY(QFileInfo::exists(rec + "/tracker.csv") && QFileInfo::exists(rec + "/calibration_captured.json"));
    QVERIFY(w_->saveCapturedCalibration(d + "/saved.json"));
    const TrackerCalibration back = readTrackerCalibration((d + "/saved.json").toStdString());
    QVERIFY(std::abs(back.lag_s - found->lag_s) < 1e-6);  // 10 significant digits: 0.1 us at 1234 s
    QVERIFY(back.camera_from_tracker.isApprox(found->camera_from_tracker, 1e-8));
    // The marker channel stays gated with the captured calibration; its window is in the AP's mm.
    QVERIFY2(hi > lo && lo > 50 && hi < 600, qPrintable(QString("%1 .. %2").arg(lo).arg(hi)));
    w_->screenshot().save(d + "/calibrated.png");
  }

  void aboutBoxNamesTheVersionAndTheGitCommit() {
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

  void headlessScreenshotIsNotBlank() {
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
};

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
      qInfo("slow event %d to %s '%s': %lld ms", type, o->metaObject()->className(), qPrintable(o->objectName()), t.elapsed());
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

#include "test_gui.moc"
