# tofgate_core: no Qt, no device SDK. Frames, files, surface analysis, signals, the engine.
file(GLOB_RECURSE TOFGATE_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)

# CHOLMOD (SuiteSparse) for the registration's sparse Cholesky, when installed.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
find_library(CHOLMOD_LIBRARY cholmod)

# libpng: the compact recording layout's 16-bit depth and amplitude images.
find_package(PNG REQUIRED)

# nlohmann/json (header-only): JSON parsing and serialisation behind tofgate/json.h.
find_package(nlohmann_json 3.10 REQUIRED)

# tofgate_add_core(NAME [SANITIZER FLAGS...]): the library, once per instrumentation.
function(tofgate_add_core name)
  add_library(${name} STATIC ${TOFGATE_CORE_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC Eigen3::Eigen Threads::Threads)
  target_link_libraries(${name} PRIVATE PNG::PNG nlohmann_json::nlohmann_json)
  if(CHOLMOD_INCLUDE_DIR AND CHOLMOD_LIBRARY)
    target_include_directories(${name} PRIVATE ${CHOLMOD_INCLUDE_DIR})
    target_link_libraries(${name} PUBLIC ${CHOLMOD_LIBRARY})
    target_compile_definitions(${name} PRIVATE TOFGATE_HAVE_CHOLMOD=1)
  endif()
  target_compile_definitions(${name} PUBLIC TOFGATE_VERSION="${PROJECT_VERSION}")
  target_compile_options(${name} PRIVATE ${TOFGATE_WARNINGS})
  target_include_directories(${name} PRIVATE ${TOFGATE_GENERATED_DIR})  # tofgate/git_commit.h
  add_dependencies(${name} tofgate_git_commit)
  if(ARGN)
    target_compile_options(${name} PUBLIC ${ARGN})
    target_link_options(${name} PUBLIC ${ARGN})
  endif()
endfunction()

tofgate_add_core(tofgate_core)
if(TOFGATE_BUILD_TESTS AND TOFGATE_SANITIZE_TESTS)
  tofgate_add_core(tofgate_core_asan ${TOFGATE_SANITIZER_FLAGS})
endif()
if(TOFGATE_BUILD_TESTS AND TOFGATE_TSAN_TESTS)
  tofgate_add_core(tofgate_core_tsan ${TOFGATE_TSAN_FLAGS})
endif()
add_subdirectory(stereo)
add_subdirectory(planning)
