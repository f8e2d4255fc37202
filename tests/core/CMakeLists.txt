flytrap_add_test(test_core SOURCES test_status.cpp test_rotation.cpp test_containers.cpp test_support.cpp test_stats.cpp LABELS unit)
