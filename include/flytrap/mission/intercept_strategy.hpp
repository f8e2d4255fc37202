#pragma once
// InterceptCatchStrategy: issue 9's predictive intercept as a mission `CatchStrategy`, selected by
// `MissionSettings::strategy = InterceptStrategy::Intercept` (`flytrap-mission --strategy intercept`).
//
//  - observe(): every guidance tick, in every state, the filtered target track (valid, sigma under
//    `max_track_sigma`, fresh) is fed to the learned path (mission/learned_path.hpp) at
//    `sample_period`; the figure eight is refitted every `fit_period`.
//  - feasible(): the fit is accepted, the ball is tracked (as for the chase), and the intercept
//    planner finds a reachable intercept (checked at most every `feasibility_period`, cached).
//  - begin()/goal(): mission::InterceptGuidance plans the intercept (earliest straight-enough
//    crossing, min-snap approach arriving under the ball with its velocity plus a slow rise, CHOMP
//    around the target when needed) and re-plans at its own rate; the goal is the plan's
//    reference (position, velocity, acceleration) at the current time, plus a terminal
//    correction: the low-passed difference between the measured ball (the camera's ball filter)
//    and the learned prediction of it, so the last metres follow the measured ball rather than
//    the model (the fit's phase error is ~0.2-0.3 m, more than the 0.17 m cage radius). Past the
//    intercept time the goal keeps the ball's velocity and the cage rises on through the ball
//    for `rise_through` (as long as it rose into the cage), then drops away.
//  - finished(): Completed once the intercept time has passed by `pass_time`, NoPlan after
//    `max_no_plan` without a plan.
//  - Until the figure eight is first learned (no accepted fit yet) it does not attempt: the
//    learner needs ~15 s of track and most of a lap. Chase attempts in that time were measured
//    and dropped: the chase's attempt came 11 s earlier (first attempt a median 22.8 s after the
//    first detection, not 34.1 s) but caught a quarter of the time, and its pass lost the track
//    the learner needed: 300 trials at 8 m/s light, 150 s, caught 271 / 262 / 245 with 0 / 1 / 2
//    chase attempts, one collision with each of 1 and 2 (docs/results.md, twenty-sixth session).
//
// The strategy is owned by the runner and holds state (the learner, the guidance): the
// CatchStrategy interface is const, so that state is `mutable` here (one strategy object per
// runner, never shared between threads).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/estimation/path_learning.hpp"
#include "flytrap/mission/guidance.hpp"
#include "flytrap/mission/learned_path.hpp"
#include "flytrap/mission/predictive_intercept.hpp"

namespace flytrap::mission {

struct InterceptStrategySettings {
  /// 150 samples at 10 Hz (~15 s of track) before a first fit; the fit over the last 1200 (120 s
  /// of track, 3-4 figure eights): a refit costs in proportion to the samples kept
  /// (bench_path_learning: 1.9 ms against 6.3 ms with the learner's default 4096, 410 s of
  /// track); 15-minute trials longer than 600 s ran at 52x real time against 43x, catching 299
  /// against 300 of 300 (docs/results.md, nineteenth session). Until a fit is first accepted
  /// it tries five starting shapes (PathLearnerSettings::cold_starts): before a full lap the
  /// extents' start alone settled on a wrong, shorter shape. 8 m/s light: 150 s, seeds 301-600,
  /// caught 271 -> 277 (+7 / -1); 15 minutes, seeds 1-300, 300 -> 300, median 54.7 -> 54.5 s.
  /// Fitting from 100 samples and half the curve as well caught 280 at 150 s but made the fits
  /// rougher: 15 minutes, 40.4 -> 31.7 % per attempt, p90 99.8 -> 105.4 s (docs/results.md,
  /// twenty-sixth session).
  est::PathLearnerSettings learner = intercept_learner_settings();
  /// intercepts 2-6 s ahead: the vehicle waits in FOLLOW_SHORT_RANGE until a straight crossing
  /// is that close (long plans from a state moving the other way wander and fail)
  InterceptSettings planner{.t_min = 2.0, .t_max = 6.0};
  InterceptGuidanceSettings guidance{.keep_plan_on_replan_failure = true};
  double sample_period = 0.1;       ///< target track samples fed to the learner [s]
  double fit_period = 0.5;          ///< refit period [s]
  double max_track_sigma = 1.0;     ///< only well-tracked target estimates are learned from [m]
  double feasibility_period = 0.5;  ///< the FSM guard's planner check is cached this long [s]
  double pass_time = 0.4;           ///< the attempt ends this long after the intercept time [s]
  /// the cage keeps rising at the planner's rise_speed this long past the intercept time before
  /// it drops away [s]
  double rise_through = 0.3;
  double max_no_plan = 1.5;         ///< ... or after this long without a plan [s]
  /// the terminal correction is the latest fresh measured ball minus the learned prediction,
  /// unfiltered: a 0.3 s low-pass (the earlier default) lagged the figure eight's turns; 8 m/s
  /// light, 150 s, seeds 301-600 caught 276 / 281 / 285 at 0.3 / 0.1 / 0 s (docs/results.md,
  /// twenty-eighth session); larger corrections are clamped [m]
  double correction_max = 1.5;
  double correction_fresh = 0.25;   ///< a ball estimate older than this does not update it [s]
  double stiffness = 3.0;           ///< reference filter natural frequency while intercepting [rad/s]
  /// the plan is flown this far ahead in time: misses at 8 m/s had the ball 0.2-0.9 m AHEAD of
  /// the cage along its motion at the closest pass (21 attempts, seeds 1-10), from the
  /// vehicle's tracking lag (~0.17 m) and the prediction's phase lag; calibrated, not derived:
  /// 300 trials at 8 m/s light caught 121 / 162 / 150 / 114 / 69 at 0 / 0.03 / 0.06 / 0.09 /
  /// 0.12 s, and 151 against 0.06's 123 at 0.035 on the held-out seeds 301-600 [s]
  double lead_time = 0.035;

