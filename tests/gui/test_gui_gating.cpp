// Workstation GUI tests: the beam indicator and gating panel (band, fail-safe holds, mode
// switches, refused windows, pending edits), injected faults from the debug menu.
#include "gui_test.h"

// Issue 6 §5: the beam indicator, the gating window on the curve, settings per ROI, and the
// fail-safe hold with its reason when the camera is unplugged.
void GuiTest::beamIndicatorGatingBandAndFailSafeHold() {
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
  for (auto& [a, b] : plots->beamOnSpans(ab))
    QVERIFY(a <= b && a >= now_s - plots->windowSeconds() - 1 && b <= now_s + 1);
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
  // Unplugged: the beam holds, with the reason. (How fast: the stall timeout, 82-84 ms p99 in
  // make bench's tofgate_bench_faults - a timing, so not asserted here.)
  w_->setUnplugged(true);
  QTRY_VERIFY_WITH_TIMEOUT(!beam->beamOn(), 5000);
  QTRY_VERIFY_WITH_TIMEOUT(
      beam->reason() == describe(GateReason::SourceLost) || beam->reason() == describe(GateReason::SourceStalled),
      3000);
  w_->screenshot().save(bd + "/beam_hold.png");
  w_->setUnplugged(false);
}

void GuiTest::debugMenuInjectsFaultsAndTheBeamHoldsWithTheirReason() {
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

void GuiTest::gatingModeSwitchKeepsEachModesLimits() {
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

void GuiTest::applyRefusesAnUnreachableWindowAndTheBeamShowsIt() {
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
  QVERIFY2(w_->statusBar()->currentMessage().contains("out of reach"), qPrintable(w_->statusBar()->currentMessage()));
  // The reason also stands in the panel, beside the button (the status bar is far from it).
  auto* edited = w_->findChild<QLabel*>("gateEdited");
  QVERIFY(edited);
  QVERIFY2(edited->isVisible() && edited->text().contains("out of reach") &&
               edited->text().contains("abdomen gates with: amplitude-percent"),
           qPrintable(edited->text()));
  // Issue 30 §9: all of it is shown - wrapped onto as many lines as it needs, none cut (it
  // ended in "(168.1 .." at 1280 px).
  w_->resize(1280, 800);
  QTRY_VERIFY2_WITH_TIMEOUT(
      edited->height() >= edited->heightForWidth(edited->width()),
      qPrintable(
          QString("%1 px high for %2 px of text").arg(edited->height()).arg(edited->heightForWidth(edited->width()))),
      3000);
  // ... and in view: Apply again, the panel scrolls to the reason.
  QTest::mouseClick(apply, Qt::LeftButton);
  auto* side = w_->findChild<QScrollArea*>("sidePanel");
  QTRY_VERIFY_WITH_TIMEOUT(
      side->viewport()->rect().contains(QRect(edited->mapTo(side->viewport(), QPoint(0, 0)), edited->size())), 3000);
  w_->screenshot().save(tmpDir("refusal") + "/refusal_1280.png");  // to look at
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

void GuiTest::gatingPanelShowsEditsUntilAppliedOrReverted() {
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

void GuiTest::gatingOnThePredictedSignalFromThePanel() {
  // Issue 35 §3: the gating panel's "Gate on the predicted signal" (latency compensation) -
  // an edit until applied, then the engine gates the abdomen on its prediction, the curve
  // draws the prediction dashed ahead of now by the horizon (beam latency 100 ms + the measured
  // frame-to-gate latency), the signals CSV gains abdomen_pred_mm, and the setting persists.
  startSim();
  auto* roi = w_->findChild<QComboBox*>("gateRoi");
  auto* predict = w_->findChild<QCheckBox*>("gatePredict");
  auto* edited = w_->findChild<QLabel*>("gateEdited");
  auto* apply = w_->findChild<QPushButton*>("gateApply");
  QVERIFY(roi && predict && edited && apply);
  roi->setCurrentText("abdomen");
  QVERIFY(!predict->isChecked());                 // off by default
  const QPoint on_box(8, predict->height() / 2);  // the indicator, where an operator clicks
  QTest::mouseClick(predict, Qt::LeftButton, Qt::NoModifier, on_box);
  QVERIFY(predict->isChecked());
  QTRY_VERIFY_WITH_TIMEOUT(edited->isVisible(), 2000);  // not applied yet
  QVERIFY(!w_->gateSettings().at("abdomen").predict);
  QTest::mouseClick(apply, Qt::LeftButton);
  QVERIFY2(!edited->isVisible(), qPrintable(edited->text()));
  QVERIFY(w_->gateSettings().at("abdomen").predict);
  QVERIFY(w_->engine().gating().at("abdomen").predict);
  // The engine's decisions carry the prediction once the predictor has history, and trust it.
  QTRY_VERIFY_WITH_TIMEOUT(
      [&] {
        const ResultPtr r = w_->engine().latest();
        const RoiGating* g = r ? r->gatingFor("abdomen") : nullptr;
        return g && g->gate.predicting && std::isfinite(g->gate.predicted_mm) && g->gate.on_prediction;
      }(),
      40000);
  const double horizon_s = w_->engine().status().prediction_horizon_ms / 1e3;
  QVERIFY2(horizon_s >= 0.099 && horizon_s <= 0.3, qPrintable(QString::number(horizon_s)));
  auto* plots = w_->findChild<ui::SignalPlots*>("signalPlots");
  const auto names = plots->curveNames();
  const int ab = static_cast<int>(std::find(names.begin(), names.end(), "abdomen") - names.begin());
  const int th = 1 - ab;
  QTRY_VERIFY_WITH_TIMEOUT(std::isfinite(plots->predictionLeadS(ab)), 5000);
  QVERIFY2(std::fabs(plots->predictionLeadS(ab) - horizon_s) < 0.05,
           qPrintable(QString::number(plots->predictionLeadS(ab))));
  QVERIFY(!std::isfinite(plots->predictionLeadS(th)));  // the thorax does not predict
  const QString dir = tmpDir("predict");
  w_->screenshot().save(dir + "/predicted_curve.png");  // to look at
  // The signals CSV export: the prediction made at each frame beside the measured value (a
  // second of predictions at least).
  SignalsTable tab;
  int pc = -1;
  QTRY_VERIFY_WITH_TIMEOUT(
      [&] {
        QString err;
        if (!plots->exportCsv(dir + "/s.csv", &err)) return false;
        tab = readSignalsCsv((dir + "/s.csv").toStdString());
        pc = tab.column("abdomen_pred_mm");
        return pc > 0 && std::count_if(tab.values[pc].begin(), tab.values[pc].end(),
                                       [](double v) { return std::isfinite(v); }) > 25;
      }(),
      10000);
  QVERIFY(tab.column("thorax_pred_mm") < 0);
  QCOMPARE(tab.columns.back(), std::string("gate"));
  {
    ui::MainWindow w2(app::makeSourceFactory());
    QVERIFY(w2.gateSettings().at("abdomen").predict);  // saved with the gating
  }
  // Off again: the dashed line goes.
  QTest::mouseClick(predict, Qt::LeftButton, Qt::NoModifier, on_box);
  QVERIFY(!predict->isChecked());
  QTest::mouseClick(apply, Qt::LeftButton);
  QVERIFY(!w_->gateSettings().at("abdomen").predict);
  QTRY_VERIFY_WITH_TIMEOUT(!std::isfinite(plots->predictionLeadS(ab)), 5000);
}

// Issue 34 §5: the patient-facing display (View > Patient display) on the simulated patient
// with the default gating: the gated ROI's signal and its window, large, with one word of
// instruction that follows the value.
void GuiTest::patientDisplayShowsTheGatedSignalAndItsBand() {
  startSim();
  auto* beam = w_->findChild<ui::BeamIndicator*>("beamIndicator");
  QTRY_VERIFY_WITH_TIMEOUT(beam->beamOn(), 60000);  // the analysis settled: the window is known
  QAction* open = nullptr;
  for (QAction* a : w_->findChildren<QAction*>())
    if (a->text() == "&Patient display") open = a;
  QVERIFY(open);
  open->trigger();
  ui::CoachingWindow* c = w_->coaching();
  QVERIFY(c && c->isVisible() && c->isWindow());
  QTRY_VERIFY2_WITH_TIMEOUT(c->state().valid, qPrintable(c->state().note + " " + c->state().title), 5000);
  QCOMPARE(c->state().title, QString("BREATHING"));
  const auto r = w_->engine().latest();
  const RoiGating* g = r->gatingFor("abdomen");
  QVERIFY(g);
  // Amplitude 0-30 %: open-ended below (drawn 5 mm deep), the upper bound the gate's.
  QVERIFY2(std::fabs(c->state().high - g->gate.window_high_mm) < 1.0,
           qPrintable(QString("%1 vs %2").arg(c->state().high).arg(g->gate.window_high_mm)));
  QVERIFY(c->state().low < c->state().high);
  // The instruction follows the value: inside the band "GOOD", outside "WAIT" - both seen
  // over a few breaths.
  bool seen_good = false, seen_wait = false;
  for (int k = 0; k < 200 && !(seen_good && seen_wait); ++k) {
    QTest::qWait(50);
    seen_good |= c->state().instruction == "GOOD";
    seen_wait |= c->state().instruction == "WAIT";
  }
  QVERIFY(seen_good && seen_wait);
  // Drawn large: the band (green) and the marker across the window.
  c->resize(800, 600);
  const QImage img = c->grab().toImage();
  int band = 0;
  for (int y = 0; y < img.height(); y += 4)
    for (int x = 0; x < img.width(); x += 4)
      if (img.pixelColor(x, y) == QColor(30, 120, 50)) ++band;
  QVERIFY2(band > 500, qPrintable(QString("%1 band samples").arg(band)));
  img.save(tmpDir("coaching") + "/patient_display.png");  // to look at
  const ui::CoachingState none = ui::coachingState("BREATHING", NAN, 0, 1, false);
  QVERIFY(!none.valid && none.note == "no signal");
  QCOMPARE(ui::coachingState("BREATH HOLD", -3, -2, 2, true).instruction, QString("BREATHE IN"));
  QCOMPARE(ui::coachingState("BREATH HOLD", 0.5, -2, 2, true).instruction, QString("HOLD"));
}
