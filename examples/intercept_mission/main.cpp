// flytrap-mission: one command flies the whole MBZIRC 2020 Challenge 1 mission in the closed-loop
// simulator (search, follow, catch, deliver, land; balloons), prints a summary, writes logs and
// plots, and runs seeded Monte Carlo campaigns in parallel.
//
//   flytrap-mission                                  # default scenario, seed 1, summary
//   flytrap-mission --seed 7 --target-speed 8 --wind light --out run7
//   flytrap-mission --trials 100 --jobs 2 --target-speed 8 --wind light --json
//   flytrap-mission --trials 300 --jobs 2 --set target_keepout_max_climb=0 --set intercept.lead_time=0.09 --json
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "flytrap/core/stats.hpp"
#include "flytrap/mission/mission.hpp"
#include "flytrap/mission/settings_json.hpp"
#include "flytrap/sim/scenario_json.hpp"

using namespace flytrap;
using flytrap::mission::MissionRunner;
using flytrap::mission::TrialResult;

namespace {

struct Options {
  std::string scenario;
  std::uint64_t seed = 1;
  bool seed_set = false;
  double target_speed = -1;
  std::string wind;
  double duration = 300.0;
  bool duration_set = false;
  std::string task = "ball";
  int trials = 1;
  int jobs = 1;
  std::string out;
  bool json = false;
  bool quiet = false;
  std::string controller = "nmpc";
  double max_wall = 120.0;
  std::string strategy = "chase";
  std::string ball_model = "point";
  bool end_at_catch = false;
  std::string settings;                                  ///< --settings FILE
  std::vector<std::pair<std::string, std::string>> sets;  ///< --set KEY=VALUE, in order
  bool print_settings = false;
};

void usage(FILE* f) {
  std::fprintf(f,
               "usage: flytrap-mission [--scenario FILE] [--seed N] [--target-speed V]\n"
               "                       [--wind calm|light|moderate] [--duration S] [--task ball|balloons|both]\n"
               "                       [--trials N --jobs J] [--out DIR] [--json] [--controller nmpc|pid]\n"
               "                       [--max-wall S] [--quiet] [--strategy chase|intercept] [--end-at-catch]\n"
               "                       [--ball-model point|pendulum] [--settings FILE] [--set KEY=VALUE]...\n"
               "                       [--print-settings]\n"
               "  --scenario FILE   scenario JSON (default: built-in defaults = examples/scenarios/default.json)\n"
               "  --seed N          seed of the (first) trial (default 1 or the scenario's)\n"
               "  --target-speed V  target speed for the whole trial [m/s] (default: the scenario's 8 then 5)\n"
               "  --wind W          calm | light | moderate (default: the scenario's)\n"
               "  --duration S      trial length in simulated seconds (default 300; the last 40 s are\n"
               "                    kept for delivering and landing)\n"
               "  --task T          ball | balloons | both (default ball)\n"
               "  --trials N        Monte Carlo campaign of N seeded trials (seeds seed .. seed+N-1)\n"
               "  --jobs J          parallel worker threads for the campaign (default 1)\n"
               "  --out DIR         write CSV logs and gnuplot PNG plots to DIR\n"
               "  --json            print one JSON object instead of the text summary\n"
               "  --controller C    nmpc (default) | pid (the cascaded PD adapter)\n"
               "  --max-wall S      end a trial that uses more wall time than this (default 120)\n"
               "  --strategy S      chase (default, the paper's) | intercept (predictive, on the learned figure eight)\n"
               "  --ball-model M    ball estimate: point (default, constant acceleration) | pendulum (swings under the target)\n"
               "  --end-at-catch    end each trial at the catch (no delivery and landing; for campaigns)\n"
               "  --settings FILE   mission settings JSON (the flight software's tuning; keys as --print-settings)\n"
               "  --set KEY=VALUE   one mission setting, after --settings (repeatable), e.g.\n"
               "                    --set intercept.lead_time=0.09 --set target_keepout_max_climb=inf\n"
               "  --print-settings  print every mission setting with its value (JSON) and exit\n");
}

bool parse(int argc, char** argv, Options& o, std::string& err) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto need = [&](const char* name) -> const char* {
      if (i + 1 >= argc) {
        err = std::string(name) + " needs a value";
        return nullptr;
      }
      return argv[++i];
    };
    auto num = [&](const char* name, double lo, double hi, double& out) {
      const char* v = need(name);
      if (!v) return false;
      char* end = nullptr;
      out = std::strtod(v, &end);
      if (end == v || *end != '\0' || !std::isfinite(out) || out < lo || out > hi) {
        err = std::string(name) + ": '" + v + "' is not a number in [" + std::to_string(lo) + ", " +
              std::to_string(hi) + "]";
        return false;
      }
      return true;
    };
    double x = 0;
    if (a == "--help" || a == "-h") {
      usage(stdout);
      std::exit(0);
    } else if (a == "--scenario") {
      const char* v = need("--scenario");
      if (!v) return false;
      o.scenario = v;
    } else if (a == "--seed") {
      if (!num("--seed", 0, 4e18, x)) return false;
      o.seed = static_cast<std::uint64_t>(x);
      o.seed_set = true;
    } else if (a == "--target-speed") {
      if (!num("--target-speed", 0.0, 20.0, x)) return false;
      o.target_speed = x;
    } else if (a == "--wind") {
      const char* v = need("--wind");
      if (!v) return false;
      o.wind = v;
      if (o.wind != "calm" && o.wind != "light" && o.wind != "moderate") {
        err = "--wind: '" + o.wind + "' is not calm, light or moderate";
        return false;
      }
    } else if (a == "--duration") {
      if (!num("--duration", 1.0, 1e5, x)) return false;
      o.duration = x;
      o.duration_set = true;
    } else if (a == "--task") {
      const char* v = need("--task");
      if (!v) return false;
      o.task = v;
      if (o.task != "ball" && o.task != "balloons" && o.task != "both") {
        err = "--task: '" + o.task + "' is not ball, balloons or both";
        return false;
      }
    } else if (a == "--trials") {
      if (!num("--trials", 1, 100000, x)) return false;
      o.trials = static_cast<int>(x);
    } else if (a == "--jobs") {
      if (!num("--jobs", 1, 256, x)) return false;
      o.jobs = static_cast<int>(x);
    } else if (a == "--out") {
      const char* v = need("--out");
      if (!v) return false;
      o.out = v;
    } else if (a == "--json") {
      o.json = true;
    } else if (a == "--quiet") {
      o.quiet = true;
    } else if (a == "--controller") {
      const char* v = need("--controller");
      if (!v) return false;
      o.controller = v;
      if (o.controller != "nmpc" && o.controller != "pid") {
        err = "--controller: '" + o.controller + "' is not nmpc or pid";
        return false;
      }
    } else if (a == "--ball-model") {
      const char* v = need("--ball-model");
      if (v == nullptr) return false;
      o.ball_model = v;
      if (o.ball_model != "pendulum" && o.ball_model != "point") {
        err = "--ball-model: '" + o.ball_model + "' is not pendulum or point";
        return false;
      }
    } else if (a == "--strategy") {
      const char* v = need("--strategy");
      if (!v) return false;
      o.strategy = v;
      if (o.strategy != "chase" && o.strategy != "intercept") {
        err = "--strategy: '" + o.strategy + "' is not chase or intercept";
        return false;
      }
    } else if (a == "--settings") {
      const char* v = need("--settings");
      if (!v) return false;
      o.settings = v;
    } else if (a == "--set") {
      const char* v = need("--set");
      if (!v) return false;
      const std::string kv = v;
      const std::size_t eq = kv.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == kv.size()) {
        err = "--set: '" + kv + "' is not KEY=VALUE (e.g. intercept.lead_time=0.09)";
        return false;
      }
      o.sets.emplace_back(kv.substr(0, eq), kv.substr(eq + 1));
    } else if (a == "--print-settings") {
      o.print_settings = true;
    } else if (a == "--end-at-catch") {
      o.end_at_catch = true;
    } else if (a == "--max-wall") {
      if (!num("--max-wall", 1, 1e5, x)) return false;
      o.max_wall = x;
    } else {
      err = "unknown option '" + a + "' (see --help)";
      return false;
    }
  }
  return true;
}

