// Workstation GUI tests: sources (hot-plug, the last session, cameras by double click),
// playback (seek, pause), unplug and recovery, recording (and a full disk), simulator settings.
#include "gui_test.h"

// Issue 4 §1: cameras on USB are listed in the source panel and the list follows hot-plug
// events (a scripted discovery: this machine has no camera); no USB access is a visible state.
void GuiTest::cameraPanelFollowsHotplugEvents() {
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

void GuiTest::reopensTheLastSessionsSource() {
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

void GuiTest::aListedCameraConnectsByDoubleClick() {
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

void GuiTest::seekWhilePlayingByMouseAndKeys() {
  // Issue 17 §3: seeking works while playing - a drag of the handle (it snapped back on
  // release), a click on the track, Home/End - with a time readout; the stream time never
  // runs backwards (the engine and the curves see a new segment after a gap).
  const QString d = tmpDir("seek");
  writeSimRecording(d + "/rec", 500);  // 20 s
  QVERIFY(w_->connectRecording(d + "/rec"));
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK - TRACKING"), 30000);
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
  QVERIFY(waitFramesProcessed(30));  // playing on from there, not snapping back
  QVERIFY2(slider->value() >= 750, qPrintable(QString::number(slider->value())));
  QVERIFY2(readout->text().startsWith("0:1"), qPrintable(readout->text()));
  auto after = w_->engine().latest();
  QVERIFY2(after->t_s > t_before, "the stream time ran backwards after a seek");
  // Keys with focus: Home goes to the start, while playing.
  slider->setFocus();
  QTest::keyClick(slider, Qt::Key_Home);
  QTRY_VERIFY_WITH_TIMEOUT(readout->text().startsWith("0:0"), 1000);
  QVERIFY(waitFramesProcessed(6));
  QVERIFY2(slider->value() < 60, qPrintable(QString::number(slider->value())));
  const double t_home = w_->engine().latest()->t_s;
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->t_s > t_home + 0.5, 5000);
  // A click on the track jumps there (issue 30 §5: it paged by 5 %).
  QTest::mouseClick(slider, Qt::LeftButton, Qt::NoModifier, QPoint(slider->width() / 2, slider->height() / 2));
  QTRY_VERIFY_WITH_TIMEOUT(slider->value() >= 420 && slider->value() <= 600, 1000);
  QVERIFY(waitFramesProcessed(12));
  QVERIFY2(slider->value() >= 420 && slider->value() <= 700, qPrintable(QString::number(slider->value())));
  QVERIFY2(readout->text().startsWith("0:09") || readout->text().startsWith("0:1"), qPrintable(readout->text()));
  // The analysis starts a new segment after the seek and settles again.
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK - TRACKING"), 10000);
}

void GuiTest::pausedPlaybackFreezesTheCurvesAndResumesDrawing() {
  // Issue 17 §3: while playback is paused the curves stand still (they scrolled empty), and
  // after resuming they draw the new frames at once (after a 35 s pause nothing new was
  // drawn for 15 s: the engine's frameless results had run ahead of the frames' time).
  const QString d = tmpDir("pause");
  writeSimRecording(d + "/rec", 400);
  QVERIFY(w_->connectRecording(d + "/rec"));
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK - TRACKING"), 30000);
  auto* play = w_->findChild<QPushButton*>("playPause");
  QVERIFY(play && play->isEnabled());
  QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->sampleCount(0) > 50, 10000);
  QTest::mouseClick(play, Qt::LeftButton);
  QVERIFY(play->isChecked());
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK PAUSED - rec"), 2000);
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->frameless, 3000);  // the engine holds
  // (a frame that was in flight has been drawn)
  QVERIFY(waitGateDecisions(3));
  const double end0 = w_->plots()->viewEnd();
  // ... and says why: paused on purpose, not a stalled camera (a pause is not counted in the
  // duty cycle either - Gate.DutyCycleExcludesPausesAndRestartsOnNewSettings).
  auto* beam = w_->findChild<ui::BeamIndicator*>("beamIndicator");
  QTRY_COMPARE_WITH_TIMEOUT(beam->reason(), QString(describe(GateReason::SourcePaused)), 3000);
  QVERIFY(w_->engine().latest()->beam.reason == GateReason::SourcePaused);
  QVERIFY(waitGateDecisions(30));  // 3 s of the engine's holds (one per 100 ms without frames)
  QVERIFY2(w_->plots()->viewEnd() < end0 + 0.05, qPrintable(QString("%1 -> %2").arg(end0).arg(w_->plots()->viewEnd())));
  QTest::mouseClick(play, Qt::LeftButton);
  QVERIFY(!play->isChecked());
  // New frames are drawn within a second or two (under load the first redraw may bring
  // several seconds at once: no upper bound on how far it got).
  QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->lastDrawnTime(0) > end0 + 1.0, 5000);
}

