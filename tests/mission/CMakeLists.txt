find_package(nlohmann_json 3 REQUIRED)
flytrap_add_test(test_mission_fsm SOURCES test_fsm.cpp test_settings_json.cpp LIBS nlohmann_json::nlohmann_json
                 LABELS unit mission)
flytrap_add_test(test_mission_closed_loop SOURCES test_closed_loop.cpp LABELS mission TIMEOUT 300)
flytrap_add_test(test_mission_ball_filter SOURCES test_ball_filter.cpp LABELS unit mission)
