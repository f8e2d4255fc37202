#pragma once
// Guidance per mission state: where to go, how fast, with which controller profile. Guidance is
// pure: it maps (own state, target and ball estimates, state time) to a moving goal
//   g(tau) = p + v tau + a tau^2 / 2     (tau >= 0, seconds from now; or a plan's own preview)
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
// Catch geometry used here (the "chase" strategy, ChaseStrategy): at the start of CATCH_BALL the
// cage's offset from the ball, in the ball's motion frame, is planned as a quintic from the
// vehicle's measured relative state to zero offset with a small diagonal entry velocity (from
// behind and below); the goal is the ball's prediction plus that offset, previewed over the
// reference horizon.
//
// Strategies are pluggable (`CatchStrategy`): issue 9's predictive intercept implements the same
// interface and is selected by `InterceptStrategy`.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>

#include "flytrap/core/validate.hpp"
#include "flytrap/mission/fsm.hpp"
#include "flytrap/mission/search_pattern.hpp"

namespace flytrap::mission {

/// A filtered estimate of a moving object (target UAV or ball), world frame.
struct TrackEstimate {
  bool valid = false;
  /// The filter has had a measurement: `position` is its (coasted) estimate, meaningful even
  /// when no longer `valid`; false: nothing was ever seen, the fields are their defaults.
  bool started = false;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();
  double position_sigma = 1e3;  ///< 1-sigma position uncertainty (largest axis) [m]
  double vertical_sigma = 1e3;  ///< 1-sigma of the height alone [m]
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
  /// Optional preview of the goal's future (a planned manoeuvre): fills p, v, a of the goal tau
  /// seconds from now; without it the goal is extrapolated as p + v tau + a tau^2 / 2.
  bool (*preview)(const void* ctx, double tau, Eigen::Vector3d& p, Eigen::Vector3d& v, Eigen::Vector3d& a) = nullptr;
  const void* preview_ctx = nullptr;
  /// the reference stays in this box (the runner sets it from the geofence)
  Eigen::Vector3d box_min = Eigen::Vector3d::Constant(-1e9);
  Eigen::Vector3d box_max = Eigen::Vector3d::Constant(1e9);
};

/// The keep-out of the target's body: while the vehicle is near the target horizontally, the
/// top of its goal box is held `below` under the target.
///
/// A reliable estimate (sigma < 1 m) is used as it is and remembered. When the estimate stops
/// being reliable, typically out of view just after a missed pass, its coasting height drifts
/// (meters in a second or two, upward in every collision examined) while its horizontal position
/// stays usable. For `memory` seconds the keep-out then takes the coasting estimate's horizontal
/// position (or, once the track is dropped, the last reliable one moved on at its velocity) at no
/// more than the last reliable height moved on at the last reliable vertical velocity (upwards
/// at most `max_unseen_climb`) and lowered by `unseen_sink` per second; the radius grows with
/// the age (the target may be turning). A target whose keep-out would press the vehicle to within
/// 1 m of the floor (never taken under `min_altitude`) is ignored: a bogus low estimate must not
/// push it down.
class TargetKeepOut {
 public:
  struct Settings {
    double radius = 3.85;  ///< horizontal distance within which it applies [m]
    double below = 1.3;    ///< the CoM stays this far below the target [m]
    double memory = 2.0;   ///< hold after the last reliable estimate [s]
    double spread = 3.0;   ///< the radius grows by spread age^2 / 2 meanwhile (the target turns) [m/s^2]
    /// During a catch the cage may rise this far above the ball estimate: the chase's sweep
    /// climbs through the ball, and a wind-swung ball rides high under the target [m].
    double catch_rise = 0.5;
    /// ... but the CoM never comes closer than this under the target (hull and body in contact
    /// at (hull_height + body_height) / 2, plus a margin) [m]
    double catch_below = 0.725;
    double gripper_height = 0.35;  ///< the cage centre above the CoM [m]
    /// The remembered height of an unreliable target rises at most this fast [m/s] and falls
    /// unseen_sink [m/s] faster than last seen. Safer settings cost catches: 0 and 0 (a track
    /// drifting up when lost no longer lifts the ceiling) and 0 and 1.5 took the collisions of
    /// 300 + 300 trials at 8 m/s in light wind from 2 to 1 and 0, and the catches from 330 to
    /// 301 and 296 (docs/results.md, thirteenth session).
    double max_unseen_climb = std::numeric_limits<double>::infinity();
    double unseen_sink = 0.0;
    /// the floor passed to ceiling() is taken no lower than this (a LAND box reaches the ground;
    /// a wrong estimate low over the field once pushed the vehicle onto it) [m]
    double min_altitude = 1.5;
    /// An estimate is reliable (remembered, the memory restarted) while valid with a
    /// position_sigma under trust_sigma and a vertical_sigma under trust_vertical_sigma [m].
    /// Under the target the camera looks up, so the box ranging's along-ray error is height
    /// error: a track 0.5-1.5 m too high at sigma < 1 m led the chase's collisions at 6 m/s.
    double trust_sigma = 1.0;
    double trust_vertical_sigma = std::numeric_limits<double>::infinity();

