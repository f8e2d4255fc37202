flytrap_add_test(test_intercept SOURCES test_intercept.cpp LABELS unit)
