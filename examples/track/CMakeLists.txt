# flytrap-track: closed-loop simulation of the quadrotor model under the NMPC at 100 Hz.
find_package(nlohmann_json 3 REQUIRED)
add_executable(flytrap_track main.cpp)
set_target_properties(flytrap_track PROPERTIES OUTPUT_NAME flytrap-track)
target_link_libraries(flytrap_track PRIVATE flytrap::flytrap nlohmann_json::nlohmann_json)
target_compile_options(flytrap_track PRIVATE -Wall -Wextra)
# Backends when present (the app then accepts --solver ipopt / nlopt).
if(TARGET flytrap::ipopt AND EXISTS ${PROJECT_SOURCE_DIR}/include/flytrap/backends/ipopt/nmpc_ipopt.hpp)
  target_link_libraries(flytrap_track PRIVATE flytrap::ipopt)
endif()
if(TARGET flytrap::nlopt AND EXISTS ${PROJECT_SOURCE_DIR}/include/flytrap/backends/nlopt/nmpc_nlopt.hpp)
  target_link_libraries(flytrap_track PRIVATE flytrap::nlopt)
endif()
if(FLYTRAP_BUILD_TESTS)
  add_test(NAME example_track_step5 COMMAND flytrap_track --scenario step5 --duration 6)
  add_test(NAME example_track_circle_sqp COMMAND flytrap_track --scenario circle8_r25 --solver sqp --duration 11)
  add_test(NAME example_track_bad_args COMMAND flytrap_track --scenario nowhere)
  set_tests_properties(example_track_step5 example_track_circle_sqp PROPERTIES LABELS example TIMEOUT 120)
  set_tests_properties(example_track_bad_args PROPERTIES LABELS example WILL_FAIL TRUE)
  # the backends end to end (exit 0 and the JSON keys of issue 5), short runs
  if(TARGET flytrap::ipopt AND EXISTS ${PROJECT_SOURCE_DIR}/include/flytrap/backends/ipopt/nmpc_ipopt.hpp)
    add_test(NAME example_track_ipopt COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:flytrap_track>
             "-DARGS=--scenario;step5;--solver;ipopt;--duration;3" -P ${CMAKE_CURRENT_SOURCE_DIR}/check_run.cmake)
    set_tests_properties(example_track_ipopt PROPERTIES LABELS example TIMEOUT 300)
  endif()
  if(TARGET flytrap::nlopt AND EXISTS ${PROJECT_SOURCE_DIR}/include/flytrap/backends/nlopt/nmpc_nlopt.hpp)
    add_test(NAME example_track_nlopt COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:flytrap_track>
             "-DARGS=--scenario;step5;--solver;nlopt;--duration;3" -P ${CMAKE_CURRENT_SOURCE_DIR}/check_run.cmake)
    set_tests_properties(example_track_nlopt PROPERTIES LABELS example TIMEOUT 300)
  endif()
  # ---- issue 6: disturbances and observer (begin) ----
  add_test(NAME example_track_observer COMMAND flytrap_track --scenario step5 --duration 8
           --external-accel 1.5,-1,0 --mass-change 0.2@0 --observer on)
  add_test(NAME example_track_wind COMMAND flytrap_track --scenario circle8_r25 --duration 4
           --wind dryden-light+gust:1,1,2,0,0 --observer on)
  add_test(NAME example_track_bad_wind COMMAND flytrap_track --scenario step5 --wind hurricane)
  set_tests_properties(example_track_observer example_track_wind PROPERTIES LABELS example TIMEOUT 120)
  set_tests_properties(example_track_bad_wind PROPERTIES LABELS example WILL_FAIL TRUE)
  # ---- issue 6 (end) ----
endif()
