#pragma once
// SurfaceView's VTK pipeline (private to ui/src: surface_view.cpp builds and fills it,
// surface_view_camera.cpp frames, picks and grabs it). Camera frame, metres.
#include <vtkActor.h>
#include <vtkBillboardTextActor3D.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkGlyph3D.h>
#include <vtkLookupTable.h>
#include <vtkNew.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkSmartPointer.h>

#include <vector>

#include "tofgate/ui/surface_view.h"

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
  // Markers not seen now: grey spheres at their last position, each with a billboard label.
  vtkNew<vtkPolyData> greyed_points;
  vtkNew<vtkGlyph3D> greyed_glyphs;
  vtkNew<vtkActor> greyed_actor;
  std::vector<vtkSmartPointer<vtkBillboardTextActor3D>> greyed_text;
  // Overlay points (stereo corners) coloured by a value in mm, with their own colour bar.
  vtkNew<vtkPolyData> overlay_points;
  vtkNew<vtkGlyph3D> overlay_glyphs;
  vtkNew<vtkPolyDataMapper> overlay_mapper;
  vtkNew<vtkActor> overlay_actor;
  vtkNew<vtkLookupTable> overlay_lut;
  vtkNew<vtkScalarBarActor> overlay_bar;
  vtkNew<vtkRenderer> overlay_renderer;  // layer 1, the surface's camera: never hidden by it
  // The patient-setup reference surface as points.
  vtkNew<vtkPolyData> reference_points;
  vtkNew<vtkPolyDataMapper> reference_mapper;
  vtkNew<vtkActor> reference_actor;
};

}  // namespace tofgate::ui
