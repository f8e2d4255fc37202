flytrap_add_test(test_control SOURCES test_model.cpp LABELS unit oracle)
