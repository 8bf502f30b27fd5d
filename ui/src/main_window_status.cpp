// MainWindow's status block: source state, beam indicator, recording indicator and the
// figures under the views, refreshed from the engine's status. Split from main_window.cpp.
#include "tofgate/ui/main_window.h"

#include <QApplication>
#include <QCloseEvent>
#include <QComboBox>
#include <sys/syscall.h>
#include <unistd.h>

#include <QDateTime>
#include <QDir>
#include <QDockWidget>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFormLayout>
#include <QGroupBox>
#include <QListWidget>
#include <QPointer>
#include <QHBoxLayout>
#include <QInputDialog>
#include <QLabel>
#include <QFileInfo>
#include <QMenuBar>
#include <QPainter>
#include <QMessageBox>
#include <QProgressBar>
#include <QPushButton>
#include <QSlider>
#include <QScrollArea>
#include <QSplitter>
#include <QStatusBar>
#include <QToolBar>
#include <QVBoxLayout>
#include <Eigen/Core>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "tofgate/fs_util.h"
#include "tofgate/recording.h"
#include "tofgate/ui/amplitude_view.h"
#include "tofgate/ui/beam_indicator.h"
#include "tofgate/ui/registration_panel.h"
#include "tofgate/ui/signal_plots.h"
#include "tofgate/ui/status_text.h"
#include "tofgate/ui/surface_view.h"
#include "tofgate/numbers.h"
#include "tofgate/ui/wheel_guard.h"

