flytrap_add_test(test_estimation SOURCES test_state_estimator.cpp test_target_filter.cpp LABELS unit oracle)

# Allocation checks of every per-measurement call (estimation and perception), with Eigen's
# runtime malloc check enabled in this executable only.
flytrap_add_test(test_estimation_realtime SOURCES test_realtime.cpp LABELS unit realtime)
target_compile_definitions(test_estimation_realtime PRIVATE EIGEN_RUNTIME_NO_MALLOC)
