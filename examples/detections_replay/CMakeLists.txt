find_package(nlohmann_json 3 REQUIRED)
add_executable(flytrap_detections_replay main.cpp)
set_target_properties(flytrap_detections_replay PROPERTIES OUTPUT_NAME flytrap-detections-replay)
target_link_libraries(flytrap_detections_replay PRIVATE flytrap::flytrap nlohmann_json::nlohmann_json)
if(FLYTRAP_BUILD_TESTS)
  add_test(NAME example_detections_replay
           COMMAND flytrap_detections_replay --csv ${CMAKE_CURRENT_SOURCE_DIR}/sample_detections.csv
                   --json ${CMAKE_CURRENT_BINARY_DIR}/replay.json)
  set_tests_properties(example_detections_replay PROPERTIES LABELS example TIMEOUT 60)
endif()
