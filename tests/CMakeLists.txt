find_package(GTest REQUIRED)

set(TOFGATE_TEST_DATA "${TOFGATE_SHARED_DATA_DIR}")

# Core + devices tests: built twice, plain and with ASan+UBSan (one configure).
set(TOFGATE_CORE_TEST_SOURCES
  test_pcd_io.cpp test_recording.cpp test_json_roi.cpp test_simulator.cpp
  test_plane_detection.cpp test_signals.cpp test_engine.cpp test_traces.cpp test_gating.cpp test_engine_gating.cpp
  test_breathing.cpp test_registration.cpp test_depth_image.cpp
  test_stereo_geometry.cpp test_tracker_formats.cpp test_tracker_stream.cpp test_simulated_tracker.cpp test_signal_fidelity.cpp test_registration_fidelity.cpp test_jobs.cpp test_text_lines.cpp test_locale.cpp test_session.cpp test_source_session.cpp test_prediction.cpp test_main.cpp)

function(tofgate_add_core_tests name devices)
  add_executable(${name} ${TOFGATE_CORE_TEST_SOURCES})
  target_link_libraries(${name} PRIVATE ${devices} GTest::gtest)
  target_compile_options(${name} PRIVATE ${TOFGATE_WARNINGS})
  target_compile_definitions(${name} PRIVATE
    TOFGATE_TEST_DATA="${TOFGATE_TEST_DATA}"
    TOFGATE_CLI="$<TARGET_FILE:tofgate-cli>")
  add_test(NAME ${name} COMMAND ${name} --gtest_brief=1)
  set_tests_properties(${name} PROPERTIES TIMEOUT 1200 ENVIRONMENT "TOFGATE_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_${name}")
endfunction()

