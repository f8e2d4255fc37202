#pragma once
// The NMPC controller a user calls at 100 Hz (paper Sec. "Motion Control System"): the
// disturbance EKF, the tracking OCP filled from a reference trajectory, the real-time solver and
// the yaw P law, in one object.
//
//   flytrap::nmpc::NmpcController ctrl(settings);                 // allocates everything here
//   flytrap::nmpc::CircleReference ref{.center = {0, 0, 10}, .radius = 25, .speed = 8};
//   each 10 ms:
//     const auto& out = ctrl.step(odometry, ref);                   // allocation-free
//     send(out.command.roll, out.command.pitch, out.command.yaw_rate, out.command.thrust);
//   between calls (optional, 100..400 Hz):  ctrl.observe(odometry);
//   on a mission state change:               ctrl.set_weights(WeightPreset::Aggressive);
//
// One call, at time t = odometry.t:
//  1. observer: DisturbanceEkf::update(odometry) (predicts with the commands it was given, then
//     corrects); its estimate w = [a_ext, s] (nominal when the observer is off);
//  2. OCP: for node k = 0..N-1 at t_k = t + k dt: params w_k = w, reference p, v and the
//     feed-forward attitude and thrust of a_ref (TrackingOcp::set_reference, at the vehicle's
//     current yaw: the model holds yaw constant over the horizon); terminal reference at t + N dt;
//  3. solver: RtiSolver::prepare() then feedback(x0), x0 = [p, v, roll, pitch, yaw] of the odometry
//     (one real-time iteration per call; the solver warm-starts from its shifted plan);
//  4. yaw: r = YawController::command(yaw, yaw_ref) (yaw_ref from the reference when it has one,
//     else the set-point of set_yaw_setpoint(), else the yaw at the first call);
//  5. the applied command goes back to the observer (it predicts with it until the next sample).
// Returns roll_ref, pitch_ref (rad), yaw rate (rad/s), thrust (N = T * mass; T is per nominal mass).
//
// Weight presets (the paper: aggressive in FOLLOW_SHORT_RANGE and CATCH_BALL, gentle elsewhere):
// both stage weights and their Riccati terminal weights are computed in the constructor, so
// switching is a copy (no allocation, no CARE solve).
//
// Failure handling: non-finite odometry -> the observer rejects it, the command is the last good
// command (or hover) and the status InvalidInput; a solver failure -> the solver's safe command
// (shifted previous plan or hover), status from the solver; a stale observer (no odometry
// accepted for its stale_timeout) is reported in `observer_status` = Stale. The command is
// always finite and inside the input box.

#include <Eigen/Core>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <stdexcept>
#include <string_view>

#include "flytrap/control/disturbance_ekf.hpp"
#include "flytrap/control/quadrotor_model.hpp"
#include "flytrap/control/reference.hpp"
#include "flytrap/control/rti_solver.hpp"
#include "flytrap/control/tracking_ocp.hpp"
#include "flytrap/control/yaw_controller.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::nmpc {

/// Named cost-weight presets.
enum class WeightPreset : unsigned char { Aggressive, Gentle };

constexpr std::string_view to_string(WeightPreset p) noexcept {
  return p == WeightPreset::Aggressive ? "aggressive" : "gentle";
}
/// Parse "aggressive" / "gentle"; false when the name is unknown.
inline bool parse_weight_preset(std::string_view name, WeightPreset& out) noexcept {
  if (name == "aggressive") { out = WeightPreset::Aggressive; return true; }
  if (name == "gentle") { out = WeightPreset::Gentle; return true; }
  return false;
}

