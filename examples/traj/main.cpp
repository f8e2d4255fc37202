// flytrap-traj: minimum-derivative trajectories from JSON, to JSON.
//
//   flytrap-traj [input.json]        (reads stdin when no file is given; writes stdout)
//
// Input:  {"derivative": 4, "degree": 9, "waypoints": [[x,y,z], ...],
//          "segment_times": [...]  |  "time_allocation": "paper"|"heuristic"|"ramp"|"optimize",
//          "v_max": 15, "a_max": 20, "f_v": 4, "end_derivatives_fixed_up_to": 3,
//          "start_derivatives": [[vx,vy,vz], [ax,ay,az], ...], "end_derivatives": [...],
//          "sample_times": [...], "enforce_limits": false, "rho": 1000, "solver": "banded"|"dense"}
// Output: {"status": "ok", "cost": J, "segment_times": [...],
//          "samples": [{"t":..,"p":[..],"v":[..],"a":[..]}], "max_speed":.., "max_acceleration":..}
// J is the sum over segments and axes of the integral of the squared r-th derivative (no 1/2).
// Bad input: {"status": "invalid_input", "message": "..."} and exit code 1 (2 for unreadable JSON).
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "flytrap/trajectory/trajectory.hpp"

using nlohmann::json;
namespace traj = flytrap::traj;

