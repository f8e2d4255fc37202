#pragma once
// Path -> trajectory in one call (paper, "Motion Planning System"): CHOMP path -> waypoints ->
// segment times by the paper's rule with the mission's velocity factor f_v (4 fast tracking,
// 1 slow search / precise manoeuvres) -> minimum-snap polynomial trajectory -> feasibility pass
// (least-stretch time scaling to v_max, a_max) -> check of the trajectory against the physical
// bodies (moving with the trajectory's own clock) and the bounds.
//
//   flytrap::chomp::PaperTrajectoryPlanner planner;          // paper settings, f_v = 4
//   const auto& r = planner.plan(start, goal, obstacles, bounds);
//   if (r) r.plan.trajectory.state(t, p, v, a);              // else r.status / r.message
//
// The polynomial work is the trajectory module's (flytrap::traj::MinSnapPlanner); this header
// only picks the waypoints and checks the result. Waypoints: Douglas-Peucker on the CHOMP path
// (tolerance `simplify_tolerance`), so the curve keeps the detour's shape without dozens of tiny
// segments, with pieces longer than `max_segment_length` split (the paper's rule is meant for
// short segments: it grows exponentially with d). Timing: obstacles move, so CHOMP needs the path's duration before the trajectory
// exists: the first pass uses the times at which the straight flight (this pipeline on the
// straight path) reaches each path point; while the trajectory still meets a moving body,
// the next pass re-plans with the times at which that trajectory passes each point
// (`timing_passes` in total).
// Clearance of the trajectory: sampled every `check_dt`, minus the Lipschitz slack
// (peak speed + obstacle speed) * check_dt / 2, so the reported value is a lower bound.

#include <algorithm>
#include <cmath>
#include <span>
#include <vector>

#include "flytrap/planning/paper_planner.hpp"
#include "flytrap/trajectory/planner.hpp"

namespace flytrap::chomp {

struct TrajectoryPipelineSettings {
  traj::PlanSettings plan{};       ///< min snap, paper segment times, f_v = 4, v 15, a 20, scaling
  double simplify_tolerance = 0.1;  ///< Douglas-Peucker tolerance for the waypoints [m]
  /// Longest waypoint spacing along the path [m]. The paper's T_seg grows like d exp(d / 30 m),
  /// a rule made for the short pieces of a CHOMP path: long straight pieces are split.
  double max_segment_length = 10.0;
  int max_waypoints = 64;           ///< upper bound on waypoints (tolerance doubles until it fits)
  double check_dt = 0.01;           ///< sampling step of the trajectory check [s]
  int timing_passes = 4;            ///< CHOMP + trajectory passes when obstacles move (>= 1)

  [[nodiscard]] Result validate() const noexcept {
    if (max_waypoints < 2) return Result::error(Status::InvalidInput, "max_waypoints must be >= 2");
    if (timing_passes < 1) return Result::error(Status::InvalidInput, "timing_passes must be >= 1");
    return first_error({check_positive(simplify_tolerance, "simplify_tolerance"),
                        check_positive(check_dt, "check_dt"),
                        check_positive(max_segment_length, "max_segment_length"),
                        plan.time_settings().validate(),
                        plan.limits().validate()});
  }
};

struct TrajectoryPipelineResult {
  Status status = Status::NotReady;
  Message message;
  Eigen::Matrix<double, 3, Eigen::Dynamic> waypoints;  ///< 3 x M picked from the CHOMP path
  traj::PlanResult<3> plan;   ///< trajectory, segment_times, exact maxima, stretch
  double duration = 0.0;      ///< trajectory duration [s]
  double min_clearance = std::numeric_limits<double>::infinity();  ///< lower bound [m]
  double max_bound_violation = 0.0;  ///< of the sampled trajectory [m]
  int passes = 0;
  /// Ok only when the trajectory clears every physical body and stays in the bounds.
  explicit operator bool() const noexcept { return succeeded(status); }
};

/// Douglas-Peucker: indices of `path` columns kept with tolerance `tol` (ends always kept).
/// `stack` and `keep` are caller-owned scratch (no allocation when their capacity suffices).
inline void simplify_path(const Path<3>& path, double tol, std::vector<char>& keep,
                          std::vector<std::pair<Eigen::Index, Eigen::Index>>& stack) {
  const Eigen::Index n = path.cols();
  keep.assign(static_cast<std::size_t>(n), 0);
  keep.front() = keep.back() = 1;
  stack.clear();
  stack.emplace_back(0, n - 1);
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    if (b - a < 2) continue;
    const Eigen::Vector3d pa = path.col(a), ab = path.col(b) - pa;
    const double len2 = ab.squaredNorm();
    double worst = -1.0;
    Eigen::Index wi = a;
    for (Eigen::Index i = a + 1; i < b; ++i) {
      const Eigen::Vector3d ap = path.col(i) - pa;
      const double t = len2 > 0.0 ? std::clamp(ap.dot(ab) / len2, 0.0, 1.0) : 0.0;
      const double d = (ap - t * ab).norm();
      if (d > worst) worst = d, wi = i;
    }
    if (worst > tol) {
      keep[static_cast<std::size_t>(wi)] = 1;
      stack.emplace_back(a, wi);
      stack.emplace_back(wi, b);
    }
  }
}

