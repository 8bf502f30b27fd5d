#pragma once
// StatusText: a paint-only text line (or lines) for values that change many times a second.
// Unlike QLabel it never calls updateGeometry(), so a new value repaints only itself instead of
// re-laying out the whole window (which, with the 3-D view inside, costs ~15 ms in software GL).
#include <QColor>
#include <QPainter>
#include <QWidget>

namespace tofgate::ui {

class StatusText : public QWidget {
  Q_OBJECT
 public:
  explicit StatusText(int lines = 1, QWidget* parent = nullptr) : QWidget(parent), lines_(lines) {
    setFixedHeight(lines * fontMetrics().lineSpacing() + 6);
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
    setFixedHeight(lines_ * fontMetrics().lineSpacing() + 6);
  }

 protected:
  void paintEvent(QPaintEvent*) override {
    QPainter p(this);
    p.setPen(color_.isValid() ? color_ : palette().color(QPalette::WindowText));
    p.drawText(rect().adjusted(3, 3, -3, -3), Qt::AlignLeft | Qt::AlignVCenter, text_);
  }

 private:
  int lines_;
  QString text_;
  QColor color_;
};

}  // namespace tofgate::ui
