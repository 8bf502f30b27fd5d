#include "tofgate/ui/surface_view.h"
#include "tofgate/enum_names.h"

#include <QVTKOpenGLNativeWidget.h>
#include <QVTKOpenGLStereoWidget.h>
#include <QVTKOpenGLWindow.h>
#include <vtkActor.h>
#include <vtkBillboardTextActor3D.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkCellPicker.h>
#include <vtkCubeSource.h>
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
#include <QMouseEvent>
#include <QOffscreenSurface>
#include <QOpenGLContext>
#include <QOpenGLFunctions>
#include <QVBoxLayout>

#include <vtkIdTypeArray.h>
#include <vtkImageData.h>
#include <vtkRenderStepsPass.h>
#include <vtkTranslucentPass.h>
#include <vtkWindowToImageFilter.h>

#include "surface_view_pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace tofgate::ui {

namespace {
double nowMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// A plane drawn as a translucent quad within its bounding box.
struct Quad {
  const Eigen::Vector3d* corners;  ///< 4
  std::uint32_t rgb;
  double opacity;
};

/// An unlit quad actor (4 points, one cell); placeQuad() gives it corners and colour.
vtkSmartPointer<vtkActor> newQuadActor() {
  auto pts = vtkSmartPointer<vtkPoints>::New();
  pts->SetNumberOfPoints(4);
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
  actor->GetProperty()->LightingOff();
  return actor;
}

void placeQuad(vtkActor* a, const Quad& q) {
  vtkPoints* pts = vtkPolyData::SafeDownCast(a->GetMapper()->GetInput())->GetPoints();
  for (int j = 0; j < 4; ++j) pts->SetPoint(j, q.corners[j].data());
  pts->Modified();
  a->GetProperty()->SetColor(((q.rgb >> 16) & 0xff) / 255.0, ((q.rgb >> 8) & 0xff) / 255.0, (q.rgb & 0xff) / 255.0);
  a->GetProperty()->SetOpacity(q.opacity);
}
}  // namespace

namespace {
SurfaceView::Backend g_default_backend = SurfaceView::Backend::Auto;
}  // namespace

void SurfaceView::setDefaultBackend(Backend b) { g_default_backend = b; }

namespace {
constexpr EnumName<SurfaceView::Backend> kBackends[] = {{SurfaceView::Backend::Auto, "auto"},
                                                        {SurfaceView::Backend::Widget, "widget"},
                                                        {SurfaceView::Backend::Window, "window"}};
}  // namespace

const char* SurfaceView::backendName(Backend b) { return enumName(kBackends, b, "auto"); }
bool SurfaceView::parseBackend(const QString& s, Backend* out) {
  return parseEnumName(kBackends, s.toStdString(), out);
}

bool SurfaceView::softwareGl(QString* renderer) {
  static int probed = -1;  // GUI thread only
  static QString name;
  if (probed < 0) {
    probed = 0;
    QOpenGLContext ctx;
    QOffscreenSurface surf;
    surf.setFormat(ctx.format());
    surf.create();
    if (ctx.create() && ctx.makeCurrent(&surf)) {
      const auto* r = reinterpret_cast<const char*>(ctx.functions()->glGetString(GL_RENDERER));
      name = r ? QString::fromLatin1(r) : QString();
      const QString l = name.toLower();
      probed = l.contains("llvmpipe") || l.contains("softpipe") || l.contains("swrast") || l.contains("software");
      ctx.doneCurrent();
    }
  }
  if (renderer) *renderer = name;
  return probed == 1;
}