    [[nodiscard]] Result validate() const {
      if (!(max_unseen_climb >= 0)) return Result::error(Status::InvalidInput, "max_unseen_climb = %g must be >= 0", max_unseen_climb);
      if (!(trust_vertical_sigma > 0))
        return Result::error(Status::InvalidInput, "trust_vertical_sigma = %g must be > 0", trust_vertical_sigma);
      return first_error({check_positive(radius, "radius"), check_non_negative(below, "below"),
                          check_non_negative(memory, "memory"), check_non_negative(spread, "spread"),
                          check_non_negative(catch_rise, "catch_rise"), check_non_negative(catch_below, "catch_below"),
                          check_finite(gripper_height, "gripper_height"), check_non_negative(unseen_sink, "unseen_sink"),
                          check_finite(min_altitude, "min_altitude"), check_positive(trust_sigma, "trust_sigma")});
    }
  };
  TargetKeepOut() = default;
  explicit TargetKeepOut(const Settings& s) : s_(s) {}

  /// The highest the vehicle at `own` may go at time t (kNone: no constraint); `floor` is the
  /// goal box's bottom. Call it at every replan: it remembers the last reliable estimate.
  /// During a catch pass the ball estimate as `catch_ball`: `below` under the target would cap
  /// the climb through a ball that hangs less than below + gripper_height under it (the wind
  /// swings it up), so the cage may then reach catch_rise above the ball, never closer than
  /// catch_below to the target. With `below` through the catch too, 104 of 300 chase trials at
  /// 6 m/s in moderate wind caught, with this 133 (docs/results.md).
  [[nodiscard]] double ceiling(double t, const TrackEstimate& te, const Eigen::Vector3d& own, double floor,
                               const TrackEstimate* catch_ball = nullptr) {
    if (te.valid && te.position_sigma < s_.trust_sigma && te.vertical_sigma < s_.trust_vertical_sigma) {
      t_ = t;
      reliable_ = target_ = te.position;
      velocity_ = te.velocity;
      set_ = true;
    } else {
      const double age = t - t_;
      if (!set_ || age > s_.memory) return kNone;
      target_ = te.valid ? te.position : Eigen::Vector3d(reliable_ + velocity_ * age);
      target_.z() = std::min(target_.z(), reliable_.z() + (std::min(velocity_.z(), s_.max_unseen_climb) - s_.unseen_sink) * age);
    }
    const double age = t - t_, radius = s_.radius + 0.5 * s_.spread * age * age;
    const double top = target_.z() - s_.below;
    if (top <= std::max(floor, s_.min_altitude) + 1.0 || (target_ - own).head<2>().norm() >= radius) return kNone;
    if (catch_ball == nullptr || !catch_ball->valid) return top;
    return std::max(top, std::min(catch_ball->position.z() - s_.gripper_height + s_.catch_rise,
                                  target_.z() - s_.catch_below));
  }
  [[nodiscard]] const Settings& settings() const { return s_; }
  /// Where the last ceiling() took the target to be.
  [[nodiscard]] const Eigen::Vector3d& target() const { return target_; }

  static constexpr double kNone = 1e9;