void GuiTest::unpluggingShowsLostAndRecovers() {
  startSim();
  auto* state = w_->findChild<QLabel*>("sourceState");
  QVERIFY(state);
  w_->setUnplugged(true);
  QTRY_VERIFY_WITH_TIMEOUT(state->text().contains("LOST"), 5000);
  QVERIFY(state->styleSheet().contains("#c62828"));
  // Issue 17 §4: the counter counts while the camera is gone, and the rates say "-".
  QTRY_VERIFY_WITH_TIMEOUT(state->text().contains("no frames for 2.") || state->text().contains("no frames for 3."),
                           8000);
  auto* stats = w_->findChild<ui::StatusText*>("sourceStats");
  QVERIFY(stats);
  auto plain = [&] { return QString(stats->text()).replace(QChar(0xA0), ' '); };
  QTRY_VERIFY_WITH_TIMEOUT(plain().startsWith("fps -"), 3000);
  QVERIFY2(plain().contains("latency - ms"), qPrintable(plain()));
  // The curves show the time passing (they froze at "now" with the last breaths, the rate and
  // the amplitude still shown, for as long as the camera was gone): the view moves on past the
  // last frame, nothing is drawn after it, and rate and amplitude say "--".
  const double last_frame_t = w_->engine().latest()->t_s;  // frameless: stamped with the last frame's time
  QVERIFY(w_->engine().latest()->frameless);
  QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->viewEnd() > last_frame_t + 1.5, 5000);
  QVERIFY(w_->plots()->lastDrawnTime(0) <= last_frame_t + 1e-6);
  auto* info = w_->findChild<ui::StatusText*>("curveInfo_abdomen");
  QVERIFY(info);
  QTRY_VERIFY_WITH_TIMEOUT(QString(info->text()).contains("rate -- /min"), 3000);
  QVERIFY2(QString(info->text()).contains("amplitude -- mm"), qPrintable(QString(info->text())));
  w_->screenshot().save(tmpDir("unplugged") + "/unplugged.png");
  w_->setUnplugged(false);
  QTRY_VERIFY_WITH_TIMEOUT(state->text() == "TRACKING", 10000);
  // Frames again: a rate once the new segment holds a breath (the curve re-learns after a gap).
  QTRY_VERIFY_WITH_TIMEOUT(!QString(info->text()).contains("rate --"), 20000);
  // Issue 17 §6: opening the registration dock narrows the side panel; the stats line wraps
  // between its items instead of being cut.
  QVERIFY(stats->fits());
  auto* dock = w_->findChild<QDockWidget*>("registrationDock");
  QVERIFY(dock);
  const int stats_width = stats->width();
  dock->show();
  QTRY_VERIFY(dock->isVisible());
  QTRY_VERIFY(stats->width() < stats_width);  // the dock's layout pass narrowed the panel
  QVERIFY2(stats->fits(), qPrintable(QString("stats line cut at %1 px: %2").arg(stats->width()).arg(plain())));
  QVERIFY(plain().contains("valid"));
  w_->screenshot().save(tmpDir("dock") + "/registration_dock.png");
  dock->hide();
}