SurfaceView::SurfaceView(QWidget* parent, Backend backend) : QWidget(parent), p_(std::make_unique<Pipeline>()) {
  auto* lay = new QVBoxLayout(this);
  lay->setContentsMargins(0, 0, 0, 0);
  if (backend == Backend::Auto) backend = g_default_backend;
  if (backend == Backend::Auto) backend = softwareGl() ? Backend::Window : Backend::Widget;
  backend_ = backend;
  if (backend_ == Backend::Window) {
    windowed_ = new QVTKOpenGLStereoWidget(this);
    windowed_->setRenderWindow(p_->window.Get());
    // Mouse events go to the embedded QWindow, not to the container widget.
    windowed_->embeddedOpenGLWindow()->installEventFilter(this);
    shown_ = windowed_;
  } else {
    native_ = new QVTKOpenGLNativeWidget(this);
    native_->setRenderWindow(p_->window);
    native_->installEventFilter(this);
    shown_ = native_;
  }
  shown_->setObjectName("surfaceVtk");
  lay->addWidget(shown_);
  p_->window->AddRenderer(p_->renderer);
  p_->window->SetMultiSamples(0);  // no MSAA: 4-8x the fill cost in software GL
  // The ROI planes are a few translucent quads: plain alpha blending (vtkTranslucentPass).
  // VTK 9.1's default, order-independent translucency, renders into extra float buffers -
  // measured 14 ms of a 42 ms redraw under Mesa's software rasteriser.
  p_->renderer->UseDepthPeelingOff();
  vtkNew<vtkRenderStepsPass> steps;
  vtkNew<vtkTranslucentPass> blend;
  steps->SetTranslucentPass(blend);
  p_->renderer->SetPass(steps);
  p_->renderer->SetBackground(0.08, 0.09, 0.11);
  p_->mesh_mapper->SetInputData(p_->mesh);
  p_->mesh_mapper->SetLookupTable(p_->lut);
  p_->mesh_mapper->SetScalarModeToUsePointData();
  p_->mesh_mapper->ScalarVisibilityOn();
  p_->mesh_actor->SetMapper(p_->mesh_mapper);
  p_->renderer->AddActor(p_->mesh_actor);
  p_->lut->SetHueRange(0.667, 0.0);
  p_->lut->SetNanColor(0.45, 0.45, 0.45, 1.0);  // no value (beyond the reference's distance field)
  p_->lut->Build();
  p_->bar->SetLookupTable(p_->lut);
  p_->bar->SetNumberOfLabels(5);
  p_->bar->SetWidth(0.08);
  p_->bar->SetHeight(0.6);
  p_->bar->GetLabelTextProperty()->SetFontSize(12);
  // As the overlay's bar: the title clear of the top label (issue 30 §7: it covered it in the
  // 3-D PNG), upright, readable at any bar width; labels as numbers, not "4.95e+03".
  p_->bar->GetTitleTextProperty()->SetFontSize(13);
  p_->bar->GetTitleTextProperty()->ItalicOff();
  p_->bar->UnconstrainedFontSizeOn();
  p_->bar->SetVerticalTitleSeparation(8);
  p_->bar->SetLabelFormat("%.4g");
  p_->bar->SetTitle("amplitude (a.u.)");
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
  p_->greyed_glyphs->SetSourceConnection(sphere->GetOutputPort());
  p_->greyed_glyphs->SetInputData(p_->greyed_points);
  vtkNew<vtkPolyDataMapper> ggm;
  ggm->SetInputConnection(p_->greyed_glyphs->GetOutputPort());
  p_->greyed_actor->SetMapper(ggm);
  p_->greyed_actor->GetProperty()->SetColor(0.55, 0.55, 0.55);
  p_->renderer->AddActor(p_->greyed_actor);
  // Overlay: 10 mm cubes with black edges (visible on any surface colouring), a diverging
  // blue-white-red scale (NaN grey), a bar on the left.
  vtkNew<vtkCubeSource> cube;
  cube->SetXLength(0.010);
  cube->SetYLength(0.010);
  cube->SetZLength(0.010);
  p_->overlay_glyphs->SetSourceConnection(cube->GetOutputPort());
  p_->overlay_glyphs->SetInputData(p_->overlay_points);
  p_->overlay_glyphs->SetScaleModeToDataScalingOff();
  p_->overlay_glyphs->SetColorModeToColorByScalar();
  p_->overlay_lut->SetNumberOfTableValues(256);
  for (int i = 0; i < 256; ++i) {
    const double t = i / 255.0;  // 0 blue (in front of the surface), 0.5 white, 1 red (beyond)
    const double r = t < 0.5 ? 2 * t : 1.0, b = t < 0.5 ? 1.0 : 2 * (1 - t), g = 1.0 - std::abs(2 * t - 1);
    p_->overlay_lut->SetTableValue(i, 0.15 + 0.85 * r, 0.15 + 0.85 * g, 0.15 + 0.85 * b, 1.0);
  }
  p_->overlay_lut->SetNanColor(0.55, 0.55, 0.55, 1.0);
  p_->overlay_mapper->SetInputConnection(p_->overlay_glyphs->GetOutputPort());
  p_->overlay_mapper->SetLookupTable(p_->overlay_lut);
  p_->overlay_mapper->SetScalarModeToUsePointData();
  p_->overlay_mapper->ScalarVisibilityOn();
  p_->overlay_actor->SetMapper(p_->overlay_mapper);
  p_->overlay_actor->GetProperty()->LightingOff();
  p_->overlay_actor->GetProperty()->EdgeVisibilityOn();
  p_->overlay_actor->GetProperty()->SetEdgeColor(0, 0, 0);
  p_->overlay_actor->VisibilityOff();
  // Corners behind the (noisy) surface would be hidden by it: they are drawn in a second layer
  // that shares the surface's camera, after the surface, with its own depth buffer.
  p_->window->SetNumberOfLayers(2);
  p_->overlay_renderer->SetLayer(1);
  p_->overlay_renderer->InteractiveOff();
  p_->overlay_renderer->SetActiveCamera(p_->renderer->GetActiveCamera());
  p_->overlay_renderer->AddActor(p_->overlay_actor);
  p_->window->AddRenderer(p_->overlay_renderer);
  p_->overlay_bar->SetLookupTable(p_->overlay_lut);
  p_->overlay_bar->SetNumberOfLabels(5);
  p_->overlay_bar->SetWidth(0.08);
  p_->overlay_bar->SetHeight(0.45);
  p_->overlay_bar->SetPosition(0.02, 0.1);
  p_->overlay_bar->GetLabelTextProperty()->SetFontSize(12);
  p_->overlay_bar->GetTitleTextProperty()->SetFontSize(13);
  p_->overlay_bar->GetTitleTextProperty()->ItalicOff();
  p_->overlay_bar->UnconstrainedFontSizeOn();  // readable whatever the bar's width
  p_->overlay_bar->SetVerticalTitleSeparation(6);
  p_->overlay_bar->SetTitle("stereo - ToF mm");
  p_->overlay_bar->VisibilityOff();
  p_->renderer->AddActor2D(p_->overlay_bar);
  p_->reference_mapper->SetInputData(p_->reference_points);
  p_->reference_mapper->ScalarVisibilityOff();
  p_->reference_actor->SetMapper(p_->reference_mapper);
  p_->reference_actor->GetProperty()->SetColor(0.85, 0.85, 0.6);
  p_->reference_actor->GetProperty()->SetPointSize(2);
  p_->reference_actor->GetProperty()->SetOpacity(0.6);
  p_->reference_actor->VisibilityOff();
  p_->renderer->AddActor(p_->reference_actor);
  setMinimumSize(320, 240);
}