 private:
  Settings s_;
  bool set_ = false;
  double t_ = -1e9;
  Eigen::Vector3d reliable_ = Eigen::Vector3d::Zero(), velocity_ = Eigen::Vector3d::Zero(),
                  target_ = Eigen::Vector3d::Zero();
};

struct GuidanceSettings {
  // vehicle
  double gripper_height = 0.35;  ///< gripper cage centre above the CoM [m] (body z)
  double v_max = 15.0;           ///< paper: 15 m/s
  double a_max = 20.0;           ///< paper: 20 m/s^2 (the reference uses less, see below)
  double f_maxv = 6.5;           ///< paper's maximum velocity factor
  // follow long range
  double long_range_step = 5.0;      ///< paper: 5 m towards each detection
  /// Re-acquisition: SEARCH flies towards the learned path's predicted target (as FOLLOW_LONG_RANGE
  /// flies towards a detection) and the camera looks at it, while the path is accepted and its
  /// last sample is at most this old [s]; 0: always the paper's search pattern.
  double reacquire_max_age = 15.0;
  double follow_altitude = 4.0;      ///< low constant altitude in FOLLOW_LONG_RANGE [m]
  // follow short range
  double standoff = 4.0;             ///< paper: 4 m from the target (horizontal, behind)
  double below_ball = 1.2;           ///< gripper this far below the ball while following [m]
  double slowdown_radius = 6.0;      ///< paper: safety slow-down under 6 m
  double closing_speed_near = 2.5;   ///< closing-speed cap inside the slow-down radius [m/s]
  double tether_length = 1.45;       ///< ball under the target [m]
  double min_altitude = 1.5;         ///< never lower than this [m]
  // catch (chase strategy)
  double catch_max_stale = 0.8;      ///< abort when the ball was not measured for this long [s]
  double catch_max_sigma = 0.5;      ///< catch only with a ball estimate this good [m]
  // planned chase: a quintic in the ball's frame from the vehicle's relative state to the ball
  double catch_entry_along_speed = 1.5;  ///< cage minus ball velocity at the entry, along the motion [m/s]
  double catch_entry_climb_speed = 1.5;  ///< ... and upwards: a diagonal entry from behind-below [m/s]
  double catch_plan_min_time = 1.5;      ///< the approach takes at least this long [s]
  double catch_plan_max_time = 4.0;      ///< ... and at most [s]
  double catch_plan_mean_speed = 1.6;    ///< approach duration = distance / this, clamped [m/s]
  double catch_pass_time = 0.35;         ///< the plan continues this long past the ball, then ends [s]
  double catch_max_target_accel = 3.0;  ///< ... and not in a hard turn [m/s^2]
  /// ... nor in one (a peak over catch_turn_max_accel) within this many seconds, by the learned
  /// figure eight or the track's trend (GuidanceInput::target_peak_accel_ahead; 0: the start
  /// only, the paper's) [s]. At 8 m/s in light wind (900 trials, seeds 1-900) the chase caught
  /// 567 with 4, 557 with 3.5 and 552 without the guard; per attempt 29.3 % against 25.0 %
  /// (docs/results.md, twentieth session). A horizon of 4 s or a peak of 2.5-3 caught fewer.
  double catch_turn_horizon = 3.0;
  double catch_turn_max_accel = 4.0;  ///< [m/s^2]
  /// ... judged, until the figure eight is fitted, from the target's velocity over this many
  /// seconds (TargetTurnTrend, mission/learned_path.hpp) [s]
  double catch_turn_window = 2.0;
  double catch_start_max_error = 2.0;   ///< ... and when close to the follow pose [m]
  double catch_start_max_rel_speed = 2.0;  ///< ... and moving with the target (|v - v_target|) [m/s]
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
  // Within the vehicle's reach: the M210's 35 deg tilt gives g tan(35 deg) = 6.9 m/s^2 in level
  // flight, less ~1.5 m/s^2 of drag at 10 m/s. With caps of 8 and 10 (before) the reference ran
  // away from the vehicle (tracking error at the closest pass 0.45 m, 45 geofence violations in
  // 100 trials); with these it is 0.1 m and none (docs/results.md).
  double ref_accel_fast = 5.0;
  double ref_accel_catch = 5.5;
  /// The intercept flies its own planned trajectory, kept feasible by its planner's limits: capped
  /// at 5.5 the reference lagged its plan in the last metres (22/100 trials at 8 m/s light wind
  /// instead of 29/100 with 10), so it keeps the earlier cap.
  double ref_accel_intercept = 10.0;
  // DELIVER: the catch leaves the vehicle under the target, moving with it and rising into the
  // ball; heading straight for the zone (a goal metres away horizontally takes all of the capped
  // acceleration) it kept rising and the target sank onto it (15 of 75 catches at 5 m/s calm).
  double break_away_time = 1.5;  ///< DELIVER first brakes and sinks for this long [s]
  double break_away_drop = 3.0;  ///< ... its goal this far under the vehicle [m]
  /// FOLLOW_SHORT_RANGE with both tracks lost: sink at up to this rate while coasting on
  /// horizontally (0: hold the altitude). The target is above the vehicle whenever it follows,
  /// and out of view above it descended onto a vehicle that held (sixteenth session: collisions
  /// before the catch 9 -> 2 in the 1800-trial grid). The same rate also caps climbing while
  /// both tracks are lost (the goal is below, so it only slows a vehicle that was climbing).
  double lost_sink_speed = 1.5;  ///< [m/s]
  /// ... down to this far under the lost target's coasted height, and no lower than
  /// follow_floor() (a vehicle already farther below holds its altitude). Sinking all the way
  /// to the floor cost 44 of 600 catches at 5 m/s; 5 m gives back 32 of them (seventeenth
  /// session, docs/results.md). 1e3: always to the floor.
  double lost_sink_clearance = 5.0;  ///< [m]

