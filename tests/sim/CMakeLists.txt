find_package(nlohmann_json 3 REQUIRED)
flytrap_add_test(test_sim
  SOURCES test_target.cpp test_dynamics.cpp test_sensors.cpp test_world.cpp test_scenario_json.cpp
          test_perception_bridge.cpp
  LIBS nlohmann_json::nlohmann_json
  LABELS unit)
target_compile_definitions(test_sim PRIVATE FLYTRAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
