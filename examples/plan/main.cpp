// flytrap-plan: the CHOMP planner and the path -> trajectory pipeline, JSON in, JSON out.
//
//   flytrap-plan [input.json | -] [--dat PREFIX]
//
// Input (keys other than start/goal optional):
//   {"start":[x,y,z], "goal":[x,y,z], "num_points":100,
//    "obstacles":[{"center":[x,y,z], "radius":R, "velocity":[vx,vy,vz], "half_height":H}],
//    "bounds":{"x":[min,max], "y":[min,max], "z":[min,max]},
//    "weights":[1,5,10,15], "f_v":4, "margin":0.5, "margin_ratio":0.3,
//    "max_iterations":1000, "time_budget_s":1.0}
// `radius` is the physical radius of the body (half_height defaults to radius); the planner's
// cost radius is radius + max(margin, margin_ratio * radius) (defaults 0.5 m and 0.3).
// Output:
//   {"status":"ok"|..., "solver_status":..., "message":..., "iterations":..., "escalations":...,
//    "costs":{"smoothness":..,"obstacle":..,"boundary":..,"altitude":..,"total":..},
//    "weights":[...], "min_clearance":..., "clearances":[...], "path":[[x,y,z],...],
//    "trajectory":{"status":..., "segment_times":[...], "duration":..., "waypoints":[[..],..],
//                  "max_speed":..., "max_acceleration":..., "min_clearance":..., "stretch":...}}
// "status" is "ok" only when the returned path, including the straight pieces between its
// points, clears every physical body and stays inside the bounds. Bad input: {"status":
// "invalid_input", "error": "..."} and exit code 2. A planned path that is not ok: exit code 1.
// --dat PREFIX also writes PREFIX_path.dat, PREFIX_traj.dat, PREFIX_obstacles.dat and
// PREFIX_closest.dat (gnuplot data; see plot_moving_target.sh).

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "flytrap/planning/planning.hpp"

namespace fc = flytrap::chomp;
using json = nlohmann::json;

namespace {

struct InputError {
  std::string what;
};

Eigen::Vector3d vec3(const json& j, const char* name) {
  if (!j.is_array() || j.size() != 3) throw InputError{std::string(name) + " must be [x, y, z]"};
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k) {
    if (!j[k].is_number()) throw InputError{std::string(name) + " must contain numbers"};
    v(k) = j[k].get<double>();
    if (!std::isfinite(v(k))) throw InputError{std::string(name) + " is not finite"};
  }
  return v;
}

double number(const json& j, const char* name) {
  if (!j.is_number()) throw InputError{std::string(name) + " must be a number"};
  const double v = j.get<double>();
  if (!std::isfinite(v)) throw InputError{std::string(name) + " is not finite"};
  return v;
}

