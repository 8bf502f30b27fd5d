#pragma once
// StatusPanel: the workstation's fixed status block, never scrolled out of view - the source
// state banner, the beam indicator, the recording indicator and the background job's row
// (progress, Cancel). It paints what the Qt-free status model decides
// (session/workstation_status.h) and the job runner reports; it talks to no other panel.
#include <QWidget>

#include "tofgate/session/workstation_status.h"

class QLabel;
class QProgressBar;
class QPushButton;

namespace tofgate::ui {

class BeamIndicator;
class StatusText;

class StatusPanel : public QWidget {
  Q_OBJECT
 public:
  explicit StatusPanel(QWidget* parent = nullptr);
  /// The banner; a long one (many ROIs settling) is elided at its end - the state word stays
  /// in view - with the whole text in the tooltip.
  void setBanner(const SourceBanner& b);
  /// The banner's whole text.
  QString bannerText() const { return banner_text_; }
  BeamIndicator* beam() const { return beam_; }
  void setRecording(const RecordingIndicator& r);

  /// The job row: a job started (its progress format, "registering %p %"), its progress
  /// (0-100, repainted in 5 % steps), Cancel pressed (the worker has not stopped yet), idle.
  void jobStarted(const QString& progress_format);
  void jobProgress(int percent);
  void jobCancelling();
  void jobIdle();

 signals:
  void cancelRequested();

 private:
  QLabel* state_label_ = nullptr;
  QString banner_text_ = "NO SOURCE";
  QString banner_color_;
  int banner_px_ = 18;
  BeamIndicator* beam_ = nullptr;
  StatusText* rec_label_ = nullptr;
  QProgressBar* progress_ = nullptr;
  QPushButton* cancel_button_ = nullptr;
};

}  // namespace tofgate::ui
