#include "tofgate/ui/signal_plots.h"
#include "tofgate/ui/export_image.h"

#include <QDateTime>
#include <QFile>
#include <QGraphicsLayout>
#include <QGraphicsScene>
#include <QHBoxLayout>
#include <QLabel>
#include <QMouseEvent>
#include <QPainter>
#include <QPdfWriter>
#include <QSaveFile>
#include <QScrollArea>
#include <QScrollBar>
#include <QSvgGenerator>
#include <QTextStream>
#include <QVBoxLayout>
#include <QtCharts/QAreaSeries>
#include <QtCharts/QChart>
#include <QtCharts/QChartView>
#include <QtCharts/QLineSeries>
#include <QtCharts/QValueAxis>
#include <algorithm>
#include <cmath>

#include "tofgate/signal/breathing_stats.h"
#include "tofgate/ui/status_text.h"

using namespace QtCharts;

namespace tofgate::ui {

SignalPlots::SignalPlots(QWidget* parent) : QWidget(parent) {
  auto* outer = new QVBoxLayout(this);
  outer->setContentsMargins(2, 2, 2, 2);
  // The curves stack in a vertical scroll area: each keeps the height its axes need to stay
  // readable (tick labels, titles), and more curves than fit scroll instead of being squeezed
  // until their labels are cut off.
  rows_scroll_ = new QScrollArea(this);
  rows_scroll_->setObjectName("curveRows");
  rows_scroll_->setWidgetResizable(true);
  rows_scroll_->setFrameShape(QFrame::NoFrame);
  rows_scroll_->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  auto* rows = new QWidget(rows_scroll_);
  layout_ = new QVBoxLayout(rows);
  layout_->setContentsMargins(0, 0, 0, 0);
  layout_->setSpacing(2);
  rows_scroll_->setWidget(rows);
  outer->addWidget(rows_scroll_, 1);
  scroll_ = new QScrollBar(Qt::Horizontal, this);
  scroll_->setObjectName("signalScroll");
  scroll_->setToolTip("Scroll back through the session (pause first)");
  scroll_->setEnabled(false);
  outer->addWidget(scroll_);
  connect(scroll_, &QScrollBar::valueChanged, this, [this](int v) {
    if (paused_) {
      view_end_s_ = v / 10.0;
      dirty_ = true;
      refresh();
    }
  });
  setMinimumHeight(200);
}

void SignalPlots::clear() {
  marks_[0] = marks_[1] = NAN;
  for (auto& c : curves_) delete c.view->parentWidget();
  curves_.clear();
  t_all_.clear();
  roi_version_ = ~0ull;
}

namespace {

struct PlotChannel {
  std::string name;
  std::uint32_t color_rgb;
};

// The deviation channels shown as curves while the patient is monitored (issue 34 §2): the
// vertical deviation (DIBH's signal) and the isocentre's displacement; all seven are the Plan
// panel's bars and the signals CSV's columns.
constexpr int kDevCurves[] = {2, 6};  // deviationColumns(): dev_vert_mm, dev_mag_mm
constexpr std::uint32_t kDevRgb[] = {0x6a1b9a, 0x37474f};

std::string devCurveName(int k) {
  const std::string& col = setup::deviationColumns()[static_cast<size_t>(k)];
  return col.substr(0, col.rfind('_'));  // dev_vert, dev_mag: the gate stream's channel names
}

std::vector<PlotChannel> plotChannels(const EngineResult& r) {
  std::vector<PlotChannel> v;
  for (auto& s : r.samples) v.push_back({s.name, s.color_rgb});
  if (r.deviation)
    for (size_t i = 0; i < std::size(kDevCurves); ++i) v.push_back({devCurveName(kDevCurves[i]), kDevRgb[i]});
  return v;
}

}  // namespace

void SignalPlots::rebuild(const EngineResult& r) {
  // A new ROI set: keep curves whose name survives, add new ones.
  std::vector<Curve> old;
  old.swap(curves_);
  for (const PlotChannel& s : plotChannels(r)) {
    auto it = std::find_if(old.begin(), old.end(), [&](const Curve& c) { return c.name == s.name && c.view; });
    if (it != old.end()) {
      it->rgb = s.color_rgb;
      curves_.push_back(*it);
      it->view = nullptr;
      continue;
    }
    Curve c;
    c.name = s.name;
    c.rgb = s.color_rgb;
    auto* row = new QWidget(layout_->parentWidget());
    auto* hl = new QHBoxLayout(row);
    hl->setContentsMargins(0, 0, 0, 0);
    auto* chart = new QChart;
    chart->legend()->hide();
    chart->setMargins(QMargins(4, 4, 4, 4));
    chart->setBackgroundRoundness(0);
    // The gating window as a translucent band behind the curve (visual coaching).
    c.band_lo = new QLineSeries;
    c.band_hi = new QLineSeries;
    c.band = new QAreaSeries(c.band_hi, c.band_lo);
    c.band->setName("gating window");
    c.band->setBrush(QColor(46, 125, 50, 60));
    c.band->setPen(QPen(QColor(46, 125, 50, 160), 1.0, Qt::DashLine));
    c.band->setVisible(false);
    chart->addSeries(c.band);
    // The beam decision along the curve that drives it: a green strip at the foot of the plot
    // under every stretch of time the beam was on (as an RPM gate trace).
    c.beam_lo = new QLineSeries;
    c.beam_hi = new QLineSeries;
    c.beam_area = new QAreaSeries(c.beam_hi, c.beam_lo);
    c.beam_area->setName("beam on");
    c.beam_area->setBrush(QColor(46, 125, 50, 200));
    c.beam_area->setPen(Qt::NoPen);
    c.beam_area->setVisible(false);
    chart->addSeries(c.beam_area);
    for (int m = 0; m < 2; ++m) {
      c.marks[m] = new QLineSeries;
      c.marks[m]->setName(m == 0 ? "registration source" : "registration target");
      c.marks[m]->setPen(QPen(QColor(m == 0 ? "#1565c0" : "#c62828"), 2.0, Qt::DashLine));
      chart->addSeries(c.marks[m]);
    }
    // The predictions (a channel gated on its predicted signal), under the measured curve: the
    // measured series stays the chart's last, drawn on top.
    c.pred_series = new QLineSeries;
    c.pred_series->setName("predicted");
    QPen dashed(QColor(38, 50, 56), 3.0, Qt::DashLine);  // dark grey, wider: it shows beside the curve
    c.pred_series->setPen(dashed);
    chart->addSeries(c.pred_series);
    c.series = new QLineSeries;
    c.series->setUseOpenGL(false);
    QPen pen(QColor::fromRgb(s.color_rgb));
    pen.setWidthF(2.0);
    c.series->setPen(pen);
    chart->addSeries(c.series);
    c.ax = new QValueAxis;
    c.ax->setTitleText("t (s)");
    c.ax->setLabelFormat("%.0f");
    c.ay = new QValueAxis;
    c.ay->setTitleText(QString::fromStdString(s.name + " (mm)"));
    c.ay->setLabelFormat("%.1f");
    chart->addAxis(c.ax, Qt::AlignBottom);
    chart->addAxis(c.ay, Qt::AlignLeft);
    c.series->attachAxis(c.ax);
    c.series->attachAxis(c.ay);
    c.pred_series->attachAxis(c.ax);
    c.pred_series->attachAxis(c.ay);
    c.band->attachAxis(c.ax);
    c.band->attachAxis(c.ay);
    c.beam_area->attachAxis(c.ax);
    c.beam_area->attachAxis(c.ay);
    for (auto* m : c.marks) {
      m->attachAxis(c.ax);
      m->attachAxis(c.ay);
    }
    c.view = new QChartView(chart, row);
    // A resize (more curves, the splitter) refits the height ticks at once, not at the next sample.
    connect(
        chart, &QChart::plotAreaChanged, this,
        [this, chart] {
          for (auto& cc : curves_)
            if (cc.view && cc.view->chart() == chart) fitValueAxis(cc);
        },
        Qt::QueuedConnection);
    c.view->viewport()->installEventFilter(this);
    c.view->setObjectName(QString::fromStdString("curve_" + s.name));
    c.view->setRenderHint(QPainter::Antialiasing);
    c.view->setMinimumHeight(kCurveMinHeightPx);
    QFont small;
    small.setPointSizeF(7.5);
    c.ax->setLabelsFont(small);
    c.ay->setLabelsFont(small);
    c.ax->setTitleFont(small);
    c.ay->setTitleFont(small);
    c.info = new StatusText(4, row);  // paint-only: a new value does not re-layout the window
    c.info->setObjectName(QString::fromStdString("curveInfo_" + s.name));
    c.info->setFixedWidth(170);
    c.info->setColor(QColor::fromRgb(s.color_rgb));
    c.info->setBold(true);
    hl->addWidget(c.view, 1);
    hl->addWidget(c.info);
    layout_->addWidget(row, 1);  // equal shares of the height
    curves_.push_back(c);
  }
  for (auto& c : old)
    if (c.view) delete c.view->parentWidget();
  // One time axis for the stack (as on an RPM or a monitor strip): its title under the lowest
  // curve only, tick labels on each so that a curve scrolled into view alone still reads.
  for (size_t k = 0; k < curves_.size(); ++k) curves_[k].ax->setTitleVisible(k + 1 == curves_.size());
  roi_version_ = r.roi_version;
}

void SignalPlots::fitValueAxis(Curve& c) {
  // A short plot gets fewer height ticks (Qt Charts elides a tick label to "..." once the
  // labels are closer than their own height) and the bare unit as its title when the ROI's
  // name would not fit along the axis.
  const double plot_h = c.view->chart()->plotArea().height();
  if (plot_h <= 0) return;
  const double label_h = QFontMetricsF(c.ay->labelsFont()).height();
  const int ticks = std::clamp(static_cast<int>(plot_h / (1.8 * label_h)) + 1, 2, 5);
  if (c.ay->tickCount() != ticks) c.ay->setTickCount(ticks);
  const QString full = QString::fromStdString(c.name + " (mm)");
  const QString t = QFontMetricsF(c.ay->titleFont()).horizontalAdvance(full) <= plot_h ? full : QString("mm");
  if (c.ay->titleText() != t) c.ay->setTitleText(t);
}

bool SignalPlots::axesReadable(QString* why) const {
  for (size_t k = 0; k < curves_.size(); ++k) {
    const Curve& c = curves_[k];
    const QChart* chart = c.view->chart();
    const QSizeF need = chart->effectiveSizeHint(Qt::MinimumSize);
    const QSize have = c.view->viewport()->size();
    const QString name = QString::fromStdString(c.name);
    if (have.height() + 0.5 < need.height()) {
      if (why) *why = QString("%1: %2 px high, its axes need %3").arg(name).arg(have.height()).arg(need.height());
      return false;
    }
    // Room under the plot area for the tick labels (and the title on the lowest curve).
    const QFontMetricsF lab(c.ax->labelsFont()), tit(c.ax->titleFont());
    const double below = chart->size().height() - chart->plotArea().bottom();
    const double want = lab.height() + (c.ax->isTitleVisible() ? tit.height() : 0.0);
    if (!c.ax->labelsVisible() || below + 0.5 < want) {
      if (why) *why = QString("%1: %2 px under the plot for %3 px of time labels").arg(name).arg(below).arg(want);
      return false;
    }
    // Height ticks far enough apart that none is elided, and the value axis titled with its unit.
    const double spacing = chart->plotArea().height() / std::max(1, c.ay->tickCount() - 1);
    if (spacing < 1.8 * lab.height()) {
      if (why) *why = QString("%1: height ticks %2 px apart for %3 px labels").arg(name).arg(spacing).arg(lab.height());
      return false;
    }
    if (!c.ay->titleText().endsWith("(mm)") && c.ay->titleText() != "mm") {
      if (why) *why = name + ": the height axis has no unit";
      return false;
    }
    if (QFontMetricsF(c.ay->titleFont()).horizontalAdvance(c.ay->titleText()) > chart->plotArea().height() + 0.5) {
      if (why) *why = name + ": the height axis title is cut";
      return false;
    }
  }
  if (!curves_.empty() && !curves_.back().ax->isTitleVisible()) {
    if (why) *why = "the time axis has no title";
    return false;
  }
  return true;
}

void SignalPlots::addResult(const EngineResult& r, double display_t_s) {
  const size_t channels = r.samples.size() + (r.deviation ? std::size(kDevCurves) : 0);
  if (r.roi_version != roi_version_ || curves_.size() != channels) rebuild(r);
  no_frames_ = r.frameless && std::isfinite(display_t_s);
  const double t = no_frames_ ? std::max(display_t_s, r.t_s) : r.t_s;
  // Frameless results ("no frame since ...") advance their time with the wall clock; a frame
  // that then arrives with an earlier time (a player resumed or slowed down, a camera's own
  // clock) replaces those placeholders, so every curve's time stays sorted (out of order, the
  // drawing stopped at the first placeholder: after a 35 s pause nothing new was drawn).
  if (!r.frameless) {
    while (!t_all_.empty() && t_all_.back() >= t) {
      t_all_.pop_back();
      for (auto& c : curves_)
        if (!c.t.empty() && c.t.back() >= t) {
          c.t.pop_back();
          c.v.pop_back();
          c.beam.pop_back();
          c.seg.pop_back();
          c.pred.pop_back();
        }
    }
  }
  t_all_.push_back(t);
  for (size_t k = 0; k < curves_.size() && k < r.samples.size(); ++k) {
    // An edited ROI (moved, resized, redrawn) is another signal: a new segment of its curve.
    for (const Roi& roi : r.rois) {
      if (roi.name != curves_[k].name) continue;
      std::vector<std::pair<double, double>> outline;
      for (auto& p : roi.polygon) outline.emplace_back(p.x(), p.y());
      if (!curves_[k].outline.empty() && outline != curves_[k].outline) ++curves_[k].cur_seg;
      curves_[k].outline = std::move(outline);
    }
    curves_[k].seg.push_back(curves_[k].cur_seg);
    curves_[k].t.push_back(t);
    curves_[k].v.push_back(r.samples[k].m.valid && !r.frameless ? r.samples[k].m.height_mm : NAN);
    curves_[k].beam.push_back(r.beam.on ? 1 : 0);
    curves_[k].drives_beam = r.beam.roi == curves_[k].name;
    const RoiGating* g = r.gatingFor(curves_[k].name);
    curves_[k].gated = g && g->gated;
    curves_[k].predicting = curves_[k].gated && g->gate.predicting;
    curves_[k].pred.push_back(curves_[k].predicting && !r.frameless ? g->gate.predicted_mm : NAN);
    if (curves_[k].predicting && std::isfinite(g->gate.prediction_horizon_s))
      curves_[k].horizon_s = g->gate.prediction_horizon_s;
    if (g) {
      curves_[k].gate_lo = g->gate.window_low_mm;
      curves_[k].gate_hi = g->gate.window_high_mm;
      curves_[k].gate_open = g->gate.open;
      curves_[k].duty = g->gated ? g->gate.duty_cycle : NAN;
    }
  }
  // The deviation curves (after the ROIs'): the tolerance as the band, the DIBH window on dev_vert.
  for (size_t i = 0; r.deviation && i < std::size(kDevCurves); ++i) {
    const size_t k = r.samples.size() + i;
    if (k >= curves_.size()) break;
    Curve& c = curves_[k];
    const setup::DeviationSample& d = *r.deviation;
    c.seg.push_back(c.cur_seg);
    c.t.push_back(t);
    c.v.push_back(d.valid && !r.frameless ? setup::deviationValue(d, kDevCurves[i]) : NAN);
    c.beam.push_back(r.beam.on ? 1 : 0);
    c.drives_beam = r.beam.roi == c.name || (r.tolerance && r.tolerance->channel == c.name);
    c.gated = tolerances_.enabled;
    c.predicting = false;
    c.pred.push_back(NAN);
    const bool vert = kDevCurves[i] == 2;
    c.gate_lo = vert ? (tolerances_.dibh ? tolerances_.dibh_low_mm : -tolerances_.vert_mm) : 0.0;
    c.gate_hi = vert ? (tolerances_.dibh ? tolerances_.dibh_high_mm : tolerances_.vert_mm) : tolerances_.mag_mm;
    c.gate_open = r.tolerance && r.tolerance->open;
    c.duty = r.tolerance ? r.tolerance->duty_cycle : NAN;
  }
  if (!paused_) view_end_s_ = t;
  dirty_ = true;
}

void SignalPlots::setMark(int which, double t_s) {
  if (which != 0 && which != 1) return;
  marks_[which] = t_s;
  dirty_ = true;
  refresh();
}

bool SignalPlots::markShown(int k, int which) const {
  if (k < 0 || k >= curveCount() || (which != 0 && which != 1)) return false;
  return curves_[k].marks[which] && curves_[k].marks[which]->count() == 2;
}

double SignalPlots::lastDrawnTime(int k) const {
  if (k < 0 || k >= curveCount()) return NAN;
  const Curve& c = curves_[k];
  double last = NAN;
  auto consider = [&](const QLineSeries* s) {
    if (s && s->count() > 0)
      last = std::isnan(last) ? s->at(s->count() - 1).x() : std::max(last, s->at(s->count() - 1).x());
  };
  consider(c.series);
  for (auto* s : c.extra) consider(s);
  return std::isnan(last) ? NAN : last + drawn_offset_;  // the offset the series were drawn with
}

size_t SignalPlots::sampleCount(int k) const {
  if (k < 0 || k >= curveCount()) return 0;
  size_t n = 0;
  for (double v : curves_[k].v) n += std::isfinite(v);
  return n;
}

std::vector<std::string> SignalPlots::curveNames() const {
  std::vector<std::string> n;
  for (auto& c : curves_) n.push_back(c.name);
  return n;
}

void SignalPlots::setWindowSeconds(double s) {
  window_s_ = std::clamp(s, 5.0, 600.0);
  dirty_ = true;
  refresh();
}

void SignalPlots::setPaused(bool p) {
  paused_ = p;
  scroll_->setEnabled(p);
  updateScrollRange();
  dirty_ = true;
  refresh();
}

void SignalPlots::updateScrollRange() {
  if (!paused_ || t_all_.empty()) return;
  // Pausing keeps the view where it is: the range change must not move it (setRange clamps the
  // old value and would emit it as a scroll). While picking, the view reaches back only as far
  // as frames are kept: every instant it shows can be picked.
  double t0 = t_all_.front();
  const double t1 = t_all_.back();
  if (pick_mode_ && std::isfinite(pickable_from_s_)) t0 = std::max(t0, pickable_from_s_);
  const int lo = static_cast<int>(std::ceil(10 * std::min(t1, t0 + window_s_))), hi = static_cast<int>(10 * t1);
  const int value = std::clamp(static_cast<int>(std::lround(10 * view_end_s_)), lo, std::max(lo, hi));
  {
    const QSignalBlocker quiet(scroll_);
    scroll_->setRange(lo, std::max(lo, hi));
    scroll_->setValue(value);
  }
  if (std::fabs(value / 10.0 - view_end_s_) > 0.05) {
    view_end_s_ = value / 10.0;  // the view was further back than frames are kept
    dirty_ = true;
  }
}

void SignalPlots::refresh() {
  if (!dirty_) return;
  dirty_ = false;
  const double t1 = view_end_s_, t0 = exportStart();
  // Live, the time axis is fixed - seconds before now, -window..0 - and the samples move: a
  // moving axis re-lays out its labels and grid on every refresh (measured: the curves cost
  // 20 % of a core at 30 Hz that way). Paused, and in exports, the axis shows session time.
  const bool relative = liveAxis();
  const double off = axisOffset();
  drawn_offset_ = off;
  // Paused curves say so (issue 30 §9: they froze while the readouts beside them went on): the
  // charts tinted, the time axis titled PAUSED, the readouts marked live.
  const bool shows_paused = paused_ && !absolute_axis_;
  const QString title = relative       ? "t - now (s)"
                        : shows_paused ? "CURVES PAUSED - t (s); the values on the right are live"
                                       : "t (s)";
  // Ticks on whole steps of 1, 2 or 5 x 10^n s, about six per window, anchored at 0 (now).
  const double raw = (t1 - t0) / 6.0, mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double step = raw / mag < 1.5 ? mag : raw / mag < 3.5 ? 2 * mag : raw / mag < 7.5 ? 5 * mag : 10 * mag;
  for (auto& c : curves_) {
    const QBrush bg(shows_paused ? QColor("#fff3cd") : QColor(Qt::white));
    if (c.view->chart()->backgroundBrush() != bg) c.view->chart()->setBackgroundBrush(bg);
    if (shows_paused && !c.ax->isTitleVisible()) c.ax->setTitleVisible(true);
    else if (!shows_paused && c.ax->isTitleVisible() != (&c == &curves_.back()))
      c.ax->setTitleVisible(&c == &curves_.back());
    WindowSamples w = windowSamples(c, t0, t1);
    drawSegments(c, w, off);
    auto& wt = w.t;
    auto& wv = w.v;
    auto& wseg = w.seg;
    double vmin = w.vmin, vmax = w.vmax;
    // A deviation curve's axis keeps its tolerance band in view: a patient outside it shows
    // how far outside.
    if (c.name.rfind("dev_", 0) == 0 && c.gated && std::isfinite(vmin) && std::isfinite(c.gate_lo) &&
        std::isfinite(c.gate_hi)) {
      vmin = std::min(vmin, c.gate_lo);
      vmax = std::max(vmax, c.gate_hi);
    }
    // The rate and amplitude since the ROI's last edit only (the edit's step is not a breath;
    // a gap alone does not change the signal's scale).
    if (!wseg.empty() && wseg.front() != wseg.back()) {
      const auto first = std::find(wseg.begin(), wseg.end(), wseg.back()) - wseg.begin();
      wt.erase(wt.begin(), wt.begin() + first);
      wv.erase(wv.begin(), wv.begin() + first);
    }
    // ... and since the stream's last break - a second without any frame: a seek, the loop of a
    // recording, a stall - where the breathing before and after are not one curve (issue 30 §5:
    // after a drag the rate read 12.1 /min instead of 15.5: the break counted as breathing time).
    const auto end = static_cast<size_t>(std::upper_bound(c.t.begin(), c.t.end(), t1) - c.t.begin());
    for (size_t j = end; j-- > w.i0 + 1;) {
      if (c.t[j] - c.t[j - 1] > kStreamBreakS) {
        const auto cut = std::lower_bound(wt.begin(), wt.end(), c.t[j]) - wt.begin();
        wt.erase(wt.begin(), wt.begin() + cut);
        wv.erase(wv.begin(), wv.begin() + cut);
        break;
      }
    }
    // A channel gated on its prediction: the axis reaches the horizon past now.
    const double ahead = c.predicting && std::isfinite(c.horizon_s) ? c.horizon_s : 0.0;
    if (c.ax->min() != t0 - off || c.ax->max() != t1 + ahead - off) c.ax->setRange(t0 - off, t1 + ahead - off);
    if (c.ax->tickType() != QValueAxis::TicksDynamic || c.ax->tickInterval() != step) {
      c.ax->setTickType(QValueAxis::TicksDynamic);
      c.ax->setTickAnchor(0.0);
      c.ax->setTickInterval(step);
    }
    if (c.ax->titleText() != title) c.ax->setTitleText(title);
    fitValueAxis(c);
    if (std::isfinite(vmin)) {
      // Vertical range with hysteresis: grows at once, shrinks only when far too wide (axis
      // relayouts are the chart's most expensive operation).
      const double pad = std::max(0.5, 0.1 * (vmax - vmin));
      const double lo_y = c.ay->min(), hi_y = c.ay->max();
      const bool outside = vmin < lo_y || vmax > hi_y;
      const bool too_wide = (hi_y - lo_y) > 2.0 * (vmax - vmin + 2 * pad);
      if (outside || too_wide) c.ay->setRange(vmin - pad, vmax + pad);
    }
    drawGateBand(c, t0, t1, off);
    drawBeamAndMarks(c, w.i0, t0, t1, off);
    drawPrediction(c, t1, off);
    const double cur = c.v.empty() ? NAN : c.v.back();
    if (c.name.rfind("dev_", 0) == 0) {  // a deviation channel: its tolerance, not a breathing rate
      c.info->setText(
          QString("%1%2\n%3 mm\n%4")
              .arg(QString::fromStdString(c.name) + (shows_paused ? " (live)" : ""))
              .arg(c.gated ? (c.gate_open ? " [open]" : " [hold]") : "")
              .arg(std::isfinite(cur) ? QString::number(cur, 'f', 1) : QString("--"))
              .arg(!c.gated              ? QString("not gating")
                   : c.name == "dev_mag" ? QString("tolerance %1 mm").arg(c.gate_hi, 0, 'f', 1)
                   : tolerances_.dibh
                       ? QString("DIBH window %1..%2 mm").arg(c.gate_lo, 0, 'f', 1).arg(c.gate_hi, 0, 'f', 1)
                       : QString("tolerance +-%1 mm").arg(c.gate_hi, 0, 'f', 1)));
      continue;
    }
    const BreathingStats st = breathingStats(wt, wv);
    c.info->setText(
        QString("%1%5\n%2 mm\nrate %3 /min\namplitude %4 mm")
            .arg(QString::fromStdString(c.name) + (shows_paused ? " (live)" : ""))
            .arg(std::isfinite(cur) ? QString::number(cur, 'f', 1) : QString("--"))
            .arg(std::isfinite(st.rate_bpm) && !no_frames_ ? QString::number(st.rate_bpm, 'f', 1) : QString("--"))
            .arg(std::isfinite(st.amplitude_mm) && !no_frames_ ? QString::number(st.amplitude_mm, 'f', 1)
                                                               : QString("--"))
            .arg(c.gated ? (c.gate_open ? " [open]" : " [hold]") : ""));
  }
}

bool SignalPlots::liveAxis() const { return !paused_ && !absolute_axis_; }

double SignalPlots::axisOffset() const { return liveAxis() ? view_end_s_ : 0.0; }

double SignalPlots::axisToSession(double x) const { return x + axisOffset(); }

void SignalPlots::setPickMode(bool on, double pickable_from_s) {
  pick_mode_ = on;
  pickable_from_s_ = pickable_from_s;
  updateScrollRange();
  dirty_ = true;
  for (auto& c : curves_) c.view->viewport()->setCursor(on ? Qt::CrossCursor : Qt::ArrowCursor);
}

std::pair<double, double> SignalPlots::scrollRangeS() const {
  return {scroll_->minimum() / 10.0, scroll_->maximum() / 10.0};
}

QPoint SignalPlots::viewportPosOfTime(int k, double t_s) const {
  if (k < 0 || k >= curveCount()) return QPoint(-1, -1);
  const Curve& c = curves_[static_cast<size_t>(k)];
  const double x = t_s - axisOffset();
  if (x < c.ax->min() || x > c.ax->max()) return QPoint(-1, -1);
  const QPointF chart_pos = c.view->chart()->mapToPosition(QPointF(x, 0.5 * (c.ay->min() + c.ay->max())), c.series);
  return c.view->mapFromScene(c.view->chart()->mapToScene(chart_pos));
}

bool SignalPlots::eventFilter(QObject* o, QEvent* e) {
  if (pick_mode_ && e->type() == QEvent::MouseButtonPress) {
    for (auto& c : curves_) {
      if (o != c.view->viewport()) continue;
      auto* me = static_cast<QMouseEvent*>(e);
      if (me->button() != Qt::LeftButton) break;
      const QPointF chart_pos = c.view->chart()->mapFromScene(c.view->mapToScene(me->pos()));
      if (!c.view->chart()->plotArea().contains(chart_pos)) return true;
      emit timePicked(axisToSession(c.view->chart()->mapToValue(chart_pos, c.series).x()));
      return true;  // picking, not panning
    }
  }
  return QWidget::eventFilter(o, e);
}

std::vector<std::pair<double, double>> SignalPlots::beamOnSpans(int k) const {
  if (k < 0 || k >= curveCount()) return {};
  return curves_[k].beam_spans;
}

bool SignalPlots::gateBand(int k, double* lo, double* hi) const {
  if (k < 0 || k >= curveCount() || !curves_[k].band->isVisible()) return false;
  *lo = curves_[k].shown_lo;
  *hi = curves_[k].shown_hi;
  return true;
}

double SignalPlots::predictionLeadS(int k) const {
  if (k < 0 || k >= curveCount()) return NAN;
  const Curve& c = curves_[k];
  if (!c.pred_series || c.pred_series->count() == 0 || c.t.empty()) return NAN;
  return axisToSession(c.pred_series->at(c.pred_series->count() - 1).x()) - c.t.back();
}

}  // namespace tofgate::ui