SurfaceView::~SurfaceView() = default;

void SurfaceView::setColoring(SurfaceColoring c) {
  coloring_ = c;
  range_[0] = range_[1] = 0;  // a new quantity: a new range
  p_->bar->SetTitle(c == SurfaceColoring::Height                              ? "height above table mm"
                    : c == SurfaceColoring::ReferenceDistance && distance_fn_ ? "to reference mm (+ in front)"
                                                                              : "amplitude (a.u.)");
}

void SurfaceView::setReferencePoints(const std::vector<Eigen::Vector3d>& pts_m) {
  vtkNew<vtkPoints> pts;
  vtkNew<vtkCellArray> verts;
  for (auto& q : pts_m) {
    const vtkIdType id = pts->InsertNextPoint(q.x(), q.y(), q.z());
    verts->InsertNextCell(1, &id);
  }
  p_->reference_points->SetPoints(pts);
  p_->reference_points->SetVerts(verts);
  p_->reference_points->Modified();
  p_->reference_actor->SetVisibility(!pts_m.empty());
}

size_t SurfaceView::referencePointCount() const {
  return p_->reference_points->GetPoints() ? static_cast<size_t>(p_->reference_points->GetNumberOfPoints()) : 0;
}

void SurfaceView::setDistanceColouring(std::function<float(const Point3f&)> fn) {
  distance_fn_ = std::move(fn);
  setColoring(coloring_);  // the bar's title
}

void SurfaceView::setMarkers(const std::vector<Eigen::Vector3d>& m) {
  vtkNew<vtkPoints> pts;
  for (auto& q : m) pts->InsertNextPoint(q.x(), q.y(), q.z());
  p_->marker_points->SetPoints(pts);
  p_->marker_points->Modified();  // drawn with the next showResult()
}

