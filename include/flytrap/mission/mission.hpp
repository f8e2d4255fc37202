#pragma once
// MissionRunner: one trial of the closed-loop Challenge 1 mission, every module bound to the
// simulated world (flytrap::sim::World):
//
//   world (400 Hz physics, stepped 4 ticks per control tick)
//     -> IMU / RTK / VIO / sonar -> est::StateEstimator (own state)
//     -> detection frames -> ranging -> target and ball filters -> k-of-n counters -> FSM events
//     -> FSM (table) -> state profile (detectors, gimbal, f_v, controller profile)
//     -> guidance (per state; catch strategy pluggable) -> smooth reference (horizon table)
//     -> controller at 100 Hz -> attitude command + gimbal command + detector switches -> world
//
//   flytrap::mission::MissionRunner runner;
//   if (auto r = runner.setup(scenario, settings); !r) ...;
//   runner.run([](const MissionRunner& m) { /* progress, called at settings.progress_rate */ });
//   const TrialResult& res = runner.result();
//
// Modules not yet available are replaced by the marked adapters in mission/detail/
// (detection ranging, target filter, position controller, gimbal pointing); see docs/mission.md.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "flytrap/core/rotation.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/control/nmpc_controller.hpp"
#include "flytrap/estimation/state_estimator.hpp"
#include "flytrap/mission/detail/detection_ranging.hpp"
#include "flytrap/mission/detail/position_controller.hpp"
#include "flytrap/mission/detail/pendulum_ball_filter.hpp"
#include "flytrap/mission/detail/track_filter.hpp"
#include "flytrap/mission/events.hpp"
#include "flytrap/mission/fsm.hpp"
#include "flytrap/mission/guidance.hpp"
#include "flytrap/mission/intercept_strategy.hpp"
#include "flytrap/mission/learned_path.hpp"
#include "flytrap/mission/reference.hpp"
#include "flytrap/mission/search_pattern.hpp"
#include "flytrap/sim/world.hpp"

namespace flytrap::mission {

/// Which model the ball estimate uses (MissionSettings::ball_model).
enum class BallModel : std::uint8_t { ConstantAcceleration, Pendulum };

/// Which controller flies the reference.
enum class ControllerKind : std::uint8_t {
  Nmpc,  ///< flytrap::nmpc::NmpcController (RTI NMPC + disturbance EKF + yaw P), the paper's
  Pid,   ///< the cascaded PD adapter (mission/detail/position_controller.hpp), for comparison
};

struct MissionSettings {
  Task task = Task::Ball;
  ControllerKind controller = ControllerKind::Nmpc;
  double control_rate = 100.0;        ///< NMPC / controller rate [Hz]
  double replan_rate = 20.0;          ///< guidance + reference horizon rate [Hz]
  double horizon = 2.2;               ///< reference horizon [s] (>= the NMPC's N dt)
  double ball_time_limit = -1.0;      ///< ball task time [s] (<0: whole trial, minus landing reserve)
  double landing_reserve = 40.0;      ///< time kept for delivering and landing [s]
  double takeoff_altitude_tolerance = 0.5;
  double geofence_margin = 2.0;       ///< the reference keeps this far inside the geofence [m]
  /// the target keep-out (TargetKeepOut, guidance.hpp): within hull + body + this + 1 m of the
  /// target horizontally, the CoM stays target_keepout_below under it, for target_keepout_memory
  /// seconds after the last reliable estimate
  double target_keepout = 1.0;        ///< horizontal margin around the target's body [m]
  double target_keepout_below = 1.3;  ///< [m]
  double target_keepout_memory = 2.0; ///< [s]
  /// the remembered height of an unreliable target rises at most this fast and falls this much
  /// faster than last seen (TargetKeepOut::Settings::max_unseen_climb, unseen_sink) [m/s]
  double target_keepout_max_climb = std::numeric_limits<double>::infinity();
  double target_keepout_sink = 0.0;
  /// the keep-out trusts (remembers) an estimate under these sigmas, all axes' and the height's
  /// (TargetKeepOut::Settings::trust_sigma, trust_vertical_sigma; inf: no vertical limit) [m]
  double target_keepout_trust_sigma = 1.0;
  double target_keepout_trust_vertical_sigma = std::numeric_limits<double>::infinity();
  /// during a catch the CoM stays (hull_height + body_height) / 2 + this under the target [m]
  double target_keepout_catch_margin = 0.35;
  /// Soft position bounds of the NMPC (NmpcController::set_position_bounds), an exact L1
  /// penalty of this weight per metre (0 = off): the CoM under the goal box's top (the target
  /// keep-out's ceiling, or the geofence's) and nmpc_geofence_margin inside the geofence
  /// horizontally. The reference alone does not hold them while the vehicle brakes. Off by
  /// default since the fifteenth session: in 2400 trials they changed neither the catches nor
  /// the collisions measurably and took a third of the NMPC's time (docs/results.md).
  double nmpc_bounds_weight = 0.0;
  double nmpc_geofence_margin = 0.5;  ///< [m] (the reference keeps geofence_margin)
  GuidanceSettings guidance;
  SearchSettings search;
  EventSettings events;
  detail::RangingSettings ranging;
  /// The target's vertical jerk density is 0.3, less than a tenth of the horizontal 4: its figure
  /// eight is tilted at most 15 degrees (vertical acceleration <= 0.26 of the horizontal), so the
  /// box ranging's height error under the target is averaged over more frames. On the held-out
  /// seeds (900 trials per strategy, 5-8 m/s) the chase caught 684 against 652 with the
  /// isotropic 4, the intercept 589 against 594; collisions 4 for the chase and none for the
  /// intercept either way (docs/results.md, nineteenth session).
  detail::TrackFilterSettings target_filter{.jerk_density = 4.0, .vertical_jerk_density = 0.3};
  detail::TrackFilterSettings ball_filter{.jerk_density = 8.0};
  /// The ball estimate: a constant-acceleration point (ball_filter), or a pendulum under the
  /// target (ball_pendulum, detail/pendulum_ball_filter.hpp). The pendulum halves the velocity
  /// error in open loop (test_mission_ball_filter) but the chase catches less with it in closed
  /// loop (docs/results.md), so the point filter stays the default.
  BallModel ball_model = BallModel::ConstantAcceleration;
  detail::PendulumBallFilterSettings ball_pendulum;  ///< tether_length set from the scenario
  InterceptStrategy strategy = InterceptStrategy::Chase;
  InterceptStrategySettings intercept;  ///< used when strategy == Intercept (arena, tether, gripper set from the scenario)
  /// The chase's learned figure eight, for its turn guard (guidance.catch_turn_horizon) and the
  /// attempt log's start_peak_accel_ahead (used when strategy == Chase and the guard is on)
  LearnedPathSettings chase_path;
  bool end_at_catch = false;          ///< end the trial at SUCCESSFUL_CATCH (campaigns: no delivery / landing)
  bool use_true_state = false;        ///< bypass the estimator (debugging)
  double max_wall_s = 300.0;          ///< a trial using more wall time than this is ended
  double log_rate = 20.0;             ///< log samples per second (0: no log)
  double progress_rate = 1.0;         ///< progress callbacks per simulated second

