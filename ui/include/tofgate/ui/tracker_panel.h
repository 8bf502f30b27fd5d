#pragma once
// TrackerPanel (issue 14 §8): the stereo tracker's side of the workstation - which tracker
// (simulated MicronTracker, a tracker recording, OpenIGTLink host:port), its own state
// (TRACKING / MARKER OUT OF VIEW / TRACKER LOST / NOT CALIBRATED), the calibration in use
// (load calibration.json: FRE, TRE, lag), and one marker's trajectory in the table frame (AP,
// SI, RL in mm; seed 001 Fig. 3) with PNG/SVG/PDF export. A thin panel: the MainWindow owns the
// tracker and the engine; the panel shows EngineResults and asks by signals.
#include <QWidget>
#include <deque>
#include <string>
#include <vector>

#include "tofgate/engine/pipeline.h"
#include "tofgate/ui/workstation_settings.h"

class QComboBox;
class QLabel;
class QLineEdit;
class QPushButton;
class QSpinBox;
class QVBoxLayout;
namespace QtCharts {
class QChartView;
class QLineSeries;
class QValueAxis;
}  // namespace QtCharts

namespace tofgate::ui {

class TrackerPanel : public QWidget {
  Q_OBJECT
 public:
  explicit TrackerPanel(QWidget* parent = nullptr);
  /// A frame result: its tracker state and marker values (the plot's points).
  void addResult(const EngineResult& r);
  /// A tracker sample's result (the trajectory's points, at the sample's camera time).
  void addTrackerResult(const TrackerResult& r);
  void refresh();
  /// What the tracker source is, after MainWindow connected or failed ("" = none).
  void setSource(const QString& what, bool connected);
  void setCalibrationText(const QString& text);
  /// The calibration capture (issue 14 §6, §8): what it is doing (capturing, solving) or what it
  /// found (FRE, TRE, lag, pairs); whether a found calibration can be used or saved.
  void setCaptureText(const QString& text);
  QString captureText() const;
  void setCaptureResult(bool available);
  void setCapturing(bool on);
  QString stateText() const;
  QString calibrationText() const;
  /// Points of the plotted marker's AP curve in the visible window, and their times (s before now).
  int plottedPoints() const;
  std::vector<double> plottedTimes() const;
  QString plottedMarker() const;
  /// False when that tool has not been seen yet.
  bool selectMarker(const QString& tool);
  bool exportImage(const QString& path, QSize size, QString* error);
  /// The tracker's kind, where, Connect / Disconnect and state line, at the top of the dock.
  QWidget* sourceBox() const { return source_box_; }
  /// The tracker's state in one line and a button that opens the dock, for the Source panel
  /// (this panel's child until reparented).
  QWidget* summaryBox() const { return summary_box_; }
  /// The choice the controls describe (for Connect).
  TrackerChoice choice() const;
  void setChoice(const TrackerChoice& c);

 signals:
  void connectRequested(const tofgate::ui::TrackerChoice& c);
  void disconnectRequested();
  void calibrationRequested(const QString& path);
  void captureRequested(int seconds);
  void useCaptureRequested();
  void saveCaptureRequested(const QString& path);
  void dockRequested();

 private:
  void renderTo(QPainter& p, const QRect& r);
  QWidget* buildSourceBox();
  QWidget* buildCaptureBox();
  void buildTrajectoryPlot(QVBoxLayout* l);
  void setState(const QString& text, const QString& style);  // both state lines
  QWidget* source_box_ = nullptr;
  QWidget* summary_box_ = nullptr;
  QComboBox* kind_ = nullptr;
  QLineEdit* where_ = nullptr;
  QPushButton *connect_ = nullptr, *disconnect_ = nullptr, *calib_ = nullptr, *export_ = nullptr;
  QLabel *state_ = nullptr, *dock_state_ = nullptr, *source_ = nullptr, *calib_label_ = nullptr,
         *capture_text_ = nullptr;
  QSpinBox* capture_secs_ = nullptr;
  QPushButton *capture_ = nullptr, *capture_use_ = nullptr, *capture_save_ = nullptr;
  QComboBox* marker_ = nullptr;
  QtCharts::QChartView* view_ = nullptr;
  QtCharts::QLineSeries* series_[3] = {nullptr, nullptr, nullptr};
  QtCharts::QValueAxis *ax_ = nullptr, *ay_ = nullptr;
  struct Point {
    double t, ap, si, rl;
  };
  std::map<std::string, std::deque<Point>> history_;  // per tool, the last 60 s
  double last_t_ = 0;
  bool dirty_ = false;
};

}  // namespace tofgate::ui
