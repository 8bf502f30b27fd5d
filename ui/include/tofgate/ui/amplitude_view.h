#pragma once
// AmplitudeView: the 2-D amplitude image with the ROIs drawn over it. The operator draws
// (rectangle: drag; polygon: click the vertices, double-click to close), selects, moves,
// resizes (drag a rectangle's corner) and deletes (Delete key) ROIs, and places or drags
// markers (marker mode: click). Edits are emitted as a complete new ROI set; the engine uses
// it from its next frame. Coordinates: image pixels of the organized frame.
#include <QElapsedTimer>
#include <QImage>
#include <QWidget>
#include <optional>
#include <vector>

#include "tofgate/signal/roi.h"

namespace tofgate::ui {

class AmplitudeView : public QWidget {
  Q_OBJECT
 public:
  enum class Mode { Select, DrawRect, DrawPolygon, PlaceMarker };
  explicit AmplitudeView(QWidget* parent = nullptr);
  void setFrame(const Frame& f);
  /// The ROI set shown (from the engine); ignored while the operator is dragging.
  void setRois(const std::vector<Roi>& rois);
  const std::vector<Roi>& rois() const { return rois_; }
  void setMode(Mode m);
  Mode mode() const { return mode_; }
  const std::vector<QPointF>& markersPx() const { return markers_; }
  /// Adds a marker at an image position (e.g. picked on the 3-D surface) and emits markersEdited.
  void addMarker(QPointF image_px);
  /// Widget position of an image pixel (for tests and overlays).
  QPointF toWidget(QPointF image_px) const;
  QPointF toImage(QPointF widget_pos) const;

 signals:
  void roisEdited(const std::vector<tofgate::Roi>& rois);
  void markersEdited(const std::vector<QPointF>& markers_px);

 protected:
  void paintEvent(QPaintEvent*) override;
  void mousePressEvent(QMouseEvent*) override;
  void mouseMoveEvent(QMouseEvent*) override;
  void mouseReleaseEvent(QMouseEvent*) override;
  void mouseDoubleClickEvent(QMouseEvent*) override;
  void keyPressEvent(QKeyEvent*) override;

 private:
  QRectF imageRect() const;
  int hitRoi(QPointF img) const;
  int hitCorner(QPointF img) const;
  void commit();
  QImage image_;
  int img_w_ = 176, img_h_ = 144;
  std::vector<Roi> rois_;
  std::optional<std::vector<Roi>> pending_;  ///< the set last committed, until the engine shows it
  QElapsedTimer pending_clock_;
  std::vector<QPointF> markers_;
  Mode mode_ = Mode::Select;
  int selected_ = -1;
  int drag_corner_ = -1;
  int drag_marker_ = -1;
  bool dragging_ = false;
  QPointF drag_start_, drag_now_;
  std::vector<Roi> before_drag_;
  std::vector<Eigen::Vector2d> poly_;
  int next_id_ = 1;
};

}  // namespace tofgate::ui
