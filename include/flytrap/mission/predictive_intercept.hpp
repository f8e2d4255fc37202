#pragma once
// Predictive interception on the fitted figure eight (issue 9): instead of chasing the target,
// pick a point AHEAD of it on the predicted ball path, where the interceptor can be in time with
// margin, and arrive there from below with the ball's velocity.
//
// Inputs: a PathLearner whose fit is accepted (the target's figure eight, phase and speed), the
// interceptor's state (p0, v0, a0) at time `now`.
//
// 1. Candidates. Intercept times tau in [now + t_min, now + t_max] every `dt_candidate`. At each:
//    ball B(tau) (quasi-static pendulum under the predicted target), its velocity V_b (central
//    difference of the prediction), the curvature kappa of the target path (prediction is best,
//    and the ball swings least, on the straight crossings of the figure eight).
// 2. Capture state. The gripper sits `gripper_offset` above the interceptor's centre of mass,
//    so the CoM must be at G = B - gripper_offset e3 at tau, moving with V_b + rise_speed e3
//    (the ball enters the cage from below at `rise_speed` relative speed), with the ball's
//    acceleration. Near the capture the relative motion is then a rise at rise_speed: the ball
//    enters the cage from below. The plan is checked to keep the gripper under the ball for the
//    last `pre_time` seconds.
// 3. Approach path. First the direct approach: one minimum-snap segment from (p0, v0, a0) to the
//    capture state, arriving exactly at tau (its speed profile is free). If that passes too close
//    to the target UAV's predicted body, CHOMP (the paper's planner) plans around the predicted
//    cylinder (a moving obstacle), and the polynomial goes through a few points of that path,
//    timed by the direct approach's arc-length profile. (A pre-capture waypoint with a short last
//    segment was tried first and rejected: minimum snap with very unequal segment durations
//    pushes a large excursion into the long segment.)
// 4. Selection. The earliest candidate on a straight-enough section (kappa <= max_curvature)
//    whose trajectory stays inside `limit_margin` of v_max, a_max (exact peaks) and clears the
//    target's predicted body by `min_clearance` is taken; if none is straight enough, the
//    feasible candidate of least curvature. None feasible: Status::Infeasible.
//
// Re-planning, abort and retry (InterceptGuidance below): re-plan at a fixed rate keeping the
// committed intercept time while it stays feasible (the goal moves with the improving
// prediction); switch to a new intercept time when the committed one becomes infeasible; abort
// (and retry with the next crossing) when the fit is rejected, or when inside `commit_time` of
// the intercept the predicted miss exceeds `abort_miss`.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <span>
#include <vector>

#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/estimation/path_learning.hpp"
#include "flytrap/planning/paper_planner.hpp"
#include "flytrap/trajectory/feasibility.hpp"
#include "flytrap/trajectory/min_derivative.hpp"

