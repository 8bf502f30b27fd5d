// MainWindow's status block: source state, beam indicator, recording indicator and the
// figures under the views, refreshed from the engine's status. Split from main_window.cpp.
#include "tofgate/ui/main_window.h"

#include <cmath>

#include "tofgate/session/workstation_status.h"
#include "tofgate/ui/beam_indicator.h"
#include "tofgate/ui/source_panel.h"
#include "tofgate/ui/status_panel.h"
#include "tofgate/ui/status_text.h"
#include "tofgate/ui/surface_view.h"

namespace tofgate::ui {

BeamIndicator* MainWindow::beamIndicator() const { return status_panel_->beam(); }

void MainWindow::updateStatus(const EngineStatus& st, const ResultPtr& r) {
  auto setText = [](StatusText* l, const QString& t) { l->setText(t); };
  const double stale_s = steadyNowS() - last_result_wall_;
  const bool running = engine_->running(), has_source = sources_->hasSource();
  const PlaybackInfo* playing = playback_ ? &*playback_ : nullptr;
  status_panel_->setBanner(
      sourceBanner(running, has_source, source_panel_->playbackPaused(), st.source, stale_s, r.get(), playing));
  // The beam: only a live engine result can turn it on; no engine / no source = hold.
  const bool live = running && has_source && r;
  const BeamState b = live ? r->beam : BeamState{};
  std::string detail = live ? beamDetail(*r, gating_.settings()) : std::string();
  if (live && playing) detail = playbackBeamDetail(detail);
  status_panel_->beam()->setPlayback(playing != nullptr);
  status_panel_->beam()->setState(live && b.on, live ? describe(b.reason) : "no source",
                                  QString::fromStdString(detail));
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
  const bool frames_flowing = engine_->running() && sources_->hasSource() && stale_s <= 1.0;
  auto num = [&](double v, int decimals) { return frames_flowing ? QString::number(v, 'f', decimals) : QString("-"); };
  setText(
      stats_label_,
      QString::fromUtf8(
          "fps\u00a0%1   dropped\u00a0%2   processing\u00a0%3\u00a0ms   latency\u00a0%4\u00a0ms   valid\u00a0%5\u00a0%")
          .arg(num(st.fps_measured, 1))
          .arg(st.frames_dropped)
          .arg(num(st.processing_ms_last, 2))
          .arg(num(st.latency_ms_last, 1))
          .arg(num(r ? 100.0 * r->valid_fraction : 0.0, 1)));
  setText(ratio_label_,
          r && std::isfinite(r->abdominal_ratio)
              ? QString("Breathing type: %1 % abdominal (last 20 s)").arg(100 * r->abdominal_ratio, 0, 'f', 0)
              : QString("Breathing type: --"));
  status_panel_->setRecording(recordingIndicator(st, steadyNowS() - rec_started_wall_));
}

}  // namespace tofgate::ui
