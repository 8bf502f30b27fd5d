# tofgate fuzz targets (issue 16 §3): libFuzzer with ASan + UBSan, built by clang-14 in a
# configure of its own (the main build is GCC): `make fuzz` (scripts/fuzz.sh) configures,
# builds and runs each target. Only the parsers' sources are compiled here, with the
# instrumentation; OpenIGTLink's library (for the message decoder) is Debian's.
cmake_minimum_required(VERSION 3.16)
project(tofgate_fuzz C CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): CXX=clang++-14")
endif()
find_package(Threads REQUIRED)
find_package(PNG REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenIGTLink REQUIRED HINTS /usr/lib/openigtlink)
find_package(DCMTK REQUIRED CONFIG)
find_library(TOFGATE_IGTL_LIBRARY NAMES ${OpenIGTLink_LIBRARIES} OpenIGTLink HINTS ${OpenIGTLink_LIBRARY_DIRS} REQUIRED)

set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)
set(SAN -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1)
add_library(tofgate_fuzzed STATIC
  ${ROOT}/core/src/frame.cpp ${ROOT}/core/src/numbers.cpp ${ROOT}/core/src/text_lines.cpp ${ROOT}/core/src/lzf.cpp ${ROOT}/core/src/fs_util.cpp
  ${ROOT}/core/src/pcd_io.cpp ${ROOT}/core/src/json.cpp ${ROOT}/core/src/png16.cpp ${ROOT}/core/src/recording.cpp
  ${ROOT}/core/src/vxp.cpp ${ROOT}/core/src/signals_csv.cpp ${ROOT}/core/src/respiratory_trace.cpp
  ${ROOT}/core/src/registration/markers_csv.cpp ${ROOT}/core/src/signal/roi.cpp ${ROOT}/core/src/gating/gate_json.cpp
  ${ROOT}/core/src/gating/gate.cpp ${ROOT}/core/src/signal/breathing_analyzer.cpp ${ROOT}/core/src/signal/prediction.cpp ${ROOT}/core/src/stats.cpp
  ${ROOT}/core/src/tracker/plus_sequence.cpp ${ROOT}/core/src/tracker/tracker_csv.cpp
  ${ROOT}/core/src/tracker/tracker_sample.cpp ${ROOT}/core/src/source_base.cpp ${ROOT}/core/src/depth_source.cpp
  ${ROOT}/core/src/tracker/marker_source.cpp ${ROOT}/devices/src/openigtlink.cpp
  ${ROOT}/core/planning/src/dicom_rt.cpp ${ROOT}/core/src/setup/room_frame.cpp ${ROOT}/core/src/setup/mesh.cpp
  ${ROOT}/core/src/setup/setup_registration.cpp ${ROOT}/core/src/setup/setup_files.cpp ${ROOT}/core/src/stereo/rigid_json.cpp)
target_include_directories(tofgate_fuzzed PUBLIC ${ROOT}/core/include ${ROOT}/core/planning/include ${ROOT}/devices/include ${ROOT}/core/src)
target_include_directories(tofgate_fuzzed SYSTEM PUBLIC ${OpenIGTLink_INCLUDE_DIRS} /usr/include/eigen3 ${DCMTK_INCLUDE_DIRS})
target_compile_options(tofgate_fuzzed PUBLIC ${SAN} -fsanitize=fuzzer-no-link)
target_compile_definitions(tofgate_fuzzed PUBLIC TOFGATE_VERSION="fuzz")
target_link_libraries(tofgate_fuzzed PUBLIC PNG::PNG nlohmann_json::nlohmann_json ${TOFGATE_IGTL_LIBRARY} Threads::Threads
  DCMTK::dcmdata DCMTK::oflog DCMTK::ofstd)

set(TOFGATE_FUZZ_TARGETS pcd recording vxp signals_csv markers_csv roi_json tracker_csv plus_sequence igtl prediction
  dicom_rt setup_json)
foreach(t ${TOFGATE_FUZZ_TARGETS})
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE tofgate_fuzzed)
  target_link_options(fuzz_${t} PRIVATE ${SAN} -fsanitize=fuzzer)
endforeach()
add_executable(fuzz_igtl_seeds fuzz_igtl_seeds.cpp)
target_link_libraries(fuzz_igtl_seeds PRIVATE tofgate_fuzzed)
target_link_options(fuzz_igtl_seeds PRIVATE ${SAN})
add_executable(fuzz_dicom_seeds fuzz_dicom_seeds.cpp)
target_link_libraries(fuzz_dicom_seeds PRIVATE tofgate_fuzzed)
target_link_options(fuzz_dicom_seeds PRIVATE ${SAN})
