flytrap_add_bench(bench_estimation SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_estimation.cpp)
