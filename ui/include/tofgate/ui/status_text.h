#pragma once
// StatusText: a paint-only text line (or lines) for values that change many times a second.
// Unlike QLabel it never calls updateGeometry(), so a new value repaints only itself instead of
// re-laying out the whole window (which, with the 3-D view inside, costs ~15 ms in software GL).
#include <QColor>
#include <QEvent>
#include <QPainter>
#include <QStringList>
#include <QWidget>

namespace tofgate::ui {

class StatusText : public QWidget {
  Q_OBJECT
 public:
  explicit StatusText(int lines = 1, QWidget* parent = nullptr) : QWidget(parent), lines_(lines) {
    fitHeight();
    setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Fixed);
  }
  void setText(const QString& t) {
    if (t == text_) return;
    text_ = t;
    update();
  }
  const QString& text() const { return text_; }
  void setColor(const QColor& c) {
    if (c == color_) return;
    color_ = c;
    update();
  }
  void setBold(bool b) {
    QFont f = font();
    f.setBold(b);
    setFont(f);
  }

  /// The whole text shows: it fits the widget's lines, wrapped at spaces if need be (text that
  /// does not fit is drawn elided with "...", never cut at the edge).
  bool fits() const { return wrappedFits(); }

 protected:
  void changeEvent(QEvent* e) override {
    // Its height follows its font (set after construction: monospace, bold).
    if (e->type() == QEvent::FontChange) fitHeight();
    QWidget::changeEvent(e);
  }
  void paintEvent(QPaintEvent*) override {
    QPainter p(this);
    p.setPen(color_.isValid() ? color_ : palette().color(QPalette::WindowText));
    const QRect r = textRect();
    if (wrappedFits()) {
      p.drawText(r, Qt::AlignLeft | Qt::AlignVCenter | Qt::TextWordWrap, text_);
      return;
    }
    QStringList rows = text_.split('\n');
    for (QString& row : rows) row = fontMetrics().elidedText(row, Qt::ElideRight, r.width());
    p.drawText(r, Qt::AlignLeft | Qt::AlignVCenter, rows.join('\n'));
  }

 private:
  void fitHeight() {
    // As tall as `lines_` lines are drawn (line spacing alone is a pixel short per line in
    // some fonts: a wrapped second line would not fit).
    const QString probe = QString("Xg\n").repeated(lines_ - 1) + "Xg";
    setFixedHeight(fontMetrics().boundingRect(QRect(0, 0, 4000, 4000), Qt::AlignLeft, probe).height() + 6);
  }
  QRect textRect() const { return rect().adjusted(3, 3, -3, -3); }
  bool wrappedFits() const {
    const QRect r = textRect();
    const QRect need = fontMetrics().boundingRect(r, Qt::AlignLeft | Qt::AlignVCenter | Qt::TextWordWrap, text_);
    return need.height() <= r.height() && need.width() <= r.width();
  }
  int lines_;
  QString text_;
  QColor color_;
};

}  // namespace tofgate::ui
