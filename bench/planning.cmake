flytrap_add_bench(bench_chomp SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_chomp.cpp)