class PaperTrajectoryPlanner {
 public:
  explicit PaperTrajectoryPlanner(const PaperPlannerSettings& chomp_settings = {},
                                  const TrajectoryPipelineSettings& settings = {})
      : chomp_(chomp_settings), settings_(settings) {
    if (Result r = settings_.validate(); !r) throw std::invalid_argument(r.message.c_str());
    const int n = chomp_settings.chomp.num_points;
    const int max_seg = std::max(settings_.max_waypoints - 1, 1);
    if (Result r = traj_.setup(settings_.plan, max_seg); !r)
      throw std::invalid_argument(r.message.c_str());
    line_.resize(3, n);
    result_.plan.trajectory.reserve(static_cast<std::size_t>(max_seg));
    result_.plan.segment_times.reserve(static_cast<std::size_t>(max_seg));
    prev_times_.reserve(static_cast<std::size_t>(n));
    keep_.reserve(static_cast<std::size_t>(n));
    times_.reserve(static_cast<std::size_t>(n));
    stack_.reserve(static_cast<std::size_t>(2 * n));
    buf_.resize(3, settings_.max_waypoints);
  }

  /// Set the velocity factor f_v of the paper's segment-time rule (mission: 4 fast, 1 slow).
  Result set_velocity_factor(double f_v) {
    if (Result r = check_positive(f_v, "f_v"); !r) return r;
    settings_.plan.f_v = f_v;
    return traj_.setup(settings_.plan, std::max(settings_.max_waypoints - 1, 1));
  }

