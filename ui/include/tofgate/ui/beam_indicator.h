#pragma once
// BeamIndicator: the beam state as a large, unambiguous, paint-only block: green "BEAM ON"
// or red "BEAM HOLD" with the closure reason underneath (and the gating ROI and mode). While a
// recording plays it says "PLAYBACK: BEAM ON/HOLD" inside a purple frame: the decision of the
// recording, no beam controlled (issue 30 §1).
// Paint-only like StatusText: a new state never re-lays out the window.
#include <QPainter>
#include <QWidget>

namespace tofgate::ui {

class BeamIndicator : public QWidget {
  Q_OBJECT
 public:
  explicit BeamIndicator(QWidget* parent = nullptr) : QWidget(parent) {
    setFixedHeight(74);
    setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Fixed);
  }
  void setState(bool on, const QString& reason, const QString& detail) {
    if (on == on_ && reason == reason_ && detail == detail_) return;
    on_ = on;
    reason_ = reason;
    detail_ = detail;
    setToolTip(detail.isEmpty() ? reason : reason + "\n" + detail);
    update();
  }
  void setPlayback(bool playback) {
    if (playback == playback_) return;
    playback_ = playback;
    update();
  }
  bool playback() const { return playback_; }
  bool beamOn() const { return on_; }
  const QString& reason() const { return reason_; }
  const QString& detail() const { return detail_; }
  QString headline() const { return QString(playback_ ? "PLAYBACK: " : "") + (on_ ? "BEAM ON" : "BEAM HOLD"); }

 protected:
  void paintEvent(QPaintEvent*) override {
    QPainter p(this);
    p.setRenderHint(QPainter::Antialiasing);
    p.setPen(Qt::NoPen);
    p.setBrush(on_ ? QColor("#2e7d32") : QColor("#c62828"));
    if (playback_) {
      p.setPen(QPen(QColor("#6a1b9a"), 6));  // kPlaybackColor (session/workstation_status.h)
      p.drawRoundedRect(rect().adjusted(3, 3, -3, -3), 6, 6);
      p.setPen(Qt::NoPen);
    } else {
      p.drawRoundedRect(rect().adjusted(1, 1, -1, -1), 6, 6);
    }
    p.setPen(Qt::white);
    QFont f = font();
    f.setBold(true);
    f.setPixelSize(26);
    p.setFont(f);
    p.drawText(rect().adjusted(8, 4, -8, -30), Qt::AlignCenter, headline());
    f.setBold(!on_);
    drawFitted(p, f, 13, rect().adjusted(8, 40, -8, -18), on_ ? detail_ : reason_);
    f.setBold(false);
    if (!on_) drawFitted(p, f, 11, rect().adjusted(8, 56, -8, -2), detail_);
  }

 private:
  /// One line in r: the font shrunk (down to 9 px) until it fits, then elided; the full text
  /// is the tooltip.
  static void drawFitted(QPainter& p, QFont f, int px, const QRect& r, const QString& text) {
    for (; px > 9; --px) {
      f.setPixelSize(px);
      if (QFontMetrics(f).horizontalAdvance(text) <= r.width()) break;
    }
    f.setPixelSize(px);
    p.setFont(f);
    p.drawText(r, Qt::AlignCenter, QFontMetrics(f).elidedText(text, Qt::ElideRight, r.width()));
  }

  bool on_ = false;
  bool playback_ = false;
  QString reason_ = "gating not configured";
  QString detail_;
};

}  // namespace tofgate::ui