void SurfaceView::setGreyedMarkers(const std::vector<Eigen::Vector3d>& m, const std::vector<std::string>& labels) {
  vtkNew<vtkPoints> pts;
  for (auto& q : m) pts->InsertNextPoint(q.x(), q.y(), q.z());
  p_->greyed_points->SetPoints(pts);
  p_->greyed_points->Modified();
  greyed_labels_.assign(labels.begin(), labels.begin() + std::min(labels.size(), m.size()));
  while (p_->greyed_text.size() < greyed_labels_.size()) {
    auto t = vtkSmartPointer<vtkBillboardTextActor3D>::New();
    t->GetTextProperty()->SetFontSize(13);
    t->GetTextProperty()->SetColor(0.85, 0.85, 0.85);
    t->GetTextProperty()->SetBackgroundColor(0.1, 0.1, 0.1);
    t->GetTextProperty()->SetBackgroundOpacity(0.6);
    // Beside the sphere, not on it; staggered (markers of one row go out of view together and
    // their labels would overlap).
    t->SetDisplayOffset(10, 6 + 16 * static_cast<int>(p_->greyed_text.size() % 4));
    p_->overlay_renderer->AddActor(t);  // layer 1: never hidden by the surface it labels
    p_->greyed_text.push_back(t);
  }
  for (size_t i = 0; i < p_->greyed_text.size(); ++i) {
    auto& t = p_->greyed_text[i];
    const bool on = i < greyed_labels_.size();
    if (on) {
      t->SetInput(greyed_labels_[i].c_str());
      t->SetPosition(m[i].x(), m[i].y(), m[i].z());
    }
    t->SetVisibility(on && !distance_map_);
  }
}

namespace {
/// The organized frame as a mesh: points and one scalar per point written straight into the
/// arrays (no per-point virtual calls); triangles over blocks of st x st pixels (st = 2 for
/// frames above 20k pixels: the display needs no more, and software GL draws it in a fraction
/// of the time), skipping invalid corners and depth edges (> 5 cm); fixed-size cells share one
/// connectivity array. *vals gets the scalars of the valid points (for the colour range).
template <class ScalarOf>
void buildMesh(vtkPolyData* mesh, const Frame& f, ScalarOf scalar_of, std::vector<float>* vals) {
  const int W = f.width, H = f.height;
  const vtkIdType n = static_cast<vtkIdType>(f.size());
  vtkNew<vtkFloatArray> coords;
  coords->SetNumberOfComponents(3);
  coords->SetNumberOfTuples(n);
  float* c = coords->GetPointer(0);
  vtkNew<vtkFloatArray> scal;
  scal->SetNumberOfValues(n);
  float* sv = scal->GetPointer(0);
  vals->clear();
  vals->reserve(f.size());
  for (size_t i = 0; i < f.size(); ++i) {
    const Point3f& p = f.points[i];
    const bool ok = p.valid();
    c[3 * i] = ok ? p.x : 0.f;
    c[3 * i + 1] = ok ? p.y : 0.f;
    c[3 * i + 2] = ok ? p.z : 0.f;
    const float v = scalar_of(i, p, ok);
    sv[i] = v;
    if (ok && std::isfinite(v)) vals->push_back(v);
  }
  vtkNew<vtkPoints> pts;
  pts->SetData(coords);
  const int st = f.size() > 20000 ? 2 : 1;
  auto ok = [&](size_t a, size_t b) { return std::fabs(f.points[a].z - f.points[b].z) < 0.05f; };
  vtkNew<vtkIdTypeArray> conn;
  conn->SetNumberOfValues(6 * static_cast<vtkIdType>((W / st + 1) * (H / st + 1)));
  vtkIdType* t = conn->GetPointer(0);
  vtkIdType nt = 0;
  for (int v = 0; v + st < H; v += st)
    for (int u = 0; u + st < W; u += st) {
      const size_t a = static_cast<size_t>(v) * W + u, b = a + st, cc = a + static_cast<size_t>(st) * W, d = cc + st;
      if (!f.points[a].valid() || !f.points[b].valid() || !f.points[cc].valid() || !f.points[d].valid()) continue;
      if (!ok(a, b) || !ok(a, cc) || !ok(b, d) || !ok(cc, d)) continue;
      vtkIdType* q = t + 3 * nt;
      q[0] = static_cast<vtkIdType>(a);
      q[1] = static_cast<vtkIdType>(cc);
      q[2] = static_cast<vtkIdType>(b);
      q[3] = static_cast<vtkIdType>(b);
      q[4] = static_cast<vtkIdType>(cc);
      q[5] = static_cast<vtkIdType>(d);
      nt += 2;
    }
  conn->SetNumberOfValues(3 * nt);
  vtkNew<vtkCellArray> tris;
  tris->SetData(3, conn);
  mesh->SetPoints(pts);
  mesh->SetPolys(tris);
  mesh->GetPointData()->SetScalars(scal);
}
}  // namespace

