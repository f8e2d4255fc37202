find_package(nlohmann_json 3 REQUIRED)
add_executable(flytrap_traj main.cpp)
set_target_properties(flytrap_traj PROPERTIES OUTPUT_NAME flytrap-traj)
target_link_libraries(flytrap_traj PRIVATE flytrap::flytrap nlohmann_json::nlohmann_json)
target_compile_options(flytrap_traj PRIVATE -Wall -Wextra)

if(FLYTRAP_BUILD_TESTS)
  add_test(NAME example_traj COMMAND flytrap_traj ${CMAKE_CURRENT_SOURCE_DIR}/example_input.json)
  set_tests_properties(example_traj PROPERTIES LABELS example
    PASS_REGULAR_EXPRESSION "\"status\": \"ok\"")
  # bad input: JSON error and a non-zero exit code
  add_test(NAME example_traj_bad_input COMMAND flytrap_traj ${CMAKE_CURRENT_SOURCE_DIR}/bad_input.json)
  set_tests_properties(example_traj_bad_input PROPERTIES LABELS example WILL_FAIL TRUE)
  add_test(NAME example_traj_bad_input_message COMMAND flytrap_traj ${CMAKE_CURRENT_SOURCE_DIR}/bad_input.json)
  set_tests_properties(example_traj_bad_input_message PROPERTIES LABELS example
    PASS_REGULAR_EXPRESSION "\"status\": \"invalid_input\".*coincide|coincide.*\"status\": \"invalid_input\"")
endif()
