// flytrap-track: closed-loop simulation of the attitude-command quadrotor model under the NMPC
// at 100 Hz on a named scenario; prints one JSON object.
//
//   flytrap-track --scenario circle8_r25 [--solver rti|sqp|ipopt|nlopt] [--tilt-limit DEG]
//                 [--duration S]
//                 [--wind SPEC] [--mass-change FRACTION@TIME] [--external-accel AX,AY,AZ]
//                 [--observer on|off]                          (disturbances: issue 6 sections)
//
// Structure (for extensions such as disturbances and an observer):
//   Scenario      the reference p, v, a at time t, and the settling time of the metrics
//   Plant         the simulated vehicle: the model plus disturbance hooks (true external
//                 acceleration and thrust scale, `Plant::disturbance`) stepped at 100 Hz
//   ParamSource   what the controller believes about the disturbance: fills the OCP's per-node
//                 parameters before each solve. Today: nominal ("no observer"). An observer
//                 plugs in here (update from the measured state and the applied input).
//   Controller    one of RtiSolver (rti: prepare + feedback; sqp: solve) / Ipopt / NLopt
//   Metrics       position errors after settling, tilt, input violation, failures, solve times
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "flytrap/control/rti_solver.hpp"
#include "flytrap/core/stats.hpp"
#include "flytrap/core/time.hpp"
// ---- issue 6: disturbances and observer (begin) ----------------------------------------------
#include "flytrap/control/disturbance_ekf.hpp"
#include "flytrap/sim/wind.hpp"
// ---- issue 6 (end) ----------------------------------------------------------------------------

#if defined(FLYTRAP_HAS_IPOPT) && __has_include("flytrap/backends/ipopt/nmpc_ipopt.hpp")
#include "flytrap/backends/ipopt/nmpc_ipopt.hpp"
#define FLYTRAP_TRACK_IPOPT 1
#endif
#if defined(FLYTRAP_HAS_NLOPT) && __has_include("flytrap/backends/nlopt/nmpc_nlopt.hpp")
#include "flytrap/backends/nlopt/nmpc_nlopt.hpp"
#define FLYTRAP_TRACK_NLOPT 1
#endif

namespace {

using namespace flytrap::nmpc;
using State = RtiSolver::State;
using Input = RtiSolver::Input;
using Param = TrackingOcp::Param;

constexpr double kControlPeriod = 0.01;  // 100 Hz

// ---- scenarios -------------------------------------------------------------------------------
struct Scenario {
  std::string name;
  double settle_s = 10.0;
  double default_duration_s = 30.0;
  NodeReference (*ref)(double t) = nullptr;
};

NodeReference step5(double) {
  NodeReference r;
  r.p << 5.0, 0.0, 0.0;
  return r;
}

template <int R10>  // radius in decimetres
NodeReference circle8(double t) {
  const double R = R10 / 10.0, w = 8.0 / R;
  NodeReference r;
  r.p << R * std::cos(w * t), R * std::sin(w * t), 0.0;
  r.v << -R * w * std::sin(w * t), R * w * std::cos(w * t), 0.0;
  r.a << -R * w * w * std::cos(w * t), -R * w * w * std::sin(w * t), 0.0;
  return r;
}

// Lemniscate of Gerono, x = A sin(wt), y = A/2 sin(2wt), peak speed 8 m/s (at the crossing).
NodeReference lemniscate8(double t) {
  const double A = 20.0, w = 8.0 / (std::sqrt(2.0) * A);
  NodeReference r;
  r.p << A * std::sin(w * t), 0.5 * A * std::sin(2 * w * t), 0.0;
  r.v << A * w * std::cos(w * t), A * w * std::cos(2 * w * t), 0.0;
  r.a << -A * w * w * std::sin(w * t), -2 * A * w * w * std::sin(2 * w * t), 0.0;
  return r;
}

const Scenario kScenarios[] = {
    {"step5", 5.0, 15.0, &step5},
    {"circle8_r25", 10.0, 30.0, &circle8<250>},
    {"circle8_r10", 10.0, 30.0, &circle8<100>},
    {"lemniscate8", 10.0, 40.0, &lemniscate8},
};

// ---- issue 6: disturbances and observer (begin) ----------------------------------------------
// What acts on the plant: wind through the airframe's drag (sim::WindModel + sim::AeroDrag), a
// constant external acceleration, and a mass step. truth() gives the plant's [a_ext, s] for the
// next control period (it advances the wind by dt at the vehicle).
//   --wind calm | constant:VX,VY,VZ | dryden-light | dryden-moderate | gust:T0,DUR,AX,AY,AZ
//          (combine with '+', e.g. dryden-moderate+constant:3,0,0+gust:5,2,4,0,0)
//   --mass-change FRACTION@TIME   mass *= 1 + FRACTION from TIME on (thrust scale 1/(1+FRACTION))
//   --external-accel AX,AY,AZ     constant, m/s^2, world
struct Disturbances {
  std::string wind_spec = "calm";
  flytrap::sim::WindSettings wind = flytrap::sim::WindSettings::calm();
  bool wind_on = false;
  flytrap::sim::WindModel wind_model;
  flytrap::sim::AeroDrag drag{};
  Eigen::Vector3d external = Eigen::Vector3d::Zero();
  double mass_fraction = 0.0, mass_time = 0.0;

