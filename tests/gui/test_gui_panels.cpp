// Workstation GUI tests: the settings class, the side panel (wheel, status in view) and the
// tracker panel (plots, exports, calibration capture).
#include "gui_test.h"

void GuiTest::settingsKeepEveryKeyInOneClass() {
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

void GuiTest::wheelOverTheSidePanelChangesNoSetting() {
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

void GuiTest::statusStaysInViewWhileThePanelScrolls() {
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
void GuiTest::trackerPanelConnectsPlotsAndExports() {
  startSim();
  auto* dock = w_->findChild<QDockWidget*>("trackerDock");
  QVERIFY(dock);
  auto* panel = w_->trackerPanel();
  QVERIFY(panel);
  auto* kind = w_->findChild<QComboBox*>("trackerKind");
  QVERIFY(kind && kind->currentData().toString() == "sim");
  auto* connect_btn = w_->findChild<QPushButton*>("trackerConnect");
  QVERIFY(connect_btn);
  // Issue 30 §8: the tracker is chosen and connected in its own dock; the Source panel shows its
  // state in one line beside the depth source and a button that opens the dock.
  QVERIFY(!dock->isVisible() && dock->isAncestorOf(connect_btn));
  auto* summary = w_->findChild<QWidget*>("trackerSummaryBox");
  QVERIFY(summary && summary->isVisible() && !dock->isAncestorOf(summary));
  QVERIFY(w_->findChild<QPushButton*>("connectSim")->parentWidget() == summary->parentWidget());
  QTest::mouseClick(w_->findChild<QPushButton*>("openTrackerDock"), Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(dock->isVisible() && connect_btn->isVisible(), 3000);
  QTest::mouseClick(connect_btn, Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(
      panel->stateText().startsWith("TRACKING") || panel->stateText().startsWith("MARKER OUT OF VIEW"), 15000);
  QVERIFY2(!panel->stateText().startsWith("TRACKING: 0"), qPrintable(panel->stateText()));
  // The Source panel repeats the state the dock shows.
  auto* summary_state = w_->findChild<QLabel*>("trackerSummary");
  QVERIFY(summary_state && summary->isAncestorOf(summary_state));
  QTRY_COMPARE(summary_state->text(), panel->stateText());
  // In the operator's terms: no clock offset in seconds since 1970 or the simulator's epoch.
  QCOMPARE(panel->calibrationText(), QString("the simulated tracker's exact calibration (no capture needed)"));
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
void GuiTest::trackerCalibrationCaptureGatingAndGreyedMarkers() {
  const QString d = tmpDir("calibration");
  QSettings().setValue("recording/dir", d);
  startSim();
  auto* dock = w_->findChild<QDockWidget*>("trackerDock");
  QVERIFY(dock);
  dock->show();
  auto* panel = w_->trackerPanel();
  QTest::mouseClick(w_->findChild<QPushButton*>("trackerConnect"), Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(
      panel->stateText().startsWith("TRACKING") || panel->stateText().startsWith("MARKER OUT OF VIEW"), 15000);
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
  QVERIFY2(label.startsWith("Marker") && (label.contains("out of view") || label.contains("missing")),
           qPrintable(label));
  w_->screenshot().save(d + "/greyed_marker.png");
  // The capture ends by itself and calibrates on the background job.
  QTRY_VERIFY_WITH_TIMEOUT(
      panel->captureText().startsWith("Calibrated") || panel->captureText().startsWith("Calibration failed"), 120000);
  QVERIFY2(panel->captureText().startsWith("Calibrated"), qPrintable(panel->captureText()));
  QVERIFY(use->isEnabled());
  QVERIFY(w_->engine().trackerCalibration()->lag_s == truth->lag_s);  // not in use before Use
  QTest::mouseClick(use, Qt::LeftButton);
  const auto found = w_->engine().trackerCalibration();
  QVERIFY(found && found->fre_mm >= 0);
  const Eigen::Isometry3d delta = truth->camera_from_tracker.inverse() * found->camera_from_tracker;
  const double rot_deg = Eigen::AngleAxisd(delta.linear()).angle() * 180.0 / M_PI;
  const double trans_mm =
      1e3 * (found->camera_from_tracker.translation() - truth->camera_from_tracker.translation()).norm();
  const double lag_ms = 1e3 * (found->lag_s - truth->lag_s);
  std::fprintf(stderr,
               "live calibration capture: rotation %.3f deg, translation %.2f mm, lag %+.2f ms, FRE %.2f TRE %.2f\n",
               rot_deg, trans_mm, lag_ms, found->fre_mm, found->tre_mm);
  QVERIFY2(rot_deg <= 0.2, qPrintable(QString::number(rot_deg)));
  QVERIFY2(trans_mm <= 1.0, qPrintable(QString::number(trans_mm)));
  QVERIFY2(std::abs(lag_ms) <= 5.0, qPrintable(QString::number(lag_ms)));  // the live time base, not the recording's
  // The patient's own skin markers come off when the tracker's sheets go on: merged with them
  // they gave FRE 2.07 mm, TRE 2.45 mm.
  QVERIFY2(found->fre_mm < 0.6 && found->tre_mm < 1.0,
           qPrintable(QString("FRE %1 TRE %2").arg(found->fre_mm).arg(found->tre_mm)));
  QVERIFY2(
      w_->trackerPanel()->calibrationText().startsWith("FRE") &&
          w_->trackerPanel()->calibrationText().contains("calibrated " + QDate::currentDate().toString("yyyy-MM-dd")) &&
          !w_->trackerPanel()->calibrationText().contains("lag"),
      qPrintable(w_->trackerPanel()->calibrationText()));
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
  // Issue 30 §8: the calibration in use outlives a restart - a new session says so before the
  // tracker connects and puts it back in use (not the simulator's truth) when the same one does.
  w_.reset();
  w_ = std::make_unique<ui::MainWindow>(app::makeSourceFactory());
  w_->show();
  QVERIFY(QTest::qWaitForWindowExposed(w_.get()));
  QVERIFY2(w_->trackerPanel()->calibrationText().contains("is kept for sim"),
           qPrintable(w_->trackerPanel()->calibrationText()));
  startSim();
  w_->findChild<QDockWidget*>("trackerDock")->show();
  QTest::mouseClick(w_->findChild<QPushButton*>("trackerConnect"), Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().trackerCalibration().has_value(), 15000);
  const auto kept = w_->engine().trackerCalibration();
  QVERIFY(kept->fre_mm >= 0 && std::abs(kept->lag_s - found->lag_s) < 1e-6);
  QVERIFY(kept->camera_from_tracker.isApprox(found->camera_from_tracker, 1e-8));
  QVERIFY2(w_->trackerPanel()->calibrationText().startsWith("FRE") &&
               w_->trackerPanel()->calibrationText().contains(" ago)"),
           qPrintable(w_->trackerPanel()->calibrationText()));
}

// Issue 30 §4 and §6: at 1280x800 the window fits the screen with the registration dock open
// and a long refusal in it (the text wraps; the window grew to 1628 px on a 1600 px screen),
// and every toolbar button is on the toolbar (its overflow menu opened behind the 3-D view).
void GuiTest::layoutFitsA1280ScreenWithTheDocksOpen() {
  startSim();
  w_->resize(1280, 800);
  // The Gating panel - what decides the beam - is in view without scrolling (it needed
  // scrolling in a ~200 px panel).
  auto* side = w_->findChild<QScrollArea*>("sidePanel");
  auto* gating = w_->findChild<QWidget*>("gatingPanel");
  QVERIFY(side && gating);
  QTRY_VERIFY_WITH_TIMEOUT(side->viewport()->height() > 300, 3000);
  side->verticalScrollBar()->setValue(0);
  {
    const QRect g(gating->mapTo(side->viewport(), QPoint(0, 0)), gating->size());
    QVERIFY2(side->viewport()->rect().contains(g),
             qPrintable(QString("gating panel at y %1..%2, the side panel shows 0..%3")
                            .arg(g.top())
                            .arg(g.bottom())
                            .arg(side->viewport()->height())));
  }
  const QString shots = tmpDir("layout1280");
  w_->screenshot().save(shots + "/no_docks.png");  // to look at
  auto* dock = w_->findChild<QDockWidget*>("registrationDock");
  QVERIFY(dock);
  dock->show();
  w_->registrationPanel()->setFrameInfo(
      false,
      "not taken: the source should be near an end-exhale; this frame is 62 % of the way up the inhale "
      "(abdomen 171.4 mm, its last end-exhale 168.1 mm, end-inhale 174.0 mm, 1.3 s ago).");
  QTRY_VERIFY2_WITH_TIMEOUT(
      w_->width() <= 1280 && w_->minimumSizeHint().width() <= 1280,
      qPrintable(QString("window %1 px, its minimum %2 px").arg(w_->width()).arg(w_->minimumSizeHint().width())), 3000);
  QVERIFY2(dock->width() <= 460, qPrintable(QString("dock %1 px").arg(dock->width())));
  // The refusal wraps onto lines inside the dock (it was cut after "should be near an").
  auto* info = w_->findChild<QLabel*>("regSourceInfo");
  QTRY_VERIFY2_WITH_TIMEOUT(info->height() >= 3 * info->fontMetrics().height() &&
                                info->mapTo(dock, QPoint(info->width(), 0)).x() <= dock->width(),
                            qPrintable(QString("%1x%2 px").arg(info->width()).arg(info->height())), 3000);
  auto* tb = w_->findChild<QToolBar*>("mainToolbar");
  QVERIFY(tb);
  for (QAction* a : tb->actions()) {
    if (a->isSeparator()) continue;
    QWidget* b = tb->widgetForAction(a);
    QVERIFY2(b && b->isVisible() && b->geometry().right() <= tb->width(),
             qPrintable("toolbar button '" + a->iconText() + "' is in the overflow menu"));
    QVERIFY2(!a->toolTip().isEmpty() && a->toolTip() != a->iconText() || a->iconText().size() > 10,
             qPrintable("'" + a->iconText() + "' has no tooltip with its full name"));
  }
  w_->screenshot().save(shots + "/docks_open.png");  // to look at
}