void SurfaceView::showResult(const EngineResult& r) {
  if (!r.frame) return;
  const double t0 = nowMs();
  if (distance_map_) {  // back to the live surface
    distance_map_ = false;
    setColoring(coloring_);
    p_->marker_actor->VisibilityOn();
    p_->greyed_actor->VisibilityOn();
    for (size_t i = 0; i < p_->greyed_text.size(); ++i) p_->greyed_text[i]->SetVisibility(i < greyed_labels_.size());
    for (auto& a : p_->plane_actors) a->VisibilityOn();
    p_->reference_actor->SetVisibility(p_->reference_points->GetNumberOfPoints() > 0);
  }
  const Frame& f = *r.frame;
  const bool height = coloring_ == SurfaceColoring::Height && r.table.has_value();
  const bool to_reference = coloring_ == SurfaceColoring::ReferenceDistance && distance_fn_;
  const float tnx = height ? float(r.table->normal.x()) : 0.f, tny = height ? float(r.table->normal.y()) : 0.f,
              tnz = height ? float(r.table->normal.z()) : 0.f, td = height ? float(r.table->distance_m) : 0.f;
  std::vector<float>& vals = scratch_;
  buildMesh(
      p_->mesh, f,
      [&](size_t i, const Point3f& p, bool ok) {
        if (to_reference) return ok ? distance_fn_(p) : NAN;
        return height && ok ? 1e3f * (tnx * p.x + tny * p.y + tnz * p.z + td) : f.amplitude[i];
      },
      &vals);
  if (to_reference) {
    if (range_[0] != -10.0 || range_[1] != 10.0) {  // a fixed, symmetric scale: 0 is "on the reference"
      range_[0] = -10.0;
      range_[1] = 10.0;
      setColourRange(-10.0, 10.0);
    }
  } else if (!vals.empty()) {
    // Colour range: the 1st and 99th percentiles (partial selection, not a sort).
    const size_t i1 = vals.size() / 100, i99 = vals.size() * 99 / 100;
    std::nth_element(vals.begin(), vals.begin() + i99, vals.end());
    const float v99 = vals[i99];
    std::nth_element(vals.begin(), vals.begin() + i1, vals.begin() + i99);
    const double lo = height ? -10.0 : vals[i1], hi0 = height ? std::max(50.0, double(v99)) : v99;
    const double hi = hi0 > lo ? hi0 : lo + 1;
    // The colour bar's labels are re-rendered (text textures) whenever the range changes: keep
    // the range until it moves by more than 5 % of its span.
    const double span = range_[1] - range_[0];
    if (!(span > 0) || std::fabs(lo - range_[0]) > 0.05 * span || std::fabs(hi - range_[1]) > 0.05 * span) {
      range_[0] = lo;
      range_[1] = hi;
      setColourRange(lo, hi);
    }
  }
  // Table and ROI planes: the quad actors are kept and moved, not rebuilt.
  std::vector<Quad> quads;
  for (auto& dp : r.planes)
    if (dp.is_table) quads.push_back({dp.bbox_corners, 0x9e9e9eu, 0.25});
  for (auto& s : r.samples)
    if (s.m.valid && show_roi_planes_) quads.push_back({s.m.corners, s.color_rgb, 0.55});
  while (p_->plane_actors.size() > quads.size()) {
    p_->renderer->RemoveActor(p_->plane_actors.back());
    p_->plane_actors.pop_back();
  }
  while (p_->plane_actors.size() < quads.size()) {
    p_->plane_actors.push_back(newQuadActor());
    p_->renderer->AddActor(p_->plane_actors.back());
  }
  for (size_t k = 0; k < quads.size(); ++k) placeQuad(p_->plane_actors[k], quads[k]);
  // The patient's extent, about once a second (every 4th pixel of the mask): the presets frame
  // it; the first time it is known the current preset is applied again to frame it.
  if (r.patient_mask && (!have_patient_ || ++frames_since_bounds_ >= 25)) {
    frames_since_bounds_ = 0;
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    const auto& mask = *r.patient_mask;
    size_t n = 0;
    for (size_t i = 0; i < f.size() && i < mask.size(); i += 4) {
      if (!mask[i] || !f.points[i].valid()) continue;
      const float c[3] = {f.points[i].x, f.points[i].y, f.points[i].z};
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], double(c[k]));
        hi[k] = std::max(hi[k], double(c[k]));
      }
      ++n;
    }
    if (n > 100) {
      std::copy(lo, lo + 3, patient_lo_);
      std::copy(hi, hi + 3, patient_hi_);
      have_patient_ = true;
    }
  }
  last_build_ms_ = nowMs() - t0;
  ensureCamera();
  if (have_patient_ && !framed_) {
    framed_ = true;
    setCameraPreset(preset_);
  }
  const double t1 = nowMs();
  p_->window->Render();
  last_draw_ms_ = nowMs() - t1;
  ++renders_;
}

