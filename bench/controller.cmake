# NMPC controller and disturbance observer benchmarks (issue 6).
flytrap_add_bench(bench_controller SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_controller.cpp)
target_include_directories(bench_controller PRIVATE ${PROJECT_SOURCE_DIR}/tests/control_ekf)