  Param truth(double t, const State& x, double dt) {
    Param w = QuadrotorModel<double>::nominal_params();
    w.head<3>() = external;
    if (wind_on) {
      const Eigen::Vector3d& air = wind_model.step(dt, x.head<3>(), x.segment<3>(3));
      w.head<3>() += drag.acceleration(air - x.segment<3>(3));
    }
    if (t >= mass_time - 1e-12) w(3) = 1.0 / (1.0 + mass_fraction);
    return w;
  }
};

bool parse_list(const std::string& s, double* v, int n) {
  std::size_t pos = 0;
  for (int i = 0; i < n; ++i) {
    const std::size_t end = i + 1 < n ? s.find(',', pos) : s.size();
    if (end == std::string::npos) return false;
    const std::string item = s.substr(pos, end - pos);
    char* e = nullptr;
    v[i] = std::strtod(item.c_str(), &e);
    if (item.empty() || *e != '\0' || !std::isfinite(v[i])) return false;
    pos = end + 1;
  }
  return pos >= s.size();
}

bool parse_wind(const std::string& spec, Disturbances& d) {
  flytrap::sim::WindSettings w = flytrap::sim::WindSettings::calm();
  std::size_t pos = 0;
  while (pos <= spec.size()) {
    const std::size_t end = std::min(spec.find('+', pos), spec.size());
    const std::string part = spec.substr(pos, end - pos);
    double v[5];
    if (part == "calm") {
    } else if (part == "dryden-light" || part == "dryden-moderate") {
      const auto p = part == "dryden-light" ? flytrap::sim::WindSettings::dryden_light()
                                             : flytrap::sim::WindSettings::dryden_moderate();
      w.dryden = p.dryden;
    } else if (part.rfind("constant:", 0) == 0 && parse_list(part.substr(9), v, 3)) {
      w.mean += Eigen::Vector3d(v[0], v[1], v[2]);
    } else if (part.rfind("gust:", 0) == 0 && parse_list(part.substr(5), v, 5) && v[1] > 0.0) {
      if (!w.add_gust({v[0], v[1], Eigen::Vector3d(v[2], v[3], v[4])})) return false;
    } else {
      return false;
    }
    pos = end + 1;
  }
  if (!w.validate()) return false;
  d.wind_spec = spec;
  d.wind = w;
  d.wind_on = spec != "calm";
  return static_cast<bool>(d.wind_model.set_settings(w));
}
// ---- issue 6 (end) ----------------------------------------------------------------------------

// ---- plant: the model with disturbance hooks -------------------------------------------------
struct Plant {
  QuadrotorModel<double> model;
  State x = State::Zero();
  /// True disturbance acting on the vehicle: [a_ext (3, world, m/s^2), thrust scale].
  /// Hooks for --wind / --mass-change / --external-accel: set (or make time-varying) here.
  Param disturbance = QuadrotorModel<double>::nominal_params();
  void step(const Input& u, double dt) { x = model.step(x, u, disturbance, dt); }
  /// Measured state (perfect today; measurement noise would go here).
  State measure() const { return x; }
};

// ---- what the controller believes about the disturbance --------------------------------------
// Plug-in point for an observer (--observer): update() sees the measurement and the applied
// input every control period; estimate() is written into the OCP's per-node parameters.
struct ParamSource {
  Param estimate_ = QuadrotorModel<double>::nominal_params();
  // ---- issue 6: the disturbance EKF behind --observer on (begin) -----------------------------
  // update(t, y, u): u was applied over [t, t + dt], y is measured at t + dt.
  bool enabled = false;
  DisturbanceEkf ekf;
  Input last_u = Input::Zero();
  double nees_sum = 0.0;
  long nees_count = 0;
  void update(double t, const State& measured, const Input& applied) {
    last_u = applied;
    if (!enabled) return;
    ekf.set_command(t, applied);
    Odometry z;
    z.t = t + kControlPeriod;
    z.p = measured.head<3>();
    z.v = measured.segment<3>(3);
    z.rpy = measured.segment<3>(6);
    ekf.update(z);
    estimate_ = ekf.params();
  }
  /// NEES of [a_ext, s] against the plant's truth (4 dof), averaged by the caller.
  void record_nees(const Param& truth) {
    if (!enabled || !ekf.initialized()) return;
    const double n = ekf.nees_disturbance(truth.head<3>(), truth(3));
    if (std::isfinite(n)) {
      nees_sum += n;
      ++nees_count;
    }
  }
  // ---- issue 6 (end) -------------------------------------------------------------------------
  const Param& estimate() const { return estimate_; }
};

// ---- issue 6: equivalent acceleration a + (s - 1) T (z_B - R D R^T v) (begin) -----------------
Eigen::Vector3d equivalent_acceleration(const QuadrotorParams& q, const Param& w, double T, const State& x) {
  const Eigen::Matrix3d R = flytrap::rotation_from_euler(x(6), x(7), x(8));
  const Eigen::Vector3d dir = R.col(2) - R * q.drag.cwiseProduct(R.transpose() * x.segment<3>(3));
  return w.head<3>() + (w(3) - 1.0) * T * dir;
}
// ---- issue 6 (end) ----------------------------------------------------------------------------

// ---- controllers -----------------------------------------------------------------------------
struct Controller {
  virtual ~Controller() = default;
  virtual const RtiInfo& control(const State& x) = 0;
};

struct RtiController final : Controller {
  RtiSolver solver;
  bool sqp;
  RtiController(const TrackingOcp& ocp, bool sqp_mode) : solver(ocp), sqp(sqp_mode) {}
  const RtiInfo& control(const State& x) override {
    if (solver.initialized()) solver.prepare();
    return sqp ? solver.solve(x) : solver.feedback(x);
  }
};

#ifdef FLYTRAP_TRACK_IPOPT
struct IpoptController final : Controller {
  IpoptOcpSolver solver;
  std::vector<State> xs;
  std::vector<Input> us;
  bool warm = false;
  int N;
  explicit IpoptController(const TrackingOcp& ocp) : solver(ocp, IpoptSettings{}), N(ocp.horizon()) {}
  const RtiInfo& control(const State& x) override {
    const RtiInfo& info = warm ? solver.solve(x, xs.data(), us.data()) : solver.solve(x);
    if (flytrap::usable(info.status)) {
      xs.assign(solver.states(), solver.states() + N + 1);
      us.assign(solver.inputs(), solver.inputs() + N);
      warm = true;
    }
    return info;
  }
};
#endif

#ifdef FLYTRAP_TRACK_NLOPT
struct NloptController final : Controller {
  NloptOcpSolver solver;
  std::vector<Input> us;
  bool warm = false;
  int N;
  explicit NloptController(const TrackingOcp& ocp) : solver(ocp, NloptSettings{}), N(ocp.horizon()) {}
  const RtiInfo& control(const State& x) override {
    const RtiInfo& info = warm ? solver.solve(x, us.data()) : solver.solve(x);
    if (flytrap::usable(info.status)) {
      us.assign(solver.inputs(), solver.inputs() + N);
      warm = true;
    }
    return info;
  }
};
#endif

int usage(const char* msg) {
  std::fprintf(stderr,
               "flytrap-track: %s\nusage: flytrap-track --scenario step5|circle8_r25|circle8_r10|lemniscate8"
               " [--solver rti|sqp|ipopt|nlopt] [--tilt-limit DEG] [--duration S]\n"
               // issue 6
               "       [--wind calm|constant:VX,VY,VZ|dryden-light|dryden-moderate|gust:T0,DUR,AX,AY,AZ (join with +)]\n"
               "       [--mass-change FRACTION@TIME] [--external-accel AX,AY,AZ] [--observer on|off]\n",
               msg);
  return 2;
}

bool parse_double(const char* s, double* out) {
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_name, solver_name = "rti";
  double tilt_deg = -1.0, duration = -1.0;
  Disturbances dist;       // issue 6
  bool observer = false;   // issue 6
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--scenario" && has_value) scenario_name = argv[++i];
    else if (a == "--solver" && has_value) solver_name = argv[++i];
    else if (a == "--tilt-limit" && has_value) {
      if (!parse_double(argv[++i], &tilt_deg) || tilt_deg <= 0.0 || tilt_deg >= 90.0)
        return usage("--tilt-limit must be a number of degrees in (0, 90)");
    } else if (a == "--duration" && has_value) {
      if (!parse_double(argv[++i], &duration) || duration <= 0.0 || duration > 3600.0)
        return usage("--duration must be a number of seconds in (0, 3600]");
    // ---- issue 6 flags (begin) ----
    } else if (a == "--wind" && has_value) {
      if (!parse_wind(argv[++i], dist)) return usage("--wind: calm, constant:VX,VY,VZ, dryden-light, dryden-moderate, gust:T0,DUR,AX,AY,AZ (joined with +)");
    } else if (a == "--mass-change" && has_value) {
      const std::string v = argv[++i];
      const std::size_t at = v.find('@');
      if (at == std::string::npos || !parse_double(v.substr(0, at).c_str(), &dist.mass_fraction) ||
          !parse_double(v.substr(at + 1).c_str(), &dist.mass_time) || dist.mass_fraction <= -0.9 ||
          dist.mass_fraction > 4.0 || dist.mass_time < 0.0)
        return usage("--mass-change FRACTION@TIME: FRACTION in (-0.9, 4], TIME >= 0 s");
    } else if (a == "--external-accel" && has_value) {
      double v[3];
      if (!parse_list(argv[++i], v, 3)) return usage("--external-accel AX,AY,AZ (m/s^2)");
      dist.external = Eigen::Vector3d(v[0], v[1], v[2]);
    } else if (a == "--observer" && has_value) {
      const std::string v = argv[++i];
      if (v != "on" && v != "off") return usage("--observer on|off");
      observer = v == "on";
    // ---- issue 6 flags (end) ----
    } else if (a == "--help" || a == "-h") {
      usage("help");
      return 0;
    } else if (a[0] != '-' && scenario_name.empty()) scenario_name = a;
    else return usage(("unknown or incomplete argument '" + a + "'").c_str());
  }
  const Scenario* sc = nullptr;
  for (const Scenario& s : kScenarios)
    if (s.name == scenario_name) sc = &s;
  if (!sc) return usage(("unknown scenario '" + scenario_name + "'").c_str());
  if (duration < 0.0) duration = sc->default_duration_s;

