# app/: thin main()s wiring devices into the engine.
add_executable(tofgate-cli
  cli/main.cpp cli/cli_args.cpp cli/cmd_simulate.cpp cli/cmd_info.cpp
  cli/cmd_planes.cpp cli/cmd_signals.cpp cli/cmd_gating.cpp cli/cmd_register.cpp cli/cmd_devices.cpp cli/cmd_stereo.cpp
  cli/cmd_tracker.cpp cli/cmd_monitor.cpp)
target_link_libraries(tofgate-cli PRIVATE tofgate_devices tofgate_stereo tofgate_core)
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
