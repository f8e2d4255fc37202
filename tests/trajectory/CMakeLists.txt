find_package(nlohmann_json 3 REQUIRED)
flytrap_add_test(test_trajectory
  SOURCES test_reference.cpp test_analytic.cpp test_time_optimization.cpp
  LIBS nlohmann_json::nlohmann_json
  LABELS unit oracle)

# 1000 random problems per variant (Release: a few seconds); NLopt variant when available.
set(_traj_slow_libs "")
if(TARGET flytrap::nlopt)
  set(_traj_slow_libs flytrap::nlopt)
endif()
flytrap_add_test(test_trajectory_slow
  SOURCES test_random_feasibility.cpp
  LIBS ${_traj_slow_libs}
  LABELS slow)

if(TARGET flytrap::suitesparse)
  flytrap_add_test(test_trajectory_cholmod
    SOURCES test_cholmod.cpp
    LIBS flytrap::suitesparse
    LABELS unit oracle)
endif()
