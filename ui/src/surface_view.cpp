#include "tofgate/ui/surface_view.h"

#include <QVBoxLayout>
#include <QVTKOpenGLNativeWidget.h>
#include <vtkActor.h>
#include <QMouseEvent>
#include <vtkCamera.h>
#include <vtkCellPicker.h>
#include <vtkCellArray.h>
#include <vtkFloatArray.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkGlyph3D.h>
#include <vtkLookupTable.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkSmartPointer.h>
#include <vtkSphereSource.h>
#include <vtkTextProperty.h>

#include <algorithm>
#include <cstdio>
#include <cmath>

namespace tofgate::ui {

struct SurfaceView::Pipeline {
  vtkNew<vtkGenericOpenGLRenderWindow> window;
  vtkNew<vtkRenderer> renderer;
  vtkNew<vtkPolyData> mesh;
  vtkNew<vtkPolyDataMapper> mesh_mapper;
  vtkNew<vtkActor> mesh_actor;
  vtkNew<vtkLookupTable> lut;
  vtkNew<vtkScalarBarActor> bar;
  std::vector<vtkSmartPointer<vtkActor>> plane_actors;
  vtkNew<vtkPolyData> marker_points;
  vtkNew<vtkGlyph3D> glyphs;
  vtkNew<vtkActor> marker_actor;
};

namespace {
vtkSmartPointer<vtkActor> quadActor(const Eigen::Vector3d c[4], std::uint32_t rgb, double opacity) {
  auto pts = vtkSmartPointer<vtkPoints>::New();
  for (int k = 0; k < 4; ++k) pts->InsertNextPoint(c[k].x(), c[k].y(), c[k].z());
  auto cells = vtkSmartPointer<vtkCellArray>::New();
  vtkIdType ids[4] = {0, 1, 2, 3};
  cells->InsertNextCell(4, ids);
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(pts);
  poly->SetPolys(cells);
  auto mapper = vtkSmartPointer<vtkPolyDataMapper>::New();
  mapper->SetInputData(poly);
  auto actor = vtkSmartPointer<vtkActor>::New();
  actor->SetMapper(mapper);
  actor->GetProperty()->SetColor(((rgb >> 16) & 0xff) / 255.0, ((rgb >> 8) & 0xff) / 255.0, (rgb & 0xff) / 255.0);
  actor->GetProperty()->SetOpacity(opacity);
  actor->GetProperty()->LightingOff();
  return actor;
}
}  // namespace

SurfaceView::SurfaceView(QWidget* parent) : QWidget(parent), p_(std::make_unique<Pipeline>()) {
  auto* lay = new QVBoxLayout(this);
  lay->setContentsMargins(0, 0, 0, 0);
  vtk_ = new QVTKOpenGLNativeWidget(this);
  vtk_->setObjectName("surfaceVtk");
  vtk_->setRenderWindow(p_->window);
  lay->addWidget(vtk_);
  vtk_->installEventFilter(this);
  p_->window->AddRenderer(p_->renderer);
  p_->window->SetMultiSamples(0);  // no MSAA: 4-8x the fill cost in software GL
  p_->renderer->SetBackground(0.08, 0.09, 0.11);
  p_->mesh_mapper->SetInputData(p_->mesh);
  p_->mesh_mapper->SetLookupTable(p_->lut);
  p_->mesh_mapper->SetScalarModeToUsePointData();
  p_->mesh_mapper->ScalarVisibilityOn();
  p_->mesh_actor->SetMapper(p_->mesh_mapper);
  p_->renderer->AddActor(p_->mesh_actor);
  p_->lut->SetHueRange(0.667, 0.0);
  p_->lut->Build();
  p_->bar->SetLookupTable(p_->lut);
  p_->bar->SetNumberOfLabels(5);
  p_->bar->SetWidth(0.08);
  p_->bar->SetHeight(0.6);
  p_->bar->GetLabelTextProperty()->SetFontSize(12);
  p_->bar->SetTitle("amplitude");
  p_->renderer->AddActor2D(p_->bar);
  vtkNew<vtkSphereSource> sphere;
  sphere->SetRadius(0.008);
  p_->glyphs->SetSourceConnection(sphere->GetOutputPort());
  p_->glyphs->SetInputData(p_->marker_points);
  vtkNew<vtkPolyDataMapper> gm;
  gm->SetInputConnection(p_->glyphs->GetOutputPort());
  p_->marker_actor->SetMapper(gm);
  p_->marker_actor->GetProperty()->SetColor(1.0, 1.0, 0.2);
  p_->renderer->AddActor(p_->marker_actor);
  setMinimumSize(320, 240);
}

SurfaceView::~SurfaceView() = default;

void SurfaceView::setColoring(SurfaceColoring c) {
  coloring_ = c;
  p_->bar->SetTitle(c == SurfaceColoring::Amplitude ? "amplitude" : "height mm");
}

void SurfaceView::setMarkers(const std::vector<Eigen::Vector3d>& m) {
  vtkNew<vtkPoints> pts;
  for (auto& q : m) pts->InsertNextPoint(q.x(), q.y(), q.z());
  p_->marker_points->SetPoints(pts);
  p_->marker_points->Modified();  // drawn with the next showResult()
}

void SurfaceView::showResult(const EngineResult& r) {
  if (!r.frame) return;
  const Frame& f = *r.frame;
  const int W = f.width, H = f.height;
  vtkNew<vtkPoints> pts;
  pts->SetDataTypeToFloat();
  pts->SetNumberOfPoints(static_cast<vtkIdType>(f.size()));
  vtkNew<vtkFloatArray> scal;
  scal->SetNumberOfValues(static_cast<vtkIdType>(f.size()));
  const bool height = coloring_ == SurfaceColoring::Height && r.table.has_value();
  std::vector<float> vals;
  vals.reserve(f.size());
  for (size_t i = 0; i < f.size(); ++i) {
    const Point3f& p = f.points[i];
    pts->SetPoint(static_cast<vtkIdType>(i), p.valid() ? p.x : 0.f, p.valid() ? p.y : 0.f, p.valid() ? p.z : 0.f);
    float v = f.amplitude[i];
    if (height && p.valid()) v = static_cast<float>(1e3 * r.table->heightOf(Eigen::Vector3d(p.x, p.y, p.z)));
    scal->SetValue(static_cast<vtkIdType>(i), v);
    if (p.valid()) vals.push_back(v);
  }
  // Triangles over blocks of st x st pixels (st = 2 for frames above 20k pixels: the display
  // needs no more, and software GL draws it in a fraction of the time), skipping invalid
  // corners and depth edges (> 5 cm).
  vtkNew<vtkCellArray> tris;
  const int st = f.size() > 20000 ? 2 : 1;
  auto ok = [&](size_t a, size_t b) { return std::fabs(f.points[a].z - f.points[b].z) < 0.05f; };
  for (int v = 0; v + st < H; v += st)
    for (int u = 0; u + st < W; u += st) {
      const size_t a = static_cast<size_t>(v) * W + u, b = a + st, c = a + static_cast<size_t>(st) * W, d = c + st;
      if (!f.points[a].valid() || !f.points[b].valid() || !f.points[c].valid() || !f.points[d].valid()) continue;
      if (!ok(a, b) || !ok(a, c) || !ok(b, d) || !ok(c, d)) continue;
      vtkIdType t1[3] = {static_cast<vtkIdType>(a), static_cast<vtkIdType>(c), static_cast<vtkIdType>(b)};
      vtkIdType t2[3] = {static_cast<vtkIdType>(b), static_cast<vtkIdType>(c), static_cast<vtkIdType>(d)};
      tris->InsertNextCell(3, t1);
      tris->InsertNextCell(3, t2);
    }
  p_->mesh->SetPoints(pts);
  p_->mesh->SetPolys(tris);
  p_->mesh->GetPointData()->SetScalars(scal);
  if (!vals.empty()) {
    std::sort(vals.begin(), vals.end());
    const double lo = height ? -10.0 : vals[vals.size() / 100], hi = height ? std::max(50.0, double(vals[vals.size() * 99 / 100])) : vals[vals.size() * 99 / 100];
    p_->mesh_mapper->SetScalarRange(lo, hi > lo ? hi : lo + 1);
    p_->lut->SetTableRange(lo, hi > lo ? hi : lo + 1);
  }
  for (auto& a : p_->plane_actors) p_->renderer->RemoveActor(a);
  p_->plane_actors.clear();
  for (auto& dp : r.planes)
    if (dp.is_table) p_->plane_actors.push_back(quadActor(dp.bbox_corners, 0x9e9e9e, 0.25));
  for (auto& s : r.samples)
    if (s.m.valid && show_roi_planes_) p_->plane_actors.push_back(quadActor(s.m.corners, s.color_rgb, 0.55));
  for (auto& a : p_->plane_actors) p_->renderer->AddActor(a);
  if (!camera_set_) {
    setCameraPreset(Preset::Sensor);
    camera_set_ = true;
  }
  p_->window->Render();
}

void SurfaceView::setCameraPreset(Preset preset) {
  vtkCamera* cam = p_->renderer->GetActiveCamera();
  // Scene centre: about 1.1 m in front of the sensor.
  const double cz = 1.1;
  cam->SetFocalPoint(0, 0, cz);
  switch (preset) {
    case Preset::Sensor:
      cam->SetPosition(0, 0, -0.3);
      cam->SetViewUp(0, -1, 0);
      break;
    case Preset::Side:
      cam->SetPosition(1.8, 0, cz - 0.2);
      cam->SetViewUp(0, 0, -1);
      break;
    case Preset::Feet:
      cam->SetPosition(0, 1.8, cz - 0.4);
      cam->SetViewUp(0, 0, -1);
      break;
  }
  cam->SetViewAngle(40);
  p_->renderer->ResetCameraClippingRange();
  p_->window->Render();
}

size_t SurfaceView::markerCount() const {
  return p_->marker_points->GetPoints() ? static_cast<size_t>(p_->marker_points->GetNumberOfPoints()) : 0;
}

bool SurfaceView::pickAt(const QPoint& pos, Eigen::Vector3d* out) {
  vtkNew<vtkCellPicker> picker;
  picker->SetTolerance(0.002);
  picker->PickFromListOn();
  picker->AddPickList(p_->mesh_actor);
  const double ratio = vtk_->devicePixelRatioF();
  const int* size = p_->window->GetSize();
  const double x = pos.x() * ratio, y = size[1] - 1 - pos.y() * ratio;  // VTK: origin bottom left
  if (!picker->Pick(x, y, 0, p_->renderer) || picker->GetCellId() < 0) return false;
  double w[3];
  picker->GetPickPosition(w);
  *out = Eigen::Vector3d(w[0], w[1], w[2]);
  return true;
}

bool SurfaceView::eventFilter(QObject* o, QEvent* e) {
  if (o == vtk_ && pick_mode_ && e->type() == QEvent::MouseButtonPress) {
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
  p_->window->Render();
  QImage img = vtk_->grabFramebuffer();
  if (width > 0 && height > 0) img = img.scaled(width, height, Qt::KeepAspectRatio, Qt::SmoothTransformation);
  return img;
}

}  // namespace tofgate::ui
