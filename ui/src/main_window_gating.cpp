// MainWindow's part of the gating: one channel's settings applied to the engine, the gating
// session and the saved settings at once; the panel (GatingPanel) shows and edits them.
#include "tofgate/ui/gating_panel.h"
#include "tofgate/ui/main_window.h"
#include "tofgate/ui/signal_plots.h"

namespace tofgate::ui {

void MainWindow::setGateConfig(const std::string& channel, const GateConfig& cfg) {
  const bool listed = gating_.set(channel, cfg);
  engine_->setGating(gating_.settings());
  settings_.setGating(gating_.settings());
  plots_->setGateSettings(gating_.settings());
  if (listed) gating_panel_->channelsChanged();
  gating_panel_->configChanged(channel);
}

}  // namespace tofgate::ui
