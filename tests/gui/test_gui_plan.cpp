// The Plan panel (issue 33 §5): a patient displaced on the couch (the real structure set's BODY,
// simulated), the room calibration beside the recording, the structure set and plan loaded on
// the background job, "Compute setup" clicked, the couch correction in six numbers against the
// truth, the reference and the distance colouring in the 3-D view.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <QCheckBox>
#include <QDir>
#include <QDoubleSpinBox>
#include <QProgressBar>

#include "gui_test.h"
#include "tofgate/devices/igtl_monitor_stream.h"
#include "tofgate/devices/simulated_setup_scene.h"
#include "tofgate/planning/dicom_rt.h"
#include "tofgate/setup/setup_files.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/plan_panel.h"
#include "tofgate/ui/status_text.h"

namespace {

const QString kDicom = QString(TOFGATE_TEST_DATA) + "/dicom";

}  // namespace

void GuiTest::patientSetupFromThePlanPanel() {
  // The patient: displaced by lat,long,vert 8,-6,4 mm and pitch,roll,yaw 1,-1.5,2 degrees,
  // breathing; 12 s at 20 fps; the room calibration (the simulated camera's pose) beside it.
  const QString dir = tmpDir("plan") + "/rec";
  setup::Pose6 truth;
  truth.lat_mm = 8;
  truth.long_mm = -6;
  truth.vert_mm = 4;
  truth.pitch_deg = 1;
  truth.roll_deg = -1.5;
  truth.yaw_deg = 2;
  {
    const planning::Plan plan = planning::readPlan((kDicom + "/rtplan.dcm").toStdString());
    planning::ContourMeshOptions mo;
    mo.spacing_mm = 0.8;
    mo.origin_shift_mm = 0.37;
    const planning::Reference body = planning::loadReference((kDicom + "/rtss.dcm").toStdString(), &plan, mo);
    SetupSceneConfig cfg;
    cfg.seed = 4;
    cfg.patient_from_reference = setup::fromPose6(truth);
    SimulatedSetupScene scene(body.mesh, cfg);
    RecordingWriterOptions wo;
    wo.fps = cfg.fps;
    wo.intrinsics = scene.intrinsics();
    wo.layout = RecordingLayout::Depth16;
    RecordingWriter wr(dir.toStdString(), wo);
    for (int k = 0; k < 240; ++k) wr.append(scene.render(k));
    wr.close();
    setup::RoomCalibration room;
    room.camera_from_room_m = scene.cameraFromRoom();
    room.method = "simulated (truth)";
    setup::writeRoomJson((dir + "/room.json").toStdString(), room);
  }
  auto* panel = w_->planPanel();
  QVERIFY(panel);
  auto* compute = w_->findChild<QPushButton*>("planCompute");
  auto* why = w_->findChild<QLabel*>("planWhyNot");
  QVERIFY(compute && why);
  QVERIFY(!compute->isEnabled());
  QVERIFY2(why->text().contains("no reference"), qPrintable(why->text()));

  QVERIFY(w_->connectRecording(dir));
  auto* room_text = w_->findChild<QLabel*>("planRoomText");
  QTRY_VERIFY2_WITH_TIMEOUT(room_text->text().contains("simulated (truth)"), qPrintable(room_text->text()), 5000);
  // A file that is not DICOM: one clear line in the panel, the workstation goes on.
  const QString bad = tmpDir("plan_bad") + "/not.dcm";
  QFile f(bad);
  QVERIFY(f.open(QIODevice::WriteOnly));
  f.write("not DICOM at all\n");
  f.close();
  QVERIFY(w_->loadSetupReference(bad, kDicom + "/rtplan.dcm"));
  auto* ref_text = w_->findChild<QLabel*>("planReferenceText");
  QTRY_VERIFY2_WITH_TIMEOUT(ref_text->text().contains("not.dcm") && ref_text->text().startsWith("none"),
                            qPrintable(ref_text->text()), 30000);
  QVERIFY(!w_->setupSession().reference());

  QTRY_VERIFY_WITH_TIMEOUT(!w_->analysisRunning(), 10000);
  QVERIFY(w_->loadSetupReference(kDicom + "/rtss.dcm", kDicom + "/rtplan.dcm"));
  QTRY_VERIFY_WITH_TIMEOUT(w_->setupSession().reference() != nullptr, 60000);
  QVERIFY2(ref_text->text().contains("BODY"), qPrintable(ref_text->text()));
  // The reference beside the live surface, the live one coloured by its distance to it.
  QVERIFY(w_->surface()->referencePointCount() > 1000);
  QTRY_VERIFY_WITH_TIMEOUT(w_->surface()->colourLegend().contains("to reference mm"), 5000);
  auto* region = w_->findChild<QComboBox*>("planRegion");
  QVERIFY(region && region->findText("Breast") >= 0);

  // Frames of the last seconds kept: the button comes on; clicked, the setup runs on the job.
  QTRY_VERIFY_WITH_TIMEOUT(w_->setupSession().keptFrames() >= 25, 30000);
  QTRY_VERIFY_WITH_TIMEOUT(compute->isEnabled(), 5000);
  QTest::mouseClick(compute, Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(w_->setupSession().result().has_value(), 60000);
  const setup::SetupResult& r = *w_->setupSession().result();
  const Eigen::Isometry3d E = r.patient_from_reference.inverse() * setup::fromPose6(truth);
  QVERIFY2(
      E.translation().norm() <= 0.5 && setup::rotationAngleDeg(E) <= 0.2,
      qPrintable(QString("%1 mm, %2 deg from the truth").arg(E.translation().norm()).arg(setup::rotationAngleDeg(E))));
  // The six numbers are the couch correction (the inverse of the displacement), with their signs.
  const setup::Pose6 couch = setup::toPose6(setup::fromPose6(truth).inverse());
  const QStringList shown = panel->shownNumbers();
  const double expect[6] = {couch.lat_mm, couch.long_mm, couch.vert_mm, couch.pitch_deg, couch.roll_deg, couch.yaw_deg};
  for (int k = 0; k < 6; ++k)
    QVERIFY2(std::fabs(shown[k].toDouble() - expect[k]) <= (k < 3 ? 0.6 : 0.25),
             qPrintable(QString("number %1: shown %2, truth %3").arg(k).arg(shown[k]).arg(expect[k])));
  auto* quality = w_->findChild<QLabel*>("planQuality");
  QVERIFY2(quality->text().contains("RMS") && quality->text().contains("overlap"), qPrintable(quality->text()));
  auto* lat = w_->findChild<QLabel*>("planValueLAT");
  QVERIFY(lat && lat->text().startsWith("-"));  // the patient lies 8 mm towards +X: the couch goes -X
  auto* dock = w_->findChild<QDockWidget*>("planDock");
  QVERIFY(dock && dock->isVisible());
  const QString shots = tmpDir("plan_shots");
  QVERIFY(waitRendersShown(3));
  w_->screenshot().save(shots + "/plan_panel.png");  // to look at
  const QImage view = w_->surface()->snapshot(640, 480);
  QVERIFY(distinctColours(view) > 20);

  // Colouring off: the live surface goes back to its own colours; the reference stays shown.
  panel->setColourByDistance(false);
  QTRY_VERIFY_WITH_TIMEOUT(!w_->surface()->colourLegend().contains("to reference"), 5000);
  QVERIFY(w_->surface()->referencePointCount() > 1000);

  // Capture reference (by mouse): the live surface becomes the reference, kept for the next
  // fraction; the same patient set up against it is (almost) where it was - breathing moves
  // the capture's chest by up to its 2 mm amplitude.
  QTest::mouseClick(w_->findChild<QPushButton*>("planCaptureReference"), Qt::LeftButton);
  QTRY_VERIFY2_WITH_TIMEOUT(ref_text->text().startsWith("captured live surface") && !w_->analysisRunning(),
                            qPrintable(ref_text->text()), 60000);
  QVERIFY2(ref_text->text().contains("kept in"), qPrintable(ref_text->text()));
  QVERIFY(!w_->setupSession().result().has_value());  // a new reference clears the old result
  QTRY_VERIFY_WITH_TIMEOUT(compute->isEnabled(), 10000);
  QTest::mouseClick(compute, Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(w_->setupSession().result().has_value(), 60000);
  const Eigen::Isometry3d C = w_->setupSession().result()->patient_from_reference;
  qInfo("setup against the captured reference: %.3f mm, %.3f deg", C.translation().norm(), setup::rotationAngleDeg(C));
  QVERIFY2(
      C.translation().norm() <= 2.5 && setup::rotationAngleDeg(C) <= 1.0,
      qPrintable(
          QString("%1 mm, %2 deg against the capture").arg(C.translation().norm()).arg(setup::rotationAngleDeg(C))));
}

void GuiTest::monitoringFromThePlanPanel() {
  // Issue 34 §6 by mouse: a patient lying 8 mm / -6 mm / 4 mm and 1 / -1.5 / 2 degrees off the
  // plan, breathing, 40 s at 20 fps with the room beside it. The Plan panel's Monitor button:
  // after the breathing is learned (10 s) the seven deviation numbers show the displacement
  // against the site's tolerances (red beyond), and the beam holds naming the axis.
  const QString dir = tmpDir("monitor") + "/rec";
  setup::Pose6 truth{8, -6, 4, 1, -1.5, 2};
  {
    const planning::Plan plan = planning::readPlan((kDicom + "/rtplan.dcm").toStdString());
    planning::ContourMeshOptions mo;
    mo.spacing_mm = 1.25;
    mo.origin_shift_mm = 0.37;
    const planning::Reference body = planning::loadReference((kDicom + "/rtss.dcm").toStdString(), &plan, mo);
    SetupSceneConfig cfg;
    cfg.seed = 6;
    cfg.patient_from_reference = setup::fromPose6(truth);
    SimulatedSetupScene scene(body.mesh, cfg);
    RecordingWriterOptions wo;
    wo.fps = cfg.fps;
    wo.intrinsics = scene.intrinsics();
    wo.layout = RecordingLayout::Depth16;
    RecordingWriter wr(dir.toStdString(), wo);
    for (int k = 0; k < 800; ++k) wr.append(scene.render(k));
    wr.close();
    setup::RoomCalibration room;
    room.camera_from_room_m = scene.cameraFromRoom();
    room.method = "simulated (truth)";
    setup::writeRoomJson((dir + "/room.json").toStdString(), room);
  }
  auto* panel = w_->planPanel();
  QVERIFY(panel);
  auto* monitor = w_->findChild<QPushButton*>("planMonitor");
  auto* state = w_->findChild<QLabel*>("planMonitorState");
  QVERIFY(monitor && state);
  QVERIFY(!monitor->isEnabled());  // no reference, no room yet
  QVERIFY(w_->connectRecording(dir));
  QVERIFY(w_->loadSetupReference(kDicom + "/rtss.dcm", kDicom + "/rtplan.dcm"));
  QTRY_VERIFY_WITH_TIMEOUT(w_->setupSession().reference() != nullptr && w_->setupSession().room().has_value(), 60000);
  QTRY_VERIFY_WITH_TIMEOUT(monitor->isEnabled(), 5000);
  auto* plan_dock = w_->findChild<QDockWidget*>("planDock");
  QVERIFY(plan_dock);
  plan_dock->show();
  plan_dock->raise();
  // The workstation's engine serves the monitored patient on OpenIGTLink as `tofgate
  // --igtl-port` wires it (a ResultOutput); a peer on loopback.
  IgtlMonitorConfig ic;
  ic.port = 0;
  auto igtl = std::make_shared<IgtlMonitorStream>(ic);
  w_->engine().addResultOutput(igtl);
  const int peer = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(igtl->port()));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  QCOMPARE(::connect(peer, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  QTest::mouseClick(monitor, Qt::LeftButton);
  QVERIFY(panel->monitoring());
  QTRY_VERIFY2_WITH_TIMEOUT(state->text().contains("learning"), qPrintable(state->text()), 15000);
  QTRY_VERIFY2_WITH_TIMEOUT(state->text().startsWith("tracking"), qPrintable(state->text()), 25000);
  // The numbers: the patient's displacement (within the monitor's accuracy), the magnitude red.
  QTRY_VERIFY_WITH_TIMEOUT(panel->shownDeviation()[0] != "-", 2000);
  const QStringList shown = panel->shownDeviation();
  const double expect[6] = {truth.lat_mm, truth.long_mm, truth.vert_mm, truth.pitch_deg, truth.roll_deg, truth.yaw_deg};
  for (int k = 0; k < 6; ++k)
    QVERIFY2(std::fabs(shown[k].toDouble() - expect[k]) <= (k < 3 ? 0.8 : 0.4),
             qPrintable(QString("deviation %1: shown %2, truth %3").arg(k).arg(shown[k]).arg(expect[k])));
  auto* lat = w_->findChild<QLabel*>("planDeviation0");
  QVERIFY2(lat->styleSheet().contains("#c62828"), qPrintable(lat->styleSheet()));  // 8 mm > 3 mm: red
  // The beam holds, naming the axis and the reason.
  QTRY_VERIFY_WITH_TIMEOUT(
      w_->engine().latest() && w_->engine().latest()->beam.reason == GateReason::PositionOutOfTolerance, 5000);
  QVERIFY(!w_->engine().latest()->beam.on);
  QVERIFY2(QString::fromStdString(w_->engine().latest()->beam.roi).startsWith("dev_"),
           qPrintable(QString::fromStdString(w_->engine().latest()->beam.roi)));
  // Tracking: a TRANSFORM per frame and the surface at 2 Hz went to the peer, which read them.
  QTRY_VERIFY_WITH_TIMEOUT(igtl->counters().transforms > 5 && igtl->counters().surfaces > 0, 5000);
  {
    std::vector<char> buf(1 << 20);
    QVERIFY(::recv(peer, buf.data(), buf.size(), MSG_DONTWAIT) > 58);  // at least one whole header
    ::close(peer);
  }
  // The curves: dev_vert and dev_mag under the ROIs', their tolerance as the band and in the
  // readout; the magnitude's curve reads what the panel's |d| shows.
  auto* vert_info = w_->findChild<ui::StatusText*>("curveInfo_dev_vert");
  auto* mag_info = w_->findChild<ui::StatusText*>("curveInfo_dev_mag");
  QVERIFY(w_->findChild<QWidget*>("curve_dev_vert") && w_->findChild<QWidget*>("curve_dev_mag"));
  QVERIFY(vert_info && mag_info);
  QTRY_VERIFY2_WITH_TIMEOUT(mag_info->text().contains("tolerance 3.0 mm"), qPrintable(mag_info->text()), 3000);
  QVERIFY2(vert_info->text().contains("tolerance +-3.0 mm"), qPrintable(vert_info->text()));
  QTRY_VERIFY2_WITH_TIMEOUT(mag_info->text().contains("[hold]"), qPrintable(mag_info->text()), 3000);
  {
    const double shown_mag = panel->shownDeviation()[6].toDouble();
    const QStringList lines = mag_info->text().split('\n');
    QVERIFY(lines.size() >= 2);
    const double curve_mag = lines[1].split(' ')[0].toDouble();
    QVERIFY2(std::fabs(curve_mag - shown_mag) <= 0.25,
             qPrintable(mag_info->text() + " vs " + QString::number(shown_mag)));
    QVERIFY(curve_mag > 5);  // 8, -6, 4 mm: 10.8 mm at the isocentre
  }
  const QString shots = tmpDir("monitor_shots");
  QVERIFY(waitRendersShown(3));
  w_->screenshot().save(shots + "/monitoring.png");  // to look at
  // DIBH from the panel: a window of -20..+20 mm on the vertical deviation replaces the site's
  // vertical tolerance (the bar's limit reads 20), the monitor restarts without the breathing
  // taken out, and the state line counts the breath holds.
  auto* dibh = w_->findChild<QCheckBox*>("planDibh");
  auto* low = w_->findChild<QDoubleSpinBox*>("planDibhLow");
  auto* high = w_->findChild<QDoubleSpinBox*>("planDibhHigh");
  QVERIFY(dibh && low && high);
  low->setValue(-20);
  high->setValue(20);
  QTest::mouseClick(dibh, Qt::LeftButton, {}, QPoint(8, dibh->height() / 2));
  QVERIFY(dibh->isChecked());
  QTRY_VERIFY2_WITH_TIMEOUT(state->text().contains("learning"), qPrintable(state->text()), 15000);
  QTRY_VERIFY2_WITH_TIMEOUT(state->text().contains("breath holds"), qPrintable(state->text()), 25000);
  bool window_shown = false;
  for (QProgressBar* b : panel->findChildren<QProgressBar*>()) window_shown |= b->format().endsWith("/ 20.0");
  QVERIFY(window_shown);
  QTRY_VERIFY2_WITH_TIMEOUT(
      w_->findChild<ui::StatusText*>("curveInfo_dev_vert") &&
          w_->findChild<ui::StatusText*>("curveInfo_dev_vert")->text().contains("DIBH window -20.0..20.0 mm"),
      "the dev_vert curve shows the DIBH window", 5000);
  w_->screenshot().save(shots + "/monitoring_dibh.png");  // to look at
  QTest::mouseClick(dibh, Qt::LeftButton, {}, QPoint(8, dibh->height() / 2));
  QVERIFY(!dibh->isChecked());
  // Stopped: the deviation goes, the beam no longer held by the position.
  QTest::mouseClick(monitor, Qt::LeftButton);
  QVERIFY(!panel->monitoring());
  QTRY_VERIFY_WITH_TIMEOUT(w_->engine().latest() && !w_->engine().latest()->deviation.has_value(), 5000);
  QVERIFY(w_->engine().latest()->beam.reason != GateReason::PositionOutOfTolerance);
  QTRY_VERIFY_WITH_TIMEOUT(!w_->findChild<QWidget*>("curve_dev_mag"), 5000);  // the deviation curves go too
}
