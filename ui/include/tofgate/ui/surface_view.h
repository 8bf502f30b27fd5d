#pragma once
#include <cstdint>
// SurfaceView: the live 3-D surface (VTK 9). The organized cloud becomes
// a triangle mesh (two triangles per 2x2 pixel block whose four corners are valid and depth
// continuous), coloured by amplitude or by height above the table, with a colour bar; the
// table plane; each ROI plane as a semi-transparent quad within its bounding box in the ROI's
// colour; markers as sphere glyphs. Camera presets: from the sensor, the side, the feet.
// Display only: geometry comes from the engine's immutable result (GUI thread).
//
// Two ways to put the VTK render window on screen (the scene, picking and snapshots are the same):
// - Widget: QVTKOpenGLNativeWidget (a QOpenGLWidget). Qt then composites the whole top-level
//   window through OpenGL on every repaint of any widget in it - cheap with a GPU; in software
//   GL (Mesa llvmpipe) measured 12 ms of rasteriser time per composite of a 1500x950 window.
// - Window: QVTKOpenGLStereoWidget (a QOpenGLWindow in a native child window). The rest of
//   the window stays raster and only the 3-D view's own pixels go through GL; this is what lets
//   the view follow a 30 fps camera in software GL (docs/benchmarks.md, "Display").
// Auto picks Window when the GL renderer is a software rasteriser, Widget otherwise.
#include <QRectF>
#include <QWidget>
#include <functional>
#include <memory>
#include <string>

#include "tofgate/engine/pipeline.h"

class QVTKOpenGLNativeWidget;
class QVTKOpenGLStereoWidget;

namespace tofgate::ui {

/// ReferenceDistance: the signed distance to the patient-setup reference (setDistanceColouring).
enum class SurfaceColoring { Amplitude, Height, ReferenceDistance };

class SurfaceView : public QWidget {
  Q_OBJECT
 public:
  enum class Backend { Auto, Widget, Window };
  explicit SurfaceView(QWidget* parent = nullptr, Backend backend = Backend::Auto);
  ~SurfaceView() override;
  void showResult(const EngineResult& r);
  /// A registration's distance map (issue 4 §1): the registered surface coloured by each
  /// point's distance to the target (mm, colour bar 0 to the 95th percentile); ROI planes and
  /// markers hidden. The next showResult() returns to the live surface.
  void showDistanceMap(const Frame& surface, const std::vector<float>& distance_mm);
  bool showingDistanceMap() const { return distance_map_; }
  void setColoring(SurfaceColoring c);
  /// Patient setup (issue 33 §5): the reference surface beside the live one, as points
  /// (camera frame, m; empty: hidden), and the live surface's colour by its signed distance to
  /// it (fn: mm for a camera point, NaN unknown; colour bar -10..+10 mm, + in front of the
  /// reference). Colouring takes effect with setColoring(ReferenceDistance); without fn that
  /// colouring shows amplitude.
  void setReferencePoints(const std::vector<Eigen::Vector3d>& pts_m);
  size_t referencePointCount() const;
  void setDistanceColouring(std::function<float(const Point3f& p_camera_m)> fn);
  SurfaceColoring coloring() const { return coloring_; }
  void setMarkers(const std::vector<Eigen::Vector3d>& markers_m);
  /// Markers not seen now (a tracker marker out of view, missing or stale) at their last known
  /// position, as grey spheres labelled with the reason ("Marker3 out of view"). Drawn with the
  /// next showResult(); hidden with a distance map.
  void setGreyedMarkers(const std::vector<Eigen::Vector3d>& markers_m, const std::vector<std::string>& labels);
  size_t greyedMarkerCount() const { return greyed_labels_.size(); }
  const std::vector<std::string>& greyedLabels() const { return greyed_labels_; }
  /// Points over the surface (triangulated stereo corners, camera frame, m) as 10 mm cubes
  /// coloured by a value in mm on a diverging scale -range..+range (blue in front of the
  /// surface, red beyond it, grey NaN), with their own colour bar titled `title` (say the
  /// unit). Empty: hidden. Drawn with the next showResult().
  void setOverlayPoints(const std::vector<Eigen::Vector3d>& pts_m, const std::vector<double>& values_mm,
                        const std::string& title = "stereo - ToF mm", double range_mm = 5.0);
  size_t overlayCount() const;
  const std::vector<double>& overlayValues() const { return overlay_values_; }
  enum class Preset { Sensor, Side, Feet };
  void setCameraPreset(Preset p);
  Preset cameraPreset() const { return preset_; }  ///< the last preset applied
  /// Where the patient's bounding box (camera frame) falls in the view, as fractions of the
  /// viewport (0..1 inside); empty before a patient was seen. For tests of the presets.
  QRectF patientInView() const;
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
  /// What the surface's colours show: its colour bar's title ("height above table mm", ...).
  QString colourLegend() const;
  /// The widget that shows the render window (a QVTKOpenGLNativeWidget or a
  /// QVTKOpenGLStereoWidget, after backend()).
  QWidget* vtkWidget() const { return shown_; }
  /// The way in use (never Auto).
  Backend backend() const { return backend_; }
  /// The process-wide default for Backend::Auto (set before windows are built; e.g. from the
  /// command line's --view3d). Auto itself resolves through softwareGl().
  static void setDefaultBackend(Backend b);
  /// True when the default OpenGL context is a software rasteriser (llvmpipe, softpipe,
  /// swrast); *renderer gets GL_RENDERER. Probed once with an offscreen context.
  static bool softwareGl(QString* renderer = nullptr);
  static const char* backendName(Backend b);
  static bool parseBackend(const QString& s, Backend* out);

 signals:
  void surfacePicked(const Eigen::Vector3d& point_m);

 protected:
  bool eventFilter(QObject* o, QEvent* e) override;

 private:
  void setColourRange(double lo, double hi);  ///< mapper and colour bar together
  void ensureCamera();                        ///< the sensor preset before the first draw
  struct Pipeline;
  std::unique_ptr<Pipeline> p_;
  QVTKOpenGLNativeWidget* native_ = nullptr;    // Backend::Widget
  QVTKOpenGLStereoWidget* windowed_ = nullptr;  // Backend::Window
  QWidget* shown_ = nullptr;
  Backend backend_ = Backend::Widget;
  SurfaceColoring coloring_ = SurfaceColoring::Amplitude;
  bool camera_set_ = false;
  // The patient's bounding box (camera frame, m), from the patient mask: what the presets frame.
  double patient_lo_[3] = {0, 0, 0}, patient_hi_[3] = {0, 0, 0};
  bool have_patient_ = false, framed_ = false;
  int frames_since_bounds_ = 0;
  double last_build_ms_ = 0, last_draw_ms_ = 0;
  double range_[2] = {0, 0};  // colour range in use
  std::uint64_t renders_ = 0;
  bool show_roi_planes_ = true;
  bool distance_map_ = false;
  Preset preset_ = Preset::Sensor;
  std::vector<float> scratch_;  // scalars of valid points (colour range), reused
  std::vector<double> overlay_values_;
  std::vector<std::string> greyed_labels_;
  std::string overlay_title_;
  bool pick_mode_ = false;
  std::function<float(const Point3f&)> distance_fn_;
};

}  // namespace tofgate::ui
