#pragma once
// SignalPlots: one live, scrolling breathing curve per ROI (Qt Charts), in the ROI's colour,
// with the current value, breathing rate and amplitude; a window of 30 s by default
// (adjustable); pause and scroll back through the whole session. Also exports the plots to
// PNG, SVG and PDF and the session's signals to CSV.
#include <QWidget>
#include <map>
#include <string>
#include <vector>

#include "tofgate/engine/pipeline.h"
#include "tofgate/gating/gate.h"

class QVBoxLayout;
class QScrollBar;
class QLabel;
namespace QtCharts {
class QChartView;
class QLineSeries;
class QAreaSeries;
class QValueAxis;
}  // namespace QtCharts
class QScrollArea;

namespace tofgate::ui {

class SignalPlots : public QWidget {
  Q_OBJECT
 public:
  explicit SignalPlots(QWidget* parent = nullptr);
  /// Appends the result's samples (one per ROI); a new ROI set starts new curves.
  /// display_t_s (finite): the time to draw a frameless result at instead of its own (the
  /// engine stamps those with the last frame's time): a live source that stopped shows the time
  /// passing - the curves move on, empty, and rate and amplitude read "--".
  void addResult(const EngineResult& r, double display_t_s = NAN);
  /// Redraws the visible window (called on the GUI timer, coalesced).
  void refresh();
  void setWindowSeconds(double s);
  double windowSeconds() const { return window_s_; }
  void setPaused(bool p);
  bool paused() const { return paused_; }
  void clear();
  int curveCount() const { return static_cast<int>(curves_.size()); }
  /// Samples received by curve k (valid ones).
  size_t sampleCount(int k) const;
  /// Line segments drawn for curve k in the visible window (a gap or an ROI edit starts one).
  int segmentCount(int k) const { return k >= 0 && k < curveCount() ? curves_[k].segments_shown : 0; }
  /// Session time of the newest point drawn on curve k (NaN when nothing is drawn), and the
  /// end of the visible window (s).
  double lastDrawnTime(int k) const;
  double viewEnd() const { return view_end_s_; }
  std::vector<std::string> curveNames() const;
  /// Every curve is tall enough for its axes: tick labels under each plot, the time axis's
  /// title under the lowest; *why names the first that is not (for tests and diagnostics).
  bool axesReadable(QString* why = nullptr) const;
  /// Minimum height of one curve (px): a plot, its tick labels and the time axis title.
  static constexpr int kCurveMinHeightPx = 125;
  /// A second without any frame (a seek, a recording's loop, a stall): the rate and amplitude
  /// count from after it.
  static constexpr double kStreamBreakS = 1.0;
  /// The gating window drawn on curve k (signal units, as shown: open-ended bounds clipped
  /// to the axis); false when that ROI is not gated.
  bool gateBand(int k, double* lo, double* hi) const;
  /// The beam-on stretches drawn on curve k (session time, s; first and last sample of each
  /// run) within the visible window; empty unless that ROI drives the beam.
  std::vector<std::pair<double, double>> beamOnSpans(int k) const;
  /// Curve k's channel gates on its predicted signal: the predictions are drawn dashed at the
  /// times they are for, ahead of now by the horizon. How far the dashed line reaches past the
  /// newest sample (s; NaN when none is drawn).
  double predictionLeadS(int k) const;

  bool exportImage(const QString& path, QSize size, QString* error);  ///< .png .svg .pdf
  /// Names the session in exports (the source: "Simulated patient", a recording's folder).
  void setSessionLabel(const QString& label);
  /// The configured gating per channel: an export's legend says the window as configured
  /// ("amplitude-percent 0-30 %"), then where that puts it now in mm.
  void setGateSettings(const std::map<std::string, GateConfig>& settings) { gate_settings_ = settings; }
  /// The position tolerances in use (the deviation curves' bands: dev_vert, dev_mag).
  void setTolerances(const ToleranceConfig& t) { tolerances_ = t; }
  /// The signals CSV contract with the beam decision as the trailing `gate` column; written to
  /// a temporary file and renamed (never half-written).
  bool exportCsv(const QString& path, QString* error) const;

  /// Marks an instant on every curve (which 0: the registration's source, 1: its target) as a
  /// dashed vertical line; NaN removes it.
  void setMark(int which, double t_s);
  double mark(int which) const { return which == 0 || which == 1 ? marks_[which] : NAN; }
  /// The mark is drawn on curve k (it lies within the visible window).
  bool markShown(int k, int which) const;
  /// While on, a left click on a curve emits timePicked with the session time under it.
  /// pickable_from_s: the oldest instant a frame is kept for (NaN: no limit); while picking,
  /// the paused view scrolls back only that far.
  void setPickMode(bool on, double pickable_from_s = NAN);
  /// The span the paused view's end can scroll over (s, session time).
  std::pair<double, double> scrollRangeS() const;
  bool pickMode() const { return pick_mode_; }
  /// Where session time t_s is drawn on curve k, in its chart view's viewport (for tests and
  /// overlays); (-1, -1) when outside the window.
  QPoint viewportPosOfTime(int k, double t_s) const;

