flytrap_add_test(test_mission_fsm SOURCES test_fsm.cpp LABELS unit mission)