  [[nodiscard]] Result validate() const {
    if (!(control_rate >= 20 && control_rate <= 400))
      return Result::error(Status::InvalidInput, "mission.control_rate: %g outside [20, 400] Hz", control_rate);
    if (!(replan_rate > 0 && replan_rate <= control_rate))
      return Result::error(Status::InvalidInput, "mission.replan_rate: %g must be in (0, control_rate]", replan_rate);
    if (!(horizon > 0.1 && horizon <= 6.0))
      return Result::error(Status::InvalidInput, "mission.horizon: %g outside (0.1, 6] s", horizon);
    // the nested settings' own checks, their messages prefixed with the key's path
    auto under = [](const char* prefix, const Result& r) {
      return r ? r : Result::error(r.status, "%s%s", prefix, r.message.c_str());
    };
    for (const Result& r : {under("mission.guidance.", guidance.validate()), under("mission.search.", search.validate()),
                            under("mission.events.", events.validate()), under("mission.ranging.", ranging.validate()),
                            under("mission.target_filter.", target_filter.validate()),
                            under("mission.ball_filter.", ball_filter.validate()),
                            under("mission.ball_pendulum.", ball_pendulum.validate()),
                            under("mission.intercept.learner.", intercept.learner.validate()),
                            under("mission.chase_path.", chase_path.validate()),
                            under("mission.intercept.guidance.", intercept.guidance.validate())})
      if (!r) return r;
    if (Result r = intercept.validate(); !r) return r;
    if (!(max_wall_s > 0)) return Result::error(Status::InvalidInput, "mission.max_wall_s must be > 0");
    if (!(nmpc_bounds_weight >= 0 && std::isfinite(nmpc_bounds_weight)))
      return Result::error(Status::InvalidInput, "mission.nmpc_bounds_weight = %g must be finite and >= 0",
                           nmpc_bounds_weight);
    if (!(nmpc_geofence_margin >= 0 && nmpc_geofence_margin <= geofence_margin))
      return Result::error(Status::InvalidInput, "mission.nmpc_geofence_margin = %g must be in [0, geofence_margin = %g]",
                           nmpc_geofence_margin, geofence_margin);
    // the keep-out's fields by their mission keys: they are all TargetKeepOut::Settings takes
    // from here (keepout_settings), so its own validate() would only repeat these checks
    if (!(target_keepout_max_climb >= 0))  // inf allowed
      return Result::error(Status::InvalidInput, "mission.target_keepout_max_climb = %g must be >= 0",
                           target_keepout_max_climb);
    if (!(target_keepout_trust_vertical_sigma > 0))  // inf allowed
      return Result::error(Status::InvalidInput, "mission.target_keepout_trust_vertical_sigma = %g must be > 0",
                           target_keepout_trust_vertical_sigma);
    if (Result r = first_error({check_non_negative(target_keepout, "mission.target_keepout"),
                                check_non_negative(target_keepout_below, "mission.target_keepout_below"),
                                check_non_negative(target_keepout_memory, "mission.target_keepout_memory"),
                                check_non_negative(target_keepout_sink, "mission.target_keepout_sink"),
                                check_non_negative(target_keepout_catch_margin, "mission.target_keepout_catch_margin"),
                                check_positive(target_keepout_trust_sigma, "mission.target_keepout_trust_sigma")});
        !r)
      return r;
    return Result::success();
  }

  /// The keep-out's settings from these and the scenario's geometry: within hull_radius +
  /// body_radius + target_keepout + 1 m of the target horizontally, and at a catch no closer
  /// than (hull_height + body_height) / 2 + target_keepout_catch_margin under it.
  [[nodiscard]] TargetKeepOut::Settings keepout_settings(double clearance_radius, double clearance_height,
                                                         double gripper_height) const {
    return {.radius = clearance_radius + target_keepout + 1.0,
            .below = target_keepout_below,
            .memory = target_keepout_memory,
            .catch_below = 0.5 * clearance_height + target_keepout_catch_margin,
            .gripper_height = gripper_height,
            .max_unseen_climb = target_keepout_max_climb,
            .unseen_sink = target_keepout_sink,
            .min_altitude = guidance.min_altitude,
            .trust_sigma = target_keepout_trust_sigma,
            .trust_vertical_sigma = target_keepout_trust_vertical_sigma};
  }
};

/// One logged instant (for CSV and plots).
struct LogSample {
  double t = 0;
  State state = State::START_STATE;
  Eigen::Vector3d interceptor = Eigen::Vector3d::Zero();
  Eigen::Vector3d interceptor_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d estimate = Eigen::Vector3d::Zero();
  Eigen::Vector3d reference = Eigen::Vector3d::Zero();
  Eigen::Vector3d reference_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();  ///< the guidance goal the reference is pulled to
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  Eigen::Vector3d ball = Eigen::Vector3d::Zero();
  Eigen::Vector3d ball_estimate = Eigen::Vector3d::Zero();
  Eigen::Vector3d target_estimate = Eigen::Vector3d::Constant(NAN);  ///< NaN while the track is invalid
  double target_estimate_sigma = NAN;
  double target_estimate_age = NAN;  ///< time since the target track's last update [s]; NaN while invalid
  double ceiling = NAN;  ///< the goal box's top (the target keep-out lowers it) [m]
  bool ball_estimate_valid = false;
  double ball_estimate_age = 0;  ///< time since the ball filter's last update [s]
  double ball_distance = 0;    ///< ball centre to cage centre [m] (truth)
  double target_clearance = 0; ///< hull to target body [m] (truth)
  double speed = 0;
  double solve_time_us = 0;
  bool debug_valid = false;                            ///< the strategy's plan / prediction below
  Eigen::Vector3d planned = Eigen::Vector3d::Constant(NAN);         ///< planned CoM (intercept)
  Eigen::Vector3d predicted_ball = Eigen::Vector3d::Constant(NAN);  ///< learned-path ball prediction
};

/// One catch attempt.
struct AttemptRecord {
  double start_s = 0;
  double end_s = 0;
  bool caught = false;
  double min_ball_distance = 1e9;  ///< closest ball-cage distance during the attempt [m]
  double relative_speed = 0;       ///< ball vs interceptor at capture (caught) or at the closest approach [m/s]
  /// Geometry at the closest approach (truth), ball centre minus cage centre, in the ball's
  /// horizontal-motion frame: along its horizontal velocity, cross (left), vertical [m].
  double along = 0, cross = 0, vertical = 0;
  /// Ball estimate minus truth at the closest approach, same frame [m], and the estimate's age [s].
  double est_along = 0, est_cross = 0, est_vertical = 0, est_age = 0;
  /// Reference (what the controller was asked to fly) minus the vehicle, same frame [m].
  double track_along = 0, track_cross = 0, track_vertical = 0;
  /// At the start: vehicle minus reference distance [m], |v - v_target| [m/s], the target
  /// estimate's horizontal acceleration [m/s^2]; the largest true target acceleration during it.
  double start_track_error = 0, start_rel_speed = 0, start_target_accel = 0, max_target_accel = 0;
  /// At the start, the chase's turn guard's peak horizontal target acceleration (turn_ahead())
  /// over the attempt's planned length (plan duration + catch_pass_time); NaN: the guard off, it
  /// could not tell, or the attempt is the intercept's own (not a chase) [m/s^2]
  double start_peak_accel_ahead = NAN;
  /// At the start, the forecast the turn guard compared with catch_turn_max_accel: the same
  /// peak over catch_turn_horizon; NaN as above [m/s^2]
  double start_turn_forecast = NAN;
  /// At the closest approach: the goal's cage position minus the ball estimate, and the
  /// reference minus the goal (the reference filter's lag), same frame [m].
  double plan_along = 0, plan_cross = 0, plan_vertical = 0;
  double lag_along = 0, lag_cross = 0, lag_vertical = 0;
  /// Ball estimate's velocity minus the true velocity, same frame [m/s]: at the start, at the
  /// closest approach, and its rms over the attempt's control ticks with a valid estimate.
  double vel_start_along = NAN, vel_start_cross = NAN, vel_start_vertical = NAN;
  double vel_along = NAN, vel_cross = NAN, vel_vertical = NAN;
  double vel_rms_along = NAN, vel_rms_cross = NAN, vel_rms_vertical = NAN;
  PlanEnd end = PlanEnd::Running;  ///< why the plan ended (Running: it caught, or the state was left)
  /// A catch in FOLLOW_SHORT_RANGE, just after a missed pass (the ball swung into the cage
  /// after the attempt had ended): the FSM counts it as an attempt of its own
  /// (actions::record_lucky_catch), and this record stands for it, starting and ending at the
  /// catch.
  bool after_pass = false;
  /// The paper's chase (ChaseStrategy, `--strategy chase`); else the intercept's.
  bool chase = false;
  AttemptPlanStats plan_stats;     ///< what the strategy's planner did (intercept only)
};

struct TrialResult {
  std::uint64_t seed = 0;
  bool caught = false;
  bool delivered = false;
  bool finished = false;            ///< the mission reached DONE (else: time up or ended)
  std::string end_reason;           ///< "done", "time", or why the trial was ended
  double sim_time_s = 0;
  double wall_time_s = 0;
  double realtime_factor = 0;
  double first_detection_s = -1;    ///< first LONG/SHORT_RANGE_UAV_DETECTED event
  double catch_time_s = -1;         ///< SUCCESSFUL_CATCH
  double capture_relative_speed = -1;  ///< ball vs interceptor when it entered the cage [m/s]
  double time_to_catch_s = -1;      ///< catch - first detection
  int attempts = 0;
  int misses = 0;
  std::vector<AttemptRecord> attempt_log;
  double min_target_clearance = 1e9;  ///< min hull - target body gap [m] (< 0: collision)
  int collisions = 0;
  int pole_collisions = 0;          ///< hull against a balloon pole
  int tether_contacts = 0;
  int geofence_violations = 0;
  int hard_landings = 0;
  int capture_rejections = 0;
  double peak_speed = 0;
  double min_ball_distance = 1e9;
  int balloons_total = 0;
  int balloons_popped = 0;
  long controller_calls = 0;
  double solve_time_mean_us = 0;
  double solve_time_max_us = 0;
  double solve_time_p99_us = 0;
  long controller_failures = 0;
  int estimator_restarts = 0;
  /// The learned figure eight (the intercept's, or the chase's turn guard's): refits, and how
  /// many were accepted. Rejected ones leave the intercept without a plan and the guard on the
  /// track's trend, and each refit after a rejection is a cold one.
  int path_fits = 0;
  int path_fits_accepted = 0;
  FitRejections path_fit_rejections;  ///< the rejected refits by the acceptance test they failed
  long frames = 0;
  long detections_used = 0;
  int transitions = 0;
};

/// Gimbal pointing (ADAPTER until perception::GimbalController is wired in): elevation/yaw that
/// put a world point on the optical axis, clamped by the sim's gimbal limits.
inline sim::GimbalCommand point_gimbal_at(const Eigen::Vector3d& cam, const Eigen::Vector3d& target) {
  const Eigen::Vector3d d = target - cam;
  sim::GimbalCommand g;
  g.yaw = std::atan2(d.y(), d.x());
  g.elevation = std::atan2(d.z(), d.head<2>().norm());
  return g;
}

/// The smooth reference seen by the NMPC (a flytrap::nmpc::ReferenceTrajectory).
struct NmpcReference {
  const ReferenceGenerator* gen = nullptr;
  [[nodiscard]] nmpc::ReferenceSample sample(double t) const noexcept {
    const ReferenceSampleM m = gen->sample(t);
    nmpc::ReferenceSample s;
    s.p = m.p;
    s.v = m.v;
    s.a = m.a;
    s.yaw = m.yaw;
    s.has_yaw = m.has_yaw;
    return s;
  }
};

class MissionRunner {
 public:
  MissionRunner() = default;

