# tofgate_devices: DepthSource / MarkerSource implementations. Links core (and libusb for
# camera discovery).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
file(GLOB TOFGATE_DEVICES_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)

function(tofgate_add_devices name core)
  add_library(${name} STATIC ${TOFGATE_DEVICES_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${core} PRIVATE PkgConfig::LIBUSB)
  target_compile_options(${name} PRIVATE ${TOFGATE_WARNINGS})
endfunction()

tofgate_add_devices(tofgate_devices tofgate_core)
if(TOFGATE_BUILD_TESTS AND TOFGATE_SANITIZE_TESTS)
  tofgate_add_devices(tofgate_devices_asan tofgate_core_asan)
endif()
