#pragma once
// Workstation GUI tests (issue 2 §5, issue 4 §3), QTest under xvfb-run. Widgets are found by
// objectName; waits are conditions with a timeout (QTRY_*), never fixed sleeps.
#include <QVTKOpenGLNativeWidget.h>
#include <QVTKOpenGLStereoWidget.h>
#include <QVTKOpenGLWindow.h>
#include <QAction>
#include <QApplication>
#include <QCheckBox>
#include <QComboBox>
#include <QDir>
#include <QDockWidget>
#include <QDoubleSpinBox>
#include <QElapsedTimer>
#include <QFile>
#include <QFileInfo>
#include <QLabel>
#include <QLineEdit>
#include <QListWidget>
#include <QMenu>
#include <QMessageBox>
#include <QProcess>
#include <QProgressBar>
#include <QPushButton>
#include <QRegularExpression>
#include <QScrollArea>
#include <QScrollBar>
#include <QSet>
#include <QSettings>
#include <QSignalSpy>
#include <QSlider>
#include <QSpinBox>
#include <QStatusBar>
#include <QStyle>
#include <QStyleOptionSlider>
#include <QSurfaceFormat>
#include <QTimer>
#include <QToolBar>
#include <QWheelEvent>
#include <QWindow>
#include <QtCharts/QChartView>
#include <QtCharts/QLineSeries>
#include <QtCharts/QValueAxis>
#include <QtTest/QtTest>
#include <algorithm>
#include <atomic>
#include <mutex>
#include <thread>
#include "../file_size_limit.h"
#include "source_factory.h"
#include "tofgate/devices/frame_list_source.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/simulated_stereo_rig.h"
#include "tofgate/fs_util.h"
#include "tofgate/gating/gate_output.h"
#include "tofgate/recording.h"
#include "tofgate/session/workstation_status.h"
#include "tofgate/signals_csv.h"
#include "tofgate/stereo/rigid_json.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/ui/amplitude_view.h"
#include "tofgate/ui/beam_indicator.h"
#include "tofgate/ui/coaching_window.h"
#include "tofgate/ui/registration_panel.h"
#include "tofgate/ui/signal_plots.h"
#include "tofgate/ui/status_text.h"
#include "tofgate/ui/surface_view.h"
#include "tofgate/ui/tracker_panel.h"
#include "tofgate/version.h"

using namespace tofgate;
Q_DECLARE_METATYPE(Eigen::Vector3d)

namespace guitest {
inline QString tmpDir(const QString& leaf) {
  const QString base = qEnvironmentVariable("TOFGATE_TEST_TMP", QDir::tempPath() + "/tofgate_gui");
  QDir d(base + "/" + leaf);
  d.removeRecursively();
  QDir().mkpath(d.path());
  return d.path();
}

/// A recording of the simulated patient (no markers), written as fast as it renders.
inline void writeSimRecording(const QString& dir, int frames, double fps = 25.0) {
  SimulatedPatientConfig cfg;
  cfg.realtime = false;
  cfg.fps = fps;
  SimulatedPatientCamera cam(cfg);
  RecordingWriter wr(dir.toStdString(), {});
  for (int k = 0; k < frames; ++k) wr.append(cam.render(k));
}

/// A left click on the 3-D view: on the native widget, or on the QWindow the window backend
/// embeds (its container widget never sees the mouse).
inline void clickSurface(ui::SurfaceView* sv, QPoint pos) {
  if (auto* st = qobject_cast<QVTKOpenGLStereoWidget*>(sv->vtkWidget()))
    QTest::mouseClick(st->embeddedOpenGLWindow(), Qt::LeftButton, Qt::NoModifier, pos);
  else QTest::mouseClick(sv->vtkWidget(), Qt::LeftButton, Qt::NoModifier, pos);
}

inline int distinctColours(const QImage& img) {
  QSet<QRgb> s;
  for (int y = 0; y < img.height(); y += 3)
    for (int x = 0; x < img.width(); x += 3) s.insert(img.pixel(x, y) & 0xf0f0f0);
  return s.size();
}
}  // namespace guitest

using namespace guitest;

class GuiTest : public QObject {
  Q_OBJECT
 private:
  std::unique_ptr<ui::MainWindow> w_;
  QStringList questions_;
  bool answer_ = true;

