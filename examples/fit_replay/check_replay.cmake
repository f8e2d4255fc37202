# flytrap-fit-replay feeds a logged track through the learner as the mission does: on a logged
# intercept trial it must make the trial's refits, accept the trial's accepted ones, and count
# the rejections under the same tests; and it must refuse bad input with a message.
# Run by ctest: cmake -DAPP=<flytrap-mission> -DREPLAY=<flytrap-fit-replay> -DWORK=<dir> -P check_replay.cmake

function(fail msg)
  message(FATAL_ERROR "check_replay: ${msg}")
endfunction()

file(REMOVE_RECURSE "${WORK}")
# seed 12, 8 m/s in light wind: 32 refits from 34 s on, 9 of them rejected, caught at 50 s
execute_process(COMMAND "${APP}" --seed 12 --target-speed 8 --wind light --strategy intercept --duration 90
                        --out "${WORK}" --json
                OUTPUT_VARIABLE mission RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  fail("flytrap-mission exited with ${rc}: ${err}")
endif()
execute_process(COMMAND "${REPLAY}" --csv "${WORK}/trajectory.csv" --json "${WORK}/replay.json" --fits "${WORK}/fits.csv"
                OUTPUT_VARIABLE out RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  fail("flytrap-fit-replay exited with ${rc}: ${err}")
endif()
message(STATUS "${out}")
file(READ "${WORK}/replay.json" replay)

foreach(k path_fits path_fits_accepted path_fit_rejections.rms path_fit_rejections.max_distance
          path_fit_rejections.coverage path_fit_rejections.phase_rms path_fit_rejections.outliers)
  string(REPLACE "." ";" keys "${k}")
  string(JSON want ERROR_VARIABLE e GET "${mission}" per_trial 0 ${keys})
  if(e)
    fail("flytrap-mission --json: no per_trial.0.${k}: ${e}")
  endif()
  string(JSON got ERROR_VARIABLE e GET "${replay}" ${keys})
  if(e)
    fail("flytrap-fit-replay --json: no ${k}: ${e}")
  endif()
  if(NOT got EQUAL want)
    fail("${k}: the replay gives ${got}, the mission ${want}")
  endif()
endforeach()
string(JSON fits GET "${replay}" path_fits)
if(fits LESS 20)
  fail("only ${fits} refits: the scenario no longer exercises the learner")
endif()
file(STRINGS "${WORK}/fits.csv" rows)
list(LENGTH rows n)
math(EXPR n "${n} - 1")
if(NOT n EQUAL fits)
  fail("--fits has ${n} rows for ${fits} refits")
endif()
# accepted fits predict the true target: the median error 2 s ahead is that of the track (under 1.5 m)
string(JSON e2 GET "${replay}" prediction_error_m 2 median)
string(JSON h2 GET "${replay}" prediction_error_m 2 ahead_s)
if(NOT h2 EQUAL 2 OR e2 GREATER 1.5)
  fail("median prediction error ${h2} s ahead is ${e2} m")
endif()

# bad input: a clear message and exit code 2, never a crash
file(WRITE "${WORK}/no_track.csv" "t,x,y,z\n0.0,1,2,3\n")
foreach(args "--csv;${WORK}/does_not_exist.csv" "--csv;${WORK}/no_track.csv" "--csv;${WORK}/trajectory.csv;--set;learner.nope=1"
             "--csv;${WORK}/trajectory.csv;--set;learner.capacity=abc" "--csv;${WORK}/trajectory.csv;--set;learner.capacity=2"
             "--csv;${WORK}/trajectory.csv;--from;10;--to;5")
  execute_process(COMMAND "${REPLAY}" ${args} RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
  if(NOT rc EQUAL 2 OR NOT err MATCHES "^error: ")
    fail("'${args}' gave exit ${rc} and '${err}', not a usage error")
  endif()
endforeach()
