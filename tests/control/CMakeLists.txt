flytrap_add_test(test_control SOURCES test_model.cpp test_qp.cpp LABELS unit oracle)