/// Why a missed attempt ended, for logs: the plan ran its course ("completed"), the ball estimate
/// went stale ("stale"), the strategy found no plan ("no_plan"), or the FSM left CATCH_BALL for
/// another reason ("left_state").
const char* attempt_end(const mission::AttemptRecord& a) {
  if (a.after_pass) return "caught_after_pass";
  if (a.caught) return "caught";
  return a.end == mission::PlanEnd::Running ? "left_state" : mission::to_string(a.end).data();
}

nlohmann::json trial_json(const TrialResult& r) {
  nlohmann::json j;
  j["seed"] = r.seed;
  j["caught"] = r.caught;
  j["delivered"] = r.delivered;
  j["end_reason"] = r.end_reason;
  j["sim_time_s"] = r.sim_time_s;
  j["first_detection_s"] = r.first_detection_s;
  j["catch_time_s"] = r.catch_time_s;
  j["capture_relative_speed_mps"] = r.caught ? nlohmann::json(r.capture_relative_speed) : nlohmann::json(nullptr);
  j["time_to_catch_s"] = r.time_to_catch_s;
  j["attempts"] = r.attempts;
  j["min_target_clearance_m"] = r.min_target_clearance;
  j["collisions"] = r.collisions;
  j["pole_collisions"] = r.pole_collisions;
  j["tether_contacts"] = r.tether_contacts;
  j["geofence_violations"] = r.geofence_violations;
  j["peak_speed_mps"] = r.peak_speed;
  j["min_ball_distance_m"] = r.min_ball_distance;
  j["balloons_total"] = r.balloons_total;
  j["balloons_popped"] = r.balloons_popped;
  j["realtime_factor"] = r.realtime_factor;
  j["solve_time_mean_us"] = r.solve_time_mean_us;
  j["solve_time_p99_us"] = r.solve_time_p99_us;
  j["solve_time_max_us"] = r.solve_time_max_us;
  j["controller_failures"] = r.controller_failures;
  j["estimator_restarts"] = r.estimator_restarts;
  j["path_fits"] = r.path_fits;
  j["path_fits_accepted"] = r.path_fits_accepted;
  const mission::FitRejections& fr = r.path_fit_rejections;
  j["path_fit_rejections"] = {{"rms", fr.rms},           {"max_distance", fr.max_distance},
                              {"coverage", fr.coverage}, {"phase_rms", fr.phase_rms},
                              {"outliers", fr.outliers}, {"non_finite", fr.non_finite},
                              {"other", fr.other}};
  nlohmann::json att = nlohmann::json::array();
  for (const auto& a : r.attempt_log) {
    att.push_back({{"start_s", a.start_s}, {"end_s", a.end_s}, {"caught", a.caught}, {"kind", a.chase ? "chase" : "intercept"},
                   {"min_ball_distance_m", a.min_ball_distance}, {"relative_speed_mps", a.relative_speed},
                   {"closest_along_cross_vertical_m", {a.along, a.cross, a.vertical}},
                   {"estimate_error_along_cross_vertical_m", {a.est_along, a.est_cross, a.est_vertical}},
                   {"estimate_age_s", a.est_age},
                   {"tracking_error_along_cross_vertical_m", {a.track_along, a.track_cross, a.track_vertical}},
                   {"start_tracking_error_m", a.start_track_error},
                   {"start_relative_speed_mps", a.start_rel_speed},
                   {"start_target_accel_mps2", a.start_target_accel},
                   {"start_peak_accel_ahead_mps2", a.start_peak_accel_ahead},
                   {"start_turn_forecast_mps2", a.start_turn_forecast},
                   {"max_target_accel_mps2", a.max_target_accel},
                   {"plan_error_along_cross_vertical_m", {a.plan_along, a.plan_cross, a.plan_vertical}},
                   {"reference_lag_along_cross_vertical_m", {a.lag_along, a.lag_cross, a.lag_vertical}},
                   {"start_velocity_error_along_cross_vertical_mps", {a.vel_start_along, a.vel_start_cross, a.vel_start_vertical}},
                   {"closest_velocity_error_along_cross_vertical_mps", {a.vel_along, a.vel_cross, a.vel_vertical}},
                   {"rms_velocity_error_along_cross_vertical_mps", {a.vel_rms_along, a.vel_rms_cross, a.vel_rms_vertical}},
                   {"ended_stale", a.end == mission::PlanEnd::Stale},
                   {"end_reason", attempt_end(a)}});
    if (const mission::AttemptPlanStats& ps = a.plan_stats; ps.reported) {
      const auto& rj = ps.last_rejections;
      const auto& rr = ps.replan_rejections;
      att.back()["planner"] = {
          {"plans", ps.plans},
          {"aborts", ps.aborts},
          {"last_abort", ps.last_abort},
          {"replans_failed", ps.replans_failed},
          {"plan_failures", ps.plan_failures},
          {"first_plan_s", std::isfinite(ps.first_plan_s) ? nlohmann::json(ps.first_plan_s) : nlohmann::json(nullptr)},
          {"last_failure_rejections",
           {{"arena", rj[0]}, {"solve", rj[1]}, {"limits", rj[2]}, {"clearance", rj[3]}, {"below", rj[4]}}},
          {"replan_failure_rejections",
           {{"arena", rr[0]}, {"solve", rr[1]}, {"limits", rr[2]}, {"clearance", rr[3]}, {"below", rr[4]},
            {"other", rr[5]}}}};
    }
  }
  j["attempt_log"] = att;
  return j;
}