  Result setup(const sim::Scenario& sc, const MissionSettings& ms) {
    if (Result r = ms.validate(); !r) return r;
    if (Result r = world_.reset(sc); !r) return r;
    sc_ = sc;
    ms_ = ms;
    const double ctrl_dt_ticks = sc.physics_rate / ms.control_rate;
    ticks_per_control_ = std::max(1L, std::lround(ctrl_dt_ticks));
    dt_ = ticks_per_control_ / sc.physics_rate;
    replan_every_ = std::max(1L, std::lround(ms.control_rate / ms.replan_rate));
    arena_.min = Eigen::Vector3d::Zero();
    arena_.max = sc.arena.size;
    search_ = SearchPattern(arena_, ms.search);
    if (Result r = search_.validate(); !r) return r;
    ms_.guidance.gripper_height = sc.gripper.cage_center_body.z();
    ms_.guidance.tether_length = sc.ball.tether_length + sc.ball.attach_offset;
    if (ms.strategy == InterceptStrategy::Intercept) {
      InterceptStrategySettings is = ms.intercept;
      is.planner.tether = sc.ball.tether_length + sc.ball.attach_offset;
      is.planner.gripper_offset = sc.gripper.cage_center_body.z();
      is.planner.gravity = sc.gravity;
      is.planner.target_radius = sc.target.body_radius + sc.interceptor.hull_radius;
      is.planner.target_half_height = 0.5 * (sc.target.body_height + sc.interceptor.hull_height);
      const double m = sc.arena.geofence_margin + ms.geofence_margin;
      is.planner.arena_lower = Eigen::Vector3d(m, m, ms.guidance.min_altitude + 0.5);
      is.planner.arena_upper = Eigen::Vector3d(sc.arena.size.x() - m, sc.arena.size.y() - m, sc.arena.size.z() - m);
      if (Result r = is.planner.validate(); !r) return r;
      if (Result r = is.learner.validate(); !r) return r;
      intercept_ = std::make_unique<InterceptCatchStrategy>(is);
      chase_path_.reset();
      guidance_ = std::make_unique<Guidance>(ms_.guidance, search_, *intercept_);
    } else {
      intercept_.reset();
      guidance_ = std::make_unique<Guidance>(ms_.guidance, search_, chase_);
      // the learner costs (in long trials most of the run time: docs/results.md, twentieth
      // session), so it runs only for the turn guard
      if (ms.guidance.catch_turn_horizon > 0)
        chase_path_ = std::make_unique<LearnedTargetPath>(ms.chase_path);
      else
        chase_path_.reset();
      turn_trend_ = TargetTurnTrend(ms.guidance.catch_turn_window);
    }
    fsm_ = StateMachine();
    ctx_ = FsmContext{};
    ctx_.task = ms.task;
    ctx_.balloons_left = static_cast<int>(world_.balloons().size());
    const double limit = ms.ball_time_limit > 0 ? ms.ball_time_limit : sc.duration - ms.landing_reserve;
    ctx_.ball_deadline_s = ms.task == Task::Both ? std::min(limit, 0.6 * sc.duration) : limit;
    events_ = EventGenerator(ms.events);
    target_ = detail::TrackFilter(ms.target_filter);
    keepout_ = TargetKeepOut(ms.keepout_settings(sc.interceptor.hull_radius + sc.target.body_radius,
                                                 sc.interceptor.hull_height + sc.target.body_height,
                                                 ms_.guidance.gripper_height));
    ball_ = detail::TrackFilter(ms.ball_filter);
    detail::PendulumBallFilterSettings ps = ms.ball_pendulum;
    ps.tether_length = sc.ball.tether_length;
    ps.drag_per_speed = sc.ball.drag_per_mass(sc.air_density);
    ball_pendulum_ = detail::PendulumBallFilter(ps);
    detail::PositionControllerSettings pc;
    pc.mass = sc.interceptor.mass;
    pc.gravity = sc.gravity;
    pc.max_tilt = sc.interceptor.max_tilt_deg * M_PI / 180.0;
    pc.max_thrust = sc.interceptor.thrust_to_weight * sc.interceptor.mass * sc.gravity;
    pc.drag_linear = sc.interceptor.drag_linear;
    pc.drag_quadratic = sc.interceptor.drag_quadratic;
    controller_ = detail::PositionController(pc);
    nmpc::NmpcControllerSettings ns;
    ns.vehicle = nmpc::QuadrotorParams::matrice210();
    ns.vehicle.mass = sc.interceptor.mass;
    ns.vehicle.gravity = sc.gravity;
    ns.vehicle.thrust_max = sc.interceptor.thrust_to_weight * sc.gravity;
    ns.vehicle.tilt_max = sc.interceptor.max_tilt_deg * M_PI / 180.0;
    // the sim's attitude loop (2nd order wn, zeta, plus a transport delay) as a first-order lag
    const double tau = 2.0 * sc.interceptor.attitude_damping / sc.interceptor.attitude_natural_freq +
                       sc.interceptor.attitude_delay;
    ns.vehicle.tau_roll = ns.vehicle.tau_pitch = std::max(0.05, tau);
    ns.control_period = dt_;
    if (Result r = ns.validate(); !r) return r;
    nmpc_ = std::make_unique<nmpc::NmpcController>(ns);
    // the calibrated box-size noise of the short-range detector: log-size sigma per side s,
    // geometric mean of two sides -> s / sqrt(2)
    ms_.ranging.rel_range_sigma = std::max(0.05, world_.short_range_detector().box_sigma() / std::sqrt(2.0));
    ms_.ranging.pixel_sigma = std::max(2.0, sc.long_range.pixel_noise);
    ms_.ranging.assumed_altitude = sc.target.center_altitude;
    // own-state estimator with the sensor suite's rates, noise and delays
    est::StateEstimatorSettings es;
    es.rtk.sigma = Eigen::Vector3d::Constant(std::max(1e-3, sc.sensors.rtk_noise));
    es.rtk.delay = sc.sensors.rtk_delay;
    es.vio.sigma = Eigen::Vector3d::Constant(std::max(1e-3, sc.sensors.vio_noise));
    es.vio.delay = sc.sensors.vio_delay;
    es.vio.frame = est::VelocityFrame::World;
    es.sonar.sigma = std::max(1e-3, sc.sensors.sonar_noise);
    es.sonar.delay = sc.sensors.sonar_delay;
    es.sonar.min_range = sc.sensors.sonar_min_range;
    es.sonar.max_range = sc.sensors.sonar_max_range;
    es.gravity = sc.gravity;
    es.imu.accel_noise_density = std::max(1e-4, sc.sensors.accel_noise / std::sqrt(sc.sensors.imu_rate));
    es.imu.gyro_noise_density = std::max(1e-5, sc.sensors.gyro_noise / std::sqrt(sc.sensors.imu_rate));
    es.imu.accel_bias_walk = std::max(1e-5, sc.sensors.accel_bias_walk);
    es.imu.gyro_bias_walk = std::max(1e-6, sc.sensors.gyro_bias_walk);
    estimator_ = std::make_unique<est::StateEstimator>(es);
    const auto& x0 = world_.interceptor();
    est::InitialUncertainty iu;
    iu.accel_bias = std::max(0.01, sc.sensors.accel_bias_initial * 2);
    iu.gyro_bias = std::max(0.001, sc.sensors.gyro_bias_initial * 2);
    if (Result r = estimator_->initialize(Stamp(0.0), x0.position, x0.velocity,
                                          Eigen::Quaterniond(x0.rotation), iu);
        !r)
      return r;
    // everything a trial changes, at once: a runner reused for the next trial must fly it as a
    // fresh one (a hand-kept reset list once missed the last UAV detection, and a seed's result
    // depended on the seed flown before it on the same campaign worker)
    st_ = TrialState{};
    st_.own_p = x0.position;
    st_.own_R = x0.rotation;
    st_.own_yaw = x0.yaw;
    st_.cmd.gimbal.yaw = x0.yaw;
    reference_.reset(0.0, st_.own_p, st_.own_v, st_.own_yaw);
    result_ = TrialResult{};
    result_.seed = sc.seed;
    result_.balloons_total = static_cast<int>(world_.balloons().size());
    log_.clear();
    if (ms.log_rate > 0) log_.reserve(static_cast<std::size_t>(sc.duration * ms.log_rate) + 16);
    solve_times_.clear();
    solve_times_.reserve(static_cast<std::size_t>(sc.duration * ms.control_rate) + 16);
    log_every_ = ms.log_rate > 0 ? std::max(1L, std::lround(ms.control_rate / ms.log_rate)) : 0;
    ready_ = true;
    fsm_.dispatch(Event::START_MISSION, ctx_);
    on_state_entry();
    wall_.restart();
    return Result::success();
  }

