// SurfaceView: the camera presets framing the patient, the patient's extent in the view,
// picking on the surface (pick mode) and the snapshot read back from VTK's framebuffer.
#include <QVTKOpenGLNativeWidget.h>
#include <QVTKOpenGLStereoWidget.h>
#include <QVTKOpenGLWindow.h>
#include <vtkCamera.h>
#include <vtkCellPicker.h>
#include <vtkImageData.h>
#include <vtkWindowToImageFilter.h>
#include <QMouseEvent>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "surface_view_pipeline.h"

namespace tofgate::ui {

QRectF SurfaceView::patientInView() const {
  if (!have_patient_) return {};
  double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
  for (int k = 0; k < 8; ++k) {
    const double w[3] = {k & 1 ? patient_hi_[0] : patient_lo_[0], k & 2 ? patient_hi_[1] : patient_lo_[1],
                         k & 4 ? patient_hi_[2] : patient_lo_[2]};
    p_->renderer->SetWorldPoint(w[0], w[1], w[2], 1.0);
    p_->renderer->WorldToView();
    double v[3];
    p_->renderer->GetViewPoint(v);  // -1..1 across the viewport
    x0 = std::min(x0, 0.5 * (v[0] + 1));
    x1 = std::max(x1, 0.5 * (v[0] + 1));
    y0 = std::min(y0, 0.5 * (v[1] + 1));
    y1 = std::max(y1, 0.5 * (v[1] + 1));
  }
  return QRectF(QPointF(x0, y0), QPointF(x1, y1));
}

void SurfaceView::ensureCamera() {
  if (camera_set_) return;
  setCameraPreset(Preset::Sensor);
  camera_set_ = true;
}

void SurfaceView::setCameraPreset(Preset preset) {
  preset_ = preset;
  vtkCamera* cam = p_->renderer->GetActiveCamera();
  // Each preset looks at the patient's bounding box from its side, at the distance that fits
  // the box's bounding sphere in the 40 deg view angle (+10 %); before a patient is seen, at a
  // scene about 1.1 m in front of the sensor. (Fixed positions framed the patient small from
  // the side and the feet.)
  double c[3] = {0, 0, 1.1}, radius = 0.45;
  if (have_patient_) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      c[k] = 0.5 * (patient_lo_[k] + patient_hi_[k]);
      d2 += (patient_hi_[k] - patient_lo_[k]) * (patient_hi_[k] - patient_lo_[k]);
    }
    radius = std::max(0.1, 0.5 * std::sqrt(d2));
  }
  const double dist = 1.1 * radius / std::sin(20.0 * M_PI / 180.0);
  // Directions from the patient to the eye (camera frame: the sensor looks along +z, so the
  // side facing it is -z; x to the patient's side, y along the body, +y the feet by default).
  // Side and feet: from the patient's side or feet, the eye raised 24 deg towards the sensor.
  double dir[3] = {0, 0, -1}, up[3] = {0, -1, 0};
  auto lookFrom = [&](double x, double y) {
    const double d[3] = {x, y, -0.45}, u[3] = {0, 0, -1};
    std::copy(d, d + 3, dir);
    std::copy(u, u + 3, up);
  };
  switch (preset) {
    case Preset::Sensor: break;
    case Preset::Side: lookFrom(1, 0); break;
    case Preset::Feet: lookFrom(0, 1); break;
  }
  const double dn = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
  cam->SetFocalPoint(c);
  cam->SetViewUp(up);
  cam->SetViewAngle(40);
  double d = dist;
  for (int iter = 0; iter < 4; ++iter) {
    cam->SetPosition(c[0] + d * dir[0] / dn, c[1] + d * dir[1] / dn, c[2] + d * dir[2] / dn);
    cam->OrthogonalizeViewUp();
    if (!have_patient_) break;
    // The sphere is conservative for a long, flat patient: move in until the box's projection
    // fills 80 % of the view's tighter direction (perspective: extent ~ 1 / distance).
    const QRectF r = patientInView();
    const double fill = std::max(r.width(), r.height());
    if (!(fill > 0.05) || std::fabs(fill - 0.8) < 0.03) break;
    d *= std::clamp(fill / 0.8, 0.5, 2.0);
  }
  p_->renderer->ResetCameraClippingRange();
  p_->window->Render();
}

bool SurfaceView::pickAt(const QPoint& pos, Eigen::Vector3d* out) {
  vtkNew<vtkCellPicker> picker;
  picker->SetTolerance(0.002);
  picker->PickFromListOn();
  picker->AddPickList(p_->mesh_actor);
  const double ratio = shown_->devicePixelRatioF();
  const int* size = p_->window->GetSize();
  const double x = pos.x() * ratio, y = size[1] - 1 - pos.y() * ratio;  // VTK: origin bottom left
  if (!picker->Pick(x, y, 0, p_->renderer) || picker->GetCellId() < 0) return false;
  double w[3];
  picker->GetPickPosition(w);
  *out = Eigen::Vector3d(w[0], w[1], w[2]);
  return true;
}

bool SurfaceView::eventFilter(QObject* o, QEvent* e) {
  const bool view = windowed_ ? o == windowed_->embeddedOpenGLWindow() : o == native_;
  if (view && pick_mode_ && e->type() == QEvent::MouseButtonPress) {
    auto* me = static_cast<QMouseEvent*>(e);
    if (me->button() == Qt::LeftButton) {
      Eigen::Vector3d p;
      if (pickAt(me->pos(), &p)) emit surfacePicked(p);
      return true;  // in pick mode a click picks; it does not rotate the camera
    }
  }
  return QWidget::eventFilter(o, e);
}

QImage SurfaceView::snapshot(int width, int height) {
  // Read back from VTK's own framebuffer after a fresh render: the same for both backends
  // (a QOpenGLWindow's grabFramebuffer() reads its back buffer, which is stale after a swap).
  vtkNew<vtkWindowToImageFilter> grab;
  grab->SetInput(p_->window);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  grab->ShouldRerenderOn();
  grab->Update();
  vtkImageData* im = grab->GetOutput();
  int dims[3] = {0, 0, 0};
  im->GetDimensions(dims);
  if (dims[0] <= 0 || dims[1] <= 0 || im->GetNumberOfScalarComponents() != 3) return QImage();
  QImage img(dims[0], dims[1], QImage::Format_RGB888);
  const auto* src = static_cast<const unsigned char*>(im->GetScalarPointer());
  for (int y = 0; y < dims[1]; ++y)  // VTK rows run bottom to top
    std::memcpy(img.scanLine(dims[1] - 1 - y), src + static_cast<size_t>(y) * dims[0] * 3,
                static_cast<size_t>(dims[0]) * 3);
  if (width > 0 && height > 0) img = img.scaled(width, height, Qt::KeepAspectRatio, Qt::SmoothTransformation);
  return img;
}

}  // namespace tofgate::ui
