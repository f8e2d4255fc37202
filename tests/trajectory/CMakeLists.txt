find_package(nlohmann_json 3 REQUIRED)
flytrap_add_test(test_trajectory
  SOURCES test_reference.cpp test_analytic.cpp
  LIBS nlohmann_json::nlohmann_json
  LABELS unit oracle)