json vec_json(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

int emit_error(const std::string& msg) {
  json out = {{"status", "invalid_input"}, {"error", msg}};
  std::cout << out.dump(2) << std::endl;
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string input_path = "-", dat_prefix;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << "usage: flytrap-plan [input.json | -] [--dat PREFIX]\n"
                   "Reads a planning problem as JSON (stdin by default), writes the result as "
                   "JSON to stdout. See docs/planning.md.\n";
      return 0;
    }
    if (a == "--dat") {
      if (i + 1 >= argc) return emit_error("--dat needs a prefix");
      dat_prefix = argv[++i];
    } else {
      input_path = a;
    }
  }
  json in;
  try {
    if (input_path == "-") {
      in = json::parse(std::cin);
    } else {
      std::ifstream f(input_path);
      if (!f) return emit_error("cannot open " + input_path);
      in = json::parse(f);
    }
  } catch (const std::exception& e) {
    return emit_error(std::string("JSON parse error: ") + e.what());
  }

  fc::PaperPlannerSettings ps;
  ps.chomp.time_budget_s = 1.0;
  fc::TrajectoryPipelineSettings ts;
  Eigen::Vector3d start, goal;
  std::vector<fc::Obstacle> obstacles;
  fc::Bounds bounds;
  try {
    if (!in.is_object()) throw InputError{"input must be a JSON object"};
    static const char* known[] = {"start",   "goal",         "num_points",     "obstacles",
                                  "bounds",  "weights",      "f_v",            "margin",
                                  "margin_ratio", "max_iterations", "time_budget_s"};
    for (auto it = in.begin(); it != in.end(); ++it) {
      bool ok = false;
      for (const char* k : known) ok |= it.key() == k;
      if (!ok) throw InputError{"unknown key \"" + it.key() + "\""};
    }
    if (!in.contains("start") || !in.contains("goal")) throw InputError{"start and goal are required"};
    start = vec3(in["start"], "start");
    goal = vec3(in["goal"], "goal");
    if (in.contains("num_points")) {
      if (!in["num_points"].is_number_integer()) throw InputError{"num_points must be an integer"};
      const long n = in["num_points"].get<long>();
      if (n < 3 || n > 100000) throw InputError{"num_points must be in [3, 100000]"};
      ps.chomp.num_points = static_cast<int>(n);
    }
    if (in.contains("weights")) {
      const json& w = in["weights"];
      if (!w.is_array() || w.size() != 4) throw InputError{"weights must be [w1, w2, w3, w4]"};
      for (int k = 0; k < 4; ++k) {
        ps.chomp.weights[k] = number(w[k], "weights");
        if (ps.chomp.weights[k] < 0.0) throw InputError{"weights must be >= 0"};
      }
    }
    if (in.contains("margin")) ps.margin = number(in["margin"], "margin");
    if (in.contains("margin_ratio")) ps.margin_ratio = number(in["margin_ratio"], "margin_ratio");
    if (ps.margin < 0.0 || ps.margin_ratio < 0.0) throw InputError{"margin must be >= 0"};
    if (in.contains("f_v")) {
      ts.plan.f_v = number(in["f_v"], "f_v");
      if (ts.plan.f_v <= 0.0) throw InputError{"f_v must be > 0"};
    }
    if (in.contains("max_iterations")) {
      if (!in["max_iterations"].is_number_integer() || in["max_iterations"].get<long>() < 0)
        throw InputError{"max_iterations must be a non-negative integer"};
      ps.chomp.max_iterations = static_cast<int>(in["max_iterations"].get<long>());
    }
    if (in.contains("time_budget_s")) ps.chomp.time_budget_s = number(in["time_budget_s"], "time_budget_s");
    if (in.contains("obstacles")) {
      const json& obs = in["obstacles"];
      if (!obs.is_array()) throw InputError{"obstacles must be an array"};
      if (obs.size() > static_cast<std::size_t>(fc::kMaxObstacles))
        throw InputError{"at most " + std::to_string(fc::kMaxObstacles) + " obstacles"};
      for (const json& o : obs) {
        if (!o.is_object() || !o.contains("center") || !o.contains("radius"))
          throw InputError{"each obstacle needs center and radius"};
        for (auto it = o.begin(); it != o.end(); ++it)
          if (it.key() != "center" && it.key() != "radius" && it.key() != "velocity" &&
              it.key() != "half_height")
            throw InputError{"unknown obstacle key \"" + it.key() + "\""};
        fc::Obstacle ob;
        ob.center = vec3(o["center"], "obstacle center");
        ob.radius = number(o["radius"], "obstacle radius");
        if (ob.radius <= 0.0) throw InputError{"obstacle radius must be > 0"};
        if (o.contains("velocity")) ob.velocity = vec3(o["velocity"], "obstacle velocity");
        if (o.contains("half_height")) {
          ob.half_height = number(o["half_height"], "obstacle half_height");
          if (ob.half_height <= 0.0) throw InputError{"obstacle half_height must be > 0"};
        }
        obstacles.push_back(ob);
      }
    }
    if (in.contains("bounds")) {
      const json& b = in["bounds"];
      if (!b.is_object()) throw InputError{"bounds must be an object with x, y, z"};
      const char* axes[] = {"x", "y", "z"};
      for (auto it = b.begin(); it != b.end(); ++it)
        if (it.key() != "x" && it.key() != "y" && it.key() != "z")
          throw InputError{"unknown bounds key \"" + it.key() + "\""};
      for (int k = 0; k < 3; ++k) {
        if (!b.contains(axes[k])) continue;
        const json& r = b[axes[k]];
        if (!r.is_array() || r.size() != 2) throw InputError{std::string("bounds.") + axes[k] + " must be [min, max]"};
        bounds.lower(k) = number(r[0], "bounds");
        bounds.upper(k) = number(r[1], "bounds");
        if (bounds.lower(k) > bounds.upper(k))
          throw InputError{std::string("bounds.") + axes[k] + ": min > max"};
      }
    }
    if (flytrap::Result r = ps.chomp.validate(); !r) throw InputError{r.message.c_str()};
  } catch (const InputError& e) {
    return emit_error(e.what);
  } catch (const std::exception& e) {
    return emit_error(e.what());
  }

  fc::PaperTrajectoryPlanner planner(ps, ts);
  const auto& tr = planner.plan(start, goal, obstacles, bounds);
  const auto& r = planner.path_result();
  if (r.status == flytrap::Status::InvalidInput) return emit_error(r.message.c_str());

  // "ok": usable solver status, every body cleared by the polygonal path, every point in bounds.
  bool in_bounds = true;
  for (Eigen::Index i = 0; i < r.path.cols(); ++i) in_bounds &= bounds.contains(r.path.col(i));
  const bool clear = r.num_obstacles == 0 || r.min_clearance_all >= 0.0;
  const bool ok = flytrap::usable(r.status) && clear && in_bounds && r.path.allFinite();
  std::string status = ok ? "ok" : std::string(flytrap::to_string(r.status));
  if (!ok && flytrap::usable(r.status)) status = clear ? "out_of_bounds" : "collision";

  json out;
  out["status"] = status;
  out["solver_status"] = std::string(flytrap::to_string(r.status));
  out["message"] = r.message.c_str();
  out["iterations"] = r.iterations;
  out["escalations"] = r.escalations;
  out["solve_time_s"] = r.solve_time_s;
  const char* names[] = {"smoothness", "obstacle", "boundary", "altitude"};
  json costs;
  for (int k = 0; k < 4; ++k) costs[names[k]] = r.term_costs[k];
  costs["total"] = r.cost;
  out["costs"] = costs;
  out["weights"] = json::array({r.weights[0], r.weights[1], r.weights[2], r.weights[3]});
  out["min_clearance"] = r.num_obstacles == 0 ? json(nullptr) : json(r.min_clearance_all);
  json clear_list = json::array();
  for (int j = 0; j < r.num_obstacles; ++j) clear_list.push_back(r.min_clearance[j]);
  out["clearances"] = clear_list;
  out["goal_clamped"] = r.goal_clamped;
  json path = json::array();
  for (Eigen::Index i = 0; i < r.path.cols(); ++i) path.push_back(vec_json(r.path.col(i)));
  out["path"] = path;
  json traj;
  traj["status"] = std::string(tr.status == flytrap::Status::Ok ? "ok" : flytrap::to_string(tr.status));
  traj["message"] = tr.message.c_str();
  json st = json::array();
  for (double t : tr.plan.segment_times) st.push_back(t);
  traj["segment_times"] = st;
  traj["duration"] = tr.duration;
  json wps = json::array();
  for (Eigen::Index i = 0; i < tr.waypoints.cols(); ++i) wps.push_back(vec_json(tr.waypoints.col(i)));
  traj["waypoints"] = wps;
  traj["max_speed"] = tr.plan.maxima.speed;
  traj["max_acceleration"] = tr.plan.maxima.acceleration;
  traj["stretch"] = tr.plan.stretch;
  traj["min_clearance"] =
      std::isfinite(tr.min_clearance) ? json(tr.min_clearance) : json(nullptr);
  traj["f_v"] = ts.plan.f_v;
  out["trajectory"] = traj;
  std::cout << out.dump(2) << std::endl;

  if (!dat_prefix.empty()) {
    // Path points with their planned times; trajectory samples; obstacle positions over time.
    const auto& set = planner.path_planner().obstacles();
    std::ofstream fp(dat_prefix + "_path.dat"), ft(dat_prefix + "_traj.dat"),
        fo(dat_prefix + "_obstacles.dat");
    fp << "# x y z t\n";
    const double ds = fc::path_spacing(r.path.cols());
    for (Eigen::Index i = 0; i < r.path.cols(); ++i)
      fp << r.path(0, i) << ' ' << r.path(1, i) << ' ' << r.path(2, i) << ' '
         << set.timing.time_at(static_cast<double>(i) * ds) << '\n';
    ft << "# t x y z\n";
    const int n = 400;
    for (int k = 0; tr.duration > 0.0 && k <= n; ++k) {
      const double t = tr.duration * k / n;
      const Eigen::Vector3d p = tr.plan.trajectory.evaluate(t);
      ft << t << ' ' << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
    }
    // For each obstacle: its body outline (circle of the physical radius) at 6 times over the
    // trajectory; blocks separated by blank lines, columns x y t.
    fo << "# x y t (circle outlines of the physical radius)\n";
    for (const fc::Obstacle& o : obstacles)
      for (int k = 0; k <= 5; ++k) {
        const double t = tr.duration * k / 5.0;
        const Eigen::Vector3d c = o.position(t);
        for (int a = 0; a <= 48; ++a) {
          const double th = 2.0 * M_PI * a / 48.0;
          fo << c.x() + o.radius * std::cos(th) << ' ' << c.y() + o.radius * std::sin(th) << ' '
             << t << '\n';
        }
        fo << "\n\n";
      }
    // Closest approach of the trajectory to each body: interceptor and body centre at that time.
    std::ofstream fc_(dat_prefix + "_closest.dat");
    fc_ << "# t x y z (interceptor)  cx cy cz (body centre)  clearance\n";
    for (const fc::Obstacle& o : obstacles) {
      double best = std::numeric_limits<double>::infinity(), tb = 0.0;
      for (int k = 0; tr.duration > 0.0 && k <= 4000; ++k) {
        const double t = tr.duration * k / 4000;
        const double d = fc::cylinder_signed_distance(tr.plan.trajectory.evaluate(t) - o.position(t),
                                                      o.radius, o.body_half_height());
        if (d < best) best = d, tb = t;
      }
      const Eigen::Vector3d p = tr.plan.trajectory.evaluate(tb), c = o.position(tb);
      fc_ << tb << ' ' << p.transpose() << ' ' << c.transpose() << ' ' << best << '\n';
    }
  }
  return ok ? 0 : 1;
}
