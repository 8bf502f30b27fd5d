# tofgate_devices: DepthSource / MarkerSource implementations. Links core (and libusb for
# camera discovery).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
# OpenIGTLink 1.11 (Debian's libopenigtlink-dev: an old-style config in /usr/lib/openigtlink
# with variables, no imported target) for the tracker client and server.
find_package(OpenIGTLink REQUIRED HINTS /usr/lib/openigtlink)
find_library(TOFGATE_IGTL_LIBRARY NAMES ${OpenIGTLink_LIBRARIES} OpenIGTLink HINTS ${OpenIGTLink_LIBRARY_DIRS} REQUIRED)
file(GLOB TOFGATE_DEVICES_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)

function(tofgate_add_devices name core)
  add_library(${name} STATIC ${TOFGATE_DEVICES_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${core} PRIVATE PkgConfig::LIBUSB ${TOFGATE_IGTL_LIBRARY})
  target_include_directories(${name} SYSTEM PRIVATE ${OpenIGTLink_INCLUDE_DIRS})
  target_compile_options(${name} PRIVATE ${TOFGATE_WARNINGS})
endfunction()

tofgate_add_devices(tofgate_devices tofgate_core)
if(TOFGATE_BUILD_TESTS AND TOFGATE_SANITIZE_TESTS)
  tofgate_add_devices(tofgate_devices_asan tofgate_core_asan)
endif()
if(TOFGATE_BUILD_TESTS AND TOFGATE_TSAN_TESTS)
  tofgate_add_devices(tofgate_devices_tsan tofgate_core_tsan)
  # The simulated camera's ray caster is the tests' scenery, not a thread of tofgate's: 25 k rays
  # x ~30 surface evaluations per frame. Instrumented it rendered 1-2 fps on a loaded 2-core
  # machine, too few frames per breath for the analysis to settle, and the TSan gating tests
  # failed on frames, not on races. Its memory accesses are left out of TSan in that library only;
  # the threads around it (DepthSource's grab loop, the ring, the engine) stay instrumented.
  set_property(SOURCE src/simulated_patient_camera.cpp APPEND PROPERTY COMPILE_OPTIONS
    "$<$<STREQUAL:$<TARGET_PROPERTY:NAME>,tofgate_devices_tsan>:-fno-sanitize=thread>")
endif()

# OpenNI 2 cameras through PCL's grabber: one translation unit in a library of its own, so that
# only the programs that open cameras (tofgate, tofgate-cli, the interop tests) link PCL io.
set(TOFGATE_HAVE_OPENNI2 OFF PARENT_SCOPE)
if(TOFGATE_WITH_OPENNI2)
  find_package(PCL 1.10 QUIET COMPONENTS common io)
  set(_pcl_config "")
  foreach(_d ${PCL_INCLUDE_DIRS})
    if(EXISTS "${_d}/pcl/pcl_config.h")
      set(_pcl_config "${_d}/pcl/pcl_config.h")
    endif()
  endforeach()
  set(_has_openni2 FALSE)
  if(PCL_IO_FOUND AND _pcl_config)
    file(STRINGS "${_pcl_config}" _line REGEX "^#define HAVE_OPENNI2 1")
    if(_line)
      set(_has_openni2 TRUE)
    endif()
  endif()
  if(_has_openni2)
    add_library(tofgate_openni2 STATIC ${CMAKE_CURRENT_SOURCE_DIR}/openni2/openni2_camera.cpp)
    target_include_directories(tofgate_openni2 PRIVATE ${PCL_INCLUDE_DIRS})
    target_link_libraries(tofgate_openni2 PUBLIC tofgate_devices PRIVATE ${PCL_IO_LIBRARIES} ${PCL_COMMON_LIBRARIES})
    target_compile_definitions(tofgate_openni2 PUBLIC TOFGATE_HAVE_OPENNI2=1)
    target_compile_options(tofgate_openni2 PRIVATE ${TOFGATE_WARNINGS})
    set(TOFGATE_HAVE_OPENNI2 ON PARENT_SCOPE)
    message(STATUS "tofgate: OpenNI2 camera backend on (PCL ${PCL_VERSION} io)")
  else()
    message(STATUS "tofgate: OpenNI2 camera backend off (PCL io without OpenNI2 support)")
  endif()
endif()