namespace flytrap::mission {

struct InterceptSettings {
  // candidate intercept times
  double t_min = 2.0;          ///< earliest intercept, seconds from now
  double t_max = 14.0;         ///< latest intercept, seconds from now
  double dt_candidate = 0.2;   ///< candidate spacing (s)
  double max_curvature = 0.035;  ///< straight enough (1/m); the lobes of a 35 m eight reach ~0.09
  // capture geometry
  double tether = 1.45;          ///< ball tether length (m)
  double gripper_offset = 0.35;  ///< gripper centre above the interceptor's CoM (m)
  double rise_speed = 0.4;       ///< ball enters the cage from below at this relative speed (m/s)
  double pre_time = 1.0;         ///< the gripper stays under the ball this long before capture (s)
  // limits (the trajectory must stay inside limit_margin of them)
  double v_max = 14.0;           ///< m/s
  double a_max = 6.0;            ///< m/s^2 horizontal+vertical (tilt ~35 deg with margin)
  double limit_margin = 0.85;    ///< a new intercept must stay inside this fraction of the limits
  /// A committed one is re-planned (from the vehicle's state) only while inside this; a re-plan
  /// that needs more keeps the old plan (the mission's keep_plan_on_replan_failure). 0.9, not
  /// 1.0: the re-plans near the limits were ones the vehicle tracked badly (8 m/s light,
  /// seeds 301-600, 150 s: 285 / 290 / 286 caught, 41.2 / 44.8 / 42.3 % per attempt at 1.0 /
  /// 0.9 / 0.85; 15 minutes, seeds 1-300: 41.4 -> 44.5 % at 0.9; with the limits raised 18 %
  /// 27 %: docs/results.md, twenty-eighth session)
  double commit_limit_margin = 0.9;
  double min_clearance = 0.6;    ///< from the target's predicted body (m), before the capture rise
  double target_radius = 0.45;   ///< target body radius (m)
  double target_half_height = 0.25;
  // arena (the plan must stay inside)
  Eigen::Vector3d arena_lower = Eigen::Vector3d(0, 0, 1.0);
  Eigen::Vector3d arena_upper = Eigen::Vector3d(100, 40, 19.0);
  bool use_chomp = true;         ///< plan the approach with CHOMP around the predicted target
  int approach_points = 4;       ///< interior points taken from the CHOMP path
  double encounter_window = 1.0; ///< ... spread over +- this around the closest approach (s)
  double gravity = 9.8066;
  /// CHOMP's wall-time budget per solve (<= 0: none). Off by default so that a plan depends on
  /// the inputs only (seeded trials stay deterministic on a loaded machine).
  double chomp_time_budget_s = 0.0;

  [[nodiscard]] Result validate() const {
    return first_error({check_positive(t_min, "t_min"), check_positive(t_max - t_min, "t_max - t_min"),
                        check_positive(dt_candidate, "dt_candidate"), check_positive(max_curvature, "max_curvature"),
                        check_positive(tether, "tether"), check_non_negative(gripper_offset, "gripper_offset"),
                        check_non_negative(rise_speed, "rise_speed"), check_positive(pre_time, "pre_time"), check_positive(t_min - pre_time, "t_min - pre_time"),
                        check_positive(v_max, "v_max"), check_positive(a_max, "a_max"),
                        check_in_range(limit_margin, 0.1, 1.0, "limit_margin"),
                        check_in_range(commit_limit_margin, limit_margin, 1.0, "commit_limit_margin"),
                        check_non_negative(min_clearance, "min_clearance"), check_bounds(arena_lower, arena_upper, "arena"),
                        check_in_range(approach_points, 0, 8, "approach_points")});
  }
};

/// One intercept plan: where and when, and the trajectory that gets there.
struct InterceptPlan {
  Status status = Status::NotReady;
  Message message;
  double t_intercept = 0.0;                       ///< absolute time of the capture
  Eigen::Vector3d ball = Eigen::Vector3d::Zero();  ///< predicted ball at t_intercept
  Eigen::Vector3d ball_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();  ///< interceptor CoM at t_intercept
  double curvature = 0.0;                          ///< target path curvature there (1/m)
  double peak_speed = 0.0, peak_acceleration = 0.0;
  double min_clearance = 0.0;                      ///< to the predicted target body along the approach
  int candidates_tried = 0;
  /// Why candidates were rejected: outside the arena, polynomial solve, speed/acceleration
  /// limits, too close to the target's body.
  bool around_target = false;  ///< the approach was planned around the target by CHOMP
  int rejected_arena = 0, rejected_solve = 0, rejected_limits = 0, rejected_clearance = 0, rejected_below = 0;
  traj::PiecewiseTrajectory<3> trajectory;         ///< starts at t_start (local time 0)
  double t_start = 0.0;
  explicit operator bool() const noexcept { return succeeded(status); }
  /// Reference at absolute time t (clamped to the plan).
  void reference(double t, Eigen::Vector3d& p, Eigen::Vector3d& v, Eigen::Vector3d& a) const {
    trajectory.state(t - t_start, p, v, a);
  }
};

class InterceptPlanner {
 public:
  static constexpr int kMaxSegments = 12;

