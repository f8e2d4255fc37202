flytrap_add_bench(bench_mission SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_mission.cpp)