void GuiTest::aFullDiskStopsTheRecordingVisiblyAndTheBeamGoesOn() {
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
  QVERIFY(ind->text().contains("REC STOPPED"));                       // stays in view
  w_->screenshot().save(top + "/rec_stopped.png");
  QVERIFY(record && record->isChecked());
  record->trigger();  // the operator acknowledges: the recording is closed
  QTRY_VERIFY_WITH_TIMEOUT(ind->text() == "not recording", 3000);
  try {
    RecordingReader rec(d.toStdString());
    QVERIFY2(rec.size() >= kept && rec.size() <= kept + 1,
             qPrintable(QString("%1 frames, %2 kept").arg(rec.size()).arg(kept)));
    for (size_t k = 0; k < rec.size(); ++k) rec.read(k);  // every kept frame reads
  } catch (const std::exception& e) {
    QFAIL(e.what());
  }
}

void GuiTest::recordsTheSession() {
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
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->frameless, 3000);  // a frame in flight is through
  const auto frozen = w_->engine().status().frames_processed;
  QVERIFY(waitGateDecisions(5));  // half a second of the engine's holds
  QCOMPARE(w_->engine().status().frames_processed, frozen);
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK PAUSED - "), 2000);  // not "lost"
  play->click();
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().status().frames_processed > frozen + 3, 10000);
}

void GuiTest::simulatorSettingsShowEditsUntilAppliedOrReverted() {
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

// Issue 30 §1: a recording that plays can never pass for the patient on the couch - the state
// bar says PLAYBACK with the recording's name and date in its own colour, the window title
// says so, and the beam indicator says its decision is the recording's; back to live, none of it.
void GuiTest::playbackIsUnmistakableEverywhere() {
  const QString d = tmpDir("playback");
  writeSimRecording(d + "/session_0412", 300);
  QVERIFY(w_->connectRecording(d + "/session_0412"));
  const QString today = QDate::currentDate().toString("yyyy-MM-dd");
  QTRY_VERIFY2_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK - TRACKING - session_0412, recorded " + today),
                            qPrintable(w_->sourceStateText()), 30000);
  auto* state = w_->findChild<QLabel*>("sourceState");
  QVERIFY(state->styleSheet().contains(kPlaybackColor));
  // At 1280 px the name and the date are still in the bar (set smaller, then on two lines,
  // before anything is cut).
  w_->resize(1280, 800);
  QTRY_VERIFY2_WITH_TIMEOUT(QString(state->text()).replace('\n', " - ") == w_->sourceStateText(),
                            qPrintable(state->text() + " | " + w_->sourceStateText()), 5000);
  QVERIFY2(w_->windowTitle().contains("PLAYBACK of session_0412") && w_->windowTitle().contains("not a live patient"),
           qPrintable(w_->windowTitle()));
  auto* beam = w_->findChild<ui::BeamIndicator*>("beamIndicator");
  QVERIFY(beam->playback());
  QVERIFY2(beam->headline().startsWith("PLAYBACK: BEAM "), qPrintable(beam->headline()));
  QTRY_VERIFY_WITH_TIMEOUT(beam->detail().startsWith("PLAYBACK: the recording's beam decision"), 5000);
  // Paused: still the recording's name.
  auto* play = w_->findChild<QPushButton*>("playPause");
  QTest::mouseClick(play, Qt::LeftButton);
  QTRY_VERIFY2_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK PAUSED - session_0412"),
                            qPrintable(w_->sourceStateText()), 3000);
  w_->screenshot().save(d + "/playback.png");  // to look at
  // Live again: no trace of playback.
  startSim();
  QVERIFY2(!w_->windowTitle().contains("PLAYBACK"), qPrintable(w_->windowTitle()));
  QVERIFY(!beam->playback());
  QVERIFY(!beam->headline().contains("PLAYBACK"));
  QVERIFY(!state->styleSheet().contains(kPlaybackColor));
}