  explicit InterceptPlanner(const InterceptSettings& settings = {})
      : settings_(settings), chomp_(chomp_settings(settings)) {
    traj::MinDerivativeSettings ms;
    ms.derivative = 4;
    ms.degree = 7;  // vertex carries p, v, a, jerk
    solver_.setup(ms, kMaxSegments);
    problem_.vertices.reserve(kMaxSegments + 1);
    problem_.durations.reserve(kMaxSegments);
    candidate_.trajectory.reserve(kMaxSegments);
    chomp_path_.resize(3, chomp_.settings().chomp.num_points);
  }

  [[nodiscard]] const InterceptSettings& settings() const { return settings_; }
  void set_settings(const InterceptSettings& s) { settings_ = s; }

  /// Plan an intercept from state (p0, v0, a0) at `now`. `out` keeps its capacity (reserve it once
  /// with reserve(out)); allocation-free after that apart from CHOMP's own (also allocation-free).
  Result plan(const est::PathLearner& learner, double now, const Eigen::Vector3d& p0, const Eigen::Vector3d& v0,
              const Eigen::Vector3d& a0, InterceptPlan& out) {
    out.status = Status::NotReady;
    out.candidates_tried = 0;
    reasons_ = {};
    if (Result r = check_inputs(learner, now, p0, v0, a0); !r) return fail(out, r);
    const InterceptSettings& s = settings_;
    double best_kappa = INFINITY;
    bool have_fallback = false;
    for (double tau = now + s.t_min; tau <= now + s.t_max + 1e-9; tau += s.dt_candidate) {
      ++out.candidates_tried;
      if (!evaluate_candidate(learner, now, tau, p0, v0, a0, s.limit_margin)) continue;
      if (candidate_.curvature <= s.max_curvature) {  // earliest straight-enough: take it
        copy_candidate(out);
        out.status = Status::Ok;
        return Result::success();
      }
      if (candidate_.curvature < best_kappa) {
        best_kappa = candidate_.curvature;
        copy_candidate(out);
        have_fallback = true;
      }
    }
    if (have_fallback) {
      out.status = Status::Ok;
      out.message.assign("no straight section reachable; least curvature %.3f 1/m", best_kappa);
      return Result::success();
    }
    return fail(out, Result::error(Status::Infeasible,
                                   "no reachable intercept in [%.1f, %.1f] s (%d candidates: %d arena, %d solve, "
                                   "%d limits, %d clearance, %d not from below)",
                                   s.t_min, s.t_max, out.candidates_tried, reasons_[0], reasons_[1], reasons_[2],
                                   reasons_[3], reasons_[4]));
  }

  /// Re-plan for a fixed intercept time (keeps the commitment while feasible).
  Result plan_at(const est::PathLearner& learner, double now, double tau, const Eigen::Vector3d& p0,
                 const Eigen::Vector3d& v0, const Eigen::Vector3d& a0, InterceptPlan& out) {
    out.status = Status::NotReady;
    out.candidates_tried = 1;
    reasons_ = {};
    if (Result r = check_inputs(learner, now, p0, v0, a0); !r) return fail(out, r);
    if (!(tau - now > settings_.pre_time + 0.2))
      return fail(out, Result::error(Status::Infeasible, "intercept time too close (%.2f s)", tau - now));
    if (!evaluate_candidate(learner, now, tau, p0, v0, a0, settings_.commit_limit_margin))
      return fail(out, Result::error(Status::Infeasible,
                                     "committed intercept at %.2f s no longer feasible (%d arena, %d solve, %d limits, "
                                     "%d clearance, %d not from below)",
                                     tau - now, reasons_[0], reasons_[1], reasons_[2], reasons_[3], reasons_[4]));
    copy_candidate(out);
    out.status = Status::Ok;
    return Result::success();
  }

  static void reserve(InterceptPlan& p) { p.trajectory.reserve(kMaxSegments); }

