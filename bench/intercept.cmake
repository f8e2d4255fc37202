flytrap_add_bench(bench_intercept SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_intercept.cpp)
