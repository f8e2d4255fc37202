# Runs flytrap-track with the given arguments and checks that it exits 0 and prints one JSON object
# with the keys issue 5 asks for. Usage:
#   cmake -DEXE=<flytrap-track> "-DARGS=--scenario;step5;--solver;ipopt;--duration;3" -P check_run.cmake
execute_process(COMMAND ${EXE} ${ARGS} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "flytrap-track ${ARGS} exited with ${rc}\n${out}\n${err}")
endif()
foreach(key scenario solver rms_position_error_m max_position_error_m final_position_error_m
            max_tilt_deg max_input_violation solver_failures solve_time_us median p99 max)
  if(NOT out MATCHES "\"${key}\"")
    message(FATAL_ERROR "flytrap-track ${ARGS}: key \"${key}\" missing from the output:\n${out}")
  endif()
endforeach()
string(JSON solver GET "${out}" solver)
string(JSON failures GET "${out}" solver_failures)
message(STATUS "flytrap-track ${ARGS}: solver ${solver}, failures ${failures}")
