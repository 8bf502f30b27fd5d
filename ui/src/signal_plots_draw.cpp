// SignalPlots: the drawing steps of refresh() - the window's samples in segments, the curve's
// line series, the gating band, the beam-on strip and marks, the predicted signal.
#include <QtCharts/QAreaSeries>
#include <QtCharts/QChart>
#include <QtCharts/QChartView>
#include <QtCharts/QLineSeries>
#include <QtCharts/QValueAxis>
#include <algorithm>
#include <cmath>

#include "tofgate/ui/signal_plots.h"

using namespace QtCharts;

namespace tofgate::ui {

/// The valid samples of the window [t0, t1], in segments: a new one at an ROI edit and after
/// more than 0.5 s without a valid sample (a seek, an unplug, settling) - the line is not drawn
/// through a gap or across two different ROIs.
SignalPlots::WindowSamples SignalPlots::windowSamples(const Curve& c, double t0, double t1) {
  WindowSamples w;
  w.i0 = static_cast<size_t>(std::lower_bound(c.t.begin(), c.t.end(), t0) - c.t.begin());
  const size_t i0 = w.i0;
  auto& segs = w.segs;
  auto& wt = w.t;
  auto& wv = w.v;
  auto& wseg = w.seg;
  double& vmin = w.vmin;
  double& vmax = w.vmax;
  std::uint32_t last_seg = 0;
  for (size_t i = i0; i < c.t.size() && c.t[i] <= t1; ++i) {
    if (!std::isfinite(c.v[i])) continue;
    if (wt.empty() || c.seg[i] != last_seg || c.t[i] - wt.back() > 0.5) segs.emplace_back(wt.size(), wt.size());
    wt.push_back(c.t[i]);
    wv.push_back(c.v[i]);
    wseg.push_back(c.seg[i]);
    segs.back().second = wt.size();
    last_seg = c.seg[i];
    vmin = std::min(vmin, c.v[i]);
    vmax = std::max(vmax, c.v[i]);
  }
  return w;
}

/// The window's segments as line series (at most 16, at most ~400 points per curve).
void SignalPlots::drawSegments(Curve& c, WindowSamples& w, double off) {
  auto& segs = w.segs;
  const auto& wt = w.t;
  const auto& wv = w.v;
  // At most 16 drawn segments: older ones beyond that are joined into the first.
  constexpr size_t kMaxSegs = 16;
  if (segs.size() > kMaxSegs) {
    const size_t cut = segs.size() - kMaxSegs + 1;
    segs[cut - 1].first = segs.front().first;
    segs.erase(segs.begin(), segs.begin() + static_cast<std::ptrdiff_t>(cut - 1));
  }
  // At most ~400 drawn points per curve (min/max pairs per bucket keep every peak), so a long
  // window costs the chart no more than a short one; each segment gets its share.
  const size_t kMaxPts = 400;
  while (c.extra.size() + 1 < segs.size()) {
    auto* more = new QLineSeries;
    more->setPen(c.series->pen());
    c.view->chart()->addSeries(more);
    more->attachAxis(c.ax);
    more->attachAxis(c.ay);
    c.extra.push_back(more);
  }
  for (size_t j = 0; j < c.extra.size() + 1; ++j) {
    QLineSeries* line = j == 0 ? c.series : c.extra[j - 1];
    QVector<QPointF> pts;
    if (j < segs.size()) {
      const size_t a0 = segs[j].first, n = segs[j].second - segs[j].first;
      const size_t budget = std::max<size_t>(4, kMaxPts * n / std::max<size_t>(1, wt.size()));
      if (n <= budget) {
        for (size_t i = a0; i < a0 + n; ++i) pts.append(QPointF(wt[i] - off, wv[i]));
      } else {
        const size_t buckets = budget / 2;
        for (size_t b = 0; b < buckets; ++b) {
          const size_t a = a0 + b * n / buckets, e = a0 + (b + 1) * n / buckets;
          size_t imin = a, imax = a;
          for (size_t i = a; i < e; ++i) {
            if (wv[i] < wv[imin]) imin = i;
            if (wv[i] > wv[imax]) imax = i;
          }
          pts.append(QPointF(wt[std::min(imin, imax)] - off, wv[std::min(imin, imax)]));
          if (imin != imax) pts.append(QPointF(wt[std::max(imin, imax)] - off, wv[std::max(imin, imax)]));
        }
      }
    }
    if (!(pts.isEmpty() && line->count() == 0)) line->replace(pts);
  }
  c.segments_shown = static_cast<int>(segs.size());
}

void SignalPlots::drawGateBand(Curve& c, double t0, double t1, double off) {
  // Gating band: open-ended bounds are clipped to the axis.
  const bool band = c.gated && (std::isfinite(c.gate_lo) || std::isfinite(c.gate_hi)) &&
                    !(std::isnan(c.gate_lo) || std::isnan(c.gate_hi));
  if (band) {
    const double blo = std::max(c.gate_lo, c.ay->min()), bhi = std::min(c.gate_hi, c.ay->max());
    if (blo != c.shown_lo || bhi != c.shown_hi || !c.band->isVisible() || c.band_lo->count() == 0 ||
        c.band_lo->at(0).x() != t0 - off) {
      c.band_lo->replace(QVector<QPointF>{QPointF(t0 - off, blo), QPointF(t1 - off, blo)});
      c.band_hi->replace(QVector<QPointF>{QPointF(t0 - off, bhi), QPointF(t1 - off, bhi)});
      c.shown_lo = blo;
      c.shown_hi = bhi;
    }
  }
  if (c.band->isVisible() != band) c.band->setVisible(band);
  if (!band) c.shown_lo = c.shown_hi = NAN;
}

/// The beam-on steps at the axis' foot and the registration's two picked instants.
void SignalPlots::drawBeamAndMarks(Curve& c, size_t i0, double t0, double t1, double off) {
  // Beam-on stretches within the window (session time), drawn as steps on the axis' foot.
  c.beam_spans.clear();
  if (c.drives_beam) {
    for (size_t i = i0; i < c.t.size() && c.t[i] <= t1; ++i) {
      if (!c.beam[i]) continue;
      const double a = c.t[i];
      while (i + 1 < c.t.size() && c.t[i + 1] <= t1 && c.beam[i + 1]) ++i;
      c.beam_spans.emplace_back(a, c.t[i]);
    }
  }
  const double ylo = c.ay->min(), yhi = ylo + 0.06 * (c.ay->max() - c.ay->min());
  QVector<QPointF> steps;
  for (auto& [a, b] : c.beam_spans)
    steps << QPointF(a - off, ylo) << QPointF(a - off, yhi) << QPointF(b - off, yhi) << QPointF(b - off, ylo);
  c.beam_hi->replace(steps);
  if (c.beam_lo->count() != 2 || c.beam_lo->at(0) != QPointF(t0 - off, ylo) ||
      c.beam_lo->at(1) != QPointF(t1 - off, ylo))
    c.beam_lo->replace(QVector<QPointF>{QPointF(t0 - off, ylo), QPointF(t1 - off, ylo)});
  if (c.beam_area->isVisible() != !steps.isEmpty()) c.beam_area->setVisible(!steps.isEmpty());
  for (int m = 0; m < 2; ++m) {
    QVector<QPointF> line;
    if (std::isfinite(marks_[m]) && marks_[m] >= t0 && marks_[m] <= t1)
      line << QPointF(marks_[m] - off, c.ay->min()) << QPointF(marks_[m] - off, c.ay->max());
    if (line != c.marks[m]->pointsVector()) c.marks[m]->replace(line);
  }
}

/// The predictions made in the last two seconds, each at the time it is for: the dashed line
/// lies along the measured curve where it predicted well, shows beside it where not, and runs on
/// to now + horizon.
void SignalPlots::drawPrediction(Curve& c, double t1, double off) {
  QVector<QPointF> pts;
  if (c.predicting && std::isfinite(c.horizon_s)) {
    const auto from = std::lower_bound(c.t.begin(), c.t.end(), t1 - 2.0) - c.t.begin();
    for (size_t i = static_cast<size_t>(from); i < c.t.size() && c.t[i] <= t1; ++i)
      if (std::isfinite(c.pred[i])) pts.append(QPointF(c.t[i] + c.horizon_s - off, c.pred[i]));
  }
  if (!(pts.isEmpty() && c.pred_series->count() == 0)) c.pred_series->replace(pts);
}

}  // namespace tofgate::ui
