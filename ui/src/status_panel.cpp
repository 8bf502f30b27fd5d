#include "tofgate/ui/status_panel.h"

#include <algorithm>

#include <QFontMetrics>
#include <QHBoxLayout>
#include <QLabel>
#include <QProgressBar>
#include <QPushButton>
#include <QStringList>
#include <QVBoxLayout>

#include "tofgate/ui/beam_indicator.h"
#include "tofgate/ui/status_text.h"

namespace tofgate::ui {

namespace {
QString bannerStyle(const QString& color, int px = 18) {
  return QString("font-size: %2px; font-weight: bold; color: white; background: %1; border-radius: 4px;")
      .arg(color)
      .arg(px);
}
}  // namespace

StatusPanel::StatusPanel(QWidget* parent) : QWidget(parent) {
  setObjectName("statusBlock");
  auto* stl = new QVBoxLayout(this);
  stl->setContentsMargins(2, 2, 2, 2);
  state_label_ = new QLabel(banner_text_, this);
  state_label_->setObjectName("sourceState");
  state_label_->setAlignment(Qt::AlignCenter);
  state_label_->setMinimumHeight(44);
  state_label_->setStyleSheet(bannerStyle("#555555"));
  state_label_->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Fixed);
  stl->addWidget(state_label_);
  beam_ = new BeamIndicator(this);
  beam_->setObjectName("beamIndicator");
  stl->addWidget(beam_);
  rec_label_ = new StatusText(1, this);
  rec_label_->setObjectName("recordingIndicator");
  rec_label_->setBold(true);
  stl->addWidget(rec_label_);
  progress_ = new QProgressBar(this);
  progress_->setObjectName("jobProgress");
  // The job row is always laid out (showing or hiding it would resize - and redraw - the 3-D
  // view at the start and end of every job); it is just idle between jobs.
  progress_->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Fixed);
  cancel_button_ = new QPushButton("Cancel", this);
  cancel_button_->setObjectName("jobCancel");
  connect(cancel_button_, &QPushButton::clicked, this, [this] { emit cancelRequested(); });
  auto* job = new QHBoxLayout;
  job->addWidget(progress_, 1);
  job->addWidget(cancel_button_);
  stl->addLayout(job);
  jobIdle();
}

void StatusPanel::setBanner(const SourceBanner& b) {
  const QString color = QString::fromStdString(b.color);
  // Style sheets re-polish the widget: only touch them when the state changes.
  banner_text_ = QString::fromStdString(b.text);
  // A long state (a recording's name and date) is set smaller, down to 14 px, then on two lines
  // (the state, then what it is about: split at its last " - ") down to 11 px, before it is cut.
  const int room = std::max(40, state_label_->width() - 16);
  int px = 18;
  QString shown = banner_text_;
  if (state_label_->isVisible()) {
    QFont f = state_label_->font();
    f.setBold(true);
    auto fits = [&](const QString& t, int size) {
      f.setPixelSize(size);
      const QFontMetrics fm(f);
      for (const QString& line : t.split('\n'))
        if (fm.horizontalAdvance(line) > room) return false;
      return true;
    };
    while (px > 14 && !fits(shown, px)) px -= 2;
    const int split = banner_text_.lastIndexOf(" - ");
    if (!fits(shown, px) && split > 0) {
      shown = banner_text_.left(split) + "\n" + banner_text_.mid(split + 3);
      for (px = 14; px > 11 && !fits(shown, px); --px) {
      }
    }
    f.setPixelSize(px);
    const QFontMetrics fm(f);
    QStringList lines = shown.split('\n');
    for (QString& line : lines) line = fm.elidedText(line, Qt::ElideRight, room);
    shown = lines.join('\n');
  }
  if (color != banner_color_ || px != banner_px_) {
    banner_color_ = color;
    banner_px_ = px;
    state_label_->setStyleSheet(bannerStyle(color, px));
  }
  if (state_label_->text() != shown) {
    state_label_->setText(shown);
    state_label_->setToolTip(shown == banner_text_ ? QString() : banner_text_);
  }
}

void StatusPanel::setRecording(const RecordingIndicator& r) {
  rec_label_->setColor(r.recording ? QColor("#d32f2f") : QColor());
  rec_label_->setText(QString::fromStdString(r.text));
}

void StatusPanel::jobStarted(const QString& format) {
  progress_->setRange(0, 100);
  progress_->setValue(0);
  progress_->setFormat(format);
  cancel_button_->setEnabled(true);
}

void StatusPanel::jobProgress(int percent) {
  if (percent / 5 != progress_->value() / 5) progress_->setValue(percent);
}

void StatusPanel::jobCancelling() {
  cancel_button_->setEnabled(false);
  progress_->setFormat("cancelling...");
}

void StatusPanel::jobIdle() {
  progress_->setFormat("no background job");
  progress_->setValue(0);
  cancel_button_->setEnabled(false);
}

}  // namespace tofgate::ui
