#include "tofgate/ui/coaching_window.h"

#include <QFontMetrics>
#include <QPainter>
#include <algorithm>

namespace tofgate::ui {

CoachingState coachingState(const QString& title, double value, double low, double high, bool breath_hold) {
  CoachingState s;
  s.title = title;
  s.value = value;
  // An open-ended window (an amplitude window from 0 %): drawn 5 mm deep on its open side.
  s.low = std::isfinite(low) ? low : high - 5.0;
  s.high = std::isfinite(high) ? high : low + 5.0;
  s.valid = std::isfinite(value) && !std::isnan(low) && !std::isnan(high) && std::isfinite(s.low) &&
            std::isfinite(s.high) && s.high > s.low;
  if (!s.valid) {
    s.note = !std::isfinite(value) ? "no signal" : "no target band";
    return s;
  }
  if (value < low) s.instruction = breath_hold ? "BREATHE IN" : "WAIT";
  else if (value > high) s.instruction = breath_hold ? "A LITTLE OUT" : "WAIT";
  else s.instruction = breath_hold ? "HOLD" : "GOOD";
  return s;
}

CoachingWindow::CoachingWindow(QWidget* parent) : QWidget(parent, Qt::Window) {
  setObjectName("coachingWindow");
  setWindowTitle("tofgate - patient display");
  setMinimumSize(480, 360);
  resize(800, 600);
  setAttribute(Qt::WA_OpaquePaintEvent);
}

void CoachingWindow::setState(const CoachingState& s) {
  const bool same = s.valid == state_.valid && s.title == state_.title && s.instruction == state_.instruction &&
                    s.note == state_.note && std::fabs(s.value - state_.value) < 0.05 && s.low == state_.low &&
                    s.high == state_.high;
  state_ = s;
  if (!same) update();
}

void CoachingWindow::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.setRenderHint(QPainter::Antialiasing);
  const QRect r = rect();
  p.fillRect(r, QColor(16, 16, 24));
  QFont title = font();
  title.setBold(true);
  title.setPixelSize(std::max(18, r.height() / 12));
  p.setFont(title);
  p.setPen(QColor(220, 220, 230));
  const QRect title_box(r.left(), r.top() + r.height() / 40, r.width(), r.height() / 10);
  p.drawText(title_box, Qt::AlignCenter, state_.title.isEmpty() ? "tofgate" : state_.title);
  if (!state_.valid) {
    QFont f = font();
    f.setPixelSize(std::max(16, r.height() / 10));
    p.setFont(f);
    p.drawText(r, Qt::AlignCenter, state_.note.isEmpty() ? "waiting" : state_.note);
    return;
  }
  // The scale: the band in the middle third, a band's width of margin above and below.
  const double span = state_.high - state_.low;
  const double lo = state_.low - span, hi = state_.high + span;
  const QRect bar(r.left() + r.width() / 10, r.top() + r.height() / 6, r.width() * 45 / 100, r.height() * 3 / 4);
  auto y = [&](double v) {
    const double f = std::clamp((v - lo) / (hi - lo), 0.0, 1.0);
    return bar.bottom() - static_cast<int>(f * bar.height());
  };
  p.fillRect(bar, QColor(40, 40, 52));
  const bool inside = state_.value >= state_.low && state_.value <= state_.high;
  p.fillRect(QRect(bar.left(), y(state_.high), bar.width(), y(state_.low) - y(state_.high)), QColor(30, 120, 50));
  const QColor marker = inside ? QColor(80, 230, 110) : QColor(255, 170, 0);
  const int my = y(state_.value);
  p.fillRect(QRect(bar.left() - bar.width() / 12, my - r.height() / 60, bar.width() + bar.width() / 6,
                   std::max(6, r.height() / 30)),
             marker);
  // The value and the instruction, right of the scale.
  QFont big = font();
  big.setBold(true);
  big.setPixelSize(std::max(24, r.height() / 6));
  p.setFont(big);
  p.setPen(marker);
  const QRect text_box(bar.right() + r.width() / 20, r.top() + r.height() / 4, r.right() - bar.right() - r.width() / 20,
                       r.height() / 4);
  QString v = QString::number(state_.value, 'f', 1);
  if (state_.value > 0.05) v = "+" + v;
  v += " mm";
  // As large as fits: the digits a sixth of the height, smaller only when the box is narrow.
  while (big.pixelSize() > 16 && QFontMetrics(big).horizontalAdvance(v) > text_box.width() * 95 / 100)
    big.setPixelSize(big.pixelSize() * 9 / 10);
  p.setFont(big);
  p.drawText(text_box, Qt::AlignCenter, v);
  QFont ins = font();
  ins.setBold(true);
  ins.setPixelSize(std::max(20, r.height() / 9));
  while (ins.pixelSize() > 14 && QFontMetrics(ins).horizontalAdvance(state_.instruction) > text_box.width() * 95 / 100)
    ins.setPixelSize(ins.pixelSize() * 9 / 10);
  p.setFont(ins);
  p.drawText(text_box.translated(0, r.height() / 4), Qt::AlignCenter, state_.instruction);
}

}  // namespace tofgate::ui