struct NmpcControllerSettings {
  QuadrotorParams vehicle = QuadrotorParams::reference();
  int horizon = 20;               ///< N (paper: 20)
  double dt = 0.1;                ///< s, shooting interval (paper: 10 Hz prediction)
  double control_period = 0.01;   ///< s (paper: 100 Hz); sets the solver's warm-start shift
  RtiSettings solver{};
  DisturbanceEkfSettings observer{};  ///< its `vehicle` is overwritten by `vehicle`
  bool use_observer = true;
  YawControllerSettings yaw{};
  /// diag(Q (8), R (3)) of the presets. Aggressive: the reference weights. Gentle: half the
  /// position and velocity weights and three times the input weights (smaller accelerations).
  TrackingOcp::StageWeight aggressive_weights =
      (TrackingOcp::StageWeight() << 80, 80, 120, 80, 80, 100, 10, 10, 50, 50, 1).finished();
  TrackingOcp::StageWeight gentle_weights =
      (TrackingOcp::StageWeight() << 40, 40, 60, 40, 40, 50, 10, 10, 150, 150, 3).finished();
  WeightPreset initial_preset = WeightPreset::Aggressive;
  double max_state_age = 0.1;     ///< s: odometry older than this (vs `now`) is reported Stale

  [[nodiscard]] Result validate() const noexcept {
    if (auto r = vehicle.validate(); !r) return r;
    if (horizon < 1) return Result::error(Status::InvalidInput, "horizon = %d must be >= 1", horizon);
    if (auto r = first_error({check_positive(dt, "dt"), check_positive(control_period, "control_period"),
                              check_finite(aggressive_weights, "aggressive_weights"),
                              check_finite(gentle_weights, "gentle_weights"),
                              check_positive(max_state_age, "max_state_age"), solver.validate(),
                              yaw.validate()});
        !r)
      return r;
    if (control_period > dt)
      return Result::error(Status::InvalidInput, "control_period %g exceeds dt %g", control_period, dt);
    for (const auto* w : {&aggressive_weights, &gentle_weights}) {
      if ((w->array() < 0.0).any() || (w->tail<3>().array() <= 0.0).any())
        return Result::error(Status::InvalidInput, "preset weights must be >= 0 with R > 0");
    }
    DisturbanceEkfSettings o = observer;
    o.vehicle = vehicle;
    return o.validate();
  }
};

/// The command sent to the vehicle's attitude interface.
struct NmpcCommand {
  double roll = 0.0;      ///< roll reference, rad
  double pitch = 0.0;     ///< pitch reference, rad
  double yaw_rate = 0.0;  ///< rad/s
  double thrust = 0.0;    ///< N (T * vehicle.mass)
  Eigen::Vector3d u = Eigen::Vector3d::Zero();  ///< raw model input [roll_ref, pitch_ref, T (m/s^2)]
};

/// Outcome of one controller call.
struct NmpcOutput {
  Status status = Status::NotReady;     ///< Ok, MaxIterations, Timeout, or a failure
  Message message;
  NmpcCommand command;
  bool safe_command = false;            ///< the command is a fallback (see the header comment)
  Status observer_status = Status::NotReady;  ///< Ok, Rejected, InvalidInput, Stale, NotReady (off)
  double observer_nis = 0.0;            ///< NIS of this call's odometry update
  Eigen::Vector4d params = Eigen::Vector4d(0, 0, 0, 1);  ///< [a_ext, s] fed to the OCP
  Eigen::Vector3d equivalent_disturbance = Eigen::Vector3d::Zero();  ///< a + (s-1) T (z_B - R D R^T v), m/s^2
  RtiInfo solver;                       ///< the solver's report of this call
  double solve_time_s = 0.0;            ///< wall time of the whole call
  constexpr explicit operator bool() const noexcept { return usable(status); }
};

class NmpcController {
 public:
  using Model = QuadrotorModel<double>;
  using State = Model::State;
  using Input = Model::Input;

  /// Allocates the OCP and solver storage; throws std::invalid_argument on invalid settings.
  explicit NmpcController(const NmpcControllerSettings& settings = {})
      : settings_(checked(settings)),
        ocp_(settings_.horizon, settings_.dt, settings_.vehicle),
        solver_(ocp_, solver_settings(settings_)),
        ekf_(observer_settings(settings_)),
        yaw_(settings_.yaw) {
    preset_stage_[0] = settings_.aggressive_weights;
    preset_stage_[1] = settings_.gentle_weights;
    for (int i = 0; i < 2; ++i) {
      ocp_.stage_weight = preset_stage_[i];
      ocp_.update_terminal_weight();
      preset_terminal_[i] = ocp_.terminal_weight;
    }
    set_weights(settings_.initial_preset);
    reset();
  }

