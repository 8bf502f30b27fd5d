# tofgate_stereo: chessboard detection, stereo calibration and image files on OpenCV (core,
# imgproc, imgcodecs, calib3d). OpenCV stays inside this library's .cpp files; its header is
# OpenCV-free, and tofgate_core (camera model, triangulation, stereo.json) does not link it.
# Debian's component packages (libopencv-{core,imgproc,imgcodecs,calib3d}-dev) ship headers and
# libraries but not OpenCVConfig.cmake (that comes with the whole libopencv-dev), so the four
# libraries are found directly.
find_path(TOFGATE_OPENCV_INCLUDE_DIR opencv2/calib3d.hpp PATH_SUFFIXES opencv4 REQUIRED)
set(_cv_libs)
foreach(_m core imgproc imgcodecs calib3d)
  find_library(TOFGATE_OPENCV_${_m} opencv_${_m} REQUIRED)
  list(APPEND _cv_libs ${TOFGATE_OPENCV_${_m}})
endforeach()
add_library(tofgate_stereo STATIC src/stereo_calibration.cpp src/amplitude_board.cpp)
target_include_directories(tofgate_stereo PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(tofgate_stereo SYSTEM PRIVATE ${TOFGATE_OPENCV_INCLUDE_DIR})
target_link_libraries(tofgate_stereo PUBLIC tofgate_core PRIVATE ${_cv_libs})
target_compile_options(tofgate_stereo PRIVATE ${TOFGATE_WARNINGS})