  TrackingOcp ocp(20, 0.1, QuadrotorParams::reference());
  if (tilt_deg > 0.0) ocp.set_tilt_limit(tilt_deg * M_PI / 180.0);

  std::unique_ptr<Controller> ctl;
  if (solver_name == "rti" || solver_name == "sqp") {
    ctl = std::make_unique<RtiController>(ocp, solver_name == "sqp");
  } else if (solver_name == "ipopt") {
#ifdef FLYTRAP_TRACK_IPOPT
    ctl = std::make_unique<IpoptController>(ocp);
#else
    return usage("this build has no Ipopt backend");
#endif
  } else if (solver_name == "nlopt") {
#ifdef FLYTRAP_TRACK_NLOPT
    ctl = std::make_unique<NloptController>(ocp);
#else
    return usage("this build has no NLopt backend");
#endif
  } else {
    return usage(("unknown solver '" + solver_name + "'").c_str());
  }

  Plant plant;
  plant.model = ocp.model;
  {  // start hovering at the reference's initial position
    const NodeReference r0 = sc->ref(0.0);
    plant.x.head<3>() = r0.p;
    if (sc->name == "step5") plant.x.head<3>().setZero();
  }
  ParamSource belief;
  // ---- issue 6 (begin) ----
  belief.enabled = observer;
  {
    DisturbanceEkfSettings es;
    es.vehicle = ocp.model.params;
    belief.ekf.set_settings(es);
  }
  dist.wind_model.reset(1);
  Param truth = QuadrotorModel<double>::nominal_params();
  // ---- issue 6 (end) ----