  NmpcController(const NmpcController&) = delete;  // the solver points into this object's OCP
  NmpcController& operator=(const NmpcController&) = delete;

  /// Forget the observer, the solver's plan, the yaw set-point and the last command.
  void reset() noexcept {
    ekf_.reset();
    ocp_.set_all_params(Model::nominal_params());
    solver_initialized_ = false;
    has_yaw_setpoint_ = false;
    last_good_ = hover_input(Model::nominal_params());
    output_ = NmpcOutput{};
    calls_ = 0;
    failures_ = 0;
  }

  /// Switch the cost weights (between calls; a copy, no allocation).
  void set_weights(WeightPreset p) noexcept {
    const int i = p == WeightPreset::Aggressive ? 0 : 1;
    ocp_.stage_weight = preset_stage_[i];
    ocp_.terminal_weight = preset_terminal_[i];
    preset_ = p;
  }
  [[nodiscard]] WeightPreset weights() const noexcept { return preset_; }

  /// Soft position bounds lo <= p <= hi (per axis; +-infinity leaves an axis or a side free) on
  /// every predicted node (1..N), the RTI solver's exact L1 penalty of weight rho per metre of
  /// violation (TrackingOcp::soft_lower/upper/weight): with rho above the bound's multiplier the
  /// plan keeps to it exactly, and a vehicle already outside is brought back before the
  /// reference is tracked. A ceiling under an obstacle then holds while the vehicle brakes, which
  /// the reference alone does not: at the tilt limit the tracking cost trades height for speed.
  /// rho = 0 turns them off; an axis without a finite bound is free. Between calls; no
  /// allocation. InvalidInput (nothing changed) for a NaN bound, lo > hi on an axis, or a
  /// negative or non-finite rho.
  Result set_position_bounds(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double rho) noexcept {
    const bool ok =
        !lo.hasNaN() && !hi.hasNaN() && (lo.array() <= hi.array()).all() && rho >= 0.0 && std::isfinite(rho);
    if (!ok)
      return Result::error(Status::InvalidInput,
                           "position bounds [%g %g %g] .. [%g %g %g] with weight %g: need lo <= hi and a finite weight >= 0",
                           lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z(), rho);
    ocp_.set_soft_position_box(lo, hi, rho);  // an axis with no finite bound gets no weight
    return Result::success();
  }

  /// Observer on or off (off: the OCP gets the nominal parameters). The observer keeps
  /// estimating while off, so switching it on takes effect at once.
  void set_observer_enabled(bool on) noexcept { settings_.use_observer = on; }
  [[nodiscard]] bool observer_enabled() const noexcept { return settings_.use_observer; }

  /// Yaw set-point used when the reference has no yaw.
  void set_yaw_setpoint(double yaw) noexcept {
    if (!std::isfinite(yaw)) return;
    yaw_setpoint_ = wrap_angle(yaw);
    has_yaw_setpoint_ = true;
  }

  /// Extra odometry between controller calls (the observer runs at the odometry rate).
  EkfUpdateResult observe(const Odometry& z) noexcept { return ekf_.update(z); }

