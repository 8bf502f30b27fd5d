#include "tofgate/ui/amplitude_view.h"

#include <QKeyEvent>
#include <QMouseEvent>
#include <QPainter>
#include <algorithm>
#include <cmath>

namespace tofgate::ui {

namespace {
bool sameOutlines(const std::vector<Roi>& a, const std::vector<Roi>& b) {
  if (a.size() != b.size()) return false;
  for (size_t k = 0; k < a.size(); ++k) {
    if (a[k].name != b[k].name || a[k].polygon.size() != b[k].polygon.size()) return false;
    for (size_t i = 0; i < a[k].polygon.size(); ++i)
      if ((a[k].polygon[i] - b[k].polygon[i]).cwiseAbs().maxCoeff() > 1e-6) return false;
  }
  return true;
}
}  // namespace

AmplitudeView::AmplitudeView(QWidget* parent) : QWidget(parent) {
  setObjectName("amplitudeView");
  setMinimumSize(264, 216);
  setAttribute(Qt::WA_OpaquePaintEvent);  // paints every pixel: the panel behind is not repainted
  setFocusPolicy(Qt::StrongFocus);
  setMouseTracking(false);
  setToolTip(
      "Amplitude image. Draw ROIs (rectangle: drag; polygon: click vertices, double-click to close), "
      "select and drag to move, drag a corner to resize, Delete to remove; marker mode: click to place.");
}

void AmplitudeView::setFrame(const Frame& f) {
  img_w_ = f.width;
  img_h_ = f.height;
  std::vector<float> a;
  a.reserve(f.size());
  for (size_t i = 0; i < f.size(); ++i)
    if (f.points[i].valid()) a.push_back(f.amplitude[i]);
  float hi = 1;
  if (!a.empty()) {
    std::nth_element(a.begin(), a.begin() + a.size() * 98 / 100, a.end());
    hi = std::max(1e-6f, a[a.size() * 98 / 100]);
  }
  // RGB32, not Grayscale8: the raster engine scales RGB32 directly (a grey image is converted
  // on every paint - measured 4 ms per frame at 30 fps).
  if (image_.width() != f.width || image_.height() != f.height || image_.format() != QImage::Format_RGB32)
    image_ = QImage(f.width, f.height, QImage::Format_RGB32);
  for (int v = 0; v < f.height; ++v) {
    auto* line = reinterpret_cast<QRgb*>(image_.scanLine(v));
    for (int u = 0; u < f.width; ++u) {
      const size_t i = static_cast<size_t>(v) * f.width + u;
      const float x = f.points[i].valid() ? std::sqrt(std::min(1.0f, f.amplitude[i] / hi)) : 0.f;
      const int g = static_cast<int>(255 * x);
      line[u] = qRgb(g, g, g);
    }
  }
  update();
}

void AmplitudeView::setRois(const std::vector<Roi>& rois) {
  if (dragging_ || !poly_.empty()) return;
  // Until the engine shows the set last edited here, the results still carry the one before:
  // taking it would undo the edit on screen (an ROI deleted twice in quick succession came
  // back). After 2 s the engine's set wins (it refused or changed the edit).
  if (pending_) {
    if (!sameOutlines(rois, *pending_) && pending_clock_.elapsed() < 2000) return;
    pending_.reset();
  }
  rois_ = rois;
  if (selected_ >= static_cast<int>(rois_.size())) selected_ = -1;
  update();
}

void AmplitudeView::setMode(Mode m) {
  mode_ = m;
  poly_.clear();
  setCursor(m == Mode::Select ? Qt::ArrowCursor : Qt::CrossCursor);
  update();
}

QRectF AmplitudeView::imageRect() const {
  const double s = std::min(width() / double(img_w_), height() / double(img_h_));
  const double w = img_w_ * s, h = img_h_ * s;
  return QRectF((width() - w) / 2, (height() - h) / 2, w, h);
}

QPointF AmplitudeView::toWidget(QPointF p) const {
  const QRectF r = imageRect();
  return QPointF(r.left() + p.x() * r.width() / img_w_, r.top() + p.y() * r.height() / img_h_);
}

QPointF AmplitudeView::toImage(QPointF w) const {
  const QRectF r = imageRect();
  return QPointF((w.x() - r.left()) * img_w_ / r.width(), (w.y() - r.top()) * img_h_ / r.height());
}

int AmplitudeView::hitRoi(QPointF img) const {
  for (int k = static_cast<int>(rois_.size()) - 1; k >= 0; --k)
    if (rois_[k].contains(img.x(), img.y())) return k;
  return -1;
}

int AmplitudeView::hitCorner(QPointF img) const {
  if (selected_ < 0 || !rois_[selected_].is_rect) return -1;
  const double tol = 3.0 * img_w_ / std::max(1.0, imageRect().width()) * 2;
  for (int c = 0; c < 4; ++c) {
    const auto& p = rois_[selected_].polygon[c];
    if (std::hypot(p.x() - img.x(), p.y() - img.y()) < tol) return c;
  }
  return -1;
}

void AmplitudeView::commit() {
  pending_ = rois_;
  pending_clock_.start();
  emit roisEdited(rois_);
}

void AmplitudeView::addMarker(QPointF image_px) {
  markers_.push_back(image_px);
  emit markersEdited(markers_);
  update();
}

void AmplitudeView::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(20, 22, 26));
  const QRectF r = imageRect();
  if (!image_.isNull()) p.drawImage(r, image_);
  p.setRenderHint(QPainter::Antialiasing);
  for (size_t k = 0; k < rois_.size(); ++k) {
    const Roi& roi = rois_[k];
    QPolygonF poly;
    for (auto& v : roi.polygon) poly << toWidget(QPointF(v.x(), v.y()));
    QColor c = QColor::fromRgb(roi.color_rgb);
    QPen pen(c, static_cast<int>(k) == selected_ ? 3 : 2);
    p.setPen(pen);
    QColor fill = c;
    fill.setAlpha(50);
    p.setBrush(fill);
    p.drawPolygon(poly);
    p.drawText(poly.boundingRect().topLeft() + QPointF(4, 14), QString::fromStdString(roi.name));
    if (static_cast<int>(k) == selected_ && roi.is_rect)
      for (auto& q : poly) p.drawRect(QRectF(q - QPointF(4, 4), QSizeF(8, 8)));
  }
  if (mode_ == Mode::DrawRect && dragging_) {
    p.setPen(QPen(Qt::white, 1, Qt::DashLine));
    p.setBrush(Qt::NoBrush);
    p.drawRect(QRectF(toWidget(drag_start_), toWidget(drag_now_)).normalized());
  }
  if (!poly_.empty()) {
    p.setPen(QPen(Qt::white, 1, Qt::DashLine));
    QPolygonF poly;
    for (auto& v : poly_) poly << toWidget(QPointF(v.x(), v.y()));
    p.drawPolyline(poly);
  }
  p.setPen(QPen(QColor(255, 230, 0), 2));
  p.setBrush(Qt::NoBrush);
  for (auto& m : markers_) p.drawEllipse(toWidget(m), 6, 6);
}