// ---- logs and plots --------------------------------------------------------------------------
const char* kPlotScript = R"GP(# flytrap-mission plots (gnuplot), written by the app to --out DIR
# usage: gnuplot -e "dir='DIR'" plot_mission.gp    (reads DIR/trajectory.csv)
if (!exists("dir")) dir = "."
f = dir."/trajectory.csv"
set datafile separator ","
set terminal pngcairo size 1200,700 noenhanced font "Sans,11"
set key outside right top
set grid
set output dir."/top_view.png"
set title "Top view (x-y)"
set xlabel "x [m]"; set ylabel "y [m]"
set size ratio -1
plot f u 11:12 w l lw 1 lc rgb "#888888" t "target UAV", \
     f u 14:15 w l lw 1 lc rgb "#e69f00" t "ball", \
     f u 4:5 w l lw 2 lc rgb "#0072b2" t "interceptor"
set size noratio
set output dir."/side_view.png"
set title "Side view (x-z)"
set xlabel "x [m]"; set ylabel "z [m]"
plot f u 11:13 w l lw 1 lc rgb "#888888" t "target UAV", \
     f u 14:16 w l lw 1 lc rgb "#e69f00" t "ball", \
     f u 4:6 w l lw 2 lc rgb "#0072b2" t "interceptor"
set output dir."/ball_distance.png"
set title "Distance ball - gripper, FSM state as coloured bands"
set xlabel "t [s]"; set ylabel "distance [m]"
set logscale y
set yrange [0.05:200]
set style fill transparent solid 0.25 noborder
set boxwidth 0.05 absolute
set palette maxcolors 12
set palette defined (0 "#cccccc", 1 "#999999", 2 "#56b4e9", 3 "#009e73", 4 "#f0e442", 5 "#d55e00", 6 "#cc79a7", 7 "#0072b2", 8 "#e69f00", 9 "#000000", 10 "#777777", 11 "#444444")
set cbrange [-0.5:11.5]
set cbtics ("START" 0, "TAKE_OFF" 1, "SEARCH" 2, "FOLLOW_LR" 3, "FOLLOW_SR" 4, "CATCH" 5, "DELIVER" 6, "SEARCH_BLN" 7, "APPROACH_BLN" 8, "BURST" 9, "LAND" 10, "DONE" 11)
plot f u 1:(200):3 w boxes lc palette notitle, \
     f u 1:($19 > 0 ? $19 : 0.05) w l lw 2 lc rgb "#000000" t "ball distance"
unset logscale y
unset colorbox
set yrange [*:*]
set output dir."/speed.png"
set title "Speed"
set xlabel "t [s]"; set ylabel "[m/s]"
plot f u 1:10 w l lw 2 lc rgb "#0072b2" t "interceptor", \
     f u 1:(sqrt($23**2+$24**2+$25**2)) w l lw 1 lc rgb "#888888" t "target UAV"
