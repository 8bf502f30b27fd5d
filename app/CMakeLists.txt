# app/: thin main()s wiring devices into the engine.
# tofgate-cli: one file per command (cli/cmd_<command>.cpp), the command line on CLI11 (cli/command.h).
find_package(CLI11 2.1 REQUIRED)
add_executable(tofgate-cli
  cli/cmd_align_points.cpp cli/cmd_bin.cpp cli/cmd_calibrate.cpp cli/cmd_compare.cpp cli/cmd_devices.cpp
  cli/cmd_export_pcd.cpp cli/cmd_export_vxp.cpp cli/cmd_gate.cpp cli/cmd_igtl_record.cpp cli/cmd_igtl_serve.cpp
  cli/cmd_info.cpp cli/cmd_monitor.cpp cli/cmd_planes.cpp cli/cmd_predict.cpp cli/cmd_register.cpp cli/cmd_room_calibrate.cpp
  cli/cmd_setup.cpp cli/cmd_signals.cpp cli/cmd_simulate.cpp cli/cmd_simulate_setup.cpp cli/cmd_simulate_pair.cpp cli/cmd_simulate_stereo.cpp cli/cmd_stereo_calibrate.cpp
  cli/cmd_tracker_info.cpp cli/cmd_triangulate.cpp cli/command.cpp cli/main.cpp cli/monitor_options.cpp cli/signals_column.cpp)
target_link_libraries(tofgate-cli PRIVATE tofgate_devices tofgate_planning tofgate_stereo tofgate_core CLI11::CLI11)
if(TARGET tofgate_openni2)
  target_link_libraries(tofgate-cli PRIVATE tofgate_openni2)
endif()
target_compile_options(tofgate-cli PRIVATE ${TOFGATE_WARNINGS})
install(TARGETS tofgate-cli RUNTIME DESTINATION bin)

if(TOFGATE_BUILD_GUI)
  add_library(tofgate_app_support STATIC source_factory.cpp)
  target_include_directories(tofgate_app_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(tofgate_app_support PUBLIC tofgate_ui tofgate_devices)
  if(TARGET tofgate_openni2)
    target_link_libraries(tofgate_app_support PUBLIC tofgate_openni2)
  endif()
  target_compile_options(tofgate_app_support PRIVATE ${TOFGATE_WARNINGS})
  add_executable(tofgate gui_main.cpp)
  find_package(VTK REQUIRED COMPONENTS GUISupportQt)
  target_link_libraries(tofgate PRIVATE tofgate_app_support ${VTK_LIBRARIES})
  target_compile_options(tofgate PRIVATE ${TOFGATE_WARNINGS})
  install(TARGETS tofgate RUNTIME DESTINATION bin)
endif()
