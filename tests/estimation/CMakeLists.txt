flytrap_add_test(test_estimation SOURCES test_state_estimator.cpp LABELS unit oracle)
