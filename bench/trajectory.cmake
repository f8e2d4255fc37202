# bench_trajectory: min-snap (banded / dense / CHOLMOD), time optimization, sampling.
set(_traj_bench_libs "")
foreach(_b nlopt suitesparse)
  if(TARGET flytrap::${_b})
    list(APPEND _traj_bench_libs flytrap::${_b})
  endif()
endforeach()
flytrap_add_bench(bench_trajectory SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_trajectory.cpp
  LIBS ${_traj_bench_libs})
