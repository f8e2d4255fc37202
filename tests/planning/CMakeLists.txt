flytrap_add_test(test_planning SOURCES test_terms.cpp test_chomp.cpp LABELS unit oracle)