 private:
  static chomp::PaperPlannerSettings chomp_settings(const InterceptSettings& s) {
    chomp::PaperPlannerSettings c;
    c.chomp.time_budget_s = s.chomp_time_budget_s;
    return c;
  }

  // every failed call reports its rejected candidates (none when it failed before trying one)
  Result fail(InterceptPlan& out, const Result& r) const {
    copy_reasons(out);
    out.status = r.status;
    out.message = r.message;
    return r;
  }

  static Result check_inputs(const est::PathLearner& learner, double now, const Eigen::Vector3d& p0,
                             const Eigen::Vector3d& v0, const Eigen::Vector3d& a0) {
    if (Result r = first_error({check_finite(now, "now"), check_finite(p0, "p0"), check_finite(v0, "v0"),
                                check_finite(a0, "a0")});
        !r)
      return r;
    if (!learner.last_fit().accepted)
      return Result::error(Status::NotReady, "target path not learned yet (%s)", learner.last_fit().message.c_str());
    return Result::success();
  }

  void copy_reasons(InterceptPlan& out) const {
    out.rejected_arena = reasons_[0];
    out.rejected_solve = reasons_[1];
    out.rejected_limits = reasons_[2];
    out.rejected_clearance = reasons_[3];
    out.rejected_below = reasons_[4];
  }

  void copy_candidate(InterceptPlan& out) const {
    copy_reasons(out);
    out.t_intercept = candidate_.t_intercept;
    out.ball = candidate_.ball;
    out.ball_velocity = candidate_.ball_velocity;
    out.goal = candidate_.goal;
    out.curvature = candidate_.curvature;
    out.peak_speed = candidate_.peak_speed;
    out.peak_acceleration = candidate_.peak_acceleration;
    out.min_clearance = candidate_.min_clearance;
    out.around_target = candidate_.around_target;
    out.t_start = candidate_.t_start;
    out.trajectory.assign(candidate_.trajectory);
    out.message = "";
  }

