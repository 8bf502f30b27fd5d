// Workstation GUI tests: background jobs (responsiveness, Cancel), the offline analysis and the
// registration workflow (capture, picking on the curves, phase check).
#include "gui_test.h"

namespace {
// What "the event loop froze" means in these tests: the timer not served for a second. A
// responsive loop is late by one display pass (25-60 ms under Mesa's llvmpipe); the two
// failures these tests guard against - a job on the GUI thread, a Cancel that joins the worker -
// stop it for seconds. Latency figures are measured in make bench, not asserted here.
constexpr qint64 kFreezeMs = 1000;
}  // namespace

void GuiTest::staysResponsiveWhileALongJobRuns() {
  // A recording to analyse on the worker.
  const QString d = tmpDir("job");
  writeSimRecording(d + "/rec", 1200);
  // Live source: the recording played back in real time. A real camera costs the host little
  // CPU; the simulator's ray caster (~20 % of a core here) would measure the test bed instead.
  QVERIFY(w_->connectRecording(d + "/rec"));
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK - TRACKING"), 30000);
  QVERIFY(waitRendersShown(10));  // steady state: the 3-D view's first draws (shader set-up) are done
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
  // Responsive: the loop kept serving the timer all through the job - no freeze (the analysis
  // on the GUI thread would stop it for the whole job, seconds). Its latency figures are a
  // timing, measured in make bench (tofgate_bench_display, "background job" table).
  QVERIFY2(worst < kFreezeMs, qPrintable(QString("event loop froze for %1 ms").arg(worst)));
  QFile out(d + "/signals.csv");
  QVERIFY(out.open(QIODevice::ReadOnly));
  QCOMPARE(out.readAll().count(QByteArray("\n")), 1201);
}