  /// Its own fields (the planner's and learner's settings have their own validate(), called
  /// once the scenario's geometry is filled in): positive periods and time constants, and the
  /// attempt's timing: pass_time in (0, 2] s, rise_through in [0, pass_time], |lead_time| <= 0.5 s.
  [[nodiscard]] Result validate() const {
    if (Result r = first_error({check_positive(sample_period, "mission.intercept.sample_period"),
                                check_positive(fit_period, "mission.intercept.fit_period"),
                                check_positive(max_track_sigma, "mission.intercept.max_track_sigma"),
                                check_non_negative(feasibility_period, "mission.intercept.feasibility_period"),
                                check_in_range(pass_time, 1e-3, 2.0, "mission.intercept.pass_time"),
                                check_in_range(rise_through, 0.0, pass_time, "mission.intercept.rise_through"),
                                check_positive(max_no_plan, "mission.intercept.max_no_plan"),
                                check_non_negative(correction_max, "mission.intercept.correction_max"),
                                check_positive(correction_fresh, "mission.intercept.correction_fresh"),
                                check_positive(stiffness, "mission.intercept.stiffness"),
                                check_in_range(lead_time, -0.5, 0.5, "mission.intercept.lead_time")});
        !r)
      return r;
    return Result::success();
  }
};

class InterceptCatchStrategy final : public CatchStrategy {
 public:
  explicit InterceptCatchStrategy(const InterceptStrategySettings& s = {})
      : s_(s),
        path_(LearnedPathSettings{.learner = s.learner,
                                  .sample_period = s.sample_period,
                                  .fit_period = s.fit_period,
                                  .max_track_sigma = s.max_track_sigma}),
        ig_(s.planner, s.guidance),
        feasible_check_(s.feasibility_period) {
    InterceptPlanner::reserve(probe_);
  }
  void reset() const {
    path_.reset();
    ig_.reset();
    feasible_check_.reset();
    feasible_cache_ = false;
    correction_.setZero();
    last_plan_s_ = -INFINITY;
    begin_s_ = first_plan_s_ = NAN;
  }

  void observe(const GuidanceInput& in) const override {
    const double t = in.time_s;
    path_.observe(t, in.target);
    // the measured ball against the learned prediction (the terminal correction)
    if (path_.accepted() && in.ball.valid && in.ball.age_s < s_.correction_fresh) {
      Eigen::Vector3d d = in.ball.position - path_.learner().predict_ball(t, s_.planner.tether, s_.planner.gravity);
      if (d.norm() > s_.correction_max) d *= s_.correction_max / d.norm();
      correction_ = d;
    }
  }

