#pragma once
// JSON I/O of mission::MissionSettings, the flight software's tuning (needs nlohmann-json, like
// sim/scenario_json.hpp, which does the same for the simulated world). Keys mirror the struct:
//   { "target_keepout_max_climb": 0, "nmpc_bounds_weight": 100,
//     "guidance": { "standoff": 4.5 }, "intercept": { "lead_time": 0.09, "learner": { "capacity": 1024 } } }
// Every key is optional (absent keys keep the value already in the struct). Unknown keys, wrong
// types and out-of-range values are rejected with Status::InvalidInput and a message naming the
// key ("mission.intercept.lead_time: ...").
//
// Not keys, on purpose:
// - the mode switches (task, controller, strategy, ball_model, end_at_catch, max_wall_s,
//   log_rate, progress_rate): the app's flags own them;
// - the fields MissionRunner::setup fills from the scenario (the tether, the gripper's and the
//   bodies' geometry, gravity, the planner's arena, the ranging's detector noise and assumed
//   altitude): a value here would be overwritten, so it is not offered.
//
// set_mission_setting("intercept.lead_time", "0.09", ms) is the one-key form (flytrap-mission's
// --set KEY=VALUE).

#include <string>

#include <nlohmann/json.hpp>

#include "flytrap/core/json_io.hpp"
#include "flytrap/mission/learned_path_json.hpp"
#include "flytrap/mission/mission.hpp"

