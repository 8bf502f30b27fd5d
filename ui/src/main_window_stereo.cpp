// MainWindow's stereo corners (issue 15 §5): a triangulated corner set over the 3-D view, moved
// into the ToF camera frame; the per-frame colouring is in the display pass (poll()).
#include <QStatusBar>

#include "tofgate/ui/main_window.h"
#include "tofgate/ui/surface_view.h"

namespace tofgate::ui {

bool MainWindow::loadStereoCorners(const QString& corners_csv, const QString& transform_json, QString* error) {
  try {
    stereo_corners_.load(corners_csv.toStdString(), transform_json.toStdString());
  } catch (const std::exception& e) {
    if (error) *error = QString::fromStdString(e.what());
    return false;
  }
  surface_->setOverlayPoints(stereo_corners_.cameraPoints(), {});
  stereo_summary_ = QString("%1 stereo corners loaded%2")
                        .arg(stereo_corners_.cameraPoints().size())
                        .arg(transform_json.isEmpty() ? " (no transform: taken as camera frame)" : "");
  statusBar()->showMessage(stereo_summary_, 10000);
  return true;
}

void MainWindow::clearStereoCorners() {
  stereo_corners_.clear();
  stereo_summary_.clear();
  surface_->setOverlayPoints({}, {});
}

}  // namespace tofgate::ui
