find_package(nlohmann_json 3 REQUIRED)
add_executable(flytrap_plan main.cpp)
set_target_properties(flytrap_plan PROPERTIES OUTPUT_NAME flytrap-plan)
target_link_libraries(flytrap_plan PRIVATE flytrap::flytrap nlohmann_json::nlohmann_json)
target_compile_options(flytrap_plan PRIVATE -Wall -Wextra)

if(FLYTRAP_BUILD_TESTS)
  add_test(NAME example_plan COMMAND flytrap_plan ${CMAKE_CURRENT_SOURCE_DIR}/example.json)
  set_tests_properties(example_plan PROPERTIES LABELS example
    PASS_REGULAR_EXPRESSION "\"status\": \"ok\"")
  add_test(NAME example_plan_moving_target
           COMMAND flytrap_plan ${CMAKE_CURRENT_SOURCE_DIR}/moving_target.json)
  set_tests_properties(example_plan_moving_target PROPERTIES LABELS example
    PASS_REGULAR_EXPRESSION "\"status\": \"ok\"")
  # Bad input: a JSON error and a non-zero exit code.
  add_test(NAME example_plan_bad_input COMMAND flytrap_plan ${CMAKE_CURRENT_SOURCE_DIR}/bad_input.json)
  set_tests_properties(example_plan_bad_input PROPERTIES LABELS example WILL_FAIL TRUE)
  add_test(NAME example_plan_bad_input_message
           COMMAND sh -c "$<TARGET_FILE:flytrap_plan> ${CMAKE_CURRENT_SOURCE_DIR}/bad_input.json; test $? -eq 2")
  set_tests_properties(example_plan_bad_input_message PROPERTIES LABELS example)
endif()