  /// One control step at time `now` (default: the odometry's stamp) for any reference trajectory.
  template <ReferenceTrajectory Ref>
  const NmpcOutput& step(const Odometry& z, const Ref& reference, double now = NAN) noexcept {
    Stopwatch watch;
    NmpcOutput& out = output_;
    out.status = Status::Ok;
    out.message = "";
    out.safe_command = false;
    out.observer_nis = 0.0;
    if (!std::isfinite(now)) now = z.t;
    if (std::isfinite(z.t)) last_stamp_ = z.t;
    ++calls_;

    // 1. observer
    const bool z_ok = std::isfinite(z.t) && z.p.allFinite() && z.v.allFinite() && z.rpy.allFinite();
    if (!(ekf_.initialized() && z_ok && z.t == ekf_.last_update_time())) {  // not already observed
      const EkfUpdateResult er = ekf_.update(z);
      out.observer_status = er.status;
      out.observer_nis = er.nis;
    } else {
      out.observer_status = Status::Ok;
      out.observer_nis = ekf_.last_nis();
    }
    if (!z_ok) return fail_input(watch, "odometry is not finite");
    if (ekf_.health(now) == Status::Stale || now - z.t > settings_.max_state_age) out.observer_status = Status::Stale;
    if (!settings_.use_observer && out.observer_status != Status::Stale) out.observer_status = Status::NotReady;

    Model::Param w = Model::nominal_params();
    if (settings_.use_observer && ekf_.initialized()) w = ekf_.params();
    out.params = w;

    // 2. OCP references and parameters
    State x0;
    x0 << z.p, z.v, z.rpy.x(), z.rpy.y(), wrap_angle(z.rpy.z());
    if (!has_yaw_setpoint_) set_yaw_setpoint(x0(8));
    double yaw_ref = yaw_setpoint_;
    const int N = settings_.horizon;
    for (int k = 0; k < N; ++k) {
      const ReferenceSample s = sample_reference(reference, now + k * settings_.dt);
      if (k == 0 && s.has_yaw) yaw_ref = s.yaw;
      NodeReference nr{s.p, s.v, s.a, x0(8)};
      if (!(nr.p.allFinite() && nr.v.allFinite() && nr.a.allFinite()))
        return fail_input(watch, "reference is not finite at node %d", k);
      ocp_.params(k) = w;
      ocp_.set_reference(k, nr);
    }
    {
      const ReferenceSample s = sample_reference(reference, now + N * settings_.dt);
      if (!(s.p.allFinite() && s.v.allFinite())) return fail_input(watch, "terminal reference is not finite");
      ocp_.set_terminal_reference(NodeReference{s.p, s.v, s.a, x0(8)});
    }

    // 3. one real-time iteration
    if (!solver_initialized_) {
      if (auto r = solver_.initialize(x0); !r) return fail_solver(watch, r.status, r.message.c_str(), w);
      solver_initialized_ = true;
    }
    if (auto r = solver_.prepare(); !r) {
      // feedback() falls back to its safe command and re-initializes
      (void)r;
    }
    out.solver = solver_.feedback(x0);
    Input u = out.solver.u;
    if (!succeeded(out.solver.status) && !usable(out.solver.status)) {
      ++failures_;
      out.status = out.solver.status;
      out.message = out.solver.message;
      out.safe_command = true;
    } else if (out.solver.status != Status::Ok) {
      out.status = out.solver.status;
      out.message = out.solver.message;
    }
    if (!u.allFinite()) {  // the solver guarantees finiteness; belt and braces
      u = last_good_;
      out.safe_command = true;
    }
    if (!out.safe_command) last_good_ = u;

    // 4. yaw
    const double r_cmd = yaw_.command(x0(8), yaw_ref);

    // 5. tell the observer what is applied from now on. The observer's time line is the odometry
    // stamps: the command is applied from this sample's stamp (not `now`, which would move the
    // filter ahead of the next, possibly delayed, samples and make them "out of order").
    ekf_.set_command(z.t, u, r_cmd);
    fill_command(u, r_cmd);
    out.equivalent_disturbance = equivalent(w, u(2), x0);
    out.solve_time_s = watch.elapsed_s();
    return out;
  }

  // ---- inspection ---------------------------------------------------------------------------
  [[nodiscard]] const NmpcOutput& output() const noexcept { return output_; }
  [[nodiscard]] const DisturbanceEkf& observer() const noexcept { return ekf_; }
  [[nodiscard]] DisturbanceEkf& observer() noexcept { return ekf_; }
  [[nodiscard]] const TrackingOcp& ocp() const noexcept { return ocp_; }
  [[nodiscard]] const RtiSolver& solver() const noexcept { return solver_; }
  [[nodiscard]] const NmpcControllerSettings& settings() const noexcept { return settings_; }
  [[nodiscard]] long calls() const noexcept { return calls_; }
  [[nodiscard]] long failures() const noexcept { return failures_; }
  /// Terminal weight of a preset (computed by the constructor).
  [[nodiscard]] const TrackingOcp::TerminalWeight& terminal_weight(WeightPreset p) const noexcept {
    return preset_terminal_[p == WeightPreset::Aggressive ? 0 : 1];
  }

