# tofgate_ui: Qt 5 widgets, VTK 9 views, Qt Charts plots. Links core only (never devices): tofgate_core and
# its libraries tofgate_planning (DICOM RT, meshes) and tofgate_stereo (the chessboard detector).
set(CMAKE_AUTOMOC ON)
find_package(Qt5 5.12 REQUIRED COMPONENTS Widgets Charts Svg Network Test)
find_package(VTK REQUIRED COMPONENTS
  CommonCore CommonDataModel CommonColor FiltersSources FiltersCore
  GUISupportQt InteractionStyle RenderingCore RenderingOpenGL2 RenderingAnnotation RenderingFreeType)

add_library(tofgate_ui STATIC
  src/surface_view.cpp src/surface_view_camera.cpp src/signal_plots.cpp src/signal_plots_draw.cpp src/signal_plots_export.cpp src/amplitude_view.cpp src/main_window.cpp src/main_window_source.cpp src/main_window_gating.cpp src/main_window_stereo.cpp
  src/main_window_layout.cpp src/main_window_registration.cpp src/main_window_status.cpp
  src/registration_panel.cpp src/wheel_guard.cpp src/tracker_panel.cpp src/main_window_tracker.cpp src/main_window_jobs.cpp src/export_image.cpp src/workstation_settings.cpp src/cpu_time.cpp src/gating_panel.cpp src/source_panel.cpp src/status_panel.cpp src/instance_guard.cpp
  src/plan_panel.cpp src/main_window_plan.cpp src/coaching_window.cpp
  include/tofgate/ui/surface_view.h include/tofgate/ui/signal_plots.h
  include/tofgate/ui/amplitude_view.h include/tofgate/ui/main_window.h include/tofgate/ui/status_text.h
  include/tofgate/ui/beam_indicator.h include/tofgate/ui/registration_panel.h include/tofgate/ui/wheel_guard.h
  include/tofgate/ui/tracker_panel.h include/tofgate/ui/export_image.h include/tofgate/ui/workstation_settings.h
  include/tofgate/ui/cpu_time.h include/tofgate/ui/gating_panel.h include/tofgate/ui/source_panel.h include/tofgate/ui/status_panel.h include/tofgate/ui/instance_guard.h
  include/tofgate/ui/plan_panel.h include/tofgate/ui/coaching_window.h)
target_include_directories(tofgate_ui PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tofgate_ui PUBLIC tofgate_core tofgate_planning tofgate_stereo Qt5::Widgets Qt5::Charts Qt5::Svg PRIVATE Qt5::Network ${VTK_LIBRARIES})
target_compile_options(tofgate_ui PRIVATE ${TOFGATE_WARNINGS})
target_compile_definitions(tofgate_ui PRIVATE TOFGATE_PCL_VERSION="${TOFGATE_PCL_VERSION}")
vtk_module_autoinit(TARGETS tofgate_ui MODULES ${VTK_LIBRARIES})
