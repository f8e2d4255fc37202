find_package(benchmark REQUIRED)

# flytrap_add_bench(<name> SOURCES ... [LIBS ...]): one Google Benchmark executable.
function(flytrap_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE flytrap::flytrap benchmark::benchmark_main ${ARG_LIBS})
endfunction()

flytrap_add_bench(bench_core SOURCES bench_core.cpp)

# Module benchmarks: bench/<module>.cmake files, each calling flytrap_add_bench.
file(GLOB _flytrap_bench_parts CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(_part IN LISTS _flytrap_bench_parts)
  include(${_part})
endforeach()