 private:
  static const NmpcControllerSettings& checked(const NmpcControllerSettings& s) {
    if (auto r = s.validate(); !r) throw std::invalid_argument(r.message.c_str());
    return s;
  }
  static RtiSettings solver_settings(const NmpcControllerSettings& s) {
    RtiSettings r = s.solver;
    r.shift_fraction = s.control_period / s.dt;
    return r;
  }
  static DisturbanceEkfSettings observer_settings(const NmpcControllerSettings& s) {
    DisturbanceEkfSettings o = s.observer;
    o.vehicle = s.vehicle;
    return o;
  }

  Input hover_input(const Model::Param& w) const noexcept {
    Input u = Model(settings_.vehicle).hover_input(w);
    if (!u.allFinite()) u = Input(0, 0, settings_.vehicle.gravity);
    u(2) = std::clamp(u(2), settings_.vehicle.thrust_min, settings_.vehicle.thrust_max);
    return u;
  }

  Eigen::Vector3d equivalent(const Model::Param& w, double T, const State& x) const noexcept {
    const Eigen::Matrix3d R = rotation_from_euler(x(6), x(7), x(8));
    const Eigen::Vector3d vb = R.transpose() * x.segment<3>(3);
    const Eigen::Vector3d dir = R.col(2) - R * settings_.vehicle.drag.cwiseProduct(vb);
    return w.head<3>() + (w(3) - 1.0) * T * dir;
  }

  void fill_command(const Input& u, double yaw_rate) noexcept {
    NmpcCommand& c = output_.command;
    c.u = u;
    c.roll = u(0);
    c.pitch = u(1);
    c.yaw_rate = std::isfinite(yaw_rate) ? yaw_rate : 0.0;
    c.thrust = u(2) * settings_.vehicle.mass;
  }

  [[gnu::format(printf, 3, 4)]] const NmpcOutput& fail_input(const Stopwatch& watch, const char* fmt, ...) noexcept {
    NmpcOutput& out = output_;
    va_list args;
    va_start(args, fmt);
    char tmp[Message::kCapacity];
    std::vsnprintf(tmp, sizeof tmp, fmt, args);
    va_end(args);
    out.status = Status::InvalidInput;
    out.message.assign("%s", tmp);
    out.safe_command = true;
    ++failures_;
    fill_command(last_good_, 0.0);
    if (std::isfinite(last_stamp_)) ekf_.set_command(last_stamp_, last_good_, 0.0);
    out.solve_time_s = watch.elapsed_s();
    return out;
  }

  const NmpcOutput& fail_solver(const Stopwatch& watch, Status s, const char* what, const Model::Param& w) noexcept {
    NmpcOutput& out = output_;
    out.status = s;
    out.message.assign("%s", what);
    out.safe_command = true;
    ++failures_;
    const Input u = hover_input(w);
    fill_command(u, 0.0);
    out.solve_time_s = watch.elapsed_s();
    return out;
  }

  NmpcControllerSettings settings_;
  TrackingOcp ocp_;
  RtiSolver solver_;
  DisturbanceEkf ekf_;
  YawController yaw_;
  TrackingOcp::StageWeight preset_stage_[2];
  TrackingOcp::TerminalWeight preset_terminal_[2];
  WeightPreset preset_ = WeightPreset::Aggressive;
  bool solver_initialized_ = false;
  bool has_yaw_setpoint_ = false;
  double yaw_setpoint_ = 0.0;
  double last_stamp_ = NAN;
  Input last_good_ = Input::Zero();
  NmpcOutput output_{};
  long calls_ = 0;
  long failures_ = 0;
};

}  // namespace flytrap::nmpc