void AmplitudeView::mousePressEvent(QMouseEvent* e) {
  setFocus();
  const QPointF img = toImage(e->pos());
  drag_start_ = drag_now_ = img;
  before_drag_ = rois_;
  if (mode_ == Mode::DrawRect) {
    dragging_ = true;
  } else if (mode_ == Mode::DrawPolygon) {
    poly_.emplace_back(img.x(), img.y());
  } else if (mode_ == Mode::PlaceMarker) {
    drag_marker_ = -1;
    for (size_t k = 0; k < markers_.size(); ++k)
      if (std::hypot(markers_[k].x() - img.x(), markers_[k].y() - img.y()) < 3) drag_marker_ = static_cast<int>(k);
    if (drag_marker_ < 0) {
      markers_.push_back(img);
      drag_marker_ = static_cast<int>(markers_.size()) - 1;
    }
    dragging_ = true;
  } else {
    drag_corner_ = hitCorner(img);
    if (drag_corner_ < 0) selected_ = hitRoi(img);
    dragging_ = selected_ >= 0;
  }
  update();
}

void AmplitudeView::mouseMoveEvent(QMouseEvent* e) {
  if (!dragging_) return;
  const QPointF img = toImage(e->pos());
  const QPointF d = img - drag_now_;
  drag_now_ = img;
  if (mode_ == Mode::Select && selected_ >= 0) {
    Roi& roi = rois_[selected_];
    if (drag_corner_ >= 0) {
      // Rectangle corner: the opposite corner stays.
      const auto opp = before_drag_[selected_].polygon[(drag_corner_ + 2) % 4];
      const double x0 = std::min(opp.x(), img.x()), x1 = std::max(opp.x(), img.x());
      const double y0 = std::min(opp.y(), img.y()), y1 = std::max(opp.y(), img.y());
      Roi r = Roi::rect(roi.name, x0, y0, std::max(1.0, x1 - x0), std::max(1.0, y1 - y0));
      r.color_rgb = roi.color_rgb;
      roi = r;
    } else {
      for (auto& v : roi.polygon) v += Eigen::Vector2d(d.x(), d.y());
    }
  } else if (mode_ == Mode::PlaceMarker && drag_marker_ >= 0) {
    markers_[drag_marker_] = img;
  }
  update();
}

