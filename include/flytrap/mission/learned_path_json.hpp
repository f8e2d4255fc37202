#pragma once
// JSON keys of the path learner's settings: the one list that mission/settings_json.hpp reads
// under "chase_path" and "intercept", and that flytrap-fit-replay's --set reads on its own.
//   { "sample_period": 0.1, "fit_period": 0.5, "max_track_sigma": 1.0,
//     "learner": { "capacity": 1200, "min_points": 150, "accept_rms": 0.6 } }
// Light on purpose (json_io.hpp and learned_path.hpp only): settings_json.hpp includes all of
// mission.hpp, which costs minutes of compile in every translation unit that includes it.

#include <string>

#include <nlohmann/json.hpp>

#include "flytrap/core/json_io.hpp"
#include "flytrap/mission/learned_path.hpp"

namespace flytrap::mission {

namespace detail {

/// The path learner's fields, as an object "learner".
template <class IO>
void visit_learner(IO& io, est::PathLearnerSettings& l) {
  io.object("learner", [&] {
    io.field("capacity", l.capacity);
    io.field("min_points", l.min_points);
    io.field("speed_window_s", l.speed_window_s);
    io.field("gauss_newton_iterations", l.gauss_newton_iterations);
    io.field("warm_iterations", l.warm_iterations);
    io.field("cold_starts", l.cold_starts);
    io.field("shape_tolerance", l.shape_tolerance);
    io.field("max_speed", l.max_speed);
    io.field("plane_floor", l.plane_floor);
    io.field("accept_rms", l.accept_rms);
    io.field("accept_max", l.accept_max);
    io.field("accept_coverage", l.accept_coverage);
    io.field("accept_phase_rms", l.accept_phase_rms);
    io.field("accept_outlier_fraction", l.accept_outlier_fraction);
    io.field("min_size", l.min_size);
    io.field("max_size", l.max_size);
  });
}

/// How the track is fed to the learner: LearnedPathSettings' fields, which the intercept's
/// settings (InterceptStrategySettings) carry under the same names.
template <class IO, class S>
void visit_learned_path_sampling(IO& io, S& s) {
  io.field("sample_period", s.sample_period);
  io.field("fit_period", s.fit_period);
  io.field("max_track_sigma", s.max_track_sigma);
}

/// Every field of LearnedPathSettings.
template <class IO>
void visit_learned_path(IO& io, LearnedPathSettings& s) {
  visit_learned_path_sampling(io, s);
  visit_learner(io, s.learner);
}

}  // namespace detail

/// Reads the keys present in `j` over `out` (absent keys keep their value) and validates the result;
/// unknown keys, wrong types and invalid values are rejected with a message naming the key, and
/// `out` is then left as it was.
inline Result load_learned_path_settings(const nlohmann::json& j, LearnedPathSettings& out) {
  if (!j.is_object()) return Result::error(Status::InvalidInput, "path learning settings: not a JSON object");
  LearnedPathSettings s = out;
  flytrap::detail::JsonReader reader(j, "");
  detail::visit_learned_path(reader, s);
  reader.finish();
  if (reader.failed()) return reader.result();
  if (Result r = s.validate(); !r) return r;
  out = s;
  return Result::success();
}

/// One key, the --set KEY=VALUE form: set_learned_path_setting("learner.accept_rms", "0.5", s).
inline Result set_learned_path_setting(const std::string& key, const std::string& value, LearnedPathSettings& out) {
  nlohmann::json j;
  if (Result r = flytrap::detail::dotted_key_object(key, value, "path learning setting", j); !r) return r;
  return load_learned_path_settings(j, out);
}

}  // namespace flytrap::mission