set output dir."/solve_times.png"
set title "Controller (NMPC) time per call"
set xlabel "t [s]"; set ylabel "[us]"
plot f u 1:21 w l lw 1 lc rgb "#d55e00" t "solve time"
# interception (the catch attempts): fitted figure eight, predicted and actual ball, planned and
# flown path; CATCH_BALL samples only (state_id 5) for the planned / flown / predicted curves.
# The app sets attempts=0 for a run without any (these plots would have no points).
if (!exists("attempts")) attempts = 1
if (attempts > 0) {
c = dir."/curve.csv"
set output dir."/intercept_top.png"
set title "Interception, top view: fitted curve, predicted vs actual ball, planned vs flown (catch attempts)"
set xlabel "x [m]"; set ylabel "y [m]"
set size ratio -1
plot c u 1:2 w l lw 1 dt 2 lc rgb "#555555" t "fitted figure eight (target)", \
     f u ($3==5?$14:1/0):15 w l lw 2 lc rgb "#e69f00" t "ball (actual)", \
     f u ($3==5 && $35==1?$32:1/0):33 w l lw 1 dt 3 lc rgb "#d55e00" t "ball (predicted)", \
     f u ($3==5?$29:1/0):30 w l lw 2 dt 2 lc rgb "#009e73" t "planned CoM", \
     f u ($3==5?$4:1/0):5 w l lw 2 lc rgb "#0072b2" t "flown CoM"
set size noratio
set output dir."/intercept_time.png"
set title "Interception: height and ball-gripper distance over the catch attempts"
set xlabel "t [s]"; set ylabel "z [m]"
set y2label "distance [m]"; set y2tics; set ytics nomirror
plot f u 1:($3==5?$16:1/0) w l lw 2 lc rgb "#e69f00" t "ball z (actual)", \
     f u 1:($3==5 && $35==1?$34:1/0) w l lw 1 dt 3 lc rgb "#d55e00" t "ball z (predicted)", \
     f u 1:($3==5?$31+0.30:1/0) w l lw 2 dt 2 lc rgb "#009e73" t "planned gripper z", \
     f u 1:($3==5?$6+0.30:1/0) w l lw 2 lc rgb "#0072b2" t "flown gripper z", \
     f u 1:($3==5?$19:1/0) axes x1y2 w l lw 1 lc rgb "#000000" t "ball - gripper distance"
}
)GP";

bool write_logs(const std::string& dir, const MissionRunner& m, std::string& err) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    err = "--out: cannot create '" + dir + "': " + ec.message();
    return false;
  }
  std::ofstream f(dir + "/trajectory.csv");
  if (!f) {
    err = "--out: cannot write '" + dir + "/trajectory.csv'";
    return false;
  }
  f << "t,state,state_id,x,y,z,vx,vy,vz,speed,tx,ty,tz,bx,by,bz,ex,ey,ball_distance,clearance,solve_us,"
       "ball_est_valid,tvx,tvy,tvz,refx,refy,refz,planx,plany,planz,pbx,pby,pbz,debug_valid,bex,bey,bez,"
       "rvx,rvy,rvz,gx,gy,gz,tex,tey,tez,tsig,ceil,ez,tage\n";
  const auto& L = m.log();
  for (std::size_t i = 0; i < L.size(); ++i) {
    const auto& s = L[i];
    Eigen::Vector3d tv = Eigen::Vector3d::Zero();
    if (i > 0) tv = (s.target - L[i - 1].target) / std::max(1e-6, s.t - L[i - 1].t);
    char line[768];
    std::snprintf(line, sizeof line,
                  "%.3f,%s,%d,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.4f,%.3f,"
                  "%.1f,%d,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%d,%.3f,%.3f,%.3f,"
                  "%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f\n",
                  s.t, std::string(mission::to_string(s.state)).c_str(), static_cast<int>(s.state), s.interceptor.x(),
                  s.interceptor.y(), s.interceptor.z(), s.interceptor_velocity.x(), s.interceptor_velocity.y(),
                  s.interceptor_velocity.z(), s.speed, s.target.x(), s.target.y(), s.target.z(), s.ball.x(), s.ball.y(),
                  s.ball.z(), s.estimate.x(), s.estimate.y(), s.ball_distance, s.target_clearance, s.solve_time_us,
                  s.ball_estimate_valid ? 1 : 0, tv.x(), tv.y(), tv.z(), s.reference.x(), s.reference.y(),
                  s.reference.z(), s.planned.x(), s.planned.y(), s.planned.z(), s.predicted_ball.x(),
                  s.predicted_ball.y(), s.predicted_ball.z(), s.debug_valid ? 1 : 0, s.ball_estimate.x(),
                  s.ball_estimate.y(), s.ball_estimate.z(), s.reference_velocity.x(), s.reference_velocity.y(),
                  s.reference_velocity.z(), s.goal.x(), s.goal.y(), s.goal.z(), s.target_estimate.x(),
                  s.target_estimate.y(), s.target_estimate.z(), s.target_estimate_sigma, s.ceiling,
                  s.estimate.z(), s.target_estimate_age);
    f << line;
  }
  f.close();
  {
    std::ofstream c(dir + "/curve.csv");  // the learned figure eight (intercept strategy), else empty
    c << "x,y,z\n";
    if (const auto* is = m.intercept(); is != nullptr && is->learner().last_fit().perimeter > 0) {
      const auto& fit = is->learner().last_fit();
      for (int k = 0; k <= 720; ++k) {
        const Eigen::Vector3d p = fit.curve.point(2.0 * M_PI * k / 720.0);
        c << p.x() << ',' << p.y() << ',' << p.z() << '\n';
      }
    }
  }
  {
    std::ofstream g(dir + "/plot_mission.gp");
    g << kPlotScript;
  }
  const bool any_attempt = std::any_of(L.begin(), L.end(), [](const auto& s) { return s.state == mission::State::CATCH_BALL; });
  const std::string cmd = "gnuplot -e \"dir='" + dir + "'; attempts=" + (any_attempt ? "1" : "0") + "\" \"" + dir +
                          "/plot_mission.gp\" 2>" + dir + "/gnuplot.log";
  if (std::system(cmd.c_str()) != 0) {
    err = "gnuplot failed (see " + dir + "/gnuplot.log); the CSV log is written";
    return false;
  }
  return true;
}