  /// One control tick. Returns false once the trial is over.
  bool step() {
    if (!ready_ || st_.finished) return false;
    if (Result r = world_.step(dt_, st_.cmd); !r) return end(std::string("world: ") + r.message.c_str());
    const double t = world_.time();
    ctx_.time_s = t;
    const sim::StepOutput& out = world_.outputs();
    update_own_state(out);
    if (!st_.own_p.allFinite() || !st_.own_v.allFinite()) return end("own-state estimate is not finite");
    process_frames(out);
    const sim::Events& ev = out.events;
    if (ev.successful_catch) {
      dispatch(Event::SUCCESSFUL_CATCH);
      if (ms_.end_at_catch) return end("caught");
    }
    for (int idx : ev.balloons_popped) {
      (void)idx;
      if (!dispatch(Event::BALLOON_POPPED)) {  // popped outside the burst states: still counts
        ++ctx_.balloons_popped;
        if (ctx_.balloons_left > 0) --ctx_.balloons_left;
      }
    }
    if (ev.hard_landing) ++result_.hard_landings;
    housekeeping_events(t);
    if (fsm_.done()) return end("done");
    if (t >= sc_.duration - 1e-9) return end("time");
    if (wall_.elapsed_s() > ms_.max_wall_s) return end("wall-clock budget exceeded (no progress)");
    if (world_.interceptor().on_ground && t > 30.0 && fsm_.state() != State::LAND)
      return end("vehicle on the ground outside LAND (crashed or stuck)");
    if ((st_.tick % replan_every_) == 0) replan(t);
    control(t);
    record(t);
    ++st_.tick;
    return true;
  }

  /// Runs the trial to the end, calling progress(*this) at settings.progress_rate.
  template <class Progress>
  const TrialResult& run(Progress&& progress) {
    const long every = ms_.progress_rate > 0 ? std::max(1L, std::lround(ms_.control_rate / ms_.progress_rate)) : 0;
    while (step())
      if (every > 0 && st_.tick % every == 0) progress(*this);
    return result_;
  }
  const TrialResult& run() {
    while (step()) {
    }
    return result_;
  }

  [[nodiscard]] const TrialResult& result() const { return result_; }
  [[nodiscard]] const std::vector<LogSample>& log() const { return log_; }
  [[nodiscard]] const sim::World& world() const { return world_; }
  [[nodiscard]] State state() const { return fsm_.state(); }
  [[nodiscard]] const FsmContext& context() const { return ctx_; }
  [[nodiscard]] double time() const { return world_.time(); }
  [[nodiscard]] double ball_distance() const {
    return (world_.ball().position - world_.gripper_center()).norm();
  }
  [[nodiscard]] const MissionSettings& settings() const { return ms_; }
  [[nodiscard]] bool finished() const { return st_.finished; }
  /// The target keep-out as set up from the scenario (hull, body, cage) and the settings.
  [[nodiscard]] const TargetKeepOut& keepout() const { return keepout_; }
  /// The intercept strategy (null unless settings.strategy == Intercept).
  [[nodiscard]] const InterceptCatchStrategy* intercept() const { return intercept_.get(); }
  /// The chase's learned target path (null for the intercept, or with the turn guard off).
  [[nodiscard]] const LearnedTargetPath* chase_path() const { return chase_path_.get(); }
  /// The chase's turn trend (empty for the intercept).
  [[nodiscard]] const TargetTurnTrend& turn_trend() const { return turn_trend_; }

 private:
  // ---- own state ---------------------------------------------------------------------------
  void update_own_state(const sim::StepOutput& out) {
    const auto& x = world_.interceptor();
    if (ms_.use_true_state) {
      st_.own_p = x.position;
      st_.own_v = x.velocity;
      st_.own_R = x.rotation;
      st_.own_yaw = x.yaw;
      return;
    }
    // interleave the sensors by arrival time
    std::size_t ir = 0, iv = 0, is = 0;
    auto flush = [&](double upto) {
      while (ir < out.rtk.size() && out.rtk[ir].arrival <= upto + 1e-9) {
        estimator_->update_rtk({Stamp(out.rtk[ir].arrival), out.rtk[ir].position});
        ++ir;
      }
      while (iv < out.vio.size() && out.vio[iv].arrival <= upto + 1e-9) {
        estimator_->update_vio({Stamp(out.vio[iv].arrival), out.vio[iv].velocity});
        ++iv;
      }
      while (is < out.sonar.size() && out.sonar[is].arrival <= upto + 1e-9) {
        if (out.sonar[is].valid) {
          // sonar measures along body -z: convert to altitude with the estimated tilt
          const double c = std::max(0.5, st_.own_R(2, 2));
          estimator_->update_sonar({Stamp(out.sonar[is].arrival), out.sonar[is].range * c});
        }
        ++is;
      }
    };
    for (const auto& imu : out.imu) {
      flush(imu.arrival - 1e-6);
      estimator_->predict({Stamp(imu.arrival), imu.accel, imu.gyro});
    }
    flush(out.t_end + 1.0);
    // watchdog: a filter that rejects every RTK fix has diverged (e.g. after a hard touch-down);
    // restart it from the latest fix and VIO velocity, keeping its attitude
    const auto& rtk = estimator_->stats().rtk;
    if (rtk.accepted != st_.rtk_accepted) {
      st_.rtk_accepted = rtk.accepted;
      st_.rtk_gated_mark = rtk.gated;
    } else if (rtk.gated - st_.rtk_gated_mark >= 5 && !out.rtk.empty()) {
      const Eigen::Vector3d v0 = out.vio.empty() ? st_.own_v : out.vio.back().velocity;
      const est::Odometry o = estimator_->odometry();
      est::InitialUncertainty iu;
      iu.position = 0.1;
      iu.velocity = 0.3;
      iu.attitude = 0.05;
      iu.yaw = 0.1;
      estimator_->initialize(Stamp(out.imu.empty() ? out.t_end : out.imu.back().arrival), out.rtk.back().position, v0,
                             o.orientation, iu, o.accel_bias, o.gyro_bias);
      st_.rtk_gated_mark = rtk.gated;
      ++result_.estimator_restarts;
    }
    const est::Odometry o = estimator_->odometry();
    st_.own_p = o.position;
    st_.own_v = o.velocity;
    st_.own_R = o.orientation.toRotationMatrix();
    st_.own_yaw = std::atan2(st_.own_R(1, 0), st_.own_R(0, 0));
    // on the pad the ground holds the vehicle: the estimator keeps it by the sensors
  }

