#pragma once
// RegistrationPanel (issue 4 §1, the registration of issue 5 in the workstation): the two frames
// to register - captured now or picked on the curves (e.g. an exhale and an inhale) - with
// their markers, the correspondence strategy (Amberg NICP with the paper's four strategies,
// docs/registration.md), Start (the worker, progress bar and Cancel are the window's job row),
// and the result: distance-map figures, the correspondence histogram (how many target points
// were chosen by k registered source points; k = 1 is ideal) and the distance map on the 3-D
// surface (a toggle; the live view resumes when it is off).
#include <QWidget>

#include "tofgate/registration/nicp.h"

class QCheckBox;
class QComboBox;
class QLabel;
class QPushButton;
namespace QtCharts {
class QChartView;
class QBarSet;
class QBarCategoryAxis;
class QValueAxis;
}  // namespace QtCharts

namespace tofgate::ui {

class RegistrationPanel : public QWidget {
  Q_OBJECT
 public:
  explicit RegistrationPanel(QWidget* parent = nullptr);
  /// "t = 12.34 s, 5342 patient points, 6 markers" for the source (false) or target (true).
  void setFrameInfo(bool target, const QString& text);
  Correspondence strategy() const;
  void setStrategy(Correspondence c);
  /// While picking on the curves: 1 = the next click is the source, 2 = the target, 0 = off.
  void setPickStage(int stage);
  void setCanStart(bool can, const QString& why_not);
  /// A finished registration (nullptr: none yet) and its one-line summary.
  void setResult(const NicpResult* r, const QString& summary);
  bool showDistanceMap() const;
  void setShowDistanceMap(bool on);
  /// The histogram as drawn: bar k = target points chosen k times (the last bar: k or more).
  std::vector<double> histogramBars() const;

 signals:
  void captureRequested(bool target);
  void pickOnCurvesToggled(bool on);
  void startRequested();
  void showDistanceMapToggled(bool on);
  void strategyChanged();

 private:
  QLabel* src_info_ = nullptr;
  QLabel* tgt_info_ = nullptr;
  QPushButton* pick_ = nullptr;
  QComboBox* strategy_ = nullptr;
  QPushButton* start_ = nullptr;
  QLabel* result_ = nullptr;
  QCheckBox* show_map_ = nullptr;
  QtCharts::QChartView* hist_view_ = nullptr;
  QtCharts::QBarSet* bars_ = nullptr;
  QtCharts::QBarCategoryAxis* hist_x_ = nullptr;
  QtCharts::QValueAxis* hist_y_ = nullptr;
};

}  // namespace tofgate::ui
