#pragma once
// Guidance per mission state: where to go, how fast, with which controller profile. Guidance is
// pure: it maps (own state, target and ball estimates, state time) to a moving goal
//   g(tau) = p + v tau + a tau^2 / 2     (tau >= 0, seconds from now)
// for the reference the vehicle should track, plus a speed cap. The runner turns the goal into a
// smooth reference (mission/reference.hpp) or a planned trajectory, and the NMPC tracks it.
//
// The paper's rules:
//  - FOLLOW_LONG_RANGE: on every long-range detection, a point 5 m towards it in x-y at high speed,
//    altitude kept constant and low;
//  - FOLLOW_SHORT_RANGE: towards the detection keeping 4 m from the target, below it; slow down
//    under 6 m (a safety cap on the closing speed);
//  - CATCH_BALL: align the ball with the gripper (mounted above the centre of mass); keep flying
//    the plan when the ball leaves the field of view.
// Catch geometry used here (the "chase" strategy): the gripper goal is the predicted ball plus an
// offset behind (along the ball's horizontal velocity) and below, both shrinking to zero over the
// catch time, so the vehicle matches the ball's velocity from behind/below and then rises and
// closes gently: the relative velocity at capture is (d0, h0) / T_catch.
//
// Strategies are pluggable (`CatchStrategy`): issue 9's predictive intercept implements the same
// interface and is selected by `InterceptStrategy`.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string_view>

#include "flytrap/mission/fsm.hpp"
#include "flytrap/mission/search_pattern.hpp"