  // ---- perception --------------------------------------------------------------------------
  void process_frames(const sim::StepOutput& out) {
    const double t = world_.time();
    const auto& K = world_.camera();
    const Eigen::Vector3d cam_now = st_.own_p + st_.own_R * sc_.camera.offset_body;
    for (const sim::DetectionFrame& f : out.frames) {
      ++result_.frames;
      // camera position at capture from the current estimate, moved back by the latency
      const Eigen::Vector3d cam = cam_now - st_.own_v * (t - f.stamp);
      FrameResult fr;
      fr.detector = f.kind == sim::DetectorKind::LongRange ? FrameResult::Detector::LongRange
                                                            : FrameResult::Detector::ShortRange;
      target_.predict(f.stamp);
      ball_.predict(f.stamp);
      ball_pendulum_.predict(f.stamp);
      const TrackEstimate te = target_.estimate(f.stamp);
      const TrackEstimate be = ball_estimate(f.stamp);
      // association: per class, the detection closest to the track (Mahalanobis-like), else the
      // most confident one
      const sim::Detection* best_uav = nullptr;
      const sim::Detection* best_ball = nullptr;
      const sim::Detection* best_balloon = nullptr;
      detail::RangedDetection ru, rb, rl;
      double cost_uav = 1e18, cost_ball = 1e18, cost_balloon = 1e18;
      for (const sim::Detection& d : f.detections) {
        detail::RangedDetection r;
        bool ok = false;
        if (f.kind == sim::DetectorKind::LongRange) {
          ok = detail::range_point(d, f.camera_rotation, cam, K, ms_.ranging, r);
        } else if (d.object_class == sim::ObjectClass::Uav) {
          ok = detail::range_box(d, f.camera_rotation, cam, K, sc_.target.body_radius,
                                 0.5 * sc_.target.body_height, ms_.ranging, r);
        } else if (d.object_class == sim::ObjectClass::Ball) {
          const double rr = 0.5 * sc_.ball.diameter;
          ok = detail::range_box(d, f.camera_rotation, cam, K, rr, rr, ms_.ranging, r);
        } else {
          const double rr = 0.5 * sc_.balloons.diameter;
          ok = detail::range_box(d, f.camera_rotation, cam, K, rr, rr, ms_.ranging, r);
        }
        if (!ok) continue;
        auto cost_to = [&](const TrackEstimate& e) {
          if (!e.valid) return 1.0 - d.confidence;  // no track: the most confident
          const Eigen::Matrix3d S = r.covariance + std::pow(std::max(e.position_sigma, 0.2), 2) * Eigen::Matrix3d::Identity();
          const Eigen::Vector3d y = r.position - e.position;
          return y.dot(S.ldlt().solve(y));
        };
        if (d.object_class == sim::ObjectClass::Uav) {
          const double c = cost_to(te);
          if (c < cost_uav) { cost_uav = c; best_uav = &d; ru = r; }
        } else if (d.object_class == sim::ObjectClass::Ball) {
          const double c = cost_to(be);
          if (c < cost_ball) { cost_ball = c; best_ball = &d; rb = r; }
        } else if (d.object_class == sim::ObjectClass::Balloon) {
          const double c = st_.balloon_ok ? (r.position - st_.balloon_est).norm() : 1.0 - d.confidence;
          if (c < cost_balloon) { cost_balloon = c; best_balloon = &d; rl = r; }
        }
      }
      if (best_uav != nullptr) {
        fr.uav = true;
        st_.last_uav_detection = ru.position;
        st_.has_uav_detection = true;
        // Only box-ranged detections feed the 3-D track. A point detection is a bearing with a
        // pseudo-range (the assumed altitude, or half the maximum range): fused into the track,
        // the rays of false positives in different directions, all through the camera, meet at
        // the camera, and the track collapsed onto the interceptor itself with a sigma under
        // 1 m (docs/results.md, twenty-first session). FOLLOW_LONG_RANGE and the gimbal use the
        // point itself (last_uav_detection).
        if (ru.ranged && target_.update(f.stamp, ru.position, ru.covariance)) ++result_.detections_used;
        if (ru.ranged && ms_.ball_model == BallModel::Pendulum) ball_pendulum_.update_carrier(f.stamp, ru.position, ru.covariance);
      }
      if (best_ball != nullptr) {
        fr.ball = true;
        const bool used = ms_.ball_model == BallModel::Pendulum ? ball_pendulum_.update(f.stamp, rb.position, rb.covariance)
                                                                 : ball_.update(f.stamp, rb.position, rb.covariance);
        if (used) ++result_.detections_used;
      }
      // balloon: gated around the estimate (a false positive must not drag it); a stale estimate
      // is replaced while searching; frozen during the pass (the stand-off view, almost level,
      // ranges z best; close up the box is clipped)
      if (best_balloon != nullptr && rl.ranged) {
        const double gate = ms_.guidance.balloon_gate + 0.25 * (rl.position - cam).norm();
        const bool stale = fsm_.state() == State::SEARCH_BALLOONS && t - st_.balloon_seen_s > 0.5;
        if (!st_.balloon_ok || stale || cost_balloon <= gate) {
          fr.balloon = true;
          if (fsm_.state() != State::BURST_BALLOON)
            st_.balloon_est = st_.balloon_ok && !stale ? Eigen::Vector3d(0.7 * st_.balloon_est + 0.3 * rl.position) : rl.position;
          st_.balloon_ok = true;
          st_.balloon_seen_s = t;
        }
      }
      const EventBatch b = events_.push(fr);
      for (int i = 0; i < b.count; ++i) {
        const Event e = b.events[static_cast<std::size_t>(i)];
        if ((e == Event::LONG_RANGE_UAV_DETECTED || e == Event::SHORT_RANGE_UAV_DETECTED) &&
            result_.first_detection_s < 0)
          result_.first_detection_s = t;
        if (e == Event::DETECTION_LOST && fsm_.state() == State::CATCH_BALL) continue;  // keep the plan
        dispatch(e);
      }
    }
  }

  // ---- FSM -----------------------------------------------------------------------------------
  bool dispatch(Event e) {
    const State before = fsm_.state();
    const bool fired = fsm_.dispatch(e, ctx_);
    if (fired && fsm_.state() != before) {
      if (before == State::CATCH_BALL) close_attempt(e == Event::SUCCESSFUL_CATCH);
      if (e == Event::SUCCESSFUL_CATCH && before != State::CATCH_BALL) record_catch_after_pass();
      on_state_entry();
    } else if (fired && e == Event::SUCCESSFUL_CATCH) {
      close_attempt(true);
    }
    return fired;
  }

  void on_state_entry() {
    st_.state_entry_s = world_.time();
    const State s = fsm_.state();
    // The guard `catch_feasible` is computed by housekeeping_events() in FOLLOW_SHORT_RANGE only.
    // A value from an earlier stay (or the context's default) must not let a detector's
    // BALL_DETECTED, dispatched before this stay's first check, start an attempt: a fifth of
    // the intercept's missed attempts started so, before its path fit was even accepted.
    ctx_.catch_feasible = false;
    events_.set_tracking(s == State::FOLLOW_LONG_RANGE ? FrameResult::Detector::LongRange
                                                       : FrameResult::Detector::ShortRange);
    if (s == State::CATCH_BALL) {
      GuidanceInput in = guidance_input(world_.time());
      guidance_->strategy().begin(in, guidance_->settings(), st_.plan);
      AttemptRecord a;
      a.chase = !intercept_;
      a.start_s = world_.time();
      a.start_track_error = (st_.last_ref - world_.interceptor().position).norm();
      a.start_rel_speed = (in.velocity - in.target.velocity).norm();
      a.start_target_accel = in.target.acceleration.head<2>().norm();
      if (a.chase) {  // the turn guard is the chase's: NaN for the intercept's own attempts
        a.start_peak_accel_ahead = turn_ahead(world_.time(), st_.plan.duration + guidance_->settings().catch_pass_time);
        a.start_turn_forecast = turn_forecast(world_.time());
      }
      const Eigen::Vector3d ve = ball_velocity_error(world_.time());
      a.vel_start_along = ve.x();
      a.vel_start_cross = ve.y();
      a.vel_start_vertical = ve.z();
      st_.vel_sq.setZero();
      st_.vel_n = 0;
      result_.attempt_log.push_back(a);
    }
    if (s == State::SEARCH) st_.search_origin = st_.search_clock;
    if (s == State::SEARCH_BALLOONS) st_.balloon_ok = false;
    if (s == State::APPROACH_BALLOON || s == State::BURST_BALLOON) {
      Eigen::Vector3d d = st_.balloon_est - st_.own_p;
      d.z() = 0;
      st_.burst_dir = d.norm() > 1e-6 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::UnitX();
    }
  }

