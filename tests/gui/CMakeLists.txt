set(CMAKE_AUTOMOC ON)
# GUI tests (QTest) under xvfb-run; widgets are found by objectName.
find_package(Qt5 REQUIRED COMPONENTS Test)
find_package(VTK REQUIRED COMPONENTS GUISupportQt)
add_executable(gui_tests gui_test.h test_gui.cpp test_gui_rois.cpp test_gui_jobs.cpp test_gui_gating.cpp test_gui_source.cpp
  test_gui_panels.cpp test_gui_plan.cpp)
target_link_libraries(gui_tests PRIVATE tofgate_app_support Qt5::Test ${VTK_LIBRARIES})
target_compile_definitions(gui_tests PRIVATE TOFGATE_GUI_BIN="$<TARGET_FILE:tofgate>" TOFGATE_TEST_DATA="${TOFGATE_TEST_DATA}")
find_program(XVFB_RUN xvfb-run REQUIRED)
add_test(NAME gui_tests COMMAND ${XVFB_RUN} -a -s "-screen 0 1600x1000x24" $<TARGET_FILE:gui_tests>)
set_tests_properties(gui_tests PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE
  ENVIRONMENT "TOFGATE_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_gui;XDG_RUNTIME_DIR=${CMAKE_CURRENT_BINARY_DIR}/xdg;XDG_CONFIG_HOME=${CMAKE_CURRENT_BINARY_DIR}/config")
# The workstation's soak (issue 16 §5), short: 150 s on the simulated patient under Xvfb; after
# 90 s (the frames kept for picking on the curves fill two plot windows, 60 s, first) its RSS
# may grow by 5 MB at most and its open files not at all. make soak: 10 minutes.
add_test(NAME soak_gui_short COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/soak_gui.sh ${CMAKE_BINARY_DIR} 150 90)
set_tests_properties(soak_gui_short PROPERTIES TIMEOUT 600)
