#pragma once
#include <cstdint>
// SurfaceView: the live 3-D surface (VTK, QVTKOpenGLNativeWidget). The organized cloud becomes
// a triangle mesh (two triangles per 2x2 pixel block whose four corners are valid and depth
// continuous), coloured by amplitude or by height above the table, with a colour bar; the
// table plane; each ROI plane as a semi-transparent quad within its bounding box in the ROI's
// colour; markers as sphere glyphs. Camera presets: from the sensor, the side, the feet.
// Display only: geometry comes from the engine's immutable result (GUI thread).
#include <QWidget>
#include <memory>

#include "tofgate/engine/pipeline.h"

class QVTKOpenGLNativeWidget;

namespace tofgate::ui {

enum class SurfaceColoring { Amplitude, Height };

class SurfaceView : public QWidget {
  Q_OBJECT
 public:
  explicit SurfaceView(QWidget* parent = nullptr);
  ~SurfaceView() override;
  void showResult(const EngineResult& r);
  void setColoring(SurfaceColoring c);
  SurfaceColoring coloring() const { return coloring_; }
  void setMarkers(const std::vector<Eigen::Vector3d>& markers_m);
  enum class Preset { Sensor, Side, Feet };
  void setCameraPreset(Preset p);
  void setShowRoiPlanes(bool show) { show_roi_planes_ = show; }
  /// While on, a left click on the surface picks a 3-D point (emitted as surfacePicked).
  void setPickMode(bool on) { pick_mode_ = on; }
  size_t markerCount() const;
  /// Cost of the last showResult(): building the mesh and plane quads, and the GL draw (ms);
  /// and the number of frames shown so far (for the status bar's 3-D rate).
  double lastBuildMs() const { return last_build_ms_; }
  double lastDrawMs() const { return last_draw_ms_; }
  std::uint64_t rendersShown() const { return renders_; }
  /// Picks the surface point under a widget position (camera frame, m); false if none.
  bool pickAt(const QPoint& widget_pos, Eigen::Vector3d* out);

  QImage snapshot(int width = 0, int height = 0);
  QVTKOpenGLNativeWidget* vtkWidget() const { return vtk_; }

 signals:
  void surfacePicked(const Eigen::Vector3d& point_m);

 protected:
  bool eventFilter(QObject* o, QEvent* e) override;

 private:
  struct Pipeline;
  std::unique_ptr<Pipeline> p_;
  QVTKOpenGLNativeWidget* vtk_ = nullptr;
  SurfaceColoring coloring_ = SurfaceColoring::Amplitude;
  bool camera_set_ = false;
  double last_build_ms_ = 0, last_draw_ms_ = 0;
  double range_[2] = {0, 0};  // colour range in use
  std::uint64_t renders_ = 0;
  bool show_roi_planes_ = true;
  bool pick_mode_ = false;
};

}  // namespace tofgate::ui