  // Builds and checks the plan for intercept time tau into candidate_; true when feasible.
  bool evaluate_candidate(const est::PathLearner& learner, double now, double tau, const Eigen::Vector3d& p0,
                          const Eigen::Vector3d& v0, const Eigen::Vector3d& a0, double margin) {
    const InterceptSettings& s = settings_;
    const Eigen::Vector3d e3 = Eigen::Vector3d::UnitZ();
    const auto target = learner.predict_target(tau);
    const double h = 0.05;
    const Eigen::Vector3d ball = learner.predict_ball(tau, s.tether, s.gravity);
    const Eigen::Vector3d vb =
        (learner.predict_ball(tau + h, s.tether, s.gravity) - learner.predict_ball(tau - h, s.tether, s.gravity)) / (2 * h);
    const double v2 = std::max(target.v.squaredNorm(), 1e-6);
    const double kappa = (target.a - (target.a.dot(target.v) / v2) * target.v).norm() / v2;
    const Eigen::Vector3d goal = ball - s.gripper_offset * e3;
    if (((goal - s.arena_lower).array() < 0).any() || ((s.arena_upper - goal).array() < 0).any()) return reject(0);
    const Eigen::Vector3d v_goal = vb + s.rise_speed * e3;
    const Eigen::Vector3d a_goal = target.a;
    const double T_total = tau - now;

    // 1. the direct approach: one minimum-snap segment from the current state to the capture
    //    state (its speed profile is free, so it accelerates from rest as needed)
    int K = 1;
    candidate_.around_target = false;
    points_[0] = p0;
    points_[1] = goal;
    times_[0] = T_total;
    if (!solve_through(K, v0, a0, v_goal, a_goal)) return reject(1);
    int why = check_candidate(learner, now, tau, margin);
    // 2. blocked by the target's body: CHOMP around its predicted cylinder, then the polynomial
    //    through a few of its points, timed by the direct approach's arc-length profile
    if (why == 3 && s.use_chomp && s.approach_points > 0) {
      // the target as a moving cylinder, linearized where the direct approach came closest
      // (position(t) = center + velocity t matches the prediction at that time)
      chomp::Obstacle ob;
      const auto enc = learner.predict_target(now + t_closest_);
      ob.velocity = enc.v;
      ob.center = enc.p - enc.v * t_closest_;
      ob.radius = s.target_radius;
      ob.half_height = s.target_half_height;
      chomp::Bounds bounds;
      bounds.lower = s.arena_lower;
      bounds.upper = s.arena_upper;
      // warm start CHOMP from the direct approach sampled uniformly in TIME, so path point i is
      // reached at i / (N - 1) * T both in CHOMP's moving-obstacle model and in the polynomial
      const int N = static_cast<int>(chomp_path_.cols());
      for (int i = 0; i < N; ++i) chomp_path_.col(i) = candidate_.trajectory.evaluate(T_total * i / (N - 1), 0);
      const auto& res = chomp_.replan(chomp_path_, std::span<const chomp::Obstacle>(&ob, 1), bounds, T_total);
      if (res) {  // usable and clear of the (inflated) target body
        // waypoints from the CHOMP path around the encounter (where it departs from the direct
        // approach), spread over +-encounter_window, in time order
        int n_mid = 0;
        double t_prev = 0.0;
        for (int k = 0; k < s.approach_points; ++k) {
          const double f = s.approach_points == 1 ? 0.0 : -1.0 + 2.0 * k / (s.approach_points - 1);
          const double t_k = std::clamp(t_closest_ + f * s.encounter_window, 0.1 * T_total, T_total - s.pre_time);
          const int i = static_cast<int>(std::lround(t_k / T_total * (N - 1)));
          const double t_i = T_total * i / (N - 1);
          if (i <= 0 || i >= N - 1 || t_i - t_prev < 0.1) continue;
          points_[1 + n_mid] = res.path.col(i);
          times_[n_mid] = t_i - t_prev;
          t_prev = t_i;
          ++n_mid;
        }
        points_[1 + n_mid] = goal;
        times_[n_mid] = std::max(T_total - t_prev, 0.05);
        K = n_mid + 1;
        if (!solve_through(K, v0, a0, v_goal, a_goal)) return reject(1);
        why = check_candidate(learner, now, tau, margin);
        candidate_.around_target = true;
      }
    }
    if (why >= 0) return reject(why);
    const auto m = traj::trajectory_maxima(candidate_.trajectory);
    candidate_.t_intercept = tau;
    candidate_.ball = ball;
    candidate_.ball_velocity = vb;
    candidate_.goal = goal;
    candidate_.curvature = kappa;
    candidate_.peak_speed = m.speed;
    candidate_.peak_acceleration = m.acceleration;
    candidate_.t_start = now;
    return true;
  }

  bool reject(int reason) {
    ++reasons_[reason];
    return false;
  }

  // minimum snap through points_[0..K] with durations times_[0..K-1] and the boundary states
  bool solve_through(int K, const Eigen::Vector3d& v0, const Eigen::Vector3d& a0, const Eigen::Vector3d& v1,
                     const Eigen::Vector3d& a1) {
    problem_.vertices.resize(static_cast<std::size_t>(K + 1));
    problem_.durations.resize(static_cast<std::size_t>(K));
    for (int k = 0; k < K; ++k) problem_.durations[k] = times_[k];
    for (int j = 0; j <= K; ++j) {
      problem_.vertices[j] = traj::VertexConstraint<3>{};
      problem_.vertices[j].fix(0, points_[j]);
    }
    problem_.vertices[0].fix(1, v0);
    problem_.vertices[0].fix(2, a0);
    problem_.vertices[K].fix(1, v1);
    problem_.vertices[K].fix(2, a1);
    return static_cast<bool>(solver_.solve(problem_, candidate_.trajectory));
  }