  /// CHOMP path -> waypoints -> paper segment times (f_v) -> min-snap -> feasibility -> check.
  const TrajectoryPipelineResult& plan(const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                                       std::span<const Obstacle> obstacles, const Bounds& bounds) {
    result_.status = Status::NotReady;
    result_.message = Message();
    result_.passes = 0;
    result_.duration = 0.0;
    result_.min_clearance = std::numeric_limits<double>::infinity();
    result_.max_bound_violation = 0.0;
    result_.plan.trajectory.clear();
    result_.plan.segment_times.clear();
    if (Result r = first_error({check_finite(start, "start"), check_finite(goal, "goal")}); !r)
      return fail(r);
    if ((goal - start).norm() < 1e-6)
      return fail(Result::error(Status::InvalidInput, "start and goal coincide: nothing to plan"));
    bool moving = false;
    for (const Obstacle& o : obstacles) moving |= o.velocity.squaredNorm() > 0.0;
    // Pass 0 timing: when the straight flight (the same pipeline on the straight path) reaches
    // each path point.
    PathTiming timing;
    if (moving) {
      Eigen::Vector3d g = goal;
      for (int k = 0; k < 3; ++k)
        if (bounds.lower(k) <= bounds.upper(k)) g(k) = std::clamp(g(k), bounds.lower(k), bounds.upper(k));
      straight_line<3>(start, g, line_);
      if (make_trajectory(line_, {}, bounds)) {
        path_times(line_);
        timing.table = times_.data();
        timing.table_size = static_cast<Eigen::Index>(times_.size());
      }
    }
    const int passes = moving ? settings_.timing_passes : 1;
    for (int pass = 0; pass < passes; ++pass) {
      result_.passes = pass + 1;
      const auto& path = chomp_.plan(start, goal, obstacles, bounds, timing);
      if (!path) {
        result_.status = path.status;
        result_.message = path.message;
        return result_;
      }
      if (Result r = make_trajectory(path.path, obstacles, bounds); !r) return fail(r);
      if (!moving || result_.min_clearance >= 0.0) break;
      // Re-plan with the times at which this trajectory passes each path point, averaged with
      // the previous table (damps the back-and-forth between two timings).
      prev_times_ = times_;
      path_times(path.path);
      for (std::size_t i = 0; i < times_.size() && i < prev_times_.size(); ++i)
        times_[i] = 0.5 * (times_[i] + prev_times_[i]);
      timing.table = times_.data();
      timing.table_size = static_cast<Eigen::Index>(times_.size());
    }
    if (result_.min_clearance < 0.0) {
      result_.status = Status::Collision;
      result_.message.assign("trajectory intersects a body (clearance %.3f m)",
                             result_.min_clearance);
    } else if (result_.max_bound_violation > 1e-6) {
      result_.status = Status::Infeasible;
      result_.message.assign("trajectory leaves the bounds by %.3f m", result_.max_bound_violation);
    } else {
      result_.status = Status::Ok;
      result_.message = chomp_.result().message;
    }
    return result_;
  }

  [[nodiscard]] const TrajectoryPipelineResult& result() const noexcept { return result_; }
  [[nodiscard]] const PaperPlanner::SolveResult& path_result() const noexcept {
    return chomp_.result();
  }
  [[nodiscard]] PaperPlanner& path_planner() noexcept { return chomp_; }
  [[nodiscard]] const TrajectoryPipelineSettings& settings() const noexcept { return settings_; }

 private:
  const TrajectoryPipelineResult& fail(const Result& r) {
    result_.status = r.status;
    result_.message = r.message;
    return result_;
  }

  /// times_[i] for every path point from the trajectory through the kept waypoints: waypoint j
  /// is passed at segment_start(j); points in between by arc length along the path.
  void path_times(const Path<3>& path) {
    const Eigen::Index n = path.cols();
    times_.resize(static_cast<std::size_t>(n));
    const auto& tr = result_.plan.trajectory;
    std::size_t j = 0;  // waypoint index of the last kept point
    Eigen::Index a = 0;
    times_[0] = 0.0;
    for (Eigen::Index b = 1; b < n; ++b) {
      if (!keep_[static_cast<std::size_t>(b)] && b != n - 1) continue;
      const double ta = tr.segment_start(std::min(j, tr.size()));
      const double tb = tr.segment_start(std::min(j + 1, tr.size()));
      double total = 0.0;
      for (Eigen::Index i = a; i < b; ++i) total += (path.col(i + 1) - path.col(i)).norm();
      double acc = 0.0;
      for (Eigen::Index i = a + 1; i <= b; ++i) {
        acc += (path.col(i) - path.col(i - 1)).norm();
        const double f = total > 0.0 ? acc / total : 1.0;
        times_[static_cast<std::size_t>(i)] = ta + f * (tb - ta);
      }
      a = b;
      ++j;
    }
  }