namespace tofgate::ui {

void MainWindow::updateStatus(const EngineStatus& st, const ResultPtr& r) {
  auto setText = [](StatusText* l, const QString& t) { l->setText(t); };
  QString text, color;
  const double stale_s = steadyNowS() - last_result_wall_;
  if (!engine_->running() || !source_.source) {
    text = "NO SOURCE";
    color = "#555";
  } else if (play_button_->isChecked()) {
    text = "PLAYBACK PAUSED";
    color = "#6d4c41";
  } else if (st.source.state == SourceState::Lost || (st.source.state == SourceState::Streaming && stale_s > 1.0)) {
    text = QString("SOURCE LOST - no frames for %1 s").arg(stale_s, 0, 'f', 1);
    color = "#c62828";
  } else if (st.source.state == SourceState::Finished) {
    text = "END OF RECORDING";
    color = "#6d4c41";
  } else if (st.source.state == SourceState::Error) {
    text = "SOURCE ERROR: " + QString::fromStdString(st.source.message);
    color = "#c62828";
  } else if (r && r->state != PipelineState::Tracking) {
    text = QString("SETTLING - %1").arg(QString::fromStdString(r->state_message.empty() ? toString(r->state) : r->state_message));
    color = "#ef6c00";
  } else {
    text = "TRACKING";
    color = "#2e7d32";
  }
  // Style sheets re-polish the widget: only touch them when the state changes.
  if (color != state_color_) {
    state_color_ = color;
    state_label_->setStyleSheet(QString("font-size: 18px; font-weight: bold; color: white; background: %1; border-radius: 4px;").arg(color));
  }
  // A long state (many ROIs settling) is elided at its end - the state word stays in view;
  // the whole text is in the tooltip.
  state_text_ = text;
  const QString shown = state_label_->isVisible()
                            ? state_label_->fontMetrics().elidedText(text, Qt::ElideRight, std::max(40, state_label_->width() - 16))
                            : text;  // not laid out yet: its width means nothing
  if (state_label_->text() != shown) {
    state_label_->setText(shown);
    state_label_->setToolTip(shown == text ? QString() : text);
  }
  {
    // The beam: only a live engine result can turn it on; no engine / no source = hold.
    const bool live = engine_->running() && source_.source && r;
    const BeamState b = live ? r->beam : BeamState{};
    QString detail;
    if (live && !b.roi.empty()) {
      auto it = gating_.settings().find(b.roi);
      const bool known = it != gating_.settings().end();
      detail = QString("%1 - %2").arg(QString::fromStdString(b.roi)).arg(known ? toString(it->second.mode) : "");
      if (known && it->second.mode != GateMode::Off) detail += " " + QString::fromStdString(gateWindowText(it->second));
      const RoiGating* g = r->gatingFor(b.roi);
      if (g && std::isfinite(g->gate.duty_cycle)) detail += QString(" - duty %1 %").arg(100 * g->gate.duty_cycle, 0, 'f', 0);
      if (g && g->analysis.baseline_alarm)
        detail += QString(" - BASELINE DRIFT %1 mm").arg(g->analysis.baseline_drift_mm, 0, 'f', 1);
      // Every other channel that also decides the beam (all must be open): named, so that an
      // ROI and a marker gated together are both in view.
      QStringList others;
      for (const RoiGating& o : r->gating)
        if (o.gated && o.roi != b.roi) others << QString::fromStdString(o.roi) + (o.gate.open ? "" : " (holding)");
      if (!others.isEmpty()) detail += " - also gated: " + others.join(", ");
    }
    beam_->setState(live && b.on, live ? describe(b.reason) : "no source", detail);
  }
  {
    const double now = steadyNowS();
    if (now - view_rate_t0_ >= 1.0) {
      view_rate_hz_ = view_rate_t0_ > 0 ? (surface_->rendersShown() - view_rate_n0_) / (now - view_rate_t0_) : 0.0;
      view_rate_t0_ = now;
      view_rate_n0_ = surface_->rendersShown();
    }
  }
  // Items are separated by spaces, a value is bound to its name by no-break spaces: a narrow
  // panel wraps the line between items (StatusText), never between a name and its number.
  setText(display_label_, QString::fromUtf8("3-D view\u00a0%1\u00a0Hz   mesh\u00a0%2\u00a0ms   draw\u00a0%3\u00a0ms")
                              .arg(view_rate_hz_, 0, 'f', 1)
                              .arg(surface_->lastBuildMs(), 0, 'f', 1)
                              .arg(surface_->lastDrawMs(), 0, 'f', 1));
  // Without frames for over a second, rates and per-frame costs are not numbers to show.
  const bool frames_flowing = engine_->running() && source_.source && stale_s <= 1.0;
  auto num = [&](double v, int decimals) { return frames_flowing ? QString::number(v, 'f', decimals) : QString("-"); };
  setText(stats_label_, QString::fromUtf8("fps\u00a0%1   dropped\u00a0%2   processing\u00a0%3\u00a0ms   latency\u00a0%4\u00a0ms   valid\u00a0%5\u00a0%")
                            .arg(num(st.fps_measured, 1))
                            .arg(st.frames_dropped)
                            .arg(num(st.processing_ms_last, 2))
                            .arg(num(st.latency_ms_last, 1))
                            .arg(num(r ? 100.0 * r->valid_fraction : 0.0, 1)));
  setText(ratio_label_, r && std::isfinite(r->abdominal_ratio)
                            ? QString("Breathing type: %1 % abdominal (last 20 s)").arg(100 * r->abdominal_ratio, 0, 'f', 0)
                            : QString("Breathing type: --"));
  if (st.recording && !st.recording_error.empty()) {
    // Stopped by a write error (disk full): the reason stays in view until the operator stops.
    rec_label_->setColor(QColor("#d32f2f"));
    setText(rec_label_, QString::fromUtf8("\u25a0 REC STOPPED - %1 (press Record to close it)")
                            .arg(QString::fromStdString(st.recording_error)));
  } else if (st.recording) {
    const double el = steadyNowS() - rec_started_wall_;
    rec_label_->setColor(QColor("#d32f2f"));
    setText(rec_label_, QString::fromUtf8("\u25cf REC %1:%2  %3 frames%4")
                            .arg(static_cast<int>(el) / 60, 2, 10, QChar('0'))
                            .arg(static_cast<int>(el) % 60, 2, 10, QChar('0'))
                            .arg(st.recorded_frames)
                            .arg(st.recording_dropped_frames
                                     ? QString(", %1 LOST (disk too slow)").arg(st.recording_dropped_frames)
                                     : st.recording_queued_frames >= 25  // a second or more behind
                                           ? QString(", disk behind: %1 frames queued").arg(st.recording_queued_frames)
                                           : QString()));
  } else {
    rec_label_->setColor(QColor());
    setText(rec_label_, "not recording");
  }
}

}  // namespace tofgate::ui
