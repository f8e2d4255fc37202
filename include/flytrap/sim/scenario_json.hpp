#pragma once
// JSON I/O of sim::Scenario (the only sim header that needs nlohmann-json: link
// nlohmann_json::nlohmann_json). Keys mirror the struct fields, grouped like the struct:
//   { "seed": 7, "duration": 900, "arena": { "size": [100, 40, 20], ... },
//     "target": { "shape": "lemniscate", "speed_fast": 8, ... }, "ball": {...}, "balloons": {...},
//     "interceptor": {...}, "sensors": {...}, "camera": {...}, "short_range": {...},
//     "long_range": {...}, "gripper": {...}, "wind": { "preset": "light", ... } }
// Every key is optional (missing keys keep the value already in the struct: pass a
// default-constructed Scenario for the documented defaults). Unknown keys, wrong types and
// out-of-range or inconsistent values are rejected with Status::InvalidInput and a message
// naming the key ("target.speed_fast: ...").

#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flytrap/core/json_io.hpp"
#include "flytrap/sim/scenario.hpp"

namespace flytrap::sim {

inline const char* to_string(PathShape s) noexcept {
  return s == PathShape::Lemniscate ? "lemniscate" : "arcs_and_lines";
}
inline const char* to_string(WindPreset p) noexcept {
  switch (p) {
    case WindPreset::Calm: return "calm";
    case WindPreset::Light: return "light";
    case WindPreset::Moderate: return "moderate";
    case WindPreset::Custom: return "custom";
  }
  return "calm";
}
/// Parses "calm" | "light" | "moderate" | "custom".
inline bool parse_wind_preset(const std::string& s, WindPreset& p) noexcept {
  if (s == "calm") p = WindPreset::Calm;
  else if (s == "light") p = WindPreset::Light;
  else if (s == "moderate") p = WindPreset::Moderate;
  else if (s == "custom") p = WindPreset::Custom;
  else return false;
  return true;
}

namespace detail {

/// Visits every field of a Scenario with an IO object (reader or writer): one list of keys.
template <class IO>
void visit_scenario(IO& io, Scenario& s) {
  io.field("seed", s.seed);
  io.field("duration", s.duration);
  io.field("physics_rate", s.physics_rate);
  io.field("gravity", s.gravity);
  io.field("air_density", s.air_density);
  io.object("arena", [&] {
    auto& a = s.arena;
    io.field("size", a.size);
    io.field("geofence_margin", a.geofence_margin);
    io.field("takeoff_pad_center", a.takeoff_pad_center);
    io.field("takeoff_pad_size", a.takeoff_pad_size);
    io.field("delivery_zone_center", a.delivery_zone_center);
    io.field("delivery_zone_size", a.delivery_zone_size);
  });
  io.object("target", [&] {
    auto& t = s.target;
    io.enumeration("shape", t.shape, {{"lemniscate", PathShape::Lemniscate}, {"arcs_and_lines", PathShape::ArcsAndLines}});
    io.field("coverage", t.coverage);
    io.field("coverage_jitter", t.coverage_jitter);
    io.field("center_altitude", t.center_altitude);
    io.field("center_altitude_jitter", t.center_altitude_jitter);
    io.field("center_offset_max", t.center_offset_max);
    io.field("tilt_max_deg", t.tilt_max_deg);
    io.field("yaw_max_deg", t.yaw_max_deg);
    io.field("random_start_phase", t.random_start_phase);
    io.field("speed_fast", t.speed_fast);
    io.field("duration_fast", t.duration_fast);
    io.field("speed_slow", t.speed_slow);
    io.field("duration_slow", t.duration_slow);
    io.field("speed_ramp_time", t.speed_ramp_time);
    io.field("speed_jitter", t.speed_jitter);
    io.field("path_jitter", t.path_jitter);
    io.field("jitter_period_min", t.jitter_period_min);
    io.field("jitter_period_max", t.jitter_period_max);
    io.field("wind_gain", t.wind_gain);
    io.field("wind_bandwidth", t.wind_bandwidth);
    io.field("body_radius", t.body_radius);
    io.field("body_height", t.body_height);
  });
  io.object("ball", [&] {
    auto& b = s.ball;
    io.field("diameter", b.diameter);
    io.field("mass", b.mass);
    io.field("tether_length", b.tether_length);
    io.field("attach_offset", b.attach_offset);
    io.field("drag_coefficient", b.drag_coefficient);
    io.field("damping", b.damping);
    io.field("preroll_time", b.preroll_time);
  });
  io.object("balloons", [&] {
    auto& b = s.balloons;
    io.field("count_min", b.count_min);
    io.field("count_max", b.count_max);
    io.field("diameter", b.diameter);
    io.field("pole_height_min", b.pole_height_min);
    io.field("pole_height_max", b.pole_height_max);
    io.field("pole_radius", b.pole_radius);
    io.field("min_separation", b.min_separation);
    io.field("keepout_radius", b.keepout_radius);
    io.field("border_margin", b.border_margin);
  });
  io.object("interceptor", [&] {
    auto& i = s.interceptor;
    io.field("mass", i.mass);
    io.field("thrust_to_weight", i.thrust_to_weight);
    io.field("max_tilt_deg", i.max_tilt_deg);
    io.field("attitude_delay", i.attitude_delay);
    io.field("attitude_natural_freq", i.attitude_natural_freq);
    io.field("attitude_damping", i.attitude_damping);
    io.field("max_yaw_rate_deg", i.max_yaw_rate_deg);
    io.field("yaw_time_constant", i.yaw_time_constant);
    io.field("thrust_time_constant", i.thrust_time_constant);
    io.field("drag_linear", i.drag_linear);
    io.field("drag_quadratic", i.drag_quadratic);
    io.field("hull_radius", i.hull_radius);
    io.field("hull_height", i.hull_height);
    io.field("initial_yaw_deg", i.initial_yaw_deg);
    io.field("crash_speed", i.crash_speed);
  });
  io.object("sensors", [&] {
    auto& x = s.sensors;
    io.field("imu_rate", x.imu_rate);
    io.field("accel_noise", x.accel_noise);
    io.field("gyro_noise", x.gyro_noise);
    io.field("accel_bias_walk", x.accel_bias_walk);
    io.field("gyro_bias_walk", x.gyro_bias_walk);
    io.field("accel_bias_initial", x.accel_bias_initial);
    io.field("gyro_bias_initial", x.gyro_bias_initial);
    io.field("rtk_rate", x.rtk_rate);
    io.field("rtk_noise", x.rtk_noise);
    io.field("rtk_delay", x.rtk_delay);
    io.field("vio_rate", x.vio_rate);
    io.field("vio_noise", x.vio_noise);
    io.field("vio_delay", x.vio_delay);
    io.field("sonar_rate", x.sonar_rate);
    io.field("sonar_noise", x.sonar_noise);
    io.field("sonar_min_range", x.sonar_min_range);
    io.field("sonar_max_range", x.sonar_max_range);
    io.field("sonar_delay", x.sonar_delay);
  });
  io.object("camera", [&] {
    auto& c = s.camera;
    io.field("width", c.width);
    io.field("height", c.height);
    io.field("hfov_deg", c.hfov_deg);
    io.field("offset_body", c.offset_body);
    io.field("gimbal_rate_max_deg", c.gimbal_rate_max_deg);
    io.field("gimbal_time_constant", c.gimbal_time_constant);
    io.field("elevation_min_deg", c.elevation_min_deg);
    io.field("elevation_max_deg", c.elevation_max_deg);
    io.field("roll_max_deg", c.roll_max_deg);
  });
  for (int k = 0; k < 2; ++k) {
    DetectorConfig& d = k == 0 ? s.short_range : s.long_range;
    io.object(k == 0 ? "short_range" : "long_range", [&] {
      io.field("rate", d.rate);
      io.field("latency", d.latency);
      io.field("precision", d.precision);
      io.field("recall", d.recall);
      io.field("mean_iou", d.mean_iou);
      io.field("pixel_noise", d.pixel_noise);
      io.field("min_range", d.min_range);
      io.field("max_range", d.max_range);
      io.field("p_detect_good", d.p_detect_good);
      io.field("burst_length", d.burst_length);
      io.field("background_fp_rate", d.background_fp_rate);
      io.field("detect_ball", d.detect_ball);
      io.field("detect_balloons", d.detect_balloons);
    });
  }
  io.object("gripper", [&] {
    auto& g = s.gripper;
    io.field("cage_center_body", g.cage_center_body);
    io.field("cage_radius", g.cage_radius);
    io.field("cage_height", g.cage_height);
    io.field("max_capture_speed", g.max_capture_speed);
    io.field("laser_delay", g.laser_delay);
    io.field("needle_plate_center_body", g.needle_plate_center_body);
    io.field("needle_plate_half_size", g.needle_plate_half_size);
    io.field("needles_on_hull", g.needles_on_hull);
  });
  io.object("wind", [&] {
    auto& w = s.wind;
    io.enumeration("preset", w.preset, {{"calm", WindPreset::Calm}, {"light", WindPreset::Light},
                                        {"moderate", WindPreset::Moderate}, {"custom", WindPreset::Custom}});
    io.field("mean_speed", w.mean_speed);
    io.field("direction_deg", w.direction_deg);
    io.field("turbulence_sigma", w.turbulence_sigma);
    io.field("gust_amplitude", w.gust_amplitude);
    io.field("gust_duration", w.gust_duration);
    io.field("gust_interval", w.gust_interval);
  });
}

using flytrap::detail::JsonReader;
using flytrap::detail::JsonWriter;

}  // namespace detail

/// Reads `j` over `out` (keys absent from j keep out's values). On success `out` holds the
/// validated scenario; on failure `out` is unchanged and the message names the key.
inline Result load_scenario(const nlohmann::json& j, Scenario& out) {
  if (!j.is_object()) return Result::error(Status::InvalidInput, "scenario: the top level must be a JSON object");
  Scenario s = out;
  detail::JsonReader reader(j);
  detail::visit_scenario(reader, s);
  reader.finish();
  if (reader.failed()) return reader.result();
  if (Result r = validate(s); !r) return r;
  out = s;
  return Result::success();
}

/// Reads a scenario file (JSON); parse errors are reported with the file name.
inline Result load_scenario_file(const std::string& path, Scenario& out) {
  nlohmann::json j;
  if (Result r = flytrap::detail::read_json_file(path, "scenario file", j); !r) return r;
  return load_scenario(j, out);
}

/// The whole scenario as JSON (every key, so the dump documents the defaults).
inline nlohmann::json scenario_to_json(const Scenario& s) {
  detail::JsonWriter w;
  Scenario copy = s;
  detail::visit_scenario(w, copy);
  return w.root;
}
inline void save_scenario(const Scenario& s, nlohmann::json& j) { j = scenario_to_json(s); }

}  // namespace flytrap::sim
