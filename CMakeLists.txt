cmake_minimum_required(VERSION 3.16)
# VTK's Debian CMake package needs the C language (MPI::MPI_C).
project(tofgate VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(TOFGATE_BUILD_GUI "Build the Qt/VTK workstation (ui/ and tofgate)" ON)
option(TOFGATE_BUILD_TESTS "Build the tests" ON)
option(TOFGATE_BUILD_BENCH "Build the benchmarks (Google Benchmark, PCL baseline)" ON)
option(TOFGATE_SANITIZE_TESTS "Also build core/devices tests with ASan+UBSan" ON)
option(TOFGATE_TSAN_TESTS "Also build the engine, devices and gating tests with ThreadSanitizer" ON)
option(TOFGATE_WITH_OPENNI2 "Build the OpenNI2 camera backend (PCL io grabber; off when PCL io lacks OpenNI2)" ON)

set(TOFGATE_WARNINGS -Wall -Wextra -Wno-unused-parameter)
set(TOFGATE_SANITIZER_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
set(TOFGATE_TSAN_FLAGS -fsanitize=thread -fno-omit-frame-pointer)
set(TOFGATE_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data/real" CACHE PATH "Real data for tests")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

# PCL: only the interop tests and the benchmark baseline use it (core does not).
find_package(PCL 1.10 QUIET COMPONENTS common)
set(TOFGATE_PCL_VERSION "${PCL_VERSION}")

include(CTest)
enable_testing()

# The git commit in --version and the About box: written at build time (every build checks it;
# the header changes only when the commit does).
set(TOFGATE_GENERATED_DIR ${CMAKE_BINARY_DIR}/generated)
add_custom_target(tofgate_git_commit
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${TOFGATE_GENERATED_DIR}/tofgate/git_commit.h
          -P ${CMAKE_SOURCE_DIR}/cmake/write_git_commit.cmake
  BYPRODUCTS ${TOFGATE_GENERATED_DIR}/tofgate/git_commit.h
  COMMENT "git commit for --version")

add_subdirectory(core)
add_subdirectory(devices)
if(TOFGATE_BUILD_GUI)
  add_subdirectory(ui)
endif()
add_subdirectory(app)
if(TOFGATE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(TOFGATE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
add_subdirectory(packaging)