tofgate_add_core_tests(core_tests tofgate_devices)
if(TOFGATE_SANITIZE_TESTS)
  tofgate_add_core_tests(core_tests_asan tofgate_devices_asan)
  set_tests_properties(core_tests_asan PROPERTIES ENVIRONMENT
    "TOFGATE_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_core_tests_asan;TOFGATE_TEST_QUICK=1;ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
endif()

# ThreadSanitizer (issue 16 §4): the threaded parts - engine, devices (sources, the tracker
# stream, the gate stream), gating - in a build of their own; any report fails the test.
# CHOLMOD's OpenMP (libgomp, not instrumented) synchronises where TSan cannot see it and was
# reported racing with itself: OMP_NUM_THREADS=1 and tsan.supp (those two libraries only).
if(TOFGATE_TSAN_TESTS)
  add_executable(engine_tests_tsan test_engine.cpp test_gating.cpp test_engine_gating.cpp test_breathing.cpp
    test_registration.cpp test_tracker_stream.cpp test_simulator.cpp test_jobs.cpp test_source_session.cpp test_main.cpp)
  target_link_libraries(engine_tests_tsan PRIVATE tofgate_devices_tsan GTest::gtest)
  target_compile_options(engine_tests_tsan PRIVATE ${TOFGATE_WARNINGS})
  target_compile_definitions(engine_tests_tsan PRIVATE TOFGATE_TEST_DATA="${TOFGATE_TEST_DATA}" TOFGATE_CLI="$<TARGET_FILE:tofgate-cli>")
  # Every test of these files (the live tracker tests run since the simulator's ray caster is left
  # uninstrumented: 13 fps here, not 1-2), and the workstation's source lifecycle (start, stop,
  # fault injector, tracker attach and detach with the engine's threads running).
  add_test(NAME engine_tests_tsan COMMAND engine_tests_tsan --gtest_brief=1)
  # Alone (RUN_SERIAL): its real-time threads run 10-100x slower instrumented; beside another
  # test on a 2-core machine the engine fell below the frame rate the gate needs to open (the CI
  # run of stop 24: the beam never opened in 60 s).
  set_tests_properties(engine_tests_tsan PROPERTIES RUN_SERIAL TRUE TIMEOUT 1500 ENVIRONMENT
    "TOFGATE_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_engine_tests_tsan;TOFGATE_TEST_QUICK=1;TOFGATE_TEST_NO_TIMING=1;OMP_NUM_THREADS=1;TSAN_OPTIONS=halt_on_error=1:abort_on_error=1:second_deadlock_stack=1:suppressions=${CMAKE_CURRENT_SOURCE_DIR}/tsan.supp")
endif()

# Interop with PCL: our PCD files open in PCL; PCL's RANSAC agrees with our table.
find_package(PCL 1.10 QUIET COMPONENTS common io sample_consensus segmentation)
if(PCL_FOUND)
  add_executable(pcl_interop_tests test_pcl_interop.cpp test_main.cpp)
  target_include_directories(pcl_interop_tests PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_libraries(pcl_interop_tests PRIVATE tofgate_devices ${PCL_LIBRARIES} GTest::gtest)
  if(TARGET tofgate_openni2)
    target_link_libraries(pcl_interop_tests PRIVATE tofgate_openni2)
  endif()
  target_compile_definitions(pcl_interop_tests PRIVATE TOFGATE_TEST_DATA="${TOFGATE_TEST_DATA}")
  add_test(NAME pcl_interop_tests COMMAND pcl_interop_tests --gtest_brief=1)
  set_tests_properties(pcl_interop_tests PROPERTIES ENVIRONMENT "TOFGATE_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_pcl")
endif()

# Stereo (issue 15): OpenCV detection and calibration on the real pairs and the simulated rig.
add_executable(stereo_tests test_stereo.cpp test_main.cpp)
target_link_libraries(stereo_tests PRIVATE tofgate_stereo tofgate_devices GTest::gtest)
target_compile_options(stereo_tests PRIVATE ${TOFGATE_WARNINGS})
target_compile_definitions(stereo_tests PRIVATE TOFGATE_TEST_DATA="${TOFGATE_TEST_DATA}")
add_test(NAME stereo_tests COMMAND stereo_tests --gtest_brief=1)
set_tests_properties(stereo_tests PROPERTIES TIMEOUT 1200 ENVIRONMENT "TOFGATE_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_stereo")

# CLI end to end (shell driven by the test binary: see test_cli.cpp).
add_executable(cli_tests test_cli.cpp test_cli_gating.cpp test_cli_register.cpp test_cli_stereo.cpp test_cli_tracker.cpp test_cli_predict.cpp test_cli_setup.cpp test_cli_igtl_slicer.cpp test_main.cpp)
# libOpenIGTLink's client classes are the outside peer of the OpenIGTLink tests (what 3D Slicer
# uses); Debian's old-style config gives variables only.
find_package(OpenIGTLink REQUIRED HINTS /usr/lib/openigtlink)
target_include_directories(cli_tests SYSTEM PRIVATE ${OpenIGTLink_INCLUDE_DIRS})
target_link_libraries(cli_tests PRIVATE tofgate_planning tofgate_devices ${TOFGATE_IGTL_LIBRARY} GTest::gtest)
if(TARGET tofgate_openni2)
  # Only for TOFGATE_HAVE_OPENNI2 (the test checks tofgate-cli reports the backend it was built with).
  target_compile_definitions(cli_tests PRIVATE $<TARGET_PROPERTY:tofgate_openni2,INTERFACE_COMPILE_DEFINITIONS>)
endif()
target_compile_definitions(cli_tests PRIVATE TOFGATE_CLI="$<TARGET_FILE:tofgate-cli>" TOFGATE_TEST_DATA="${TOFGATE_TEST_DATA}")
add_test(NAME cli_tests COMMAND cli_tests --gtest_brief=1)
set_tests_properties(cli_tests PROPERTIES TIMEOUT 1200 ENVIRONMENT "TOFGATE_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_cli")

if(TOFGATE_BUILD_GUI)
  add_subdirectory(gui)
endif()

# Soak (issue 16 §5): the live path for a long time-compressed run (make soak: 60 camera
# minutes at 2x real time); the short one here: 2 minutes in real time (the recorder keeps up
# with 30 fps on a loaded machine too), 1 minute of warm-up, 1-minute recordings.
add_executable(tofgate_soak soak.cpp)
target_link_libraries(tofgate_soak PRIVATE tofgate_devices)
target_compile_options(tofgate_soak PRIVATE ${TOFGATE_WARNINGS})
add_test(NAME soak_short COMMAND tofgate_soak --minutes 2 --speed 1 --warmup-minutes 1 --segment-minutes 1
         --dir ${CMAKE_CURRENT_BINARY_DIR}/tmp_soak)
set_tests_properties(soak_short PROPERTIES TIMEOUT 600)

# Code style (issue 13 §6): every C++ file as .clang-format says (clang-format-14), and the
# check itself fails a misformatted file.
add_test(NAME format_check COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_format.sh)
add_test(NAME format_check_self_test COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_format.sh --self-test)

# Patient setup (issue 33): DICOM RT import (DCMTK), reference meshes (VTK), the room frame and
# the setup registration on simulated patients made from the real structure set.
add_executable(setup_tests test_setup.cpp test_monitor.cpp test_main.cpp)
target_link_libraries(setup_tests PRIVATE tofgate_planning tofgate_stereo tofgate_devices GTest::gtest)
target_compile_options(setup_tests PRIVATE ${TOFGATE_WARNINGS})
target_compile_definitions(setup_tests PRIVATE TOFGATE_TEST_DATA="${TOFGATE_TEST_DATA}")
add_test(NAME setup_tests COMMAND setup_tests --gtest_brief=1)
set_tests_properties(setup_tests PROPERTIES TIMEOUT 1200 ENVIRONMENT "TOFGATE_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_setup")
