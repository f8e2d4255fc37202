# Simulator benchmarks (owned by the sim module).
flytrap_add_bench(bench_sim SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_sim.cpp)