  const int steps = static_cast<int>(std::lround(duration / kControlPeriod));
  std::vector<double> times_us;
  times_us.reserve(static_cast<std::size_t>(steps));
  double sum2 = 0.0, max_err = 0.0, final_err = 0.0, max_tilt = 0.0, max_viol = 0.0;
  int n_err = 0, failures = 0;
  for (int i = 0; i <= steps; ++i) {
    const double t = i * kControlPeriod;
    const State y = plant.measure();
    const double e = (y.head<3>() - sc->ref(t).p).norm();
    final_err = e;
    if (t >= sc->settle_s - 1e-9) {
      sum2 += e * e;
      ++n_err;
      max_err = std::max(max_err, e);
    }
    if (i == steps) break;
    // references and believed parameters for the horizon starting now
    ocp.set_all_params(belief.estimate());
    for (int k = 0; k < ocp.horizon(); ++k) ocp.set_reference(k, sc->ref(t + k * ocp.dt));
    ocp.set_terminal_reference(sc->ref(t + ocp.horizon() * ocp.dt));
    flytrap::Stopwatch watch;
    const RtiInfo& info = ctl->control(y);
    times_us.push_back(watch.elapsed_us());
    if (!flytrap::usable(info.status)) ++failures;
    const Input u = info.u;
    for (int j = 0; j < 3; ++j) max_viol = std::max({max_viol, u(j) - ocp.u_max(j), ocp.u_min(j) - u(j)});
    plant.disturbance = truth = dist.truth(t, plant.x, kControlPeriod);  // issue 6
    plant.step(u, kControlPeriod);
    belief.update(t, plant.measure(), u);
    belief.record_nees(truth);  // issue 6
    max_tilt = std::max(max_tilt, std::acos(std::clamp(std::cos(plant.x(6)) * std::cos(plant.x(7)), -1.0, 1.0)));
  }