  void record_catch_after_pass() {
    AttemptRecord a;
    a.start_s = a.end_s = world_.time();
    a.caught = true;
    a.after_pass = true;
    a.chase = result_.attempt_log.empty() ? !intercept_ : result_.attempt_log.back().chase;  // the pass it follows
    a.min_ball_distance = ball_distance();
    if (world_.stats().capture_relative_speed >= 0) a.relative_speed = world_.stats().capture_relative_speed;
    result_.attempt_log.push_back(a);
  }

  void close_attempt(bool caught) {
    if (result_.attempt_log.empty()) return;
    AttemptRecord& a = result_.attempt_log.back();
    if (a.end_s > 0) return;
    a.end_s = world_.time();
    a.caught = caught;
    a.plan_stats = guidance_->strategy().plan_stats();
    if (caught && world_.stats().capture_relative_speed >= 0) a.relative_speed = world_.stats().capture_relative_speed;
  }

  void housekeeping_events(double t) {
    const State s = fsm_.state();
    const double in_state = t - st_.state_entry_s;
    if (s == State::TAKE_OFF && std::abs(st_.own_p.z() - ms_.search.altitude) < ms_.takeoff_altitude_tolerance &&
        in_state > 1.0)
      dispatch(Event::TAKE_OFF_DONE);
    if (!ctx_.ball_task_done && t >= ctx_.ball_deadline_s &&
        (s == State::TAKE_OFF || s == State::SEARCH || s == State::FOLLOW_LONG_RANGE ||
         s == State::FOLLOW_SHORT_RANGE || s == State::CATCH_BALL))
      dispatch(Event::TRIAL_TIME_UP);
    if ((s == State::SEARCH_BALLOONS || s == State::APPROACH_BALLOON || s == State::BURST_BALLOON) &&
        t >= sc_.duration - ms_.landing_reserve)
      dispatch(Event::TRIAL_TIME_UP);
    if (s == State::DELIVER) {
      if (world_.ball_in_delivery_zone() || !world_.ball_caught()) {
        result_.delivered = world_.ball_in_delivery_zone();
        dispatch(Event::DELIVERED);
      } else if (t > sc_.duration - 10.0) {
        dispatch(Event::TRIAL_TIME_UP);
      }
    }
    if (s == State::LAND && world_.interceptor().on_ground && in_state > 1.0) dispatch(Event::LANDED);
    if (s == State::FOLLOW_SHORT_RANGE) {
      // level-triggered: BALL_DETECTED while the ball lock holds and the guard allows a catch
      GuidanceInput in = guidance_input(t);
      in.target_peak_accel_ahead = turn_forecast(t);
      ctx_.catch_feasible = in_state > 1.0 && guidance_->strategy().feasible(in, guidance_->settings());
      if (events_.ball_locked() && ctx_.catch_feasible) dispatch(Event::BALL_DETECTED);
    }
    if (s == State::CATCH_BALL) {
      auto& a = result_.attempt_log.back();
      a.max_target_accel = std::max(a.max_target_accel, world_.target().acceleration.head<2>().norm());
      const Eigen::Vector3d ve = ball_velocity_error(t);
      if (ve.allFinite()) {
        st_.vel_sq += ve.cwiseAbs2();
        ++st_.vel_n;
        const Eigen::Vector3d rms = (st_.vel_sq / st_.vel_n).cwiseSqrt();
        a.vel_rms_along = rms.x();
        a.vel_rms_cross = rms.y();
        a.vel_rms_vertical = rms.z();
      }
      const double d = ball_distance();
      if (d < a.min_ball_distance && !world_.ball_caught()) {
        a.min_ball_distance = d;
        a.relative_speed = (world_.ball().velocity - world_.interceptor().velocity).norm();
        // the closest pass in the ball's motion frame (along, cross, vertical)
        const Eigen::Matrix3d Ft =
            ball_frame(horizontal_direction(world_.ball().velocity, Eigen::Vector3d::UnitX())).transpose();
        auto put = [&](double& along, double& cross, double& vertical, const Eigen::Vector3d& v) {
          const Eigen::Vector3d f = Ft * v;
          along = f.x();
          cross = f.y();
          vertical = f.z();
        };
        put(a.along, a.cross, a.vertical, world_.ball().position - world_.gripper_center());
        const TrackEstimate be = ball_estimate(t);
        put(a.est_along, a.est_cross, a.est_vertical,
            be.valid ? Eigen::Vector3d(be.position - world_.ball().position) : Eigen::Vector3d::Constant(NAN));
        a.est_age = be.age_s;
        a.vel_along = ve.x();  // ball_velocity_error is in the frame already
        a.vel_cross = ve.y();
        a.vel_vertical = ve.z();
        put(a.track_along, a.track_cross, a.track_vertical, st_.last_ref - world_.interceptor().position);
        put(a.plan_along, a.plan_cross, a.plan_vertical,
            st_.goal.position + ms_.guidance.gripper_height * Eigen::Vector3d::UnitZ() - be.position);
        put(a.lag_along, a.lag_cross, a.lag_vertical, st_.last_ref - st_.goal.position);
      }
      const GuidanceInput in = guidance_input(t);
      const PlanEnd end = guidance_->strategy().finished(in, guidance_->settings(), st_.plan);
      if (end != PlanEnd::Running) {
        a.end = end;
        dispatch(Event::CATCH_MISSED);
      }
    }
    if (s == State::SEARCH_BALLOONS && ctx_.balloons_left <= 0) dispatch(Event::ALL_BALLOONS_DONE);
    if (s == State::APPROACH_BALLOON) {
      const Goal g = guidance_->approach_balloon(guidance_input(t), st_.balloon_est);
      if ((g.position - st_.own_p).norm() < 0.3 && st_.own_v.norm() < 0.6) dispatch(Event::APPROACH_DONE);
      else if (in_state > 40.0) dispatch(Event::BALLOON_LOST);
    }
    if (s == State::BURST_BALLOON && in_state > 2.0 * ms_.guidance.balloon_standoff / ms_.guidance.balloon_pass_speed + 2.0)
      dispatch(Event::CATCH_MISSED);
  }

  /// Evaluation only (truth): the ball estimate's velocity minus the true velocity in the ball's
  /// horizontal-motion frame (along, cross, vertical); NaN without a valid estimate.
  [[nodiscard]] Eigen::Vector3d ball_velocity_error(double t) const {
    const TrackEstimate be = ball_estimate(t);
    if (!be.valid) return Eigen::Vector3d::Constant(NAN);
    return ball_frame(horizontal_direction(world_.ball().velocity, Eigen::Vector3d::UnitX())).transpose() *
           (be.velocity - world_.ball().velocity);
  }

  /// The ball estimate of the chosen model (MissionSettings::ball_model).
  [[nodiscard]] TrackEstimate ball_estimate(double t) const {
    return ms_.ball_model == BallModel::Pendulum ? ball_pendulum_.estimate(t) : ball_.estimate(t);
  }

  // ---- guidance and control -----------------------------------------------------------------
  GuidanceInput guidance_input(double t) const {
    GuidanceInput in;
    in.time_s = t;
    in.state_time_s = t - st_.state_entry_s;
    in.position = st_.own_p;
    in.velocity = st_.own_v;
    in.yaw = st_.own_yaw;
    in.target = target_.estimate(t);
    in.ball = ball_estimate(t);
    return in;
  }

  /// The chase's turn guard: the target's peak horizontal acceleration over [t, t + horizon], by
  /// the learned figure eight once it is fitted, by the track's trend before; NaN: the guard is
  /// off (or the strategy is the intercept, which has no turn guard), or neither can tell.
  [[nodiscard]] double turn_ahead(double t, double horizon) const {
    if (!chase_path_) return NAN;
    return chase_path_->accepted() ? chase_path_->peak_accel_ahead(t, horizon) : turn_trend_.peak_accel_ahead(t, horizon);
  }

  /// The turn guard's forecast at t (turn_ahead over catch_turn_horizon; NaN when the horizon is
  /// 0), computed once per time: the guard and the attempt it starts read the same value.
  double turn_forecast(double t) {
    if (t != st_.turn_forecast_s) {
      const double horizon = guidance_->settings().catch_turn_horizon;
      st_.turn_forecast = horizon > 0 ? turn_ahead(t, horizon) : NAN;
      st_.turn_forecast_s = t;
    }
    return st_.turn_forecast;
  }