namespace {

struct InputError {
  std::string message;
};

int fail(const std::string& status, const std::string& message, int code) {
  json out = {{"status", status}, {"message", message}};
  std::cout << out.dump(1) << "\n";
  return code;
}

double number(const json& j, const char* key, double fallback) {
  if (!j.contains(key)) return fallback;
  if (!j[key].is_number()) throw InputError{std::string(key) + " must be a number"};
  return j[key].get<double>();
}

Eigen::Matrix<double, 3, Eigen::Dynamic> points(const json& j, const char* key) {
  if (!j.is_array()) throw InputError{std::string(key) + " must be an array of [x, y, z]"};
  Eigen::Matrix<double, 3, Eigen::Dynamic> m(3, static_cast<Eigen::Index>(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) {
    const auto& p = j[i];
    if (!p.is_array() || p.size() != 3)
      throw InputError{std::string(key) + "[" + std::to_string(i) + "] must be [x, y, z]"};
    for (int d = 0; d < 3; ++d) {
      if (!p[d].is_number()) throw InputError{std::string(key) + "[" + std::to_string(i) + "] is not numeric"};
      m(d, static_cast<Eigen::Index>(i)) = p[d].get<double>();
    }
  }
  return m;
}

json vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

int run(const json& in) {
  if (!in.is_object()) throw InputError{"input must be a JSON object"};
  traj::PlanSettings s;
  s.derivative = static_cast<int>(number(in, "derivative", 4));
  s.degree = static_cast<int>(number(in, "degree", 9));
  s.v_max = number(in, "v_max", s.v_max);
  s.a_max = number(in, "a_max", s.a_max);
  s.f_v = number(in, "f_v", s.f_v);
  s.rho = number(in, "rho", 1000.0);
  s.end_derivatives_fixed_up_to = static_cast<int>(number(in, "end_derivatives_fixed_up_to", 3));
  if (!in.contains("waypoints")) throw InputError{"waypoints missing"};
  const auto wp = points(in["waypoints"], "waypoints");
  const bool has_times = in.contains("segment_times");
  const bool has_rule = in.contains("time_allocation");
  if (has_times && has_rule) throw InputError{"give either segment_times or time_allocation, not both"};
  if (has_times) {
    if (!in["segment_times"].is_array()) throw InputError{"segment_times must be an array"};
    for (const auto& t : in["segment_times"]) {
      if (!t.is_number()) throw InputError{"segment_times must be numbers"};
      s.segment_times.push_back(t.get<double>());
    }
    s.time_allocation = traj::TimeAllocation::Given;
  } else {
    const std::string rule = has_rule ? in["time_allocation"].get<std::string>() : "paper";
    if (rule == "paper") s.time_allocation = traj::TimeAllocation::Paper;
    else if (rule == "heuristic") s.time_allocation = traj::TimeAllocation::Heuristic;
    else if (rule == "ramp") s.time_allocation = traj::TimeAllocation::Ramp;
    else if (rule == "optimize") s.time_allocation = traj::TimeAllocation::Optimize;
    else throw InputError{"time_allocation must be paper, heuristic, ramp or optimize (got " + rule + ")"};
  }
  s.enforce_limits = in.contains("enforce_limits") ? in["enforce_limits"].get<bool>() : false;
  const std::string solver = in.contains("solver") ? in["solver"].get<std::string>() : "banded";
  if (solver != "banded" && solver != "dense") throw InputError{"solver must be banded or dense"};
  Eigen::Matrix<double, 3, Eigen::Dynamic> start, end;
  const bool has_start = in.contains("start_derivatives"), has_end = in.contains("end_derivatives");
  if (has_start) start = points(in["start_derivatives"], "start_derivatives");
  if (has_end) end = points(in["end_derivatives"], "end_derivatives");
  for (const auto* m : {&start, &end})
    if (m->cols() > s.end_derivatives_fixed_up_to)
      throw InputError{"start/end_derivatives give more derivatives than end_derivatives_fixed_up_to"};
  std::vector<double> sample_times;
  if (in.contains("sample_times")) {
    if (!in["sample_times"].is_array()) throw InputError{"sample_times must be an array"};
    for (const auto& t : in["sample_times"]) {
      if (!t.is_number()) throw InputError{"sample_times must be numbers"};
      sample_times.push_back(t.get<double>());
    }
  }

  auto res = traj::plan_min_snap<3>(wp, s, has_start ? &start : nullptr, has_end ? &end : nullptr);
  if (!res) return fail(std::string(flytrap::to_string(res.status)), res.message.c_str(), 1);
  double cost = res.cost;
  if (solver == "dense") {
    // re-solve the final problem (same times) with the dense oracle
    auto pb = traj::MinDerivativeProblem<3>::waypoints(wp, res.segment_times, s.end_derivatives_fixed_up_to,
                                                        has_start ? &start : nullptr, has_end ? &end : nullptr);
    auto info = traj::solve_dense(pb, s.solver_settings(), res.trajectory);
    if (!info) return fail(std::string(flytrap::to_string(info.status)), info.message.c_str(), 1);
    cost = info.cost;
    res.maxima = traj::trajectory_maxima(res.trajectory);
  }
  json out;
  out["status"] = "ok";
  out["cost"] = cost;
  out["segment_times"] = res.segment_times;
  out["total_time"] = res.trajectory.duration();
  out["time_stretch"] = res.stretch;
  json samples = json::array();
  for (double t : sample_times) {
    Eigen::Vector3d p, v, a;
    res.trajectory.state(t, p, v, a);
    samples.push_back({{"t", t}, {"p", vec(p)}, {"v", vec(v)}, {"a", vec(a)}});
  }
  out["samples"] = samples;
  out["max_speed"] = res.maxima.speed;
  out["max_acceleration"] = res.maxima.acceleration;
  out["max_jerk"] = res.maxima.jerk;
  std::cout.precision(17);
  std::cout << out.dump(1) << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  json in;
  try {
    if (argc > 1) {
      std::ifstream f(argv[1]);
      if (!f) return fail("invalid_input", std::string("cannot open ") + argv[1], 2);
      in = json::parse(f);
    } else {
      in = json::parse(std::cin);
    }
  } catch (const std::exception& e) {
    return fail("invalid_input", std::string("unreadable JSON: ") + e.what(), 2);
  }
  try {
    return run(in);
  } catch (const InputError& e) {
    return fail("invalid_input", e.message, 1);
  } catch (const json::exception& e) {
    return fail("invalid_input", std::string("bad field type: ") + e.what(), 1);
  }
}
