find_package(GTest REQUIRED)

set(TOFGATE_TEST_DATA "${TOFGATE_SHARED_DATA_DIR}")

# Core + devices tests: built twice, plain and with ASan+UBSan (one configure).
set(TOFGATE_CORE_TEST_SOURCES
  test_pcd_io.cpp test_recording.cpp test_json_roi.cpp test_simulator.cpp
  test_plane_detection.cpp test_signals.cpp test_engine.cpp test_traces.cpp test_gating.cpp test_depth_image.cpp
  test_stereo_geometry.cpp test_tracker_formats.cpp test_tracker_stream.cpp test_simulated_tracker.cpp test_signal_fidelity.cpp test_registration_fidelity.cpp test_main.cpp)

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
add_executable(cli_tests test_cli.cpp test_main.cpp)
target_link_libraries(cli_tests PRIVATE tofgate_devices GTest::gtest)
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
