flytrap_add_test(test_planning SOURCES test_terms.cpp LABELS unit oracle)