  // Waits on the system's own progress, never a fixed sleep (issue 13 §8). A check that
  // something does *not* change ("paused: no frame", "seeked: no snap-back") waits for the
  // engine to have done a number of things in between - frames processed, or gate decisions
  // (published for every frame and, without frames, every 100 ms as the fail-safe hold) - so the
  // check covers that much of the engine's work however fast or slow the machine is.
  bool waitFramesProcessed(std::uint64_t more, int timeout_ms = 30000) {
    const std::uint64_t from = w_->engine().status().frames_processed;
    return QTest::qWaitFor([&] { return w_->engine().status().frames_processed >= from + more; }, timeout_ms);
  }
  bool waitGateDecisions(std::uint64_t more, int timeout_ms = 30000) {
    const std::uint64_t from = w_->engine().status().gate_decisions;
    return QTest::qWaitFor([&] { return w_->engine().status().gate_decisions >= from + more; }, timeout_ms);
  }
  // The 3-D view has drawn `more` new frames (its first draws set up the shaders: a test that
  // measures the display waits for them instead of a second of sleep).
  bool waitRendersShown(std::uint64_t more, int timeout_ms = 30000) {
    const std::uint64_t from = w_->surface()->rendersShown();
    return QTest::qWaitFor([&] { return w_->surface()->rendersShown() >= from + more; }, timeout_ms);
  }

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
  void init();
  void cleanup();
  void startsOnSimulatedPatientAndEveryCurveFills();
  void drawingAnRoiChangesTheEngineRoiSet();
  void movingAnRoiStartsANewSegmentAndRestartsItsAnalysis();
  void markersPlacedInTheImageAndPickedOnTheSurface();
  void exportsWriteValidPngSvgPdf();
  void surfaceViewIsNotBlankAndShowsRoiColours();
  void displayShowsEveryFrameWhenTheLoopKeepsUp();
  void staysResponsiveWhileALongJobRuns();
  void analysisOfARecordingUsesTheOperatorsRois();
  void settingsKeepEveryKeyInOneClass();
  void beamIndicatorGatingBandAndFailSafeHold();
  void cameraPanelFollowsHotplugEvents();
  void reopensTheLastSessionsSource();
  void aListedCameraConnectsByDoubleClick();
  void registrationOfTwoCapturedFramesRunsOnAWorker();
  void cameraPresetsFrameThePatient();
  void shortcutsWorkWhileThe3dViewHasFocus();
  void registrationFramesPickedOnTheCurves();
  void pickingScrollsBackOnlyOverKeptFrames();
  void registrationPickingPausesMarksChecksThePhaseAndClears();
  void seekWhilePlayingByMouseAndKeys();
  void debugMenuInjectsFaultsAndTheBeamHoldsWithTheirReason();
  void pausedPlaybackFreezesTheCurvesAndResumesDrawing();
  void unpluggingShowsLostAndRecovers();
  void aFullDiskStopsTheRecordingVisiblyAndTheBeamGoesOn();
  void recordsTheSession();
  void stereoCornersOverTheToFSurface();
  void gatingModeSwitchKeepsEachModesLimits();
  void applyRefusesAnUnreachableWindowAndTheBeamShowsIt();
  void simulatorSettingsShowEditsUntilAppliedOrReverted();
  void gatingPanelShowsEditsUntilAppliedOrReverted();
  void gatingOnThePredictedSignalFromThePanel();
  void wheelOverTheSidePanelChangesNoSetting();
  void statusStaysInViewWhileThePanelScrolls();
  void trackerPanelConnectsPlotsAndExports();
  void trackerCalibrationCaptureGatingAndGreyedMarkers();
  void aboutBoxNamesTheVersionAndTheGitCommit();
  void headlessScreenshotIsNotBlank();
  void playbackIsUnmistakableEverywhere();
  void editingAnotherRoiDoesNotHoldTheGatedRoisBeam();
  void aSeekWhilePausedMovesViewCurvesAndReadoutTogether();
  void layoutFitsA1280ScreenWithTheDocksOpen();
  void pausedCurvesSayTheyArePaused();
  void theRateCountsFromTheLastSeek();
  void quitAsksWhileRecordingAndKeepsTheRecordingOnNo();
  void aSecondStartRaisesTheFirstWorkstation();
  void helpAndVersionAnswerWithoutADisplay();
  void patientSetupFromThePlanPanel();
  void monitoringFromThePlanPanel();
  void patientDisplayShowsTheGatedSignalAndItsBand();
};