  /// The lowest height the follow and catch goals aim for: `min_altitude` plus a metre for the
  /// reference's overshoot (the geofence box's floor is `min_altitude` itself).
  [[nodiscard]] double follow_floor() const { return min_altitude + 1.0; }

  /// Positive speeds, lengths, times and accelerations (break_away_* in [0, 10]); the catch
  /// plan's time window ordered.
  [[nodiscard]] Result validate() const {
    if (Result r = first_error(
            {check_positive(gripper_height, "gripper_height"), check_positive(v_max, "v_max"),
             check_positive(a_max, "a_max"), check_positive(f_maxv, "f_maxv"),
             check_positive(long_range_step, "long_range_step"), check_positive(follow_altitude, "follow_altitude"),
             check_in_range(standoff, 0.5, 50.0, "standoff"), check_finite(below_ball, "below_ball"),
             check_positive(slowdown_radius, "slowdown_radius"), check_positive(closing_speed_near, "closing_speed_near"),
             check_positive(tether_length, "tether_length"), check_positive(min_altitude, "min_altitude"),
             check_positive(catch_max_stale, "catch_max_stale"), check_positive(catch_max_sigma, "catch_max_sigma"),
             check_finite(catch_entry_along_speed, "catch_entry_along_speed"),
             check_finite(catch_entry_climb_speed, "catch_entry_climb_speed"),
             check_in_range(catch_plan_min_time, 0.2, 20.0, "catch_plan_min_time"),
             check_in_range(catch_plan_max_time, catch_plan_min_time, 20.0, "catch_plan_max_time"),
             check_in_range(catch_plan_mean_speed, 0.1, 20.0, "catch_plan_mean_speed"),
             check_non_negative(catch_pass_time, "catch_pass_time"),
             check_positive(catch_max_target_accel, "catch_max_target_accel"),
             check_in_range(catch_turn_horizon, 0.0, 10.0, "catch_turn_horizon"),
             check_in_range(catch_turn_window, 0.5, 6.0, "catch_turn_window"),
             check_positive(catch_turn_max_accel, "catch_turn_max_accel"),
             check_positive(catch_start_max_error, "catch_start_max_error"),
             check_positive(catch_start_max_rel_speed, "catch_start_max_rel_speed")});
        !r)
      return r;
    return first_error(
        {check_positive(balloon_standoff, "balloon_standoff"), check_positive(balloon_pass_speed, "balloon_pass_speed"),
         check_finite(balloon_pass_height, "balloon_pass_height"),
         check_positive(balloon_pass_through, "balloon_pass_through"),
         check_positive(balloon_cruise_altitude, "balloon_cruise_altitude"),
         check_positive(balloon_descend_radius, "balloon_descend_radius"), check_positive(balloon_gate, "balloon_gate"),
         check_positive(ref_accel_search, "ref_accel_search"), check_in_range(ref_accel_fast, 0.5, 50.0, "ref_accel_fast"),
         check_in_range(ref_accel_catch, 0.5, 50.0, "ref_accel_catch"),
         check_positive(ref_accel_intercept, "ref_accel_intercept"),
         check_in_range(break_away_time, 0.0, 10.0, "break_away_time"),
         check_in_range(break_away_drop, 0.0, 10.0, "break_away_drop"),
         check_in_range(lost_sink_speed, 0.0, 4.0, "lost_sink_speed"),
         check_non_negative(reacquire_max_age, "reacquire_max_age"),
         check_in_range(lost_sink_clearance, 0.0, 1e3, "lost_sink_clearance")});
  }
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
  /// The target's largest horizontal acceleration over the next `catch_turn_horizon` seconds, by
  /// its learned figure eight or, before a fit, its track's trend (MissionRunner::turn_ahead,
  /// mission/learned_path.hpp); NaN: neither can tell, or not asked for.
  double target_peak_accel_ahead = NAN;
  /// Where the learned figure eight puts the target now, for SEARCH after the track is lost
  /// (MissionRunner::target_prediction; GuidanceSettings::reacquire_max_age); NaN: none trusted.
  Eigen::Vector3d target_prediction = Eigen::Vector3d::Constant(NAN);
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
  TrackEstimate last_ball;   ///< ball estimate used when the ball leaves the field of view
  double last_ball_time_s = 0.0;
  /// planned chase: duration and the quintic coefficients of the cage-minus-ball offset in the
  /// ball's frame (along, cross, up), offset(tau) = sum_i coeff.col(i) tau^i
  double duration = 0.0;
  Eigen::Matrix<double, 3, 6> coeff = Eigen::Matrix<double, 3, 6>::Zero();
  Eigen::Vector3d entry_velocity = Eigen::Vector3d::Zero();  ///< offset rate at the entry (frame)
  /// What the goal's preview (a static function, Goal::preview) needs beyond the plan: the
  /// inputs of the last goal() call.
  struct Tick {
    double now_s = 0.0;       ///< time of the last goal() call
    double ball_age_s = 0.0;  ///< age of `last_ball` then
    double gripper_height = 0.0;
    double min_z = 0.0;       ///< floor of the CoM goal
    Eigen::Vector3d target_accel = Eigen::Vector3d::Zero();  ///< feed-forward of the carrier
  } tick;
};

/// Why a catch plan ended (CatchStrategy::finished): still running, ran its course (past the
/// ball), lost the ball (no fresh estimate for `catch_max_stale`), or could not be planned.
enum class PlanEnd : std::uint8_t { Running, Completed, Stale, NoPlan };
constexpr std::string_view to_string(PlanEnd e) noexcept {
  switch (e) {
    case PlanEnd::Running: return "running";
    case PlanEnd::Completed: return "completed";
    case PlanEnd::Stale: return "stale";
    case PlanEnd::NoPlan: return "no_plan";
  }
  return "unknown";
}

/// The ball's motion frame: columns along (horizontal velocity), cross (left), up.
inline Eigen::Matrix3d ball_frame(const Eigen::Vector3d& along) {
  Eigen::Matrix3d f;
  f.col(0) = along;
  f.col(1) = Eigen::Vector3d(-along.y(), along.x(), 0.0);  // z x along
  f.col(2) = Eigen::Vector3d::UnitZ();
  return f;
}

/// Quintic on [0, T] per row with the given boundary position, velocity, acceleration.
inline Eigen::Matrix<double, 3, 6> quintic(const Eigen::Vector3d& p0, const Eigen::Vector3d& v0,
                                           const Eigen::Vector3d& a0, const Eigen::Vector3d& p1,
                                           const Eigen::Vector3d& v1, const Eigen::Vector3d& a1, double T) {
  Eigen::Matrix<double, 3, 6> c;
  const double T2 = T * T, T3 = T2 * T, T4 = T3 * T, T5 = T4 * T;
  c.col(0) = p0;
  c.col(1) = v0;
  c.col(2) = 0.5 * a0;
  const Eigen::Vector3d dp = p1 - p0 - v0 * T - 0.5 * a0 * T2;
  const Eigen::Vector3d dv = v1 - v0 - a0 * T;
  const Eigen::Vector3d da = a1 - a0;
  c.col(3) = (10 * dp - 4 * dv * T + 0.5 * da * T2) / T3;
  c.col(4) = (-15 * dp + 7 * dv * T - da * T2) / T4;
  c.col(5) = (6 * dp - 3 * dv * T + 0.5 * da * T2) / T5;
  return c;
}

/// Position, velocity and acceleration of a quintic at tau, clamped to [0, T] (what follows T
/// is the caller's: see pass_offset).
inline void eval_quintic(const Eigen::Matrix<double, 3, 6>& c, double T, double tau, Eigen::Vector3d& p,
                         Eigen::Vector3d& v, Eigen::Vector3d& a) {
  const double t = std::clamp(tau, 0.0, T);
  p = c.col(0) + t * (c.col(1) + t * (c.col(2) + t * (c.col(3) + t * (c.col(4) + t * c.col(5)))));
  v = c.col(1) + t * (2 * c.col(2) + t * (3 * c.col(3) + t * (4 * c.col(4) + t * 5 * c.col(5))));
  a = 2 * c.col(2) + t * (6 * c.col(3) + t * (12 * c.col(4) + t * 20 * c.col(5)));
}

/// The planned chase's offset after the entry (tau > T): on along at the entry speed, the climb
/// stopped and turned into a descent (the cage must not follow the tether up to the target).
inline void pass_offset(const Eigen::Matrix<double, 3, 6>& c, double T, double tau, double sink,
                        Eigen::Vector3d& p, Eigen::Vector3d& v, Eigen::Vector3d& a) {
  eval_quintic(c, T, std::min(tau, T), p, v, a);
  if (tau <= T) return;
  const double dt = tau - T;
  p.x() += v.x() * dt;
  p.y() += v.y() * dt;
  const double vz0 = v.z(), k = 0.15;  // climb rate decays to -sink with time constant k
  p.z() += -sink * dt + (vz0 + sink) * k * (1.0 - std::exp(-dt / k));
  v.z() = -sink + (vz0 + sink) * std::exp(-dt / k);
  a.setZero();
  a.z() = -(vz0 + sink) / k * std::exp(-dt / k);
}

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

/// What a strategy's planner did during one attempt (for the attempt log; a strategy without a
/// planner of its own reports nothing). Counts since the attempt's begin().
struct AttemptPlanStats {
  bool reported = false;       ///< false: the strategy keeps no such statistics
  int plans = 0;               ///< new plans found (a re-plan keeping the intercept time is not counted)
  int aborts = 0;              ///< plans given up (see last_abort)
  int replans_failed = 0;      ///< re-plans of a committed plan that found none (the old plan was kept)
  int plan_failures = 0;       ///< calls for a new intercept time that found none
  double first_plan_s = NAN;   ///< first plan, seconds after begin() (NaN: none)
  const char* last_abort = "";
  /// The last failed planning call's rejected candidates: outside the arena, polynomial solve,
  /// speed/acceleration limits, too close to the target's body, not under the ball.
  std::array<int, 5> last_rejections{};
  /// Why the failed re-plans failed, summed over them: the same five reasons, then the others
  /// (intercept time too close, bad input).
  std::array<int, 6> replan_rejections{};
};

/// A catch strategy: begins a plan when CATCH_BALL is entered, gives the goal every tick, and
/// says when and why the plan is over (so the runner raises CATCH_MISSED if no catch happened).
class CatchStrategy {
 public:
  virtual ~CatchStrategy() = default;
  virtual void begin(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const = 0;
  virtual Goal goal(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const = 0;
  [[nodiscard]] virtual PlanEnd finished(const GuidanceInput& in, const GuidanceSettings& s,
                                         const CatchPlan& plan) const = 0;
  /// Whether an attempt may start now (the FSM guard `catch_feasible`).
  [[nodiscard]] virtual bool feasible(const GuidanceInput& in, const GuidanceSettings& s) const = 0;
  /// Called at the guidance rate in every state (a strategy that learns from the track does so here).
  virtual void observe(const GuidanceInput& in) const { (void)in; }
  /// For the attempt log: what the strategy's planner did since the attempt began.
  [[nodiscard]] virtual AttemptPlanStats plan_stats() const { return {}; }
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
  // The goal moves like the estimates it is built from: horizontally like the target (the
  // ball's when the target's track is lost: a lost track's velocity is a coast's), vertically
  // like the ball, whose height gives the goal's. The target's vertical velocity is the box
  // ranging's worst axis under it: a lost track drifting up at 2.3 m/s, fed forward, lifted the
  // vehicle 0.9 m against a goal 1.6 m below it and into the target (chase 8 m/s light, seed 362).
  const TrackEstimate& mover = in.target.valid ? in.target : ball;
  g.velocity = Eigen::Vector3d(mover.velocity.x(), mover.velocity.y(), ball.velocity.z());
  g.acceleration = mover.acceleration;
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

/// The paper's chase as a plan: at the start of CATCH_BALL the cage's offset from the ball,
/// expressed in the ball's motion frame (along its horizontal velocity, cross, up), is planned
/// as a quintic in time from the vehicle's measured relative position and velocity to zero
/// offset, arriving with a small relative velocity (entry_along, 0, entry_climb): the cage comes
/// from behind and below and sweeps diagonally through the ball. A diagonal entry presents the
/// cage's largest cross-section (2 r sin + h cos of the entry angle) to the ball, so it tolerates
/// more along / vertical error than a level or a vertical entry. Every tick the goal is the
/// ball's prediction plus the planned offset (in the current frame), with the plan's velocity
/// and acceleration as feed-forward; the plan does not depend on the vehicle's state after the
/// start (no feedback loop through the guidance). It ends `pass_time` after the entry, or when the
/// ball estimate is stale.
class ChaseStrategy final : public CatchStrategy {
 public:
  void begin(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const override {
    const TrackEstimate ball = ball_or_target(in, s);
    plan.active = true;
    plan.start_time_s = in.time_s;
    plan.direction = horizontal_direction(ball.velocity, ball.position - in.position);
    plan.last_ball = ball;
    plan.last_ball_time_s = in.time_s;
    const Eigen::Matrix3d F = ball_frame(plan.direction);
    const Eigen::Vector3d grip = in.position + s.gripper_height * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d r0 = F.transpose() * (grip - ball.position);
    const Eigen::Vector3d v0 = F.transpose() * (in.velocity - ball.velocity);
    plan.entry_velocity = Eigen::Vector3d(s.catch_entry_along_speed, 0.0, s.catch_entry_climb_speed);
    plan.duration = std::clamp(r0.norm() / s.catch_plan_mean_speed, s.catch_plan_min_time, s.catch_plan_max_time);
    plan.coeff = quintic(r0, v0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), plan.entry_velocity,
                         Eigen::Vector3d::Zero(), plan.duration);
  }

  Goal goal(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const override {
    const bool fresh = in.ball.valid && in.ball.age_s < 0.25;
    if (fresh) {
      plan.last_ball = in.ball;
      plan.last_ball_time_s = in.time_s;
    }
    const TrackEstimate& ball = fresh ? in.ball : plan.last_ball;
    const double tau_b = fresh ? 0.0 : in.time_s - plan.last_ball_time_s;
    const Eigen::Vector3d bv = ball.predict_velocity(tau_b, 0.3);
    plan.direction = horizontal_direction(bv, plan.direction);
    plan.tick.now_s = in.time_s;
    plan.tick.ball_age_s = tau_b;
    plan.tick.gripper_height = s.gripper_height;
    plan.tick.min_z = s.follow_floor();
    plan.tick.target_accel = in.target.valid ? in.target.acceleration : Eigen::Vector3d::Zero();
    Goal g;
    preview(&plan, 0.0, g.position, g.velocity, g.acceleration);
    g.preview = &ChaseStrategy::preview;
    g.preview_ctx = &plan;
    g.yaw = std::atan2(plan.direction.y(), plan.direction.x());
    g.max_speed = bv.norm() + 6.0;
    g.max_accel = s.ref_accel_catch;
    g.stiffness = 4.0;
    g.control = ControlProfile::Aggressive;
    g.holds_plan = !fresh;
    return g;
  }

  /// The goal tau seconds after the last goal() call: the ball's prediction plus the planned
  /// offset (in the ball's frame at that time), the carrier's acceleration as feed-forward.
  static bool preview(const void* ctx, double tau, Eigen::Vector3d& p, Eigen::Vector3d& v, Eigen::Vector3d& a) {
    const CatchPlan& plan = *static_cast<const CatchPlan*>(ctx);
    const CatchPlan::Tick& k = plan.tick;
    const TrackEstimate& ball = plan.last_ball;
    const Eigen::Vector3d bp = ball.predict(k.ball_age_s + tau, 0.3);
    const Eigen::Vector3d bv = ball.predict_velocity(k.ball_age_s + tau, 0.3);
    const Eigen::Matrix3d F = ball_frame(horizontal_direction(bv, plan.direction));
    Eigen::Vector3d r, rv, ra;
    pass_offset(plan.coeff, plan.duration, k.now_s + tau - plan.start_time_s, 1.0, r, rv, ra);
    p = bp + F * r - k.gripper_height * Eigen::Vector3d::UnitZ();
    p.z() = std::max(p.z(), k.min_z);
    v = bv + F * rv;
    a = k.target_accel + F * ra;
    return true;
  }

  [[nodiscard]] PlanEnd finished(const GuidanceInput& in, const GuidanceSettings& s,
                                 const CatchPlan& plan) const override {
    if (in.time_s - plan.start_time_s > plan.duration + s.catch_pass_time) return PlanEnd::Completed;
    if (in.time_s - plan.last_ball_time_s > s.catch_max_stale) return PlanEnd::Stale;
    return PlanEnd::Running;
  }

  [[nodiscard]] bool feasible(const GuidanceInput& in, const GuidanceSettings& s) const override {
    if (!in.ball.valid || !in.target.valid) return false;
    if (in.ball.position_sigma > s.catch_max_sigma || in.ball.age_s > 0.2) return false;
    if (in.target.acceleration.head<2>().norm() > s.catch_max_target_accel) return false;
    if (in.target_peak_accel_ahead > s.catch_turn_max_accel) return false;  // false for NaN
    const Goal f = follow_short_goal(in, s);
    return (f.position - in.position).norm() < s.catch_start_max_error &&
           (in.velocity - in.target.velocity).norm() < s.catch_start_max_rel_speed;
  }};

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

  /// SEARCH: the semi-ellipse, the camera towards the arena's centre line; with a trusted
  /// prediction of the lost target (in.target_prediction), towards it as FOLLOW_LONG_RANGE goes
  /// towards a detection: after a missed pass the target flies on along its figure eight, and
  /// the pattern by the border took 10-12 s to find it again (seed 5, docs/results.md,
  /// twenty-fifth session).
  [[nodiscard]] Goal search(const GuidanceInput& in, double search_time_s) const {
    if (in.target_prediction.allFinite()) return follow_long_range(in, in.target_prediction);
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

  /// FOLLOW_SHORT_RANGE: the follow pose, with the target's horizontal acceleration fed forward
  /// but not its vertical one. The figure eight's vertical acceleration is small, the estimate's
  /// is the noisiest component (box ranging along an upward ray), and fed forward it lifted the
  /// vehicle into the target after missed attempts (collisions 15 -> 6 in 200 trials, 6 and 8 m/s).
  [[nodiscard]] Goal follow_short_range(const GuidanceInput& in) const {
    if (!in.ball.valid && !in.target.valid) {
      // both tracks lost (until DETECTION_LOST ends the state): an invalid track's position is
      // no place to go (a restarted track or a long coast; one such goal was 4 m above the
      // target): coast on horizontally, and hold the altitude or sink at `lost_sink_speed`
      Goal g;
      g.position = in.position;
      g.velocity = Eigen::Vector3d(in.velocity.x(), in.velocity.y(), 0.0);
      if (s_.lost_sink_speed > 0.0) {
        // a track never started: down to the floor
        const double under_target = in.target.started ? in.target.position.z() - s_.lost_sink_clearance : -1e9;
        g.position.z() = std::min(in.position.z(), std::max(s_.follow_floor(), under_target));
        g.max_vertical_speed = s_.lost_sink_speed;
      }
      g.yaw = in.yaw;
      g.max_speed = std::max(in.velocity.norm(), 1.0);
      g.max_accel = s_.ref_accel_fast;
      g.stiffness = 1.2;
      g.control = ControlProfile::Aggressive;
      return g;
    }
    Goal g = follow_short_goal(in, s_);
    g.acceleration.z() = 0.0;
    return g;
  }

  /// DELIVER: to the delivery zone at a moderate speed and altitude.
  /// It first breaks away from the target for `break_away_time`: brakes and sinks.
  [[nodiscard]] Goal deliver(const GuidanceInput& in, const Eigen::Vector3d& zone) const {
    if (in.state_time_s < s_.break_away_time)  // a goal under the vehicle, at rest
      return Goal{.position = in.position - s_.break_away_drop * Eigen::Vector3d::UnitZ(),
                  .yaw = in.yaw,
                  .max_speed = std::max(in.velocity.norm(), 6.0),
                  .max_accel = s_.ref_accel_fast,
                  .stiffness = 1.5};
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
