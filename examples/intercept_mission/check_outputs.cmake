# The interfaces users script against (issue 8): the campaign's --json keys and the --out files.
# Run by ctest: cmake -DAPP=<flytrap-mission> -DWORK=<scratch dir> -P check_outputs.cmake
# It fails on a missing or renamed key or column, and on summary figures that disagree with
# the per-trial records they are computed from.

function(fail msg)
  message(FATAL_ERROR "check_outputs: ${msg}")
endfunction()

function(json_get out json)
  string(JSON v ERROR_VARIABLE e GET "${json}" ${ARGN})
  if(e)
    string(REPLACE ";" "." path "${ARGN}")
    fail("JSON key '${path}' missing: ${e}")
  endif()
  set(${out} "${v}" PARENT_SCOPE)
endfunction()

# ---- campaign --json ---------------------------------------------------------------------------
execute_process(COMMAND "${APP}" --seed 2 --trials 2 --jobs 2 --target-speed 5 --wind calm --duration 90 --json
                OUTPUT_VARIABLE j RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  fail("campaign exited with ${rc}: ${err}")
endif()

# the keys issue 8 names, then the miss diagnostics the campaign tables in docs/results.md read
foreach(k trials caught trial_success_rate attempts attempt_success_rate median_time_to_catch_s
          p90_time_to_catch_s collisions geofence_violations balloons_popped realtime_factor per_trial
          trial_success_ci95 attempt_success_ci95 strategy missed_attempts median_miss_distance_m
          median_capture_relative_speed_mps missed_attempts_by_closest_m missed_attempts_by_end
          miss_median_abs_along_cross_vertical_m miss_median_abs_estimate_error_along_cross_vertical_m
          miss_median_abs_plan_error_along_cross_vertical_m target_speed_mps wind duration_s settings)
  json_get(v "${j}" ${k})
endforeach()

json_get(trials "${j}" trials)
json_get(caught "${j}" caught)
json_get(attempts "${j}" attempts)
json_get(collisions "${j}" collisions)
json_get(rate "${j}" trial_success_rate)
json_get(rtf "${j}" realtime_factor)
string(JSON n LENGTH "${j}" per_trial)
if(NOT trials EQUAL 2 OR NOT n EQUAL 2)
  fail("--trials 2 gave trials=${trials} and ${n} per_trial records")
endif()
if(rtf LESS_EQUAL 0)
  fail("realtime_factor ${rtf} is not positive")
endif()

set(sum_caught 0)
set(sum_attempts 0)
set(sum_collisions 0)
foreach(i 0 1)
  json_get(seed "${j}" per_trial ${i} seed)
  math(EXPR want "2 + ${i}")
  if(NOT seed EQUAL want)
    fail("per_trial[${i}].seed is ${seed}, expected ${want} (seeds run from --seed up)")
  endif()
  foreach(k caught attempts time_to_catch_s min_target_clearance_m collisions geofence_violations
            peak_speed_mps realtime_factor solve_time_p99_us attempt_log end_reason)
    json_get(v "${j}" per_trial ${i} ${k})
  endforeach()
  json_get(c "${j}" per_trial ${i} caught)
  json_get(a "${j}" per_trial ${i} attempts)
  json_get(k "${j}" per_trial ${i} collisions)
  string(JSON na LENGTH "${j}" per_trial ${i} attempt_log)
  if(NOT na EQUAL a)
    fail("per_trial[${i}] has attempts=${a} but ${na} attempt_log records")
  endif()
  if(c STREQUAL "ON" OR c STREQUAL "true")
    math(EXPR sum_caught "${sum_caught} + 1")
  endif()
  math(EXPR sum_attempts "${sum_attempts} + ${a}")
  math(EXPR sum_collisions "${sum_collisions} + ${k}")
endforeach()
if(NOT sum_caught EQUAL caught OR NOT sum_attempts EQUAL attempts OR NOT sum_collisions EQUAL collisions)
  fail("summary caught/attempts/collisions ${caught}/${attempts}/${collisions} disagree with the per-trial sums "
       "${sum_caught}/${sum_attempts}/${sum_collisions}")
endif()
set(rate_re_0 "^0(\\.0*)?$")
set(rate_re_1 "^0\\.50*$")
set(rate_re_2 "^1(\\.0*)?$")
if(NOT rate MATCHES "${rate_re_${caught}}")
  fail("trial_success_rate ${rate} does not match caught/trials = ${caught}/${trials}")
endif()

# ---- --out DIR: the CSV log's columns and the plots ------------------------------------------
set(out "${WORK}/out")
file(REMOVE_RECURSE "${out}")
execute_process(COMMAND "${APP}" --seed 2 --target-speed 5 --wind calm --duration 90 --out "${out}"
                OUTPUT_VARIABLE summary RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  fail("--out run exited with ${rc}: ${err}")
endif()
if(summary MATCHES "gnuplot failed")
  fail("--out: the plots failed:\n${summary}")
endif()
file(STRINGS "${out}/trajectory.csv" lines LIMIT_COUNT 2)
list(GET lines 0 header)
list(GET lines 1 row)
set(want "t,state,state_id,x,y,z,vx,vy,vz,speed,tx,ty,tz,bx,by,bz,ex,ey,ball_distance,clearance,solve_us,"
         "ball_est_valid,tvx,tvy,tvz,refx,refy,refz,planx,plany,planz,pbx,pby,pbz,debug_valid,bex,bey,bez,"
         "rvx,rvy,rvz,gx,gy,gz,tex,tey,tez,tsig,ceil,ez")
string(CONCAT want ${want})
if(NOT header STREQUAL want)
  fail("trajectory.csv header changed (docs/mission.md documents it):\n  got  ${header}\n  want ${want}")
endif()
string(REPLACE "," ";" hcols "${header}")
string(REPLACE "," ";" rcols "${row}")
list(LENGTH hcols nh)
list(LENGTH rcols nr)
if(NOT nh EQUAL nr)
  fail("trajectory.csv: the header has ${nh} columns, the first row ${nr}")
endif()
# seed 2 makes catch attempts within 90 s, so the interception plots have points too
foreach(f top_view.png side_view.png ball_distance.png speed.png solve_times.png intercept_top.png
          intercept_time.png curve.csv plot_mission.gp)
  if(NOT EXISTS "${out}/${f}")
    fail("--out did not write ${f}")
  endif()
  file(SIZE "${out}/${f}" size)
  if(size EQUAL 0)
    fail("--out wrote an empty ${f}")
  endif()
endforeach()
message(STATUS "check_outputs: campaign JSON (${trials} trials, ${caught} caught, ${attempts} attempts) and --out files as documented")

# ---- mission settings: --print-settings, --set and its errors ----------------------------------
execute_process(COMMAND "${APP}" --print-settings --set intercept.lead_time=0.09 --set target_keepout_max_climb=0
                OUTPUT_VARIABLE j RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  fail("--print-settings exited with ${rc}: ${err}")
endif()
json_get(lead "${j}" intercept lead_time)
json_get(climb "${j}" target_keepout_max_climb)
json_get(capacity "${j}" intercept learner capacity)
if(NOT lead EQUAL 0.09 OR NOT climb EQUAL 0 OR NOT capacity EQUAL 4096)
  fail("--set did not reach --print-settings: lead_time ${lead}, max_climb ${climb}, capacity ${capacity}")
endif()
# the single trial's --json echoes what was set, like the campaign's
execute_process(COMMAND "${APP}" --seed 2 --target-speed 5 --wind calm --duration 20 --json --set guidance.standoff=4.5
                OUTPUT_VARIABLE j RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  fail("single trial --json --set exited with ${rc}: ${err}")
endif()
json_get(standoff "${j}" settings guidance standoff)
json_get(trials "${j}" trials)
if(NOT standoff EQUAL 4.5 OR NOT trials EQUAL 1)
  fail("single trial --json: settings.guidance.standoff = ${standoff} (want 4.5), trials = ${trials} (want 1)")
endif()
execute_process(COMMAND "${APP}" --set intercept.lead_tim=0.09 RESULT_VARIABLE rc ERROR_VARIABLE err OUTPUT_QUIET)
if(NOT rc EQUAL 2 OR NOT err MATCHES "mission\\.intercept\\.lead_tim: unknown key")
  fail("--set with an unknown key: exit ${rc}, '${err}' (want 2 and the key named)")
endif()
execute_process(COMMAND "${APP}" --set events.ball_k=9 RESULT_VARIABLE rc ERROR_VARIABLE err OUTPUT_QUIET)
if(NOT rc EQUAL 2 OR NOT err MATCHES "mission\\.events\\.ball_k")
  fail("--set with an out-of-range value: exit ${rc}, '${err}' (want 2 and the key named)")
endif()