  /// Waypoints, trajectory, check; retries once with a tighter waypoint tolerance when the
  /// polynomial cuts into a body the path cleared.
  Result make_trajectory(const Path<3>& path, std::span<const Obstacle> obstacles,
                         const Bounds& bounds) {
    double tol = settings_.simplify_tolerance;
    for (int attempt = 0; attempt < 2; ++attempt, tol *= 0.25) {
      int m = 0;
      double t = tol, len = settings_.max_segment_length;
      for (;;) {
        simplify_path(path, t, keep_, stack_);
        // Split pieces longer than `len` (arc length along the path) into equal-arc parts, at
        // the nearest path points (no tiny leftover piece: the min-snap solve dislikes very
        // unequal neighbouring segment times).
        Eigen::Index a = 0;
        for (Eigen::Index b = 1; b < path.cols(); ++b) {
          if (!keep_[static_cast<std::size_t>(b)]) continue;
          double arc = 0.0;
          for (Eigen::Index i = a; i < b; ++i) arc += (path.col(i + 1) - path.col(i)).norm();
          const int parts = static_cast<int>(std::ceil(arc / len - 1e-9));
          if (parts > 1) {
            double acc = 0.0;
            int next = 1;
            for (Eigen::Index i = a + 1; i < b && next < parts; ++i) {
              const double step = (path.col(i) - path.col(i - 1)).norm();
              const double target = arc * next / parts;
              if (acc + step >= target) {
                // nearer of i - 1 and i to the target arc length
                const Eigen::Index pick = (target - acc < acc + step - target && i - 1 > a) ? i - 1 : i;
                keep_[static_cast<std::size_t>(pick)] = 1;
                ++next;
              }
              acc += step;
            }
          }
          a = b;
        }
        m = static_cast<int>(std::count(keep_.begin(), keep_.end(), 1));
        if (m <= settings_.max_waypoints) break;
        t *= 2.0;
        len *= 1.5;
      }
      // Drop coincident neighbours (the trajectory module rejects zero-length segments).
      int k = 0;
      for (Eigen::Index i = 0; i < path.cols(); ++i) {
        if (!keep_[static_cast<std::size_t>(i)]) continue;
        if (k > 0 && (path.col(i) - buf_.col(k - 1)).norm() < 1e-6) {
          if (i == path.cols() - 1) buf_.col(k - 1) = path.col(i);
          continue;
        }
        buf_.col(k++) = path.col(i);
      }
      if (k < 2) return Result::error(Status::InvalidInput, "path has no length");
      wp_ = buf_.leftCols(k);
      traj_.plan(wp_, result_.plan);
      if (!result_.plan) return Result::error(result_.plan.status, "%s", result_.plan.message.c_str());
      result_.duration = result_.plan.trajectory.duration();
      check(obstacles, bounds);
      if (result_.min_clearance >= 0.0) break;
    }
    result_.waypoints = wp_;
    return Result::success();
  }

  /// Sampled clearance (lower bound via the Lipschitz slack) and bound violation.
  void check(std::span<const Obstacle> obstacles, const Bounds& bounds) {
    const auto& tr = result_.plan.trajectory;
    const double T = tr.duration();
    const double dt = settings_.check_dt;
    const int steps = std::max(1, static_cast<int>(std::ceil(T / dt)));
    double v_obs = 0.0;
    for (const Obstacle& o : obstacles) v_obs = std::max(v_obs, o.velocity.norm());
    const double slack = 0.5 * (result_.plan.maxima.speed + v_obs) * (T / steps);
    double clear = std::numeric_limits<double>::infinity(), viol = 0.0;
    for (int s = 0; s <= steps; ++s) {
      const double t = T * s / steps;
      const Eigen::Vector3d p = tr.evaluate(t);
      for (const Obstacle& o : obstacles)
        clear = std::min(clear, cylinder_signed_distance(p - o.position(t), o.radius,
                                                         o.body_half_height()));
      viol = std::max({viol, (bounds.lower - p).maxCoeff(), (p - bounds.upper).maxCoeff()});
    }
    result_.min_clearance = obstacles.empty() ? clear : clear - slack;
    result_.max_bound_violation = viol;
  }

  PaperPlanner chomp_;
  TrajectoryPipelineSettings settings_;
  traj::MinSnapPlanner<3> traj_;
  Path<3> line_;               // straight path (pass-0 timing)
  std::vector<double> prev_times_;
  TrajectoryPipelineResult result_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> wp_, buf_;
  std::vector<char> keep_;
  std::vector<double> times_;  // per-path-point times for the CHOMP timing (moving obstacles)
  std::vector<std::pair<Eigen::Index, Eigen::Index>> stack_;
};

}  // namespace flytrap::chomp
