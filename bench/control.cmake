# NMPC benchmarks: our RtiSolver (RTI, feedback, bounds active, SQP warm / cold) and, when the
# backends are built, Ipopt and NLopt on the same OCP and the same warm starts.
set(_flytrap_nmpc_bench_libs "")
if(TARGET flytrap::ipopt AND EXISTS ${PROJECT_SOURCE_DIR}/include/flytrap/backends/ipopt/nmpc_ipopt.hpp)
  list(APPEND _flytrap_nmpc_bench_libs flytrap::ipopt)
endif()
if(TARGET flytrap::nlopt AND EXISTS ${PROJECT_SOURCE_DIR}/include/flytrap/backends/nlopt/nmpc_nlopt.hpp)
  list(APPEND _flytrap_nmpc_bench_libs flytrap::nlopt)
endif()
flytrap_add_bench(bench_nmpc SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_nmpc.cpp
                  LIBS ${_flytrap_nmpc_bench_libs})