  nlohmann::json out;
  out["scenario"] = sc->name;
  out["solver"] = solver_name;
  out["duration_s"] = duration;
  out["settle_s"] = sc->settle_s;
  out["tilt_limit_deg"] = ocp.u_max(0) * 180.0 / M_PI;
  out["rms_position_error_m"] = n_err > 0 ? std::sqrt(sum2 / n_err) : 0.0;
  out["max_position_error_m"] = max_err;
  out["final_position_error_m"] = final_err;
  out["max_tilt_deg"] = max_tilt * 180.0 / M_PI;
  out["max_input_violation"] = max_viol;
  out["solver_failures"] = failures;
  out["solve_time_us"] = {{"median", times_us.empty() ? 0.0 : flytrap::quantile(times_us, 0.5)},
                          {"p99", times_us.empty() ? 0.0 : flytrap::quantile(times_us, 0.99)},
                          {"max", times_us.empty() ? 0.0 : *std::max_element(times_us.begin(), times_us.end())}};
  // ---- issue 6 keys (begin) ----
  {
    out["wind"] = dist.wind_spec;
    out["external_accel"] = {dist.external.x(), dist.external.y(), dist.external.z()};
    out["mass_change"] = {{"fraction", dist.mass_fraction}, {"time_s", dist.mass_time}};
    out["observer"] = observer ? "on" : "off";
    const double T = belief.last_u(2);
    const Eigen::Vector3d est = equivalent_acceleration(ocp.model.params, belief.estimate(), T, plant.x);
    const Eigen::Vector3d tru = equivalent_acceleration(ocp.model.params, truth, T, plant.x);
    // the final estimate as the equivalent acceleration relative to the nominal model (m/s^2)
    out["disturbance_estimate"] = {est.x(), est.y(), est.z()};
    out["disturbance_truth"] = {tru.x(), tru.y(), tru.z()};
    if (belief.nees_count > 0)
      out["observer_nees"] = belief.nees_sum / static_cast<double>(belief.nees_count);
    else
      out["observer_nees"] = nullptr;
  }
  // ---- issue 6 keys (end) ----
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}