void AmplitudeView::mouseReleaseEvent(QMouseEvent* e) {
  if (!dragging_) return;
  dragging_ = false;
  const QPointF img = toImage(e->pos());
  if (mode_ == Mode::DrawRect) {
    const double x0 = std::clamp(std::min(drag_start_.x(), img.x()), 0.0, double(img_w_));
    const double x1 = std::clamp(std::max(drag_start_.x(), img.x()), 0.0, double(img_w_));
    const double y0 = std::clamp(std::min(drag_start_.y(), img.y()), 0.0, double(img_h_));
    const double y1 = std::clamp(std::max(drag_start_.y(), img.y()), 0.0, double(img_h_));
    if (x1 - x0 >= 3 && y1 - y0 >= 3) {
      std::string name;
      do name = "roi" + std::to_string(next_id_++);
      while (std::any_of(rois_.begin(), rois_.end(), [&](const Roi& r) { return r.name == name; }));
      Roi r = Roi::rect(name, x0, y0, x1 - x0, y1 - y0);
      r.color_rgb = defaultRoiColor(name, rois_.size());
      rois_.push_back(r);
      selected_ = static_cast<int>(rois_.size()) - 1;
      commit();
    }
  } else if (mode_ == Mode::PlaceMarker) {
    emit markersEdited(markers_);
  } else if (selected_ >= 0 && (img - drag_start_).manhattanLength() > 0.5) {
    commit();
  }
  drag_corner_ = -1;
  update();
}

void AmplitudeView::mouseDoubleClickEvent(QMouseEvent*) {
  if (mode_ != Mode::DrawPolygon) return;
  // The double-click's second press added a duplicate vertex.
  if (poly_.size() >= 2 && (poly_[poly_.size() - 1] - poly_[poly_.size() - 2]).norm() < 1.0) poly_.pop_back();
  if (poly_.size() >= 3) {
    Roi r;
    r.name = "poly" + std::to_string(next_id_++);
    r.polygon = poly_;
    r.color_rgb = defaultRoiColor(r.name, rois_.size());
    rois_.push_back(r);
    selected_ = static_cast<int>(rois_.size()) - 1;
    poly_.clear();
    commit();
  }
  update();
}

void AmplitudeView::keyPressEvent(QKeyEvent* e) {
  if ((e->key() == Qt::Key_Delete || e->key() == Qt::Key_Backspace) && selected_ >= 0) {
    rois_.erase(rois_.begin() + selected_);
    selected_ = -1;
    commit();
    update();
    return;
  }
  if (e->key() == Qt::Key_Escape) {
    poly_.clear();
    update();
    return;
  }
  QWidget::keyPressEvent(e);
}

}  // namespace tofgate::ui