  void begin(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const override {
    ig_.reset();
    begin_s_ = in.time_s;
    first_plan_s_ = NAN;
    plan = CatchPlan{};
    plan.active = true;
    plan.start_time_s = in.time_s;
    plan.last_ball = ball_or_target(in, s);
    plan.last_ball_time_s = in.time_s;
    update(in);
  }

  Goal goal(const GuidanceInput& in, const GuidanceSettings& s, CatchPlan& plan) const override {
    const bool fresh = in.ball.valid && in.ball.age_s < s_.correction_fresh;
    if (fresh) {
      plan.last_ball = in.ball;
      plan.last_ball_time_s = in.time_s;
    }
    Goal g;
    g.control = ControlProfile::Aggressive;
    g.max_accel = s.ref_accel_intercept;
    g.stiffness = s_.stiffness;
    if (!update(in)) {  // no plan: hold the follow pose
      g = follow_short_goal(in, s);
      return g;
    }
    const InterceptPlan& p = ig_.plan();
    Eigen::Vector3d pos, vel, acc;
    p.reference(in.time_s, pos, vel, acc);
    const double to_go = p.t_intercept - in.time_s;
    if (to_go < 0) {  // past the intercept: keep the ball's velocity, rise on through it, then drop
      const double past = -to_go;
      const bool rising = past < s_.rise_through;
      const double rise = std::min(past, s_.rise_through) * s_.planner.rise_speed;
      const double drop = std::min(1.0, 2.0 * std::max(0.0, past - s_.rise_through));  // 2 m/s, at most 1 m
      pos += p.ball_velocity * past + (rise - drop) * Eigen::Vector3d::UnitZ();
      vel = p.ball_velocity + (rising ? s_.planner.rise_speed : 0.0) * Eigen::Vector3d::UnitZ();
      acc.setZero();
    }
    g.position = pos + vel * s_.lead_time + correction_;
    g.position.z() = std::max(g.position.z(), s.follow_floor());
    g.velocity = vel;
    g.acceleration = acc;
    const Eigen::Vector3d dir = horizontal_direction(p.ball_velocity, in.target.position - in.position);
    g.yaw = std::atan2(dir.y(), dir.x());
    g.max_speed = std::max(p.peak_speed, p.ball_velocity.norm()) + 3.0;
    g.holds_plan = !fresh;
    return g;
  }

  [[nodiscard]] PlanEnd finished(const GuidanceInput& in, const GuidanceSettings& /*s*/,
                                 const CatchPlan& plan) const override {
    if (ig_.phase() == InterceptGuidance::Phase::Tracking)
      return in.time_s > ig_.plan().t_intercept + s_.pass_time ? PlanEnd::Completed : PlanEnd::Running;
    const bool no_plan = in.time_s - last_plan_s_ > s_.max_no_plan && in.time_s - plan.start_time_s > s_.max_no_plan;
    return no_plan ? PlanEnd::NoPlan : PlanEnd::Running;
  }

  [[nodiscard]] bool feasible(const GuidanceInput& in, const GuidanceSettings& s) const override {
    if (!path_.accepted()) return false;
    if (!in.ball.valid || !in.target.valid) return false;
    if (in.ball.position_sigma > s.catch_max_sigma || in.ball.age_s > 0.2) return false;
    if (feasible_check_.poll(in.time_s)) {
      feasible_cache_ = static_cast<bool>(
          ig_.planner().plan(path_.learner(), in.time_s, in.position, in.velocity, Eigen::Vector3d::Zero(), probe_));
    }
    return feasible_cache_;
  }

  [[nodiscard]] AttemptPlanStats plan_stats() const override {
    AttemptPlanStats st;
    st.reported = true;
    st.plans = ig_.plans();
    st.aborts = ig_.aborts();
    st.replans_failed = ig_.replans_failed();
    st.plan_failures = ig_.plan_failures();
    st.first_plan_s = first_plan_s_ - begin_s_;
    st.last_abort = ig_.last_abort();
    st.last_rejections = ig_.last_rejections();
    st.replan_rejections = ig_.replan_rejections();
    return st;
  }

  bool debug(double t, Eigen::Vector3d& planned, Eigen::Vector3d& predicted_ball) const override {
    if (!path_.accepted()) return false;
    predicted_ball = path_.learner().predict_ball(t, s_.planner.tether, s_.planner.gravity);
    if (ig_.phase() == InterceptGuidance::Phase::Tracking) {
      Eigen::Vector3d v, a;
      ig_.plan().reference(t, planned, v, a);
    } else {
      planned.setConstant(NAN);
    }
    return true;
  }

  [[nodiscard]] const est::PathLearner& learner() const { return path_.learner(); }
  [[nodiscard]] const LearnedTargetPath& path() const { return path_; }
  [[nodiscard]] const InterceptGuidance& intercept_guidance() const { return ig_; }
  [[nodiscard]] const Eigen::Vector3d& correction() const { return correction_; }
  [[nodiscard]] const InterceptStrategySettings& settings() const { return s_; }

 private:
  bool update(const GuidanceInput& in) const {
    const bool ok = ig_.update(path_.learner(), in.time_s, in.position, in.velocity, Eigen::Vector3d::Zero());
    const bool tracking = ok && ig_.phase() == InterceptGuidance::Phase::Tracking;
    if (ok) last_plan_s_ = in.time_s;
    if (tracking && std::isnan(first_plan_s_)) first_plan_s_ = in.time_s;
    return tracking;
  }

  InterceptStrategySettings s_;
  mutable LearnedTargetPath path_;
  mutable InterceptGuidance ig_;
  mutable InterceptPlan probe_;
  mutable PeriodicSchedule feasible_check_;
  mutable bool feasible_cache_ = false;
  mutable Eigen::Vector3d correction_ = Eigen::Vector3d::Zero();
  mutable double last_plan_s_ = -INFINITY;
  mutable double begin_s_ = NAN, first_plan_s_ = NAN;  // the attempt's begin() and first plan
};

}  // namespace flytrap::mission