  /// The learned figure eight: the intercept's, or the chase's (null without its turn guard).
  [[nodiscard]] const LearnedTargetPath* learned_path() const {
    return intercept_ ? &intercept_->path() : chase_path_.get();
  }

  /// The target at t on the learned figure eight, when SEARCH may trust it: the path is accepted
  /// and its last sample at most guidance.reacquire_max_age old (the phase drifts with the speed's
  /// error while no sample arrives); NaN otherwise.
  [[nodiscard]] Eigen::Vector3d target_prediction(double t) const {
    const LearnedTargetPath* path = learned_path();
    const double max_age = ms_.guidance.reacquire_max_age;
    if (path == nullptr || !(max_age > 0) || !path->accepted() || !(t - path->last_sample_s() <= max_age))
      return Eigen::Vector3d::Constant(NAN);
    return path->learner().predict_target(t).p;
  }

  void replan(double t) {
    GuidanceInput in = guidance_input(t);
    guidance_->strategy().observe(in);
    if (chase_path_) {
      chase_path_->observe(t, in.target);
      turn_trend_.observe(t, in.target, ms_.chase_path.max_track_sigma);
    }
    const State s = fsm_.state();
    if (s == State::SEARCH) in.target_prediction = target_prediction(t);
    const Eigen::Vector3d pad(sc_.arena.takeoff_pad_center.x(), sc_.arena.takeoff_pad_center.y(), 0.0);
    const Eigen::Vector3d zone(sc_.arena.delivery_zone_center.x(), sc_.arena.delivery_zone_center.y(), 0.0);
    Goal g;
    switch (s) {
      case State::START_STATE:
      case State::DONE:
        g.position = st_.own_p;
        g.max_speed = 0.1;
        g.control = ControlProfile::Smooth;
        break;
      case State::TAKE_OFF: g = guidance_->take_off(in, pad); break;
      case State::SEARCH: g = guidance_->search(in, st_.search_clock); break;
      case State::FOLLOW_LONG_RANGE:
        g = guidance_->follow_long_range(in, st_.has_uav_detection ? st_.last_uav_detection : search_.centre());
        break;
      case State::FOLLOW_SHORT_RANGE: g = guidance_->follow_short_range(in); break;
      case State::CATCH_BALL: g = guidance_->strategy().goal(in, guidance_->settings(), st_.plan); break;
      case State::DELIVER: g = guidance_->deliver(in, zone); break;
      case State::SEARCH_BALLOONS: g = guidance_->search_balloons(in, arena_, st_.balloon_clock); break;
      case State::APPROACH_BALLOON: g = guidance_->approach_balloon(in, st_.balloon_est); break;
      case State::BURST_BALLOON: g = guidance_->burst_balloon(in, st_.balloon_est, st_.burst_dir); break;
      case State::LAND: g = guidance_->land(in, world_.ball_caught() ? zone : pad); break;
    }
    // after balloons, LAND transits to the spot at the balloon cruise altitude, above every pole
    // (land() keeps max(z, 3 m), lower than a 4 m pole top; it descends only over the spot)
    if (s == State::LAND && ctx_.task != Task::Ball && (g.position - in.position).head<2>().norm() >= 1.0)
      g.position.z() = std::max(g.position.z(), ms_.guidance.balloon_cruise_altitude);
    // keep the goal and the reference inside the geofence (margin for the hull and tracking)
    const double m = sc_.arena.geofence_margin + ms_.geofence_margin;
    // LAND goes below min_altitude only over its spot. In transit the floor is min_altitude as in
    // flight: the reference shares one acceleration cap between its axes, a long horizontal turn
    // left nothing to brake a descent begun before LAND, and the vehicle went on down to the
    // ground 45 m from the spot (chase, 8 m/s moderate, seed 303; docs/results.md, twenty-fifth
    // session). land() puts the goal over the spot (within 1 m) when it descends.
    const bool over_spot = s == State::LAND && (g.position - in.position).head<2>().norm() < 1.0;
    g.box_min = Eigen::Vector3d(m, m, over_spot ? -1.0 : ms_.guidance.min_altitude);
    g.box_max = Eigen::Vector3d(sc_.arena.size.x() - m, sc_.arena.size.y() - m, sc_.arena.size.z() - m);
    if (s == State::START_STATE || s == State::TAKE_OFF) g.box_min.z() = -1.0;
    // keep-out of the target's body: near it (horizontally), stay well below it; also with the
    // ball caught: the catch leaves the vehicle under the target, rising into the ball (without
    // it, 15 of 75 catches at 5 m/s calm hit the target in the first second of DELIVER)
    // (never within 1 m of min_altitude, also in LAND: TargetKeepOut::Settings::min_altitude)
    const double top = keepout_.ceiling(t, in.target, st_.own_p, g.box_min.z(), s == State::CATCH_BALL ? &in.ball : nullptr);
    g.box_max.z() = std::min(g.box_max.z(), top);
    g.position = g.position.cwiseMax(g.box_min).cwiseMin(g.box_max);
    st_.goal = g;
    if (s == State::SEARCH) st_.search_clock += replan_every_ * dt_;
    if (s == State::SEARCH_BALLOONS) st_.balloon_clock += replan_every_ * dt_;
  }

  void control(double t) {
    const StateProfile prof = fsm_.profile();
    reference_.update(t, dt_, st_.goal, ms_.horizon, 0.05);
    const ReferenceSampleM r = reference_.sample(t);
    Stopwatch sw;
    detail::AttitudeSetpoint u;
    if (ms_.controller == ControllerKind::Nmpc) {
      nmpc_->set_weights(st_.goal.control == ControlProfile::Aggressive ? nmpc::WeightPreset::Aggressive
                                                                     : nmpc::WeightPreset::Gentle);
      // soft bounds: under the goal box's top (keep-out ceiling or geofence), inside the
      // geofence horizontally (validated weight and margin, finite box: this cannot fail)
      const double gm = sc_.arena.geofence_margin + ms_.nmpc_geofence_margin;
      (void)nmpc_->set_position_bounds(Eigen::Vector3d(gm, gm, -INFINITY),
                                       Eigen::Vector3d(sc_.arena.size.x() - gm, sc_.arena.size.y() - gm, st_.goal.box_max.z()),
                                       ms_.nmpc_bounds_weight);
      nmpc::Odometry z;
      z.t = t;
      z.p = st_.own_p;
      z.v = st_.own_v;
      z.rpy = euler_from_rotation(st_.own_R);
      const nmpc::NmpcOutput& o = nmpc_->step(z, NmpcReference{&reference_}, t);
      if (o.safe_command || !usable(o.status)) ++result_.controller_failures;
      u.roll = o.command.roll;
      u.pitch = o.command.pitch;
      u.yaw_rate = o.command.yaw_rate;
      u.thrust = o.command.thrust;
      if (world_.ball_caught()) u.thrust *= (sc_.interceptor.mass + sc_.ball.mass) / sc_.interceptor.mass;
    } else {
      u = controller_.update(dt_, st_.own_p, st_.own_v, st_.own_yaw, r.p, r.v, r.a, r.yaw, st_.goal.control);
    }
    const double us = sw.elapsed_us();
    solve_times_.push_back(static_cast<float>(us));
    ++result_.controller_calls;
    st_.cmd.attitude.roll = u.roll;
    st_.cmd.attitude.pitch = u.pitch;
    st_.cmd.attitude.yaw_rate = u.yaw_rate;
    st_.cmd.attitude.thrust = u.thrust;
    if (fsm_.state() == State::START_STATE || fsm_.state() == State::DONE ||
        (fsm_.state() == State::LAND && world_.interceptor().on_ground && t - st_.state_entry_s > 0.5)) {
      st_.cmd.attitude = sim::AttitudeCommand{};
    }
    if (world_.ball_caught()) controller_.set_mass(sc_.interceptor.mass + sc_.ball.mass);
    st_.cmd.long_range_detector = prof.long_range_detector;
    st_.cmd.short_range_detector = prof.short_range_detector;
    // gimbal (adapter): point at what the state needs
    const Eigen::Vector3d cam = st_.own_p + st_.own_R * sc_.camera.offset_body;
    const TrackEstimate te = target_.estimate(t), be = ball_estimate(t);
    switch (prof.gimbal) {
      case GimbalMode::SearchUp: {
        if (fsm_.state() == State::SEARCH) {
          if (const Eigen::Vector3d p = target_prediction(t); p.allFinite()) {
            st_.cmd.gimbal = point_gimbal_at(cam, p);
            break;
          }
        }
        const Eigen::Vector3d c = arena_.centre();
        st_.cmd.gimbal.yaw = std::atan2(c.y() - st_.own_p.y(), c.x() - st_.own_p.x());
        st_.cmd.gimbal.elevation = search_.camera_pitch_up_rad();
        break;
      }
      case GimbalMode::TrackTarget:
        if (te.valid) st_.cmd.gimbal = point_gimbal_at(cam, 0.5 * (te.position + ball_or_target({.target = te, .ball = be}, ms_.guidance).position));
        else if (st_.has_uav_detection) st_.cmd.gimbal = point_gimbal_at(cam, st_.last_uav_detection);
        break;
      case GimbalMode::TrackBall:
        if (be.valid) st_.cmd.gimbal = point_gimbal_at(cam, be.position);
        else if (te.valid) st_.cmd.gimbal = point_gimbal_at(cam, te.position);
        break;
      case GimbalMode::LookDown:
        st_.cmd.gimbal.yaw = st_.own_yaw;
        st_.cmd.gimbal.elevation = -0.35;
        if (st_.balloon_ok && fsm_.state() != State::SEARCH_BALLOONS) st_.cmd.gimbal = point_gimbal_at(cam, st_.balloon_est);
        break;
      case GimbalMode::Stowed:
        st_.cmd.gimbal.yaw = st_.own_yaw;
        st_.cmd.gimbal.elevation = 0.0;
        break;
    }
    st_.cmd.gimbal.roll = 0.0;
    st_.last_ref = r.p;
    st_.last_ref_v = r.v;
    st_.last_solve_us = us;
    if (st_.balloon_ok && t - st_.balloon_seen_s > 3.0 && fsm_.state() == State::APPROACH_BALLOON) {
      st_.balloon_ok = false;
      dispatch(Event::BALLOON_LOST);
    }
  }