void GuiTest::analysisOfARecordingUsesTheOperatorsRois() {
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

// Issue 5 / issue 4: registration launched from the GUI runs on a worker with progress.
void GuiTest::registrationOfTwoCapturedFramesRunsOnAWorker() {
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
  // Issue 30 §9: the dock says what runs now (it said "Registration cancelled" from before).
  auto* result = w_->findChild<QLabel*>("regResult");
  QVERIFY2(result->text().startsWith("Registering (dynamic-markers)"), qPrintable(result->text()));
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
  QVERIFY(waitFramesProcessed(12));                // live frames keep coming ...
  QCOMPARE(w_->surface()->rendersShown(), shown);  // ... the view stays paused on the map
  w_->surface()->snapshot().save(tmpDir("registration") + "/distance_map.png");
  map_box->setChecked(false);
  QTRY_VERIFY_WITH_TIMEOUT(w_->surface()->rendersShown() > shown + 2, 5000);  // live again
  QVERIFY(!w_->surface()->showingDistanceMap());
}

void GuiTest::registrationFramesPickedOnTheCurves() {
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
  QVERIFY(w_->plots()->pickMode());                                     // now the target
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

void GuiTest::pickingScrollsBackOnlyOverKeptFrames() {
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
  QVERIFY2(lo - 4 > now_s - 8 - 2.5,
           qPrintable(QString("the view reaches back to %1 s at %2 s").arg(lo - 4).arg(now_s)));
  QVERIFY(hi >= lo);
  // Scroll to the oldest view by keyboard (Home on the focused scroll bar) and wait: live
  // frames keep coming, the kept ones must not move.
  auto* scroll = w_->findChild<QScrollBar*>("signalScroll");
  QVERIFY(scroll && scroll->isEnabled());
  scroll->setFocus();
  QTest::keyClick(scroll, Qt::Key_Home);
  QTRY_VERIFY(std::fabs(w_->plots()->viewEnd() - lo) < 0.11);
  QVERIFY(waitFramesProcessed(60));  // 2-3 s of live frames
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

void GuiTest::registrationPickingPausesMarksChecksThePhaseAndClears() {
  // Issue 17 §5: picking holds the curves still and marks the picked instants; a source must
  // lie near an end-exhale and a target near an end-inhale (else the operator is asked);
  // Cancel clears the previous result; another source clears the picks.
  startSim();
  QTRY_VERIFY_WITH_TIMEOUT(
      w_->engine().latest()->gatingFor("abdomen") && w_->engine().latest()->gatingFor("abdomen")->analysis.settled,
      40000);
  // Watch the abdomen for two breaths: instants near its end-exhale and end-inhale levels.
  // (Until both are seen, sampled as the results come; the levels of the analysis then.)
  double t_ex = NAN, t_in = NAN, last_t = -INFINITY;
  const BreathingState an = w_->engine().latest()->gatingFor("abdomen")->analysis;
  const bool seen = QTest::qWaitFor(
      [&] {
        auto r = w_->engine().latest();
        const RoiSample* smp = r->sample("abdomen");
        if (!smp || !smp->m.valid || !(r->t_s > last_t)) return false;
        last_t = r->t_s;
        const double f = (smp->m.height_mm - an.end_exhale_mm) / (an.end_inhale_mm - an.end_exhale_mm);
        if (f < 0.1 && std::isnan(t_ex)) t_ex = r->t_s;
        if (f > 0.9 && std::isnan(t_in)) t_in = r->t_s;
        return std::isfinite(t_ex) && std::isfinite(t_in);
      },
      30000);
  QVERIFY2(seen, "no end-exhale / end-inhale instant seen");
  QVERIFY(waitFramesProcessed(25));  // both instants well inside the curves' drawn window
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
  // timer's gaps are recorded until the job has ended.
  auto* cancel = w_->findChild<QPushButton*>("jobCancel");
  auto* job_row = w_->findChild<QProgressBar*>("jobProgress");
  QVERIFY(cancel && job_row && cancel->isEnabled());
  QTRY_VERIFY_WITH_TIMEOUT(job_row->value() > 0 || !w_->analysisRunning(), 60000);
  // (Asked well before its end: the job cannot finish by itself while the click is handled.)
  const bool asked = w_->analysisRunning() && job_row->value() < job_row->maximum() * 8 / 10;
  // The event loop's gaps from before the click: a Cancel that waited for the worker would
  // show as one gap as long as the rest of the job.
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
  QTest::mouseClick(cancel, Qt::LeftButton);
  if (asked) {
    // Cancel only asked: when the click returned the worker had not reported yet (it reports
    // on its own thread, straight to the spy - a Cancel that joined it would return after
    // its analysisFinished), and the row says so.
    QCOMPARE(done.size(), 1);
    QCOMPARE(job_row->format(), QString("cancelling..."));
    QVERIFY(!cancel->isEnabled());
  }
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
  // iteration (seconds). The latency figures: make bench (tofgate_bench_display).
  // (The message is built even when the check holds: no gaps.back() of an empty vector - the
  // job may have ended before the first tick; that crashed the test with SIGSEGV.)
  const qint64 worst_gap = gaps.empty() ? 0 : gaps.back();
  QVERIFY2(worst_gap < kFreezeMs, qPrintable(QString("event loop froze %1 ms").arg(worst_gap)));
  QTRY_COMPARE_WITH_TIMEOUT(job_row->format(), QString("no background job"), 5000);
  qInfo("second registration: %s", qPrintable(done.at(1).at(1).toString()));
  if (!done.at(1).at(0).toBool()) {  // (a registration may finish before the cancel lands)
    // (the spy hears the worker's signal at once; the window handles it queued)
    QTRY_VERIFY_WITH_TIMEOUT(!w_->lastRegistration(), 5000);
    QVERIFY(!w_->showingDistanceMap());
    QVERIFY(panel->findChild<QCheckBox*>("showDistanceMap") &&
            !panel->findChild<QCheckBox*>("showDistanceMap")->isEnabled());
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
