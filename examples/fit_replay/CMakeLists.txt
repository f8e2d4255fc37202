find_package(nlohmann_json 3 REQUIRED)
add_executable(flytrap_fit_replay main.cpp)
set_target_properties(flytrap_fit_replay PROPERTIES OUTPUT_NAME flytrap-fit-replay)
target_link_libraries(flytrap_fit_replay PRIVATE flytrap::flytrap nlohmann_json::nlohmann_json)
target_compile_options(flytrap_fit_replay PRIVATE -Wall -Wextra)
if(FLYTRAP_BUILD_TESTS)
  # a logged intercept trial replayed through the learner gives the trial's own fit counts
  add_test(NAME example_fit_replay_matches_the_mission
           COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:flytrap_mission> -DREPLAY=$<TARGET_FILE:flytrap_fit_replay>
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/check_replay -P ${CMAKE_CURRENT_SOURCE_DIR}/check_replay.cmake)
  set_tests_properties(example_fit_replay_matches_the_mission PROPERTIES LABELS example TIMEOUT 120)
endif()