void SurfaceView::showDistanceMap(const Frame& surface, const std::vector<float>& distance_mm) {
  if (distance_mm.size() != surface.size()) return;
  distance_map_ = true;
  std::vector<float>& vals = scratch_;
  buildMesh(
      p_->mesh, surface, [&](size_t i, const Point3f&, bool) { return distance_mm[i]; }, &vals);
  // 0 mm to the 95th percentile (at least 2 mm): the bar reads as "how far from the target".
  double hi = 2.0;
  if (!vals.empty()) {
    const size_t i95 = vals.size() * 95 / 100;
    std::nth_element(vals.begin(), vals.begin() + i95, vals.end());
    hi = std::max(2.0, double(vals[i95]));
  }
  setColourRange(0.0, hi);
  range_[0] = range_[1] = 0;  // the live view picks its own range again
  p_->bar->SetTitle("distance mm");
  p_->marker_actor->VisibilityOff();
  p_->greyed_actor->VisibilityOff();
  for (auto& t : p_->greyed_text) t->VisibilityOff();
  for (auto& a : p_->plane_actors) a->VisibilityOff();
  p_->reference_actor->VisibilityOff();
  ensureCamera();
  p_->window->Render();
}

void SurfaceView::setColourRange(double lo, double hi) {
  p_->mesh_mapper->SetScalarRange(lo, hi);
  p_->lut->SetTableRange(lo, hi);
}

void SurfaceView::setOverlayPoints(const std::vector<Eigen::Vector3d>& pts_m, const std::vector<double>& values_mm,
                                   const std::string& title, double range_mm) {
  if (title != overlay_title_) {  // the bar re-renders its text only when it changes
    overlay_title_ = title;
    p_->overlay_bar->SetTitle(title.c_str());
  }
  vtkNew<vtkPoints> pts;
  vtkNew<vtkFloatArray> vals;
  for (size_t i = 0; i < pts_m.size(); ++i) {
    pts->InsertNextPoint(pts_m[i].x(), pts_m[i].y(), pts_m[i].z());
    vals->InsertNextValue(i < values_mm.size() ? static_cast<float>(values_mm[i]) : NAN);
  }
  p_->overlay_points->SetPoints(pts);
  p_->overlay_points->GetPointData()->SetScalars(vals);
  p_->overlay_points->Modified();
  p_->overlay_mapper->SetScalarRange(-range_mm, range_mm);
  p_->overlay_lut->SetTableRange(-range_mm, range_mm);
  const bool on = !pts_m.empty();
  p_->overlay_actor->SetVisibility(on);
  p_->overlay_bar->SetVisibility(on);
  overlay_values_ = values_mm;
}

size_t SurfaceView::overlayCount() const {
  return p_->overlay_actor->GetVisibility() && p_->overlay_points->GetPoints()
             ? static_cast<size_t>(p_->overlay_points->GetNumberOfPoints())
             : 0;
}

size_t SurfaceView::markerCount() const {
  return p_->marker_points->GetPoints() ? static_cast<size_t>(p_->marker_points->GetNumberOfPoints()) : 0;
}

QString SurfaceView::colourLegend() const {
  const char* t = p_->bar->GetTitle();
  return t ? QString::fromUtf8(t) : QString();
}

}  // namespace tofgate::ui