// Issue 30 §3: File > Quit (Ctrl+Q) while recording asks, with what it would end; "No" keeps
// the window and the recording going, "Yes" quits with the recording closed intact. Without
// gating or recording it quits at once.
void GuiTest::quitAsksWhileRecordingAndKeepsTheRecordingOnNo() {
  startSim();
  QAction* quit = w_->findChild<QAction*>("quitAction");
  QVERIFY(quit);
  const QString d = tmpDir("quit") + "/rec";
  QVERIFY(w_->startRecording(d));
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().status().recorded_frames >= 10, 20000);
  answer_ = false;
  quit->trigger();
  QCOMPARE(questions_.size(), 1);
  QVERIFY2(questions_[0].startsWith("Quit tofgate? This stops") && questions_[0].contains("the recording (") &&
               questions_[0].contains(d),
           qPrintable(questions_[0]));
  QVERIFY(w_->isVisible());
  const auto frames = w_->engine().status().recorded_frames;
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().status().recorded_frames > frames + 5, 10000);  // goes on
  answer_ = true;
  quit->trigger();
  QCOMPARE(questions_.size(), 2);
  QVERIFY(!w_->isVisible());
  QVERIFY(!w_->engine().status().recording);
  RecordingReader rec(d.toStdString());  // closed intact: every frame opens
  QVERIFY(rec.size() > frames + 5);
  // Nothing running that matters: no question.
  w_->show();
  QVERIFY(QTest::qWaitForWindowExposed(w_.get()));
  quit->trigger();
  QCOMPARE(questions_.size(), 2);
  QVERIFY(!w_->isVisible());
}

namespace {
QProcessEnvironment guiEnv(const QString& runtime_dir) {
  QProcessEnvironment env = QProcessEnvironment::systemEnvironment();
  env.insert("XDG_RUNTIME_DIR", runtime_dir);
  return env;
}
}  // namespace

// Issue 30 §3: a second start on the same login does not open a second workstation that gates
// on its own: it raises the first one's window and exits, naming its pid.
void GuiTest::aSecondStartRaisesTheFirstWorkstation() {
  const QString run = tmpDir("instance");
  QFile::setPermissions(run, QFile::ReadOwner | QFile::WriteOwner | QFile::ExeOwner);
  QProcess first;
  first.setProcessEnvironment(guiEnv(run));
  first.start(TOFGATE_GUI_BIN, {"--source", "sim", "--quit-after", "60"});
  QVERIFY(first.waitForStarted(10000));
  QTRY_VERIFY_WITH_TIMEOUT(QFile::exists(run + "/tofgate-workstation.socket"), 30000);
  // Up: its engine decides (the audit trail on stderr), its event loop answers next.
  QString first_err;
  QTRY_VERIFY_WITH_TIMEOUT((first_err += QString::fromUtf8(first.readAllStandardError())).contains("beam HOLD"), 30000);
  QProcess second;
  second.setProcessEnvironment(guiEnv(run));
  second.start(TOFGATE_GUI_BIN, {"--source", "sim", "--quit-after", "30"});  // no refusal box in a test
  QVERIFY(second.waitForFinished(30000));
  const QString said = QString::fromUtf8(second.readAllStandardError());
  QCOMPARE(second.exitCode(), 0);
  QVERIFY2(said.contains(QString("already running (pid %1)").arg(first.processId())) && said.contains("raised"),
           qPrintable(said));
  QTRY_VERIFY_WITH_TIMEOUT(
      (first_err += QString::fromUtf8(first.readAllStandardError())).contains("a second start raised this window"),
      10000);
  QCOMPARE(first.state(), QProcess::Running);  // the first one goes on
  first.terminate();
  QVERIFY(first.waitForFinished(20000));
  // Its lock went with it: a new start is the workstation again (it runs until told to quit).
  QProcess third;
  third.setProcessEnvironment(guiEnv(run));
  third.start(TOFGATE_GUI_BIN, {"--source", "sim", "--quit-after", "2"});
  QVERIFY(third.waitForFinished(60000));
  QCOMPARE(third.exitCode(), 0);
  QVERIFY(!QString::fromUtf8(third.readAllStandardError()).contains("already running"));
}