void print_summary(const TrialResult& r, const sim::Scenario& sc, const char* strategy) {
  std::printf("\nflytrap-mission summary (seed %llu, target %.1f m/s, wind %s, strategy %s)\n",
              static_cast<unsigned long long>(r.seed), sc.target.speed_fast, sim::to_string(sc.wind.preset), strategy);
  std::printf("  result                 : %s (%s, %.1f s simulated)\n", r.caught ? "BALL CAUGHT" : "not caught",
              r.end_reason.c_str(), r.sim_time_s);
  std::printf("  delivered              : %s\n", r.delivered ? "yes" : "no");
  std::printf("  first detection        : %s\n", r.first_detection_s >= 0 ? (std::to_string(r.first_detection_s) + " s").c_str() : "none");
  if (r.caught)
    std::printf("  catch                  : at %.1f s, %.1f s after the first detection\n", r.catch_time_s, r.time_to_catch_s);
  std::printf("  attempts               : %d (%d missed)\n", r.attempts, r.misses);
  for (const auto& a : r.attempt_log)
    std::printf("    %6.1f - %6.1f s  %-9s %-10s closest %.2f m (along %+.2f cross %+.2f vert %+.2f; estimate error %+.2f %+.2f %+.2f)"
                " at %.2f m/s relative\n",
                a.start_s, a.end_s, a.chase ? "chase" : "intercept", a.caught ? "caught" : attempt_end(a), a.caught ? 0.0 : a.min_ball_distance, a.along,
                a.cross, a.vertical, a.est_along, a.est_cross, a.est_vertical, a.relative_speed);
  std::printf("  min distance to target : %.2f m (hull to body; <0 is a collision), collisions %d, tether contacts %d\n",
              r.min_target_clearance, r.collisions, r.tether_contacts);
  std::printf("  pole collisions        : %d\n", r.pole_collisions);
  std::printf("  geofence violations    : %d\n", r.geofence_violations);
  std::printf("  peak speed             : %.1f m/s\n", r.peak_speed);
  std::printf("  balloons popped        : %d of %d\n", r.balloons_popped, r.balloons_total);
  std::printf("  controller             : %ld calls, mean %.0f us, p99 %.0f us, max %.0f us, %ld fallbacks\n",
              r.controller_calls, r.solve_time_mean_us, r.solve_time_p99_us, r.solve_time_max_us, r.controller_failures);
  std::printf("  estimator restarts     : %d\n", r.estimator_restarts);
  std::printf("  path fits accepted     : %d of %d\n", r.path_fits_accepted, r.path_fits);
  if (r.path_fits > r.path_fits_accepted) {
    const mission::FitRejections& fr = r.path_fit_rejections;
    std::printf("  path fits failing      : rms %d, max distance %d, coverage %d, phase rms %d, outliers %d, other %d\n",
                fr.rms, fr.max_distance, fr.coverage, fr.phase_rms, fr.outliers, fr.non_finite + fr.other);
  }
  std::printf("  real-time factor       : %.1fx (%.1f s wall)\n", r.realtime_factor, r.wall_time_s);
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  std::string err;
  if (!parse(argc, argv, o, err)) {
    std::fprintf(stderr, "flytrap-mission: %s\n", err.c_str());
    usage(stderr);
    return 2;
  }
  sim::Scenario sc;
  if (!o.scenario.empty()) {
    if (Result r = sim::load_scenario_file(o.scenario, sc); !r) {
      std::fprintf(stderr, "flytrap-mission: %s\n", r.message.c_str());
      return 2;
    }
  }
  if (o.seed_set || o.scenario.empty()) sc.seed = o.seed;
  if (o.target_speed >= 0) sc.target.speed_fast = sc.target.speed_slow = o.target_speed;
  if (!o.wind.empty())
    sc.wind.preset = o.wind == "calm" ? sim::WindPreset::Calm : o.wind == "light" ? sim::WindPreset::Light
                                                                              : sim::WindPreset::Moderate;
  if (o.duration_set || o.scenario.empty()) sc.duration = o.duration;
  if (Result r = sim::validate(sc); !r) {
    std::fprintf(stderr, "flytrap-mission: scenario: %s\n", r.message.c_str());
    return 2;
  }
  mission::MissionSettings ms;
  ms.task = o.task == "ball" ? mission::Task::Ball : o.task == "balloons" ? mission::Task::Balloons : mission::Task::Both;
  ms.controller = o.controller == "pid" ? mission::ControllerKind::Pid : mission::ControllerKind::Nmpc;
  ms.max_wall_s = o.max_wall;
  ms.strategy = o.strategy == "intercept" ? mission::InterceptStrategy::Intercept : mission::InterceptStrategy::Chase;
  ms.ball_model = o.ball_model == "point" ? mission::BallModel::ConstantAcceleration : mission::BallModel::Pendulum;
  ms.end_at_catch = o.end_at_catch;
  // the tuning: a settings file, then each --set in order (the flags above own the mode switches)
  nlohmann::json settings_set = nlohmann::json::object();  // what the command line changed, echoed in --json
  if (!o.settings.empty()) {
    Result r = flytrap::detail::read_json_file(o.settings, "settings file", settings_set);
    if (r) r = mission::load_mission_settings(settings_set, ms);
    if (!r) {
      std::fprintf(stderr, "flytrap-mission: %s\n", r.message.c_str());
      return 2;
    }
  }
  for (const auto& [key, value] : o.sets)
    if (Result r = mission::set_mission_setting(key, value, ms, &settings_set); !r) {
      std::fprintf(stderr, "flytrap-mission: --set %s=%s: %s\n", key.c_str(), value.c_str(), r.message.c_str());
      return 2;
    }
  if (o.print_settings) {
    std::printf("%s\n", mission::mission_settings_to_json(ms).dump(2).c_str());
    return 0;
  }
  if (sc.duration <= ms.landing_reserve)
    std::fprintf(stderr,
                 "flytrap-mission: warning: a %g s trial leaves no time for the task: the last %g s "
                 "(landing_reserve) are kept for delivering and landing, so the vehicle lands at once\n",
                 sc.duration, ms.landing_reserve);

  if (o.trials == 1) {
    auto runner = std::make_unique<MissionRunner>();
    if (Result r = runner->setup(sc, ms); !r) {
      std::fprintf(stderr, "flytrap-mission: %s\n", r.message.c_str());
      return 2;
    }
    const bool tty_progress = !o.json && !o.quiet;
    runner->run([&](const MissionRunner& m) {
      if (!tty_progress) return;
      std::fprintf(stderr, "\r  t = %6.1f s  %-18s  ball distance %7.2f m  attempts %d   ", m.time(),
                   std::string(mission::to_string(m.state())).c_str(), m.ball_distance(), m.context().attempts);
      std::fflush(stderr);
    });
    if (tty_progress) std::fprintf(stderr, "\n");
    const TrialResult& r = runner->result();
    std::string plot_err;
    bool plots_ok = true;
    if (!o.out.empty()) plots_ok = write_logs(o.out, *runner, plot_err);
    if (o.json) {
      nlohmann::json j;
      j["trials"] = 1;
      j["strategy"] = o.strategy;
      j["caught"] = r.caught ? 1 : 0;
      j["trial_success_rate"] = r.caught ? 1.0 : 0.0;
      j["attempts"] = r.attempts;
      j["attempt_success_rate"] = r.attempts > 0 ? (r.caught ? 1.0 : 0.0) / r.attempts : 0.0;
      j["median_time_to_catch_s"] = r.caught ? nlohmann::json(r.time_to_catch_s) : nlohmann::json(nullptr);
      j["p90_time_to_catch_s"] = r.caught ? nlohmann::json(r.time_to_catch_s) : nlohmann::json(nullptr);
      j["collisions"] = r.collisions;
      j["geofence_violations"] = r.geofence_violations;
      j["balloons_popped"] = r.balloons_popped;
      j["realtime_factor"] = r.realtime_factor;
      j["settings"] = settings_set;
      j["per_trial"] = nlohmann::json::array({trial_json(r)});
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      print_summary(r, sc, o.strategy.c_str());
      if (!o.out.empty())
        std::printf("  logs and plots         : %s%s\n", o.out.c_str(), plots_ok ? "" : (" (" + plot_err + ")").c_str());
    }
    if (!plots_ok) std::fprintf(stderr, "flytrap-mission: %s\n", plot_err.c_str());
    return 0;
  }

  // ---- campaign ------------------------------------------------------------------------------
  std::vector<TrialResult> results(static_cast<std::size_t>(o.trials));
  std::vector<std::string> errors(static_cast<std::size_t>(o.trials));
  std::atomic<int> next{0}, done{0};
  std::mutex print_mutex;
  Stopwatch wall;
  auto worker = [&] {
    auto runner = std::make_unique<MissionRunner>();
    for (int i = next++; i < o.trials; i = next++) {
      sim::Scenario s = sc;
      s.seed = sc.seed + static_cast<std::uint64_t>(i);
      if (Result r = runner->setup(s, ms); !r) {
        errors[static_cast<std::size_t>(i)] = r.message.c_str();
        results[static_cast<std::size_t>(i)].seed = s.seed;
        results[static_cast<std::size_t>(i)].end_reason = std::string("setup: ") + r.message.c_str();
      } else {
        results[static_cast<std::size_t>(i)] = runner->run();
      }
      const int d = ++done;
      if (!o.json && !o.quiet) {
        std::lock_guard<std::mutex> lock(print_mutex);
        std::fprintf(stderr, "\r  %d / %d trials done   ", d, o.trials);
        std::fflush(stderr);
      }
    }
  };
  std::vector<std::thread> pool;
  for (int j = 0; j < std::min(o.jobs, o.trials); ++j) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  if (!o.json && !o.quiet) std::fprintf(stderr, "\n");
  const double wall_s = wall.elapsed_s();
  int caught = 0, attempts = 0, collisions = 0, violations = 0, popped = 0, ended = 0, tether = 0, poles = 0;
  double sim_total = 0;
  std::vector<double> ttc, miss, vrel;
  std::vector<double> miss_abs[3], est_abs[3], trk_abs[3], plan_abs[3], lag_abs[3];
  std::vector<double> vel_abs[3], vel_rms[3];  // ball-velocity error: misses at closest; rms, all attempts
  // misses by the closest approach (the gross ones never came near the ball) and by why they ended
  int miss_by_closest[4] = {0, 0, 0, 0};
  std::map<std::string, int> miss_by_end = {{"completed", 0}, {"stale", 0}, {"no_plan", 0}, {"left_state", 0}};
  // when attempts come: the first after the first detection, the next after each miss [s]
  std::vector<double> first_attempt, gap_after_miss;
  int kind_attempts[2] = {0, 0}, kind_caught[2] = {0, 0};  // chase, intercept
  for (const auto& r : results) {
    if (!r.attempt_log.empty() && r.first_detection_s >= 0)
      first_attempt.push_back(r.attempt_log.front().start_s - r.first_detection_s);
    for (std::size_t k = 0; k + 1 < r.attempt_log.size(); ++k)
      if (!r.attempt_log[k].caught && !r.attempt_log[k + 1].after_pass)  // a lucky catch is not a new attempt
        gap_after_miss.push_back(r.attempt_log[k + 1].start_s - r.attempt_log[k].end_s);
    caught += r.caught;
    attempts += r.attempts;
    collisions += r.collisions;
    poles += r.pole_collisions;
    violations += r.geofence_violations;
    popped += r.balloons_popped;
    tether += r.tether_contacts;
    sim_total += r.sim_time_s;
    if (r.end_reason != "done" && r.end_reason != "time" && r.end_reason != "caught") ++ended;
    for (const auto& a : r.attempt_log) {
      ++kind_attempts[a.chase ? 0 : 1];
      kind_caught[a.chase ? 0 : 1] += a.caught;
      if (std::isfinite(a.vel_rms_along)) {
        vel_rms[0].push_back(a.vel_rms_along);
        vel_rms[1].push_back(a.vel_rms_cross);
        vel_rms[2].push_back(a.vel_rms_vertical);
      }
      if (a.caught) continue;
      if (std::isfinite(a.vel_along)) {
        vel_abs[0].push_back(std::abs(a.vel_along));
        vel_abs[1].push_back(std::abs(a.vel_cross));
        vel_abs[2].push_back(std::abs(a.vel_vertical));
      }
      miss.push_back(a.min_ball_distance);
      miss_abs[0].push_back(std::abs(a.along));
      miss_abs[1].push_back(std::abs(a.cross));
      miss_abs[2].push_back(std::abs(a.vertical));
      if (std::isfinite(a.est_along)) {
        est_abs[0].push_back(std::abs(a.est_along));
        est_abs[1].push_back(std::abs(a.est_cross));
        est_abs[2].push_back(std::abs(a.est_vertical));
      }
      trk_abs[0].push_back(std::abs(a.track_along));
      trk_abs[1].push_back(std::abs(a.track_cross));
      trk_abs[2].push_back(std::abs(a.track_vertical));
      if (std::isfinite(a.plan_along)) {
        plan_abs[0].push_back(std::abs(a.plan_along));
        plan_abs[1].push_back(std::abs(a.plan_cross));
        plan_abs[2].push_back(std::abs(a.plan_vertical));
        lag_abs[0].push_back(std::abs(a.lag_along));
        lag_abs[1].push_back(std::abs(a.lag_cross));
        lag_abs[2].push_back(std::abs(a.lag_vertical));
      }
      const double d = a.min_ball_distance;
      ++miss_by_closest[d < 0.3 ? 0 : d < 0.6 ? 1 : d < 2.0 ? 2 : 3];
      ++miss_by_end[attempt_end(a)];
    }
    if (r.caught && r.capture_relative_speed >= 0) vrel.push_back(r.capture_relative_speed);
    if (r.caught && r.time_to_catch_s >= 0) ttc.push_back(r.time_to_catch_s);
  }
  const int n = o.trials;
  const auto [tlo, thi] = wilson_interval(caught, n);
  const auto [alo, ahi] = wilson_interval(caught, attempts);
  const double med = quantile(ttc, 0.5), p90 = quantile(ttc, 0.9);
  const double rtf = wall_s > 0 ? sim_total / wall_s : 0;
  if (o.json) {
    nlohmann::json j;
    j["trials"] = n;
    j["strategy"] = o.strategy;
    j["ball_model"] = o.ball_model;
    j["caught"] = caught;
    j["trial_success_rate"] = static_cast<double>(caught) / n;
    j["trial_success_ci95"] = {tlo, thi};
    j["attempts"] = attempts;
    j["attempt_success_rate"] = attempts > 0 ? static_cast<double>(caught) / attempts : 0.0;
    j["attempt_success_ci95"] = {alo, ahi};
    j["median_time_to_catch_s"] = ttc.empty() ? nlohmann::json(nullptr) : nlohmann::json(med);
    j["p90_time_to_catch_s"] = ttc.empty() ? nlohmann::json(nullptr) : nlohmann::json(p90);
    auto q = [](const std::vector<double>& v, double p) {
      return v.empty() ? nlohmann::json(nullptr) : nlohmann::json(quantile(v, p));
    };
    j["median_capture_relative_speed_mps"] = q(vrel, 0.5);
    j["p90_capture_relative_speed_mps"] = q(vrel, 0.9);
    j["missed_attempts"] = static_cast<int>(miss.size());
    j["median_miss_distance_m"] = q(miss, 0.5);
    j["p90_miss_distance_m"] = q(miss, 0.9);
    j["miss_median_abs_along_cross_vertical_m"] = {q(miss_abs[0], 0.5), q(miss_abs[1], 0.5), q(miss_abs[2], 0.5)};
    j["miss_median_abs_estimate_error_along_cross_vertical_m"] = {q(est_abs[0], 0.5), q(est_abs[1], 0.5), q(est_abs[2], 0.5)};
    j["miss_median_abs_tracking_error_along_cross_vertical_m"] = {q(trk_abs[0], 0.5), q(trk_abs[1], 0.5), q(trk_abs[2], 0.5)};
    j["miss_median_abs_plan_error_along_cross_vertical_m"] = {q(plan_abs[0], 0.5), q(plan_abs[1], 0.5), q(plan_abs[2], 0.5)};
    j["miss_median_abs_reference_lag_along_cross_vertical_m"] = {q(lag_abs[0], 0.5), q(lag_abs[1], 0.5), q(lag_abs[2], 0.5)};
    j["miss_median_abs_velocity_error_along_cross_vertical_mps"] = {q(vel_abs[0], 0.5), q(vel_abs[1], 0.5), q(vel_abs[2], 0.5)};
    j["attempt_median_rms_velocity_error_along_cross_vertical_mps"] = {q(vel_rms[0], 0.5), q(vel_rms[1], 0.5), q(vel_rms[2], 0.5)};
    j["missed_attempts_by_closest_m"] = {{"under_0.3", miss_by_closest[0]}, {"0.3_to_0.6", miss_by_closest[1]},
                                         {"0.6_to_2", miss_by_closest[2]}, {"over_2", miss_by_closest[3]}};
    j["missed_attempts_by_end"] = miss_by_end;
    j["attempts_by_kind"] = {{"chase", {{"attempts", kind_attempts[0]}, {"caught", kind_caught[0]}}},
                             {"intercept", {{"attempts", kind_attempts[1]}, {"caught", kind_caught[1]}}}};
    j["median_first_attempt_after_detection_s"] = q(first_attempt, 0.5);
    j["median_gap_after_miss_s"] = q(gap_after_miss, 0.5);
    j["end_at_catch"] = o.end_at_catch;
    j["collisions"] = collisions;
    j["pole_collisions"] = poles;
    j["tether_contacts"] = tether;
    j["geofence_violations"] = violations;
    j["balloons_popped"] = popped;
    j["trials_ended_early"] = ended;
    j["realtime_factor"] = rtf;
    j["jobs"] = o.jobs;
    j["target_speed_mps"] = sc.target.speed_fast;
    j["wind"] = sim::to_string(sc.wind.preset);
    j["duration_s"] = sc.duration;
    j["settings"] = settings_set;
    nlohmann::json per = nlohmann::json::array();
    for (const auto& r : results) per.push_back(trial_json(r));
    j["per_trial"] = per;
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("\nflytrap-mission campaign (%s): %d trials (seeds %llu..%llu), target %.1f m/s, wind %s, %.0f s each\n",
                o.strategy.c_str(), n,
                static_cast<unsigned long long>(sc.seed), static_cast<unsigned long long>(sc.seed + n - 1),
                sc.target.speed_fast, sim::to_string(sc.wind.preset), sc.duration);
    std::printf("  %-6s %-7s %-8s %-10s %-9s %-6s %-8s %-6s %s\n", "seed", "caught", "attempts", "t_catch[s]", "clear[m]",
                "coll", "geofence", "tether", "end");
    for (const auto& r : results)
      std::printf("  %-6llu %-7s %-8d %-10s %-9.2f %-6d %-8d %-6d %s\n", static_cast<unsigned long long>(r.seed),
                  r.caught ? "yes" : "no", r.attempts, r.caught ? std::to_string(r.time_to_catch_s).substr(0, 6).c_str() : "-",
                  r.min_target_clearance, r.collisions, r.geofence_violations, r.tether_contacts, r.end_reason.c_str());
    std::printf("  ------------------------------------------------------------------------------\n");
    std::printf("  per trial    : %d / %d = %.1f %%  (95 %% Wilson %.1f - %.1f %%)\n", caught, n, 100.0 * caught / n,
                100 * tlo, 100 * thi);
    std::printf("  per attempt  : %d / %d = %.1f %%  (95 %% Wilson %.1f - %.1f %%)\n", caught, attempts,
                attempts ? 100.0 * caught / attempts : 0.0, 100 * alo, 100 * ahi);
    std::printf("  time to catch: median %.1f s, p90 %.1f s (from the first detection)\n", med, p90);
    std::printf("  attempts     : chase %d (%d caught), intercept %d (%d caught); the first a median %.1f s after the"
                " first detection, the next a median %.1f s after a miss\n",
                kind_attempts[0], kind_caught[0], kind_attempts[1], kind_caught[1], quantile(first_attempt, 0.5),
                quantile(gap_after_miss, 0.5));
    std::printf("  capture rel. speed: median %.2f m/s; missed attempts %zu, miss distance median %.2f m, p90 %.2f m\n",
                quantile(vrel, 0.5), miss.size(), quantile(miss, 0.5), quantile(miss, 0.9));
    std::printf("  misses, median |along|,|cross|,|vertical| [m]: closest %.2f %.2f %.2f; estimate error %.2f %.2f %.2f;"
                " tracking error %.2f %.2f %.2f\n",
                quantile(miss_abs[0], 0.5), quantile(miss_abs[1], 0.5), quantile(miss_abs[2], 0.5),
                quantile(est_abs[0], 0.5), quantile(est_abs[1], 0.5), quantile(est_abs[2], 0.5),
                quantile(trk_abs[0], 0.5), quantile(trk_abs[1], 0.5), quantile(trk_abs[2], 0.5));
    std::printf("  collisions %d, pole collisions %d, geofence violations %d, tether contacts %d, balloons popped %d, trials ended early %d\n",
                collisions, poles, violations, tether, popped, ended);
    std::printf("  real-time factor %.1fx over %d jobs (%.1f s wall)\n", rtf, o.jobs, wall_s);
  }
  if (!o.out.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.out, ec);
    std::ofstream f(o.out + "/campaign.csv");
    f << "seed,caught,attempts,time_to_catch_s,first_detection_s,min_target_clearance_m,collisions,geofence_violations,"
         "tether_contacts,balloons_popped,end_reason\n";
    for (const auto& r : results)
      f << r.seed << ',' << r.caught << ',' << r.attempts << ',' << r.time_to_catch_s << ',' << r.first_detection_s << ','
        << r.min_target_clearance << ',' << r.collisions << ',' << r.geofence_violations << ',' << r.tether_contacts << ','
        << r.balloons_popped << ',' << r.end_reason << '\n';
  }
  return 0;
}