  // -1 when the candidate trajectory is feasible, else the rejection reason: 0 arena, 2 limits,
  // 3 clearance, 4 not from below
  int check_candidate(const est::PathLearner& learner, double now, double tau, double margin) {
    const InterceptSettings& s = settings_;
    const auto m = traj::trajectory_maxima(candidate_.trajectory);
    if (!(m.speed <= margin * s.v_max && m.acceleration <= margin * s.a_max)) return 2;
    double clearance = INFINITY;
    Eigen::Vector3d p, v, a;
    const double T = tau - now;
    for (double t = 0; t <= T + 1e-9; t += kCheckStep) {
      candidate_.trajectory.state(t, p, v, a);
      if (((p - s.arena_lower).array() < -1e-6).any() || ((s.arena_upper - p).array() < -1e-6).any()) return 0;
      const Eigen::Vector3d e = p - learner.predict_target(now + t).p;
      const double c = chomp::cylinder_signed_distance(e, s.target_radius, s.target_half_height);
      if (c < clearance) {
        clearance = c;
        t_closest_ = t;
      }
      // the last pre_time seconds: the gripper stays under the ball (it rises into the cage)
      if (t >= T - s.pre_time && t <= T - kCheckStep &&
          p.z() + s.gripper_offset > learner.predict_ball(now + t, s.tether, s.gravity).z() + 0.02)
        return 4;
    }
    if (clearance < s.min_clearance) return 3;
    candidate_.min_clearance = clearance;
    return -1;
  }

  static constexpr double kCheckStep = 0.05;
  double t_closest_ = 0.0;  // time of the closest approach to the target in the last check
  std::array<double, kMaxSegments> times_{};

  InterceptSettings settings_;
  std::array<int, 5> reasons_{};
  traj::BandedMinDerivativeSolver<3> solver_;
  traj::MinDerivativeProblem<3> problem_;
  chomp::PaperPlanner chomp_;
  chomp::Path<3> chomp_path_;
  std::array<Eigen::Vector3d, kMaxSegments + 1> points_{};
  InterceptPlan candidate_;
};

/// Re-planning, abort and retry on top of InterceptPlanner, for a guidance loop.
struct InterceptGuidanceSettings {
  double replan_period = 0.5;  ///< seconds between re-plans
  double commit_time = 1.0;    ///< inside this, no new intercept time is chosen
  double abort_miss = 0.6;     ///< abort when the committed plan's goal moved more than this inside commit_time (m)
  double retry_delay = 1.0;    ///< wait after an abort before planning again (s)
  /// When a committed plan cannot be re-planned from the current state (limits, arena), keep
  /// flying it instead of aborting (the controller tracks the old plan; the mission uses this).
  bool keep_plan_on_replan_failure = false;

  [[nodiscard]] Result validate() const {
    return first_error({check_positive(replan_period, "replan_period"), check_non_negative(commit_time, "commit_time"),
                        check_positive(abort_miss, "abort_miss"), check_non_negative(retry_delay, "retry_delay")});
  }
};

class InterceptGuidance {
 public:
  enum class Phase { Idle, Tracking, Aborted };

  explicit InterceptGuidance(const InterceptSettings& s = {}, const InterceptGuidanceSettings& g = {})
      : planner_(s), guidance_(g), replan_(g.replan_period) {
    InterceptPlanner::reserve(plan_);
    InterceptPlanner::reserve(scratch_);
  }