// Issue 30 §10: --help and --version answer without a display (over ssh, in a script); a start
// without one says so in one line and exits 1 (it aborted with SIGABRT, exit 134).
void GuiTest::helpAndVersionAnswerWithoutADisplay() {
  QProcessEnvironment env = guiEnv(tmpDir("nodisplay"));
  for (const char* v : {"DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"}) env.remove(v);
  auto run = [&](const QStringList& args, int* code, QString* out, QString* err) {
    QProcess p;
    p.setProcessEnvironment(env);
    p.start(TOFGATE_GUI_BIN, args);
    QVERIFY(p.waitForFinished(20000));
    QCOMPARE(p.exitStatus(), QProcess::NormalExit);
    *code = p.exitCode();
    *out = QString::fromUtf8(p.readAllStandardOutput());
    *err = QString::fromUtf8(p.readAllStandardError());
  };
  int code = -1;
  QString out, err;
  run({"--help"}, &code, &out, &err);
  QCOMPARE(code, 0);
  QVERIFY2(out.contains("--source") && out.contains("--quit-after"), qPrintable(out + err));
  run({"--version"}, &code, &out, &err);
  QCOMPARE(code, 0);
  QVERIFY2(out.contains(QString::fromStdString(versionString())), qPrintable(out + err));
  run({"--source", "sim"}, &code, &out, &err);
  QCOMPARE(code, 1);
  QVERIFY2(err.startsWith("tofgate: no display") && err.count('\n') == 1, qPrintable(err));
}

// Issue 30 §5: a seek while paused moves the 3-D view, the curves and the readout together (the
// readout moved, view and curves stayed until play): the player shows the sought frame once -
// a new segment - and waits again.
void GuiTest::aSeekWhilePausedMovesViewCurvesAndReadoutTogether() {
  const QString d = tmpDir("seek_paused");
  writeSimRecording(d + "/rec", 500);  // 20 s
  QVERIFY(w_->connectRecording(d + "/rec"));
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK - TRACKING"), 30000);
  QTRY_VERIFY_WITH_TIMEOUT(w_->plots()->sampleCount(0) > 50, 10000);
  auto* play = w_->findChild<QPushButton*>("playPause");
  auto* slider = w_->findChild<QSlider*>("seekSlider");
  auto* readout = w_->findChild<QLabel*>("seekTime");
  QTest::mouseClick(play, Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(w_->sourceStateText().startsWith("PLAYBACK PAUSED"), 3000);
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest()->frameless, 3000);
  QVERIFY(waitGateDecisions(3));
  const auto n0 = w_->engine().status().frames_processed;
  const double end0 = w_->plots()->viewEnd();
  const auto renders0 = w_->surface()->rendersShown();
  const QString before = readout->text();
  QTest::mouseClick(slider, Qt::LeftButton, Qt::NoModifier,
                    QPoint(slider->width() * 3 / 4, slider->height() / 2));  // 0:15 of 0:20
  QTRY_VERIFY2_WITH_TIMEOUT(readout->text().startsWith("0:1"), qPrintable(before + " -> " + readout->text()), 2000);
  QTRY_COMPARE_WITH_TIMEOUT(w_->engine().status().frames_processed, n0 + 1, 5000);  // that frame, once
  QTRY_VERIFY2_WITH_TIMEOUT(w_->plots()->viewEnd() > end0 + 1.0,
                            qPrintable(QString("curves end %1 -> %2").arg(end0).arg(w_->plots()->viewEnd())), 5000);
  QTRY_VERIFY_WITH_TIMEOUT(w_->surface()->rendersShown() > renders0, 5000);
  QVERIFY(waitGateDecisions(10));  // a second of the engine's holds: still paused, no more frames
  QCOMPARE(w_->engine().status().frames_processed, n0 + 1);
  QVERIFY(w_->sourceStateText().startsWith("PLAYBACK PAUSED"));
  QTest::mouseClick(play, Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().status().frames_processed > n0 + 10, 10000);
}
