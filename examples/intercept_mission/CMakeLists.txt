find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
add_executable(flytrap_mission main.cpp)
set_target_properties(flytrap_mission PROPERTIES OUTPUT_NAME flytrap-mission)
target_link_libraries(flytrap_mission PRIVATE flytrap::flytrap nlohmann_json::nlohmann_json Threads::Threads)
target_compile_options(flytrap_mission PRIVATE -Wall -Wextra)
if(FLYTRAP_BUILD_TESTS)
  # a short seeded run (the ball is caught around t = 60 s at 5 m/s in calm air)
  add_test(NAME example_flytrap_mission
           COMMAND flytrap_mission --seed 2 --target-speed 5 --wind calm --duration 90 --quiet)
  set_tests_properties(example_flytrap_mission PROPERTIES LABELS example TIMEOUT 120)
  add_test(NAME example_flytrap_mission_bad_scenario
           COMMAND flytrap_mission --scenario ${CMAKE_CURRENT_SOURCE_DIR}/../scenarios/does_not_exist.json)
  set_tests_properties(example_flytrap_mission_bad_scenario PROPERTIES LABELS example WILL_FAIL TRUE)
  # the campaign's --json keys and the --out CSV columns and plots, as documented
  add_test(NAME example_flytrap_mission_outputs
           COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:flytrap_mission> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/check_outputs
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/check_outputs.cmake)
  set_tests_properties(example_flytrap_mission_outputs PROPERTIES LABELS example TIMEOUT 120)
endif()