  void record(double t) {
    const auto& x = world_.interceptor();
    const sim::WorldStats& st = world_.stats();
    result_.min_target_clearance = st.min_target_clearance;
    result_.peak_speed = st.peak_speed;
    if (log_every_ > 0 && st_.tick % log_every_ == 0) {
      LogSample s;
      s.t = t;
      s.state = fsm_.state();
      s.interceptor = x.position;
      s.interceptor_velocity = x.velocity;
      s.estimate = st_.own_p;
      s.reference = st_.last_ref;
      s.reference_velocity = st_.last_ref_v;
      s.goal = st_.goal.position;
      s.ceiling = st_.goal.box_max.z();
      if (const TrackEstimate te = target_.estimate(t); te.valid) {
        s.target_estimate = te.position;
        s.target_estimate_sigma = te.position_sigma;
        s.target_estimate_age = te.age_s;
      }
      s.target = world_.target().position;
      s.ball = world_.ball().position;
      const TrackEstimate be = ball_estimate(t);
      s.ball_estimate = be.position;
      s.ball_estimate_valid = be.valid;
      s.ball_estimate_age = be.age_s;
      s.ball_distance = ball_distance();
      s.target_clearance = sim::cylinder_clearance(x.position, sc_.interceptor.hull_radius, sc_.interceptor.hull_height,
                                                   world_.target().position, sc_.target.body_radius,
                                                   sc_.target.body_height);
      s.speed = x.velocity.norm();
      s.solve_time_us = st_.last_solve_us;
      s.debug_valid = guidance_->strategy().debug(t, s.planned, s.predicted_ball);
      log_.push_back(s);
    }
  }

  bool end(const std::string& reason) {
    st_.finished = true;
    if (fsm_.state() == State::CATCH_BALL) close_attempt(world_.ball_caught());
    const sim::WorldStats& st = world_.stats();
    result_.end_reason = reason;
    result_.finished = reason == "done";
    result_.sim_time_s = world_.time();
    if (const LearnedTargetPath* path = learned_path()) {
      result_.path_fits = path->fits();
      result_.path_fits_accepted = path->accepted_fits();
      result_.path_fit_rejections = path->rejections();
    }
    result_.wall_time_s = wall_.elapsed_s();
    result_.realtime_factor = result_.wall_time_s > 0 ? result_.sim_time_s / result_.wall_time_s : 0.0;
    result_.caught = world_.ball_caught();
    result_.catch_time_s = st.catch_time;
    result_.capture_relative_speed = st.capture_relative_speed;
    if (result_.caught && result_.first_detection_s >= 0 && st.catch_time >= 0)
      result_.time_to_catch_s = st.catch_time - result_.first_detection_s;
    result_.attempts = ctx_.attempts;
    result_.misses = ctx_.misses;
    result_.collisions = st.target_collisions;
    result_.pole_collisions = st.pole_collisions;
    result_.tether_contacts = st.tether_contacts;
    result_.geofence_violations = st.geofence_violations;
    result_.capture_rejections = st.capture_rejections;
    result_.min_target_clearance = st.min_target_clearance;
    result_.min_ball_distance = st.min_ball_distance;
    result_.peak_speed = st.peak_speed;
    result_.balloons_popped = st.balloons_popped;
    result_.transitions = fsm_.transitions();
    if (!solve_times_.empty()) {
      double sum = 0, mx = 0;
      for (float v : solve_times_) {
        sum += v;
        mx = std::max(mx, static_cast<double>(v));
      }
      result_.solve_time_mean_us = sum / solve_times_.size();
      result_.solve_time_max_us = mx;
      std::vector<float> tmp = solve_times_;
      const std::size_t k = static_cast<std::size_t>(0.99 * (tmp.size() - 1));
      std::nth_element(tmp.begin(), tmp.begin() + static_cast<std::ptrdiff_t>(k), tmp.end());
      result_.solve_time_p99_us = tmp[k];
    }
    return false;
  }

  sim::Scenario sc_;
  MissionSettings ms_;
  sim::World world_;
  Arena arena_;
  SearchPattern search_;
  ChaseStrategy chase_;
  std::unique_ptr<InterceptCatchStrategy> intercept_;
  std::unique_ptr<LearnedTargetPath> chase_path_;  ///< the chase's learned figure eight (null: intercept, guard off)
  TargetTurnTrend turn_trend_;                     ///< ... and its turn guard's stand-in until it is fitted
  std::unique_ptr<Guidance> guidance_;
  StateMachine fsm_;
  FsmContext ctx_;
  EventGenerator events_;
  detail::TrackFilter target_, ball_;
  TargetKeepOut keepout_;
  detail::PendulumBallFilter ball_pendulum_;
  detail::PositionController controller_;
  std::unique_ptr<nmpc::NmpcController> nmpc_;
  std::unique_ptr<est::StateEstimator> estimator_;
  ReferenceGenerator reference_;
  /// Everything one trial changes, reset as a whole in setup() (`st_ = {}`): a runner reused for
  /// the next trial (the app's campaign workers) flies it exactly as a fresh one
  /// (MissionClosedLoop.AReusedRunnerFliesASeedAsAFreshOne). A new per-trial member goes here.
  struct TrialState {
    CatchPlan plan;
    Goal goal;
    sim::Command cmd;
    Eigen::Vector3d own_p = Eigen::Vector3d::Zero(), own_v = Eigen::Vector3d::Zero();
    Eigen::Matrix3d own_R = Eigen::Matrix3d::Identity();
    double own_yaw = 0;
    Eigen::Vector3d last_uav_detection = Eigen::Vector3d::Zero();  ///< the gimbal's and long range's fallback
    bool has_uav_detection = false;
    Eigen::Vector3d balloon_est = Eigen::Vector3d::Zero(), burst_dir = Eigen::Vector3d::UnitX();
    bool balloon_ok = false;
    double balloon_seen_s = -1e9;
    int balloon_idx = -1;
    double balloon_clock = 0;  ///< time spent in SEARCH_BALLOONS (the sweep resumes)
    Eigen::Vector3d last_ref = Eigen::Vector3d::Zero(), last_ref_v = Eigen::Vector3d::Zero();
    Eigen::Vector3d vel_sq = Eigen::Vector3d::Zero();  ///< sum of squared ball-velocity errors this attempt
    int vel_n = 0;
    double last_solve_us = 0;
    long tick = 0;
    double state_entry_s = 0, search_clock = 0, search_origin = 0;
    double turn_forecast = NAN, turn_forecast_s = NAN;  ///< turn_forecast()'s value and its time
    long rtk_accepted = 0, rtk_gated_mark = 0;
    bool finished = false;
  } st_;
  double dt_ = 0.01;
  long ticks_per_control_ = 4, replan_every_ = 5, log_every_ = 5;
  TrialResult result_;
  std::vector<LogSample> log_;
  std::vector<float> solve_times_;
  Stopwatch wall_;
  bool ready_ = false;
};

}  // namespace flytrap::mission