namespace flytrap::mission {

namespace detail {

/// Visits every tunable field of MissionSettings with a JsonReader or JsonWriter: one list of keys.
template <class IO>
void visit_mission_settings(IO& io, MissionSettings& m) {
  io.field("control_rate", m.control_rate);
  io.field("replan_rate", m.replan_rate);
  io.field("horizon", m.horizon);
  io.field("ball_time_limit", m.ball_time_limit);
  io.field("landing_reserve", m.landing_reserve);
  io.field("takeoff_altitude_tolerance", m.takeoff_altitude_tolerance);
  io.field("geofence_margin", m.geofence_margin);
  io.field("target_keepout", m.target_keepout);
  io.field("target_keepout_below", m.target_keepout_below);
  io.field("target_keepout_memory", m.target_keepout_memory);
  io.field("target_keepout_max_climb", m.target_keepout_max_climb);
  io.field("target_keepout_sink", m.target_keepout_sink);
  io.field("target_keepout_catch_margin", m.target_keepout_catch_margin);
  io.field("target_keepout_trust_sigma", m.target_keepout_trust_sigma);
  io.field("target_keepout_trust_vertical_sigma", m.target_keepout_trust_vertical_sigma);
  io.field("nmpc_bounds_weight", m.nmpc_bounds_weight);
  io.field("nmpc_geofence_margin", m.nmpc_geofence_margin);
  io.field("use_true_state", m.use_true_state);
  io.object("guidance", [&] {
    auto& g = m.guidance;
    io.field("v_max", g.v_max);
    io.field("a_max", g.a_max);
    io.field("f_maxv", g.f_maxv);
    io.field("long_range_step", g.long_range_step);
    io.field("follow_altitude", g.follow_altitude);
    io.field("standoff", g.standoff);
    io.field("below_ball", g.below_ball);
    io.field("slowdown_radius", g.slowdown_radius);
    io.field("closing_speed_near", g.closing_speed_near);
    io.field("min_altitude", g.min_altitude);
    io.field("catch_max_stale", g.catch_max_stale);
    io.field("catch_max_sigma", g.catch_max_sigma);
    io.field("catch_entry_along_speed", g.catch_entry_along_speed);
    io.field("catch_entry_climb_speed", g.catch_entry_climb_speed);
    io.field("catch_plan_min_time", g.catch_plan_min_time);
    io.field("catch_plan_max_time", g.catch_plan_max_time);
    io.field("catch_plan_mean_speed", g.catch_plan_mean_speed);
    io.field("catch_pass_time", g.catch_pass_time);
    io.field("catch_max_target_accel", g.catch_max_target_accel);
    io.field("catch_turn_horizon", g.catch_turn_horizon);
    io.field("catch_turn_window", g.catch_turn_window);
    io.field("catch_turn_max_accel", g.catch_turn_max_accel);
    io.field("catch_start_max_error", g.catch_start_max_error);
    io.field("catch_start_max_rel_speed", g.catch_start_max_rel_speed);
    io.field("balloon_standoff", g.balloon_standoff);
    io.field("balloon_pass_speed", g.balloon_pass_speed);
    io.field("balloon_pass_height", g.balloon_pass_height);
    io.field("balloon_pass_through", g.balloon_pass_through);
    io.field("balloon_cruise_altitude", g.balloon_cruise_altitude);
    io.field("balloon_descend_radius", g.balloon_descend_radius);
    io.field("balloon_gate", g.balloon_gate);
    io.field("ref_accel_search", g.ref_accel_search);
    io.field("ref_accel_fast", g.ref_accel_fast);
    io.field("ref_accel_catch", g.ref_accel_catch);
    io.field("ref_accel_intercept", g.ref_accel_intercept);
    io.field("break_away_time", g.break_away_time);
    io.field("break_away_drop", g.break_away_drop);
    io.field("lost_sink_speed", g.lost_sink_speed);
    io.field("reacquire_max_age", g.reacquire_max_age);
    io.field("lost_sink_clearance", g.lost_sink_clearance);
  });
  io.object("search", [&] {
    auto& s = m.search;
    io.field("semi_axis_along", s.semi_axis_along);
    io.field("semi_axis_inward", s.semi_axis_inward);
    io.field("border_margin", s.border_margin);
    io.field("altitude", s.altitude);
    io.field("speed", s.speed);
    io.field("camera_pitch_up_deg", s.camera_pitch_up_deg);
    io.field("lower_border", s.lower_border);
  });
  io.object("events", [&] {
    auto& e = m.events;
    io.field("long_range_k", e.long_range_k);
    io.field("long_range_n", e.long_range_n);
    io.field("short_range_k", e.short_range_k);
    io.field("short_range_n", e.short_range_n);
    io.field("ball_k", e.ball_k);
    io.field("ball_n", e.ball_n);
    io.field("lost_frames", e.lost_frames);
    io.field("balloon_k", e.balloon_k);
    io.field("balloon_n", e.balloon_n);
  });
  io.object("ranging", [&] {
    auto& r = m.ranging;
    io.field("center_rel_sigma", r.center_rel_sigma);
    io.field("border_px", r.border_px);
    io.field("point_rel_sigma", r.point_rel_sigma);
    io.field("max_range", r.max_range);
  });
  for (int k = 0; k < 2; ++k) {
    mission::detail::TrackFilterSettings& f = k == 0 ? m.target_filter : m.ball_filter;
    io.object(k == 0 ? "target_filter" : "ball_filter", [&] {
      io.field("jerk_density", f.jerk_density);
      io.field("vertical_jerk_density", f.vertical_jerk_density);
      io.field("initial_velocity_sigma", f.initial_velocity_sigma);
      io.field("initial_accel_sigma", f.initial_accel_sigma);
      io.field("gate", f.gate);
      io.field("max_age", f.max_age);
      io.field("max_accel", f.max_accel);
      io.field("accel_horizon", f.accel_horizon);
      io.field("restart_velocity_sigma", f.restart_velocity_sigma);
    });
  }
  io.object("ball_pendulum", [&] {
    auto& p = m.ball_pendulum;
    io.field("swing_damping", p.swing_damping);
    io.field("q_carrier", p.q_carrier);
    io.field("q_swing", p.q_swing);
    io.field("q_drag", p.q_drag);
    io.field("q_vertical", p.q_vertical);
    io.field("initial_velocity_sigma", p.initial_velocity_sigma);
    io.field("initial_swing_sigma", p.initial_swing_sigma);
    io.field("initial_accel_sigma", p.initial_accel_sigma);
    io.field("gate", p.gate);
    io.field("max_age", p.max_age);
    io.field("max_substep", p.max_substep);
  });
  io.object("chase_path", [&] {
    visit_learned_path(io, m.chase_path);
  });
  io.object("intercept", [&] {
    auto& i = m.intercept;
    visit_learned_path_sampling(io, i);
    io.field("feasibility_period", i.feasibility_period);
    io.field("pass_time", i.pass_time);
    io.field("rise_through", i.rise_through);
    io.field("max_no_plan", i.max_no_plan);
    io.field("correction_max", i.correction_max);
    io.field("correction_fresh", i.correction_fresh);
    io.field("stiffness", i.stiffness);
    io.field("lead_time", i.lead_time);
    visit_learner(io, i.learner);
    io.object("planner", [&] {
      auto& p = i.planner;
      io.field("t_min", p.t_min);
      io.field("t_max", p.t_max);
      io.field("dt_candidate", p.dt_candidate);
      io.field("max_curvature", p.max_curvature);
      io.field("rise_speed", p.rise_speed);
      io.field("pre_time", p.pre_time);
      io.field("v_max", p.v_max);
      io.field("a_max", p.a_max);
      io.field("limit_margin", p.limit_margin);
      io.field("commit_limit_margin", p.commit_limit_margin);
      io.field("min_clearance", p.min_clearance);
      io.field("use_chomp", p.use_chomp);
      io.field("approach_points", p.approach_points);
      io.field("encounter_window", p.encounter_window);
    });
    io.object("guidance", [&] {
      auto& g = i.guidance;
      io.field("replan_period", g.replan_period);
      io.field("commit_time", g.commit_time);
      io.field("abort_miss", g.abort_miss);
      io.field("retry_delay", g.retry_delay);
      io.field("keep_plan_on_replan_failure", g.keep_plan_on_replan_failure);
    });
  });
}

}  // namespace detail

/// Reads `j` over `out` (keys absent from j keep out's values). On success `out` holds the
/// validated settings; on failure `out` is unchanged and the message names the key.
inline Result load_mission_settings(const nlohmann::json& j, MissionSettings& out) {
  if (!j.is_object()) return Result::error(Status::InvalidInput, "mission settings: the top level must be a JSON object");
  MissionSettings m = out;
  flytrap::detail::JsonReader reader(j, "mission.");
  detail::visit_mission_settings(reader, m);
  reader.finish();
  if (reader.failed()) return reader.result();
  if (Result r = m.validate(); !r) return r;
  if (Result r = m.intercept.planner.validate(); !r)
    return Result::error(r.status, "mission.intercept.planner.%s", r.message.c_str());
  out = m;
  return Result::success();
}

/// Reads a settings file (JSON, comments allowed); parse errors name the file.
inline Result load_mission_settings_file(const std::string& path, MissionSettings& out) {
  nlohmann::json j;
  if (Result r = flytrap::detail::read_json_file(path, "settings file", j); !r) return r;
  return load_mission_settings(j, out);
}

/// One key: `key` is the dotted path ("intercept.learner.capacity"), `value` JSON text ("0.09",
/// "true", "inf"; a bare word that is not JSON is taken as a string). Adds the key to `patch`
/// (an object, for echoing what was set) and loads it over `out`.
inline Result set_mission_setting(const std::string& key, const std::string& value, MissionSettings& out,
                                  nlohmann::json* patch = nullptr) {
  nlohmann::json j;
  if (Result r = flytrap::detail::dotted_key_object(key, value, "mission setting", j); !r) return r;
  if (Result r = load_mission_settings(j, out); !r) return r;
  if (patch) patch->merge_patch(j);
  return Result::success();
}

/// Every tunable key with its value (a dump documents the defaults; inf is written "inf").
inline nlohmann::json mission_settings_to_json(const MissionSettings& m) {
  flytrap::detail::JsonWriter w;
  MissionSettings copy = m;
  detail::visit_mission_settings(w, copy);
  return w.root;
}

}  // namespace flytrap::mission