  /// Call at the guidance rate. Returns true when a plan is active (reference available).
  bool update(const est::PathLearner& learner, double now, const Eigen::Vector3d& p, const Eigen::Vector3d& v,
              const Eigen::Vector3d& a) {
    if (phase_ == Phase::Aborted && now < retry_at_) return false;
    if (phase_ == Phase::Tracking && !replan_.due(now)) return true;
    if (phase_ == Phase::Tracking && now > plan_.t_intercept + 0.5) phase_ = Phase::Idle;  // passed: miss or catch
    replan_.ran(now);
    if (!learner.last_fit().accepted) {
      if (phase_ == Phase::Tracking) abort(now, "path fit rejected");
      return false;
    }
    if (phase_ == Phase::Tracking) {
      const double to_go = plan_.t_intercept - now;
      if (to_go <= guidance_.commit_time) return true;  // committed: fly the plan to the end
      // keep the committed intercept time while feasible; the reference starts from the current state
      if (planner_.plan_at(learner, now, plan_.t_intercept, p, v, a, scratch_)) {
        const double moved = (scratch_.goal - plan_.goal).norm();
        std::swap(plan_, scratch_);
        if (to_go < 2.0 * guidance_.commit_time && moved > guidance_.abort_miss) {
          abort(now, "prediction moved the intercept point");
          return false;
        }
        return true;
      }
      ++replans_failed_;
      last_replan_failure_ = scratch_.message;
      const std::array<int, 5> why = rejections(scratch_);
      for (std::size_t i = 0; i < why.size(); ++i) replan_rejections_[i] += why[i];
      if (why == std::array<int, 5>{}) ++replan_rejections_[5];  // too close to the intercept time, or bad input
      if (guidance_.keep_plan_on_replan_failure) return true;
    }
    if (planner_.plan(learner, now, p, v, a, scratch_)) {
      std::swap(plan_, scratch_);
      phase_ = Phase::Tracking;
      ++plans_;
      return true;
    }
    ++plan_failures_;
    last_rejections_ = rejections(scratch_);
    if (phase_ == Phase::Tracking) abort(now, "no feasible intercept");
    return false;
  }

  void abort(double now, const char* why) {
    phase_ = Phase::Aborted;
    retry_at_ = now + guidance_.retry_delay;
    last_abort_ = why;
    ++aborts_;
  }
  void reset() {
    phase_ = Phase::Idle;
    plans_ = aborts_ = replans_failed_ = plan_failures_ = 0;
    last_abort_ = "";
    last_rejections_ = {};
    replan_rejections_ = {};
  }

  [[nodiscard]] Phase phase() const { return phase_; }
  [[nodiscard]] const InterceptPlan& plan() const { return plan_; }
  [[nodiscard]] int plans() const { return plans_; }
  [[nodiscard]] int aborts() const { return aborts_; }
  [[nodiscard]] const char* last_abort() const { return last_abort_; }
  [[nodiscard]] int replans_failed() const { return replans_failed_; }
  /// Calls for a new intercept time that found none, and the last one's rejected candidates
  /// (arena, solve, limits, clearance, below; as in InterceptPlan).
  [[nodiscard]] int plan_failures() const { return plan_failures_; }
  [[nodiscard]] const std::array<int, 5>& last_rejections() const { return last_rejections_; }
  [[nodiscard]] const Message& last_replan_failure() const { return last_replan_failure_; }
  /// Why the failed re-plans (replans_failed()) failed, summed: arena, solve, limits, clearance,
  /// not from below, and [5] the others (intercept time too close, bad input).
  [[nodiscard]] const std::array<int, 6>& replan_rejections() const { return replan_rejections_; }
  [[nodiscard]] InterceptPlanner& planner() { return planner_; }

 private:
  InterceptPlanner planner_;
  InterceptGuidanceSettings guidance_;
  InterceptPlan plan_, scratch_;
  Phase phase_ = Phase::Idle;
  PeriodicSchedule replan_;  // every replan_period while tracking
  double retry_at_ = -INFINITY;
  static std::array<int, 5> rejections(const InterceptPlan& p) {
    return {p.rejected_arena, p.rejected_solve, p.rejected_limits, p.rejected_clearance, p.rejected_below};
  }

  int plans_ = 0, aborts_ = 0, replans_failed_ = 0, plan_failures_ = 0;
  const char* last_abort_ = "";
  std::array<int, 5> last_rejections_{};
  std::array<int, 6> replan_rejections_{};
  Message last_replan_failure_;
};

}  // namespace flytrap::mission