 signals:
  void timePicked(double t_s);

 protected:
  bool eventFilter(QObject* o, QEvent* e) override;

 private:
  /// The axis counts seconds before now (live) rather than session time (paused, exports).
  bool liveAxis() const;
  /// Session time of axis value x (the live axis counts seconds before now).
  double axisToSession(double x) const;
  double axisOffset() const;
  bool pick_mode_ = false;
  struct Curve {
    std::string name;
    std::uint32_t rgb;
    std::vector<double> t, v;
    std::vector<std::int8_t> beam;  ///< the beam decision at each sample (1 on, 0 hold)
    QtCharts::QChartView* view = nullptr;
    QtCharts::QLineSeries* series = nullptr;
    /// More line segments (the first is `series`): a curve is broken where its ROI was
    /// edited and across gaps (> 0.5 s without a valid sample: a seek, an unplug, settling).
    std::vector<QtCharts::QLineSeries*> extra;
    QtCharts::QLineSeries* marks[2] = {nullptr, nullptr};  ///< registration source / target instants
    std::vector<std::uint32_t> seg;                        ///< segment number of each sample (new at an ROI edit)
    std::uint32_t cur_seg = 0;
    std::vector<std::pair<double, double>> outline;  ///< the ROI's outline (pixels) at the last sample
    int segments_shown = 0;
    QtCharts::QValueAxis* ax = nullptr;
    QtCharts::QValueAxis* ay = nullptr;
    class StatusText* info = nullptr;
    QtCharts::QAreaSeries* band = nullptr;  ///< the gating window (target band)
    QtCharts::QLineSeries* band_lo = nullptr;
    QtCharts::QLineSeries* band_hi = nullptr;
    bool gated = false;
    bool gate_open = false;
    double duty = NAN;                    ///< the gate's duty cycle (gated ROIs)
    double gate_lo = NAN, gate_hi = NAN;  ///< the window now (may be +-inf)
    double shown_lo = NAN, shown_hi = NAN;
    QtCharts::QAreaSeries* beam_area = nullptr;  ///< the beam-on strip
    QtCharts::QLineSeries* beam_lo = nullptr;
    QtCharts::QLineSeries* beam_hi = nullptr;
    bool drives_beam = false;  ///< this ROI's gating decides the beam
    std::vector<double> pred;  ///< the prediction made at each sample, for t + horizon_s (NaN: none)
    double horizon_s = NAN;
    bool predicting = false;                       ///< the channel gates on its predicted signal
    QtCharts::QLineSeries* pred_series = nullptr;  ///< the predictions, dashed, ahead of now
    std::vector<std::pair<double, double>> beam_spans;
  };
  void fitValueAxis(Curve& c);
  // The steps of refresh(), per curve.
  struct WindowSamples {
    size_t i0 = 0;                                ///< first sample of the window in the curve
    std::vector<std::pair<size_t, size_t>> segs;  ///< [begin, end) into t / v
    std::vector<double> t, v;
    std::vector<std::uint32_t> seg;
    double vmin = INFINITY, vmax = -INFINITY;
  };
  static WindowSamples windowSamples(const Curve& c, double t0, double t1);
  void drawSegments(Curve& c, WindowSamples& w, double off);
  void drawGateBand(Curve& c, double t0, double t1, double off);
  void drawBeamAndMarks(Curve& c, size_t i0, double t0, double t1, double off);
  void drawPrediction(Curve& c, double t1, double off);
  void updateScrollRange();
  double pickable_from_s_ = NAN;
  void rebuild(const EngineResult& r);
  double exportStart() const;  ///< the window's start (exports: the data's, when shorter)
  void renderTo(QPainter& p, const QRect& target);
  std::vector<Curve> curves_;
  std::vector<double> t_all_;
  std::uint64_t roi_version_ = ~0ull;
  double window_s_ = 30.0;
  bool paused_ = false;
  bool absolute_axis_ = false;
  bool no_frames_ = false;  ///< the newest result is a frameless one of a live source (drawn at display_t_s)
  QString session_label_;
  ToleranceConfig tolerances_;
  /// The live axis' offset at the last refresh: the drawn series' x + it = session time (the
  /// view may have moved on since - frameless results advance it between refreshes).
  double drawn_offset_ = 0;
  double marks_[2] = {NAN, NAN};  ///< session time on the axis even when live (exports)
  double view_end_s_ = 0;
  QVBoxLayout* layout_ = nullptr;  ///< the curve rows, inside rows_scroll_
  QScrollArea* rows_scroll_ = nullptr;
  std::map<std::string, GateConfig> gate_settings_;
  QScrollBar* scroll_ = nullptr;
  bool dirty_ = false;
};

}  // namespace tofgate::ui
