#pragma once
// PlanPanel (issue 33 §5): patient setup against the planning CT in the workstation. The
// reference (structure set and plan, a mesh file, or the live surface captured), a region of
// the structure set, the room calibration (room.json or the chessboard at the isocentre), and
// "Compute setup" (the window's background job: progress and Cancel under the beam indicator).
// The result: the couch correction in six large numbers (lat / long / vert in mm, pitch / roll
// / yaw in degrees, IEC 61217) with the direction each one moves the couch, and the quality
// (RMS residual, overlap). The session model is planning::SetupSession (Qt-free).
#include <QWidget>

#include "tofgate/gating/tolerance_gate.h"
#include "tofgate/setup/motion_monitor.h"
#include "tofgate/setup/setup_registration.h"

class QCheckBox;
class QDoubleSpinBox;
class QProgressBar;
class QComboBox;
class QLabel;
class QPushButton;
class QSpinBox;

namespace tofgate::ui {

class PlanPanel : public QWidget {
  Q_OBJECT
 public:
  explicit PlanPanel(QWidget* parent = nullptr);
  void setReferenceText(const QString& text);
  /// The structure set's ROIs for the region choice (empty: the whole reference only).
  void setRegions(const QStringList& rois, const QString& current);
  QString region() const;  ///< "" = the whole reference
  void setRoomText(const QString& text);
  int framesAveraged() const;
  void setCanCompute(bool can, const QString& why_not);
  /// The result (nullptr: none) and a line under the numbers (the quality, or what failed).
  void setResult(const setup::SetupResult* r, const QString& line);
  /// The six numbers as shown ("-12.0"), lat long vert pitch roll yaw; for tests.
  QStringList shownNumbers() const;
  bool colourByDistance() const;
  void setColourByDistance(bool on);
  // Intrafraction monitoring (issue 34 §6): the toggle, the treatment site's tolerances, and the
  // seven deviation bars (lat long vert mm, pitch roll yaw degrees, magnitude mm) coloured
  // against the tolerances - green inside two thirds, amber inside, red beyond.
  void setCanMonitor(bool can, const QString& why_not);
  bool monitoring() const;
  void setMonitoring(bool on);
  QString site() const;
  /// Deep-inspiration breath hold (issue 34 §4): the vertical deviation within [low, high] mm of
  /// a breath-hold reference instead of the site's vertical tolerance (breathing not taken out).
  bool dibh() const;
  double dibhLowMm() const;
  double dibhHighMm() const;
  /// The last frame's deviation (nullptr: none) against the tolerances in use; with DIBH the
  /// breath holds so far (the tolerance gate's) on the state line.
  void setDeviation(const setup::DeviationSample* d, const ToleranceConfig& tol,
                    const BreathHoldStats* holds = nullptr);
  /// The seven values as shown ("+1.2"), and the state line; for tests.
  QStringList shownDeviation() const;
  QString monitorStateText() const;

 signals:
  void openStructureSetRequested();
  void openMeshRequested();
  void captureReferenceRequested();
  void regionChanged(const QString& region);
  void openRoomRequested();
  void calibrateRoomRequested();
  void computeRequested();
  void saveRequested();
  void colourByDistanceToggled(bool on);
  void monitorToggled(bool on);
  void siteChanged(const QString& site);
  void dibhChanged();

 private:
  QLabel* ref_text_ = nullptr;
  QComboBox* region_ = nullptr;
  QLabel* room_text_ = nullptr;
  QSpinBox* frames_ = nullptr;
  QPushButton* compute_ = nullptr;
  QPushButton* save_ = nullptr;
  QLabel* why_ = nullptr;
  QLabel* value_[6] = {};
  QLabel* direction_[6] = {};
  QLabel* quality_ = nullptr;
  QCheckBox* colour_ = nullptr;
  QPushButton* monitor_ = nullptr;
  QComboBox* site_ = nullptr;
  QCheckBox* dibh_ = nullptr;
  QDoubleSpinBox* dibh_low_ = nullptr;
  QDoubleSpinBox* dibh_high_ = nullptr;
  QLabel* monitor_state_ = nullptr;
  QLabel* dev_value_[7] = {};
  QProgressBar* dev_bar_[7] = {};
};

}  // namespace tofgate::ui
