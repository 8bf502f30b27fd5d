// Workstation GUI tests: ROIs drawn and moved by mouse, markers placed in the image and picked
// on the surface, stereo corners over the ToF surface.
#include "gui_test.h"

void GuiTest::drawingAnRoiChangesTheEngineRoiSet() {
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
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->samples.size() == 3 && w_->engine().latest()->samples[2].m.valid,
                           10000);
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

void GuiTest::movingAnRoiStartsANewSegmentAndRestartsItsAnalysis() {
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

void GuiTest::markersPlacedInTheImageAndPickedOnTheSurface() {
  // A recording without simulated markers, so every marker seen is the operator's.
  const QString d = tmpDir("markers");
  writeSimRecording(d + "/rec", 100);
  QVERIFY(w_->connectRecording(d + "/rec"));
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK - TRACKING"), 30000);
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

void GuiTest::stereoCornersOverTheToFSurface() {
  // Issue 15 §5: triangulated corners (here the simulated rig's true exhale corners) over the
  // live simulated patient, moved by camera_from_stereo, coloured by their distance to it.
  const QString d = tmpDir("stereo");
  SimulatedStereoRig rig;
  std::string err;
  QVERIFY(writeWholeFile((d + "/corners.csv").toStdString(), markersCsv(rig.projectedCornersTruth()), &err));
  stereo::writeRigidJson((d + "/camera_from_stereo.json").toStdString(), "camera_from_stereo", rig.tofCameraFromLeft(),
                         "test");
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

namespace {
/// Every gate decision of one ROI, from the engine thread.
class DecisionLog : public GateOutput {
 public:
  explicit DecisionLog(std::string roi) : roi_(std::move(roi)) {}
  std::string name() const override { return "test log"; }
  void publish(const GateSample& s) override {
    if (s.roi != roi_) return;
    std::lock_guard<std::mutex> lk(mu_);
    all_.push_back(s);
  }
  std::vector<GateSample> since(double t0) const {
    std::lock_guard<std::mutex> lk(mu_);
    std::vector<GateSample> out;
    for (const GateSample& s : all_)
      if (s.t_s >= t0) out.push_back(s);
    return out;
  }
  bool everOn() const {
    std::lock_guard<std::mutex> lk(mu_);
    return std::any_of(all_.begin(), all_.end(), [](const GateSample& s) { return s.beam_on; });
  }

 private:
  std::string roi_;
  mutable std::mutex mu_;
  std::vector<GateSample> all_;
};
}  // namespace

// Issue 30 §2: drawing, moving and deleting another ROI restarts only that ROI's signal - the
// gated abdomen's signal never breaks and its beam never holds for "no valid signal" or
// "settling" (each edit held it for 6-7.5 s: every ROI's signal restarted).
void GuiTest::editingAnotherRoiDoesNotHoldTheGatedRoisBeam() {
  startSim();
  auto log = std::make_shared<DecisionLog>("abdomen");
  w_->engine().addGateOutput(log);
  QTRY_VERIFY_WITH_TIMEOUT(log->everOn(), 60000);  // the abdomen's analysis has settled: the beam opens
  auto* amp = w_->findChild<ui::AmplitudeView*>("amplitudeView");
  QTRY_VERIFY_WITH_TIMEOUT(amp->rois().size() == 2, 10000);
  const double t_edit = w_->engine().latest()->t_s;
  auto drag = [&](QPointF p0, QPointF p1) {
    const QPoint u = amp->toWidget(p0).toPoint(), v = amp->toWidget(p1).toPoint();
    QTest::mousePress(amp, Qt::LeftButton, Qt::NoModifier, u);
    QTest::mouseMove(amp, (u + v) / 2);
    QTest::mouseMove(amp, v);
    QTest::mouseRelease(amp, Qt::LeftButton, Qt::NoModifier, v);
  };
  // Draw roi1, wait until its own signal is valid.
  amp->setMode(ui::AmplitudeView::Mode::DrawRect);
  drag(QPointF(30, 30), QPointF(70, 60));
  auto roi1Valid = [&] {
    auto r = w_->engine().latest();
    const RoiSample* s = r ? r->sample("roi1") : nullptr;
    return s && s->m.valid;
  };
  QTRY_VERIFY_WITH_TIMEOUT(roi1Valid(), 15000);
  // Move it (a drag inside it in Select mode), then delete it.
  amp->setMode(ui::AmplitudeView::Mode::Select);
  const std::uint64_t v_before_move = w_->engine().latest()->roi_version;
  drag(QPointF(50, 45), QPointF(58, 50));
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->roi_version > v_before_move, 5000);
  QTRY_VERIFY_WITH_TIMEOUT(roi1Valid(), 15000);
  amp->setFocus();
  QTest::keyClick(amp, Qt::Key_Delete);
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->rois.size() == 2, 5000);
  QVERIFY(waitFramesProcessed(50));  // 2 s on the simulated patient after the last edit
  const std::vector<GateSample> after = log->since(t_edit);
  QVERIFY2(after.size() > 50, qPrintable(QString("%1 decisions").arg(after.size())));  // > 2 s at 25 fps
  int broken = 0;
  QString first;
  for (const GateSample& s : after) {
    const bool bad = !std::isfinite(s.value_mm) || s.reason == GateReason::NotSettled ||
                     s.reason == GateReason::InvalidSample || s.reason == GateReason::RoiMissing ||
                     s.reason == GateReason::RoiEmpty || s.reason == GateReason::TooFewPoints;
    if (bad && broken++ == 0) first = QString("t %1 s: %2").arg(s.t_s, 0, 'f', 2).arg(describe(s.reason));
  }
  QVERIFY2(broken == 0, qPrintable(QString("%1 of %2 abdomen decisions broken after the edits, first %3")
                                       .arg(broken)
                                       .arg(after.size())
                                       .arg(first)));
}
