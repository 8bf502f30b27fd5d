// SignalPlots: exports - the plots as PNG, SVG or PDF with a header and per-panel legends, and the
// signals CSV.
#include "tofgate/ui/export_image.h"
#include "tofgate/ui/signal_plots.h"

#include <QDateTime>
#include <QGraphicsLayout>
#include <QGraphicsScene>
#include <QHBoxLayout>
#include <QLabel>
#include <QMouseEvent>
#include <QPainter>
#include <QPdfWriter>
#include <QScrollArea>
#include <QScrollBar>
#include <QSvgGenerator>
#include <QVBoxLayout>
#include <QtCharts/QAreaSeries>
#include <QtCharts/QChart>
#include <QtCharts/QChartView>
#include <QtCharts/QLineSeries>
#include <QtCharts/QValueAxis>
#include <algorithm>
#include <cmath>

#include "tofgate/fs_util.h"
#include "tofgate/session/gating_session.h"
#include "tofgate/signal/breathing_stats.h"
#include "tofgate/signals_csv.h"
#include "tofgate/ui/status_text.h"

using namespace QtCharts;

namespace tofgate::ui {

void SignalPlots::renderTo(QPainter& p, const QRect& target) {
  if (curves_.empty()) return;
  // A header that says what this is (a plot on its own, in a report or a chart): the session,
  // when it was exported, the time span, then per curve its ROI (in its colour), its gating
  // window and duty. The charts fill the rest - each laid out at its share of the canvas
  // (rendering the on-screen view kept its aspect ratio and left half the page blank).
  const double t1 = view_end_s_, t0 = exportStart();
  QFont head = p.font();
  head.setPixelSize(std::clamp(target.width() / 80, 11, 28));
  QFont bold = head;
  bold.setBold(true);
  const int line = QFontMetrics(head).height();
  const int header_h = 2 * line + 8;
  p.save();
  p.fillRect(target, Qt::white);
  p.setPen(Qt::black);
  p.setFont(bold);
  p.drawText(QRect(target.left() + 8, target.top() + 4, target.width() - 16, line), Qt::AlignLeft | Qt::AlignVCenter,
             "tofgate respiratory signals - " + (session_label_.isEmpty() ? QString("session") : session_label_));
  p.setFont(head);
  p.drawText(QRect(target.left() + 8, target.top() + 4 + line, target.width() - 16, line),
             Qt::AlignLeft | Qt::AlignVCenter,
             QString("exported %1   session time %2 - %3 s   height above the table (mm), anterior positive")
                 .arg(QDateTime::currentDateTime().toString("yyyy-MM-dd HH:mm:ss"))
                 .arg(t0, 0, 'f', 1)
                 .arg(t1, 0, 'f', 1));
  p.restore();
  const QRect body(target.left(), target.top() + header_h, target.width(), target.height() - header_h);
  const int h = body.height() / static_cast<int>(curves_.size());
  for (size_t k = 0; k < curves_.size(); ++k) {
    const Curve& c = curves_[k];
    const QRect r(body.left(), body.top() + static_cast<int>(k) * h, body.width(), h);
    QChart* chart = c.view->chart();
    const QSizeF old = chart->size();
    // Axes readable at the export's size (issue 30 §7: about 9 px on a 1600 px image, the
    // height axis titled only "mm"): fonts scaled to the canvas, the ROI's name on its axis.
    const QFont labels0 = c.ax->labelsFont(), titles0 = c.ax->titleFont();
    const QString ay_title0 = c.ay->titleText();
    QFont labels = labels0, titles = titles0;
    labels.setPixelSize(std::clamp(target.width() / 110, 9, 22));
    titles.setPixelSize(std::clamp(target.width() / 100, 10, 24));
    for (QValueAxis* a : {c.ax, c.ay}) {
      a->setLabelsFont(labels);
      a->setTitleFont(titles);
    }
    c.ay->setTitleText(QString::fromStdString(c.name + " (mm)"));
    chart->resize(r.size());
    if (chart->layout()) chart->layout()->activate();
    c.view->scene()->render(&p, QRectF(r), QRectF(chart->pos(), QSizeF(r.size())), Qt::IgnoreAspectRatio);
    for (QValueAxis* a : {c.ax, c.ay}) {
      a->setLabelsFont(labels0);
      a->setTitleFont(titles0);
    }
    c.ay->setTitleText(ay_title0);
    chart->resize(old);
    // The legend of this panel, top right inside the plot area.
    QString legend = QString::fromStdString(c.name);
    // The window as configured (issue 30 §7: it read "gating window below 171.4 mm" for
    // "amplitude-percent 0-30 %"), then where it lies now in mm.
    const auto cfg = gate_settings_.find(c.name);
    const QString configured =
        cfg != gate_settings_.end() && cfg->second.mode != GateMode::Off
            ? QString("   gating %1 %2")
                  .arg(toString(cfg->second.mode), QString::fromStdString(gateWindowText(cfg->second)))
            : QString("   gating");
    if (!c.gated) {
      legend += "   not gated";
    } else if (std::isfinite(c.gate_lo) || std::isfinite(c.gate_hi)) {
      // An open end (amplitude-percent from 0 %: everything below the 30 % level) as words, not
      // "-inf .. 168.5 mm".
      const QString lo = QString::number(c.gate_lo, 'f', 1), hi = QString::number(c.gate_hi, 'f', 1);
      legend += configured;
      if (!std::isfinite(c.gate_lo)) legend += QString(", now below %1 mm").arg(hi);
      else if (!std::isfinite(c.gate_hi)) legend += QString(", now above %1 mm").arg(lo);
      else legend += QString(", now %1 .. %2 mm").arg(lo, hi);
    } else {
      legend += configured + " (no height window now: phase, or not settled)";
    }
    if (c.gated && std::isfinite(c.duty)) legend += QString("   duty %1 %").arg(100 * c.duty, 0, 'f', 0);
    p.save();
    p.setFont(bold);
    const QRect lr(r.left() + 8, r.top() + 2, r.width() - 24, line);
    p.setPen(QColor::fromRgb(c.rgb));
    p.drawText(lr, Qt::AlignRight | Qt::AlignVCenter, QString::fromUtf8("\u25a0 ") + legend);
    p.restore();
  }
}

void SignalPlots::setSessionLabel(const QString& label) { session_label_ = label; }

double SignalPlots::exportStart() const {
  const double t1 = view_end_s_, t0 = t1 - window_s_;
  if (!absolute_axis_) return t0;
  // An export spans the data when there is less of it than the window (no empty half page):
  // from the first valid sample, at least 5 s.
  double first = INFINITY;
  for (const Curve& c : curves_)
    for (size_t i = 0; i < c.v.size(); ++i)
      if (std::isfinite(c.v[i])) {
        first = std::min(first, c.t[i]);
        break;
      }
  return std::isfinite(first) ? std::max(t0, std::min(first, t1 - 5.0)) : t0;
}

bool SignalPlots::exportImage(const QString& path, QSize size, QString* error) {
  // Exports carry session time on the axis; the live view returns to "seconds before now" after.
  struct AbsoluteAxis {
    SignalPlots* p;
    explicit AbsoluteAxis(SignalPlots* q) : p(q) {
      p->absolute_axis_ = true;
      p->dirty_ = true;
      p->refresh();
    }
    ~AbsoluteAxis() {
      p->absolute_axis_ = false;
      p->dirty_ = true;
    }
  } absolute(this);
  if (curves_.empty()) {
    if (error) *error = "no curves to export yet";
    return false;
  }
  if (size.isEmpty()) size = QSize(1200, 300 * static_cast<int>(curves_.size()));
  return exportPainted(
      path, size, "tofgate respiratory signals", [this](QPainter& p, const QRect& r) { renderTo(p, r); }, error);
}

bool SignalPlots::exportCsv(const QString& path, QString* error) const {
  // Contract: t,thorax_mm,abdomen_mm[,<roi>_mm...][,<roi>_pred_mm...],gate (core's writer: never
  // the locale); a _pred_mm column for each ROI that gated on its predicted signal: the
  // prediction made at t, for t + the system latency.
  std::vector<int> order;
  for (const char* n : {"thorax", "abdomen"}) {
    int idx = -1;
    for (size_t k = 0; k < curves_.size(); ++k)
      if (curves_[k].name == n) idx = static_cast<int>(k);
    order.push_back(idx);
  }
  for (size_t k = 0; k < curves_.size(); ++k)
    if (curves_[k].name != "thorax" && curves_[k].name != "abdomen") order.push_back(static_cast<int>(k));
  std::vector<SignalsCsvWriter::Column> cols = {{"thorax_mm", 4}, {"abdomen_mm", 4}};
  for (size_t j = 2; j < order.size(); ++j) cols.push_back({curves_[order[j]].name + "_mm", 4});
  std::vector<int> predicted;
  for (int k : order)
    if (k >= 0 &&
        std::any_of(curves_[k].pred.begin(), curves_[k].pred.end(), [](double v) { return std::isfinite(v); })) {
      predicted.push_back(k);
      cols.push_back({curves_[k].name + "_pred_mm", 4});
    }
  cols.push_back({"gate", 0});
  SignalsCsvWriter csv(cols);
  const size_t n = curves_.empty() ? 0 : curves_[0].t.size();
  std::vector<double> values(cols.size());
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < order.size(); ++j) {
      const int k = order[j];
      values[j] = k >= 0 && i < curves_[k].v.size() ? curves_[k].v[i] : NAN;
    }
    for (size_t j = 0; j < predicted.size(); ++j) {
      const auto& p = curves_[predicted[j]].pred;
      values[order.size() + j] = i < p.size() ? p[i] : NAN;
    }
    values.back() = i < curves_[0].beam.size() && curves_[0].beam[i] ? 1 : 0;
    csv.row(curves_[0].t[i], values);
  }
  std::string err;
  if (!writeFileAtomic(path.toStdString(), csv.text(), &err)) {
    if (error) *error = "cannot write " + path + ": " + QString::fromStdString(err);
    return false;
  }
  return true;
}

}  // namespace tofgate::ui