namespace flytrap::mission {

/// A filtered estimate of a moving object (target UAV or ball), world frame.
struct TrackEstimate {
  bool valid = false;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();
  double position_sigma = 1e3;  ///< 1-sigma position uncertainty (largest axis) [m]
  double age_s = 1e9;           ///< time since the last measurement update [s]
  /// Constant-acceleration prediction tau seconds ahead (acceleration faded over `fade_s`).
  [[nodiscard]] Eigen::Vector3d predict(double tau, double fade_s = 0.5) const {
    const double ta = std::min(tau, fade_s);
    return position + velocity * tau + 0.5 * acceleration * ta * (2.0 * tau - ta);
  }
  [[nodiscard]] Eigen::Vector3d predict_velocity(double tau, double fade_s = 0.5) const {
    return velocity + acceleration * std::min(tau, fade_s);
  }
};

/// The moving goal a state asks for.
struct Goal {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      ///< of the vehicle's CoM
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();      ///< feed-forward
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();  ///< feed-forward
  double yaw = 0.0;
  double max_speed = 2.0;          ///< reference speed cap [m/s]
  double max_accel = 4.0;          ///< reference acceleration cap [m/s^2]
  double stiffness = 1.0;          ///< reference filter natural frequency [rad/s]
  ControlProfile control = ControlProfile::Normal;
  bool holds_plan = false;         ///< CATCH_BALL: the goal comes from a frozen plan
  double max_vertical_speed = 4.0; ///< reference climb / sink rate cap [m/s]
  /// the reference stays in this box (the runner sets it from the geofence)
  Eigen::Vector3d box_min = Eigen::Vector3d::Constant(-1e9);
  Eigen::Vector3d box_max = Eigen::Vector3d::Constant(1e9);
};

struct GuidanceSettings {
  // vehicle
  double gripper_height = 0.35;  ///< gripper cage centre above the CoM [m] (body z)
  double v_max = 15.0;           ///< paper: 15 m/s
  double a_max = 20.0;           ///< paper: 20 m/s^2 (the reference uses less, see below)
  double f_maxv = 6.5;           ///< paper's maximum velocity factor
  // follow long range
  double long_range_step = 5.0;      ///< paper: 5 m towards each detection
  double follow_altitude = 4.0;      ///< low constant altitude in FOLLOW_LONG_RANGE [m]
  // follow short range
  double standoff = 4.0;             ///< paper: 4 m from the target (horizontal, behind)
  double below_ball = 1.2;           ///< gripper this far below the ball while following [m]
  double slowdown_radius = 6.0;      ///< paper: safety slow-down under 6 m
  double closing_speed_near = 2.5;   ///< closing-speed cap inside the slow-down radius [m/s]
  double tether_length = 1.45;       ///< ball under the target [m]
  double min_altitude = 1.5;         ///< never lower than this [m]
  // catch (chase strategy)
  double catch_closing_speed = 2.0;  ///< relative speed along the ball's motion while closing [m/s]
  double catch_closing_ramp = 0.8;   ///< the closing speed ramps up over this time [s]
  double catch_level_distance = 1.6; ///< the cage is level with the ball from this far behind [m]
  double catch_pass_distance = 0.6;  ///< the attempt ends this far past the ball [m]
  double catch_level_offset = 0.0;   ///< cage centre this far above the ball centre when level [m]
  double catch_max_stale = 0.8;      ///< abort when the ball was not measured for this long [s]
  /// the scheduled offset never leads the measured one (ball estimate - cage, along the motion) by
  /// more than this: a vehicle that lags its reference (8 m/s) still closes and rises in order [m]
  double catch_max_lead = 0.8;
  double catch_overrun = 3.0;        ///< the attempt ends at the latest this far past the ball on the schedule [m]
  double catch_max_sigma = 0.5;      ///< catch only with a ball estimate this good [m]
  double catch_max_target_accel = 3.0;  ///< ... and not in a hard turn [m/s^2]
  double catch_start_max_error = 2.0;   ///< ... and when close to the follow pose [m]
  // balloons. The pole top is the balloon's bottom, so the hull (a vertical cylinder of
  // +-hull_height/2 about the CoM) clears a pole whenever the CoM is above the balloon centre,
  // and it touches the balloon while the CoM is within hull_height/2 + radius above it
  // (0.45 m for the defaults; the front needle plate within 0.12 + radius): the pass flies the CoM
  // `balloon_pass_height` above the balloon centre, between the two.
  double balloon_standoff = 3.0;     ///< approach point this far from the balloon [m]
  double balloon_pass_speed = 2.0;   ///< burst pass speed [m/s]
  double balloon_pass_height = 0.25; ///< CoM above the balloon centre during the pass [m]
  double balloon_pass_through = 1.5; ///< the pass ends this far past the balloon centre [m]
  /// search and transit altitude: above every pole top + balloon + hull_height/2 (4.68 m default)
  double balloon_cruise_altitude = 5.0;
  double balloon_descend_radius = 1.2; ///< leave the cruise altitude only this close to the stand-off point [m]
  double balloon_gate = 1.0;         ///< balloon detections farther than this + 25 % of the range from the estimate are ignored [m]
  // limits of the smooth reference
  double ref_accel_search = 2.0;
  double ref_accel_fast = 8.0;
  double ref_accel_catch = 10.0;
};

/// The inputs every guidance rule reads.
struct GuidanceInput {
  double time_s = 0.0;
  double state_time_s = 0.0;  ///< time since the current state was entered
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  TrackEstimate target;
  TrackEstimate ball;
};

/// Paper's T_seg velocity: v = f_v / f_maxv * v_max.
inline double state_speed(const GuidanceSettings& s, double velocity_factor) {
  return std::clamp(velocity_factor / s.f_maxv, 0.0, 1.0) * s.v_max;
}

/// Horizontal unit vector of v, or `fallback` when v is (nearly) vertical / zero.
inline Eigen::Vector3d horizontal_direction(const Eigen::Vector3d& v,
                                            const Eigen::Vector3d& fallback) {
  Eigen::Vector3d h(v.x(), v.y(), 0.0);
  if (h.norm() > 0.5) return h.normalized();
  Eigen::Vector3d f(fallback.x(), fallback.y(), 0.0);
  if (f.norm() > 1e-6) return f.normalized();
  return Eigen::Vector3d::UnitX();
}

/// The ball estimate if valid, else the target estimate moved down by the tether.
inline TrackEstimate ball_or_target(const GuidanceInput& in, const GuidanceSettings& s) {
  if (in.ball.valid) return in.ball;
  TrackEstimate b = in.target;
  b.position.z() -= s.tether_length;
  return b;
}

/// Catch plan state handed between ticks: the chase strategy freezes the approach direction and
/// the start offsets when the catch begins.
struct CatchPlan {
  bool active = false;
  double start_time_s = 0.0;
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();  ///< horizontal, along the ball motion
  double start_back = 4.0;   ///< horizontal offset behind the ball at the start [m]
  double start_below = 1.2;  ///< vertical offset below at the start [m]
  double measured_back = 1e9;  ///< measured cage offset behind the ball along `direction` [m] (chase)
  TrackEstimate last_ball;   ///< ball estimate used when the ball leaves the field of view
  double last_ball_time_s = 0.0;
};

/// Chase: the paper's (ChaseStrategy below). Intercept: issue 9's predictive intercept on the
/// learned figure eight (mission/intercept_strategy.hpp).
enum class InterceptStrategy : std::uint8_t { Chase, Intercept };
constexpr std::string_view to_string(InterceptStrategy s) noexcept {
  switch (s) {
    case InterceptStrategy::Chase: return "chase";
    case InterceptStrategy::Intercept: return "intercept";
  }
  return "unknown";
}

/// A catch strategy: begins a plan when CATCH_BALL is entered, gives the goal every tick, and
/// says when the plan is over (so the runner raises CATCH_MISSED if no catch happened).
class CatchStrategy {
 public:
  virtual ~CatchStrategy() = default;
  virtual void begin(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const = 0;
  virtual Goal goal(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const = 0;
  [[nodiscard]] virtual bool finished(const GuidanceInput& in, const GuidanceSettings& s,
                                      const CatchPlan& plan) const = 0;
  /// Whether an attempt may start now (the FSM guard `catch_feasible`).
  [[nodiscard]] virtual bool feasible(const GuidanceInput& in, const GuidanceSettings& s) const = 0;
  /// Called at the guidance rate in every state (a strategy that learns from the track does so here).
  virtual void observe(const GuidanceInput& in) const { (void)in; }
  /// For logs and plots: the planned CoM position and the predicted ball at time t (false: none).
  virtual bool debug(double t, Eigen::Vector3d& planned, Eigen::Vector3d& predicted_ball) const {
    (void)t;
    (void)planned;
    (void)predicted_ball;
    return false;
  }
};

/// The follow pose: gripper `standoff` behind the ball along its motion and `below_ball` under it.
inline Goal follow_short_goal(const GuidanceInput& in, const GuidanceSettings& s) {
  Goal g;
  const TrackEstimate ball = ball_or_target(in, s);
  const Eigen::Vector3d dir = horizontal_direction(in.target.velocity, in.target.position - in.position);
  Eigen::Vector3d grip = ball.position - s.standoff * dir - s.below_ball * Eigen::Vector3d::UnitZ();
  g.position = grip - s.gripper_height * Eigen::Vector3d::UnitZ();
  g.position.z() = std::max(g.position.z(), s.min_altitude);
  g.velocity = in.target.velocity;
  g.acceleration = in.target.acceleration;
  const Eigen::Vector3d to_target = in.target.position - in.position;
  g.yaw = std::atan2(to_target.y(), to_target.x());
  // safety slow-down: near the target the closing speed is capped
  const double dist = to_target.norm();
  const double vt = in.target.velocity.norm();
  g.max_speed = dist < s.slowdown_radius ? vt + s.closing_speed_near
                                         : std::max(state_speed(s, 4.0), vt + 3.0);
  g.max_accel = s.ref_accel_fast;
  g.stiffness = 1.2;
  g.control = ControlProfile::Aggressive;
  return g;
}

/// The paper's chase, made precise for a cage above the centre of mass. Along the ball's
/// horizontal motion e (updated every tick) the cage's offset behind the ball is
///   s(t) = s0 - v_c R(t),  R(t) = t_r (u^3 - u^4 / 2) for u = t / t_r < 1, t_r / 2 + (t - t_r) after,
/// i.e. the closing speed ramps smoothly from 0 to v_c (relative speed at capture ~ v_c, far under
/// the cage's limit), and the vertical offset below the ball is
///   h(s) = h0 S((s - L) / (s0 - L)),  S(x) = 3x^2 - 2x^3 on [0, 1],
/// so the cage rises from below and is level with the ball (and the camera still sees it) for the
/// last L metres: the ball then enters the cage from behind through its open side, the tether
/// above the hull. Cross-track errors and the height error are what decide a catch; both are
/// measured by the camera's bearing (precise), while the poor box range lies along e. The attempt
/// ends `pass` metres past the ball (a miss), or when the ball estimate is stale.
class ChaseStrategy final : public CatchStrategy {
 public:
  void begin(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const override {
    const TrackEstimate ball = ball_or_target(in, s);
    plan.active = true;
    plan.start_time_s = in.time_s;
    plan.direction = horizontal_direction(ball.velocity, ball.position - in.position);
    const Eigen::Vector3d grip = in.position + s.gripper_height * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d rel = ball.position - grip;
    plan.start_back = std::clamp(rel.dot(plan.direction), s.catch_level_distance + 0.5, 8.0);
    plan.start_below = std::clamp(rel.z(), 0.0, 3.0);
    plan.measured_back = rel.dot(plan.direction);
    plan.last_ball = ball;
    plan.last_ball_time_s = in.time_s;
  }

  /// Along-track offset behind the ball and its rate at time t into the attempt.
  static void along(const GuidanceSettings& s, const CatchPlan& plan, double t, double& off, double& rate) {
    const double tr = s.catch_closing_ramp, vc = s.catch_closing_speed;
    if (t < tr) {
      const double u = t / tr;
      off = plan.start_back - vc * tr * (u * u * u - 0.5 * u * u * u * u);
      rate = -vc * (3 * u * u - 2 * u * u * u);
    } else {
      off = plan.start_back - vc * (0.5 * tr + (t - tr));
      rate = -vc;
    }
  }

  Goal goal(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const override {
    const bool fresh = in.ball.valid && in.ball.age_s < 0.25;
    if (fresh) {
      plan.last_ball = in.ball;
      plan.last_ball_time_s = in.time_s;
    }
    const TrackEstimate& ball = fresh ? in.ball : plan.last_ball;
    const double tau = fresh ? 0.0 : in.time_s - plan.last_ball_time_s;
    const Eigen::Vector3d bp = ball.predict(tau, 0.3);
    const Eigen::Vector3d bv = ball.predict_velocity(tau, 0.3);
    plan.direction = horizontal_direction(bv, plan.direction);
    const double t = in.time_s - plan.start_time_s;
    double off = 0, rate = 0;
    along(s, plan, t, off, rate);
    // measured offset of the cage behind the ball: the schedule may not lead it by more than max_lead
    const Eigen::Vector3d grip = in.position + s.gripper_height * Eigen::Vector3d::UnitZ();
    const double measured = (bp - grip).dot(plan.direction);
    if (off < measured - s.catch_max_lead) {
      off = measured - s.catch_max_lead;
      rate = -s.catch_closing_speed;
    }
    plan.measured_back = measured;
    const double L = s.catch_level_distance;
    const double span = std::max(plan.start_back - L, 1e-3);
    const double x = std::clamp((off - L) / span, 0.0, 1.0);
    const double h = plan.start_below * x * x * (3 - 2 * x);
    const double dh = (off > L && off < plan.start_back) ? plan.start_below * 6 * x * (1 - x) * rate / span : 0.0;
    const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
    // past the ball (a miss): drop below the tether before falling back
    const double drop = off < 0 ? std::min(1.0, -off / std::max(s.catch_pass_distance, 1e-3)) * 1.0 : 0.0;
    const Eigen::Vector3d offset = -off * plan.direction - h * z + (s.catch_level_offset - drop) * z;
    const Eigen::Vector3d doffset = -rate * plan.direction - dh * z;
    Goal g;
    g.position = bp + offset - s.gripper_height * z;
    g.position.z() = std::max(g.position.z(), s.min_altitude + 1.0);
    g.velocity = bv + doffset;
    // feed-forward: the carrier's (target's) acceleration, smoother than the swinging ball's
    g.acceleration = in.target.valid ? in.target.acceleration : Eigen::Vector3d::Zero();
    g.yaw = std::atan2(plan.direction.y(), plan.direction.x());
    g.max_speed = bv.norm() + s.catch_closing_speed + 3.0;
    g.max_accel = s.ref_accel_catch;
    g.stiffness = 3.0;
    g.control = ControlProfile::Aggressive;
    g.holds_plan = !fresh;
    return g;
  }

  [[nodiscard]] bool finished(const GuidanceInput& in, const GuidanceSettings& s,
                              const CatchPlan& plan) const override {
    const double t = in.time_s - plan.start_time_s;
    double off = 0, rate = 0;
    along(s, plan, t, off, rate);
    const bool stale = in.time_s - plan.last_ball_time_s > s.catch_max_stale;
    // past the ball: measured (the schedule alone would end an attempt the vehicle lags behind)
    return (off < -s.catch_pass_distance && plan.measured_back < -s.catch_pass_distance) ||
           off < -s.catch_pass_distance - s.catch_overrun || stale;
  }

  [[nodiscard]] bool feasible(const GuidanceInput& in, const GuidanceSettings& s) const override {
    if (!in.ball.valid || !in.target.valid) return false;
    if (in.ball.position_sigma > s.catch_max_sigma || in.ball.age_s > 0.2) return false;
    if (in.target.acceleration.head<2>().norm() > s.catch_max_target_accel) return false;
    const Goal f = follow_short_goal(in, s);
    return (f.position - in.position).norm() < s.catch_start_max_error &&
           (in.velocity - in.target.velocity).norm() < 2.0;
  }
};

/// All per-state guidance rules, with the catch strategy plugged in.
class Guidance {
 public:
  Guidance(const GuidanceSettings& s, const SearchPattern& search, const CatchStrategy& strategy)
      : s_(s), search_(search), strategy_(&strategy) {}

  [[nodiscard]] const GuidanceSettings& settings() const { return s_; }
  [[nodiscard]] const SearchPattern& search() const { return search_; }
  [[nodiscard]] const CatchStrategy& strategy() const { return *strategy_; }
  void set_strategy(const CatchStrategy& st) { strategy_ = &st; }

  /// Take-off: climb over the pad to the search altitude, then SEARCH starts from there.
  [[nodiscard]] Goal take_off(const GuidanceInput& in, const Eigen::Vector3d& pad) const {
    Goal g;
    g.position = Eigen::Vector3d(pad.x(), pad.y(), search_.settings().altitude);
    g.yaw = in.yaw;
    g.max_speed = 2.0;
    g.max_accel = s_.ref_accel_search;
    g.stiffness = 1.0;
    g.control = ControlProfile::Smooth;
    return g;
  }

  /// SEARCH: the semi-ellipse, the camera towards the arena's centre line.
  [[nodiscard]] Goal search(const GuidanceInput& in, double search_time_s) const {
    Goal g;
    search_.sample(search_time_s, g.position, g.velocity);
    const Eigen::Vector3d look = Eigen::Vector3d(g.position.x(), g.position.y(), 0) -
                                 Eigen::Vector3d(search_.centre().x(), search_.centre().y(), 0);
    (void)in;
    g.yaw = std::atan2(search_.inward_sign(), 0.0) + 0.0 * look.x();
    g.max_speed = search_.settings().speed * 1.5;
    g.max_accel = s_.ref_accel_search;
    g.stiffness = 0.8;
    g.control = ControlProfile::Smooth;
    return g;
  }

  /// FOLLOW_LONG_RANGE: 5 m towards the latest detection in x-y, constant low altitude. `aim` is
  /// the goal point latched at the latest detection (the runner keeps it between detections).
  [[nodiscard]] Goal follow_long_range(const GuidanceInput& in, const Eigen::Vector3d& detection) const {
    Goal g;
    Eigen::Vector3d d = detection - in.position;
    d.z() = 0.0;
    const double n = d.norm();
    Eigen::Vector3d step = Eigen::Vector3d::Zero();
    if (n > 1e-6) step = (d / n) * std::min(s_.long_range_step, n);
    g.position = in.position + step;
    g.position.z() = s_.follow_altitude;
    g.yaw = std::atan2(d.y(), d.x());
    g.max_speed = state_speed(s_, 4.0);
    // "at high speed": the 5 m point moves with the vehicle towards the detection
    if (n > s_.long_range_step) g.velocity = (d / n) * g.max_speed;
    g.max_accel = s_.ref_accel_fast;
    g.stiffness = 1.0;
    g.control = ControlProfile::Normal;
    return g;
  }

  [[nodiscard]] Goal follow_short_range(const GuidanceInput& in) const {
    return follow_short_goal(in, s_);
  }

  /// DELIVER: to the delivery zone at a moderate speed and altitude.
  [[nodiscard]] Goal deliver(const GuidanceInput& in, const Eigen::Vector3d& zone) const {
    Goal g;
    g.position = Eigen::Vector3d(zone.x(), zone.y(), 4.0);
    const Eigen::Vector3d d = g.position - in.position;
    g.yaw = d.head<2>().norm() > 1.0 ? std::atan2(d.y(), d.x()) : in.yaw;
    g.max_speed = 6.0;
    g.max_accel = 3.0;
    g.stiffness = 0.8;
    g.control = ControlProfile::Normal;
    return g;
  }

  /// LAND: descend over `spot`.
  [[nodiscard]] Goal land(const GuidanceInput& in, const Eigen::Vector3d& spot) const {
    Goal g;
    const Eigen::Vector3d h(spot.x(), spot.y(), in.position.z());
    const bool over = (h - in.position).head<2>().norm() < 1.0;
    g.position = over ? Eigen::Vector3d(spot.x(), spot.y(), -0.2) : Eigen::Vector3d(spot.x(), spot.y(), std::max(in.position.z(), 3.0));
    g.yaw = in.yaw;
    g.max_speed = over ? 0.8 : 5.0;
    g.max_accel = 2.0;
    g.stiffness = 0.8;
    g.control = ControlProfile::Smooth;
    return g;
  }

  /// SEARCH_BALLOONS: a lawn-mower sweep at the cruise altitude (legs along x, `lanes` across y),
  /// `t` the time spent searching (the sweep resumes where it was left). Below the cruise altitude
  /// (after a pass) it first climbs in place: the poles are only cleared from above.
  [[nodiscard]] Goal search_balloons(const GuidanceInput& in, const Arena& arena, double t) const {
    Goal g;
    const int lanes = 4;
    const double margin = 5.0;
    const double len = (arena.max.x() - arena.min.x()) - 2 * margin;
    const double speed = 3.0;
    const double leg = len / speed;
    const double period = lanes * 2 * leg;
    const double tau = std::fmod(std::max(t, 0.0), period);
    const int k = static_cast<int>(tau / leg);
    const double f = (tau - k * leg) / leg;
    const int lane = k < lanes ? k : 2 * lanes - 1 - k;
    const double y = arena.min.y() + margin + (arena.max.y() - arena.min.y() - 2 * margin) * (lane + 0.5) / lanes;
    const bool forward = (k % 2) == 0;
    const double x = forward ? arena.min.x() + margin + f * len : arena.max.x() - margin - f * len;
    const double zc = s_.balloon_cruise_altitude;
    if (in.position.z() < zc - 0.5) {
      g.position = Eigen::Vector3d(in.position.x(), in.position.y(), zc);
      g.yaw = in.yaw;
    } else {
      g.position = Eigen::Vector3d(x, y, zc);
      g.velocity = Eigen::Vector3d(forward ? speed : -speed, 0, 0);
      g.yaw = forward ? 0.0 : 3.14159265358979;
    }
    g.max_speed = speed * 1.5;
    g.max_accel = 2.0;
    g.stiffness = 0.6;
    g.control = ControlProfile::Smooth;
    return g;
  }

  /// Height of the CoM during the pass over `balloon` (see balloon_pass_height).
  [[nodiscard]] double balloon_pass_z(const Eigen::Vector3d& balloon) const {
    return std::max(balloon.z() + s_.balloon_pass_height, s_.min_altitude);
  }

  /// APPROACH_BALLOON: to the stand-off point `balloon_standoff` in front of the balloon (on the
  /// line from the vehicle), at the cruise altitude; only within `balloon_descend_radius` of it
  /// down to the pass height (the camera then sees the balloon almost level: good range in z).
  /// Below the cruise altitude and farther away it climbs in place first.
  [[nodiscard]] Goal approach_balloon(const GuidanceInput& in, const Eigen::Vector3d& balloon) const {
    Goal g;
    Eigen::Vector3d d = balloon - in.position;
    d.z() = 0;
    const Eigen::Vector3d dir = d.norm() > 1e-6 ? Eigen::Vector3d(d / d.norm()) : Eigen::Vector3d::UnitX();
    g.position = balloon - s_.balloon_standoff * dir;
    const double zc = std::max(s_.balloon_cruise_altitude, balloon_pass_z(balloon));
    const double dist = (g.position - in.position).head<2>().norm();
    if (dist <= s_.balloon_descend_radius) {
      g.position.z() = balloon_pass_z(balloon);
    } else if (in.position.z() < zc - 0.5) {
      g.position = Eigen::Vector3d(in.position.x(), in.position.y(), zc);
    } else {
      g.position.z() = zc;
    }
    g.yaw = std::atan2(dir.y(), dir.x());
    g.max_speed = 4.0;
    g.max_accel = 3.0;
    g.stiffness = 1.0;
    g.control = ControlProfile::Normal;
    return g;
  }

  /// BURST_BALLOON: from the stand-off point along `direction` at the pass speed, the CoM
  /// `balloon_pass_height` above the balloon centre (the needle plate and the hull's upper part
  /// go through the balloon, the hull's bottom stays above the pole top), to
  /// `balloon_pass_through` past it, then hold (the state ends on the pop or its timeout).
  [[nodiscard]] Goal burst_balloon(const GuidanceInput& in, const Eigen::Vector3d& balloon,
                                   const Eigen::Vector3d& direction) const {
    Goal g;
    const double end = s_.balloon_pass_through;
    const double along = std::min(-s_.balloon_standoff + s_.balloon_pass_speed * std::max(in.state_time_s, 0.0), end);
    g.position = balloon + along * direction;
    g.position.z() = balloon_pass_z(balloon);
    g.velocity = along < end ? Eigen::Vector3d(s_.balloon_pass_speed * direction) : Eigen::Vector3d::Zero();
    g.velocity.z() = 0;
    g.yaw = std::atan2(direction.y(), direction.x());
    g.max_speed = s_.balloon_pass_speed + 0.5;
    g.max_accel = 3.0;
    g.stiffness = 1.5;
    g.control = ControlProfile::Normal;
    return g;
  }

 private:
  GuidanceSettings s_;
  SearchPattern search_;
  const CatchStrategy* strategy_;
};

}  // namespace flytrap::mission
