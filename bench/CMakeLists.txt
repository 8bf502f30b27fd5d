# make bench: tofgate's per-frame path and its PCL baseline side by side, in one process.
find_package(benchmark REQUIRED)
find_package(PCL 1.10 REQUIRED COMPONENTS common features segmentation)
add_executable(tofgate_bench bench_signal_path.cpp)
target_include_directories(tofgate_bench PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(tofgate_bench PRIVATE tofgate_devices ${PCL_LIBRARIES} benchmark::benchmark)
target_compile_options(tofgate_bench PRIVATE ${TOFGATE_WARNINGS})
