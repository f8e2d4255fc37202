#pragma once
// One call from waypoints to a feasible minimum-snap trajectory:
//   waypoints (D x M) -> segment times (paper / heuristic / ramp / given / optimize)
//   -> minimum-derivative solve (banded) -> exact peaks -> least-stretch time scaling.
//
//   flytrap::traj::PlanSettings s;               // r = 4, degree 9, paper times, f_v = 4
//   auto res = flytrap::traj::plan_min_snap<3>(waypoints, s);
//   if (!res) { /* res.status, res.message */ }
//   Eigen::Vector3d p, v, a; res.trajectory.state(t, p, v, a);
//
// `MinSnapPlanner<D>` is the same pipeline as an object: setup(max_segments) allocates once, then
// plan() reuses the workspace (allocation-free for M - 1 <= max_segments, given-time or closed-form
// rules; the output trajectory must have capacity).

#include <Eigen/Core>
#include <limits>
#include <vector>

#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/trajectory/feasibility.hpp"
#include "flytrap/trajectory/min_derivative.hpp"
#include "flytrap/trajectory/segment_times.hpp"
#include "flytrap/trajectory/time_optimizer.hpp"

namespace flytrap::traj {

/// Settings of the one-call planner. Defaults: the paper (v_max 15, a_max 20, f_v 4, f_maxv 6.5),
/// minimum snap with degree-9 segments, rest to rest up to jerk, limits enforced.
struct PlanSettings {
  int derivative = 4;                       ///< r (2, 3, 4)
  int degree = 9;                           ///< odd, >= 2r - 1, <= 11
  int end_derivatives_fixed_up_to = 3;      ///< k: derivatives 1..k fixed at first/last waypoint
  TimeAllocation time_allocation = TimeAllocation::Paper;
  double v_max = 15.0;                      ///< m/s (segment-time rules and the limit)
  double a_max = 20.0;                      ///< m/s^2
  double j_max = std::numeric_limits<double>::infinity();  ///< m/s^3 (limit only)
  double f_v = 4.0;                         ///< the paper's velocity factor
  double f_maxv = 6.5;                      ///< the paper's maximum velocity factor
  bool enforce_limits = true;               ///< run the least-stretch time-scaling pass
  double rho = 1.0;                         ///< time weight for TimeAllocation::Optimize
  std::vector<double> segment_times;        ///< used when time_allocation == Given

  [[nodiscard]] MinDerivativeSettings solver_settings() const noexcept { return {derivative, degree}; }
  [[nodiscard]] SegmentTimeSettings time_settings() const noexcept { return {v_max, a_max, f_v, f_maxv}; }
  [[nodiscard]] KinematicLimits limits() const noexcept { return {v_max, a_max, j_max}; }
};

/// Result of the planner: status, message, trajectory, J, and what the feasibility pass did.
template <int D>
struct PlanResult {
  Status status = Status::NotReady;
  Message message;
  PiecewiseTrajectory<D> trajectory;
  double cost = 0.0;                 ///< J of the returned trajectory
  std::vector<double> segment_times; ///< durations of the returned trajectory
  double stretch = 1.0;              ///< time-scaling factor applied by the feasibility pass
  TrajectoryMaxima maxima;           ///< exact peaks of the returned trajectory
  explicit operator bool() const noexcept { return succeeded(status); }
};

template <int D>
class MinSnapPlanner {
 public:
  using Waypoints = Eigen::Matrix<double, D, Eigen::Dynamic>;

  /// Allocate for up to max_segments segments.
  Result setup(const PlanSettings& s, int max_segments) {
    if (Result r = s.solver_settings().validate(); !r) return r;
    if (Result r = s.time_settings().validate(); !r) return r;
    if (Result r = s.limits().validate(); !r) return r;
    if (s.end_derivatives_fixed_up_to < 0 || s.end_derivatives_fixed_up_to >= s.solver_settings().vertex_derivatives())
      return Result::error(Status::InvalidInput,
                           "end_derivatives_fixed_up_to = %d not allowed by degree %d (max %d)",
                           s.end_derivatives_fixed_up_to, s.degree, s.solver_settings().vertex_derivatives() - 1);
    if (Result r = solver_.setup(s.solver_settings(), max_segments); !r) return r;
    if (s.time_allocation == TimeAllocation::Optimize)
      if (Result r = optimizer_.setup(s.solver_settings(), max_segments); !r) return r;
    settings_ = s;
    times_.reserve(static_cast<std::size_t>(max_segments));
    problem_.vertices.reserve(static_cast<std::size_t>(max_segments) + 1);
    problem_.durations.reserve(static_cast<std::size_t>(max_segments));
    max_segments_ = max_segments;
    ready_ = true;
    return Result::success();
  }

  /// Plan through waypoints (D x M). start/end (D x k, column q-1 = derivative q) give boundary
  /// derivatives other than zero (optional). `out` needs capacity M - 1 to avoid allocation.
  PlanResult<D>& plan(const Waypoints& wp, PlanResult<D>& out,
                      const Eigen::Matrix<double, D, Eigen::Dynamic>* start = nullptr,
                      const Eigen::Matrix<double, D, Eigen::Dynamic>* end = nullptr) {
    out.status = Status::NotReady;
    out.message = "";
    out.stretch = 1.0;
    out.cost = 0.0;
    auto fail = [&](const Result& r) -> PlanResult<D>& {
      out.status = r.status;
      out.message = r.message;
      out.trajectory.clear();
      return out;
    };
    if (!ready_) return fail(Result::error(Status::NotReady, "call setup() first"));
    const auto M = wp.cols();
    if (M < 2) return fail(Result::error(Status::InvalidInput, "need at least 2 waypoints (got %ld)", static_cast<long>(M)));
    if (M - 1 > max_segments_)
      return fail(Result::error(Status::InvalidInput, "%ld segments exceed the capacity %d", static_cast<long>(M - 1), max_segments_));
    if (Result r = check_finite(wp, "waypoints"); !r) return fail(r);
    for (Eigen::Index j = 0; j + 1 < M; ++j)
      if (!((wp.col(j + 1) - wp.col(j)).norm() > 1e-9))
        return fail(Result::error(Status::InvalidInput, "waypoints %ld and %ld coincide", static_cast<long>(j), static_cast<long>(j + 1)));
    const auto rule = settings_.time_allocation;
    if (rule == TimeAllocation::Given) {
      if (static_cast<Eigen::Index>(settings_.segment_times.size()) != M - 1)
        return fail(Result::error(Status::InvalidInput, "segment_times has size %zu, expected %ld",
                                  settings_.segment_times.size(), static_cast<long>(M - 1)));
      times_.assign(settings_.segment_times.begin(), settings_.segment_times.end());
    } else {
      const auto base = rule == TimeAllocation::Optimize ? TimeAllocation::Heuristic : rule;
      if (Result r = segment_times(wp, base, settings_.time_settings(), times_); !r) return fail(r);
    }
    problem_.set_waypoints(wp, times_, settings_.end_derivatives_fixed_up_to, start, end);
    if (rule == TimeAllocation::Optimize) {
      TimeOptimizationSettings ts;
      ts.rho = settings_.rho;
      ts.limits = settings_.limits();
      auto info = optimizer_.optimize(problem_, ts, out.trajectory);
      if (!info) return fail(Result::error(info.status, "%s", info.message.c_str()));
      out.stretch = info.stretch;
      out.maxima = info.maxima;
    } else {
      auto info = solver_.solve(problem_, out.trajectory);
      if (!info) return fail(Result::error(info.status, "%s", info.message.c_str()));
      if (settings_.enforce_limits) {
        const bool homogeneous = is_rest_to_rest(problem_);
        auto ts = time_scale_to_limits(out.trajectory, settings_.limits());
        if (!ts) return fail(Result::error(ts.status, "%s", ts.message.c_str()));
        out.stretch = ts.stretch;
        out.maxima = ts.after;
        if (!homogeneous && ts.stretch > 1.0) {
          // nonzero boundary derivatives: the scaled curve changed them; re-solve with the
          // stretched times (keeps the boundary values) and repeat until feasible
          double total = ts.stretch;
          for (int pass = 0; pass < 30; ++pass) {
            for (double& T : problem_.durations) T *= (pass == 0 ? total : ts.stretch);
            info = solver_.solve(problem_, out.trajectory);
            if (!info) return fail(Result::error(info.status, "%s", info.message.c_str()));
            out.maxima = trajectory_maxima(out.trajectory);
            if (within_limits(out.maxima, settings_.limits(), 0.0)) break;
            ts.stretch = std::max(least_stretch(out.maxima, settings_.limits()), 1.0 + 1e-3) * (1.0 + 1e-12);
            total *= ts.stretch;
            if (pass == 29)
              return fail(Result::error(Status::Infeasible, "limits unreachable with the given boundary derivatives"));
          }
          out.stretch = total;
        }
      } else {
        out.maxima = trajectory_maxima(out.trajectory);
      }
    }
    out.cost = trajectory_cost(out.trajectory, settings_.derivative);
    out.segment_times.resize(out.trajectory.size());
    for (std::size_t i = 0; i < out.trajectory.size(); ++i) out.segment_times[i] = out.trajectory.segment(i).duration;
    out.status = Status::Ok;
    return out;
  }

  [[nodiscard]] const PlanSettings& settings() const noexcept { return settings_; }

 private:
  PlanSettings settings_{};
  BandedMinDerivativeSolver<D> solver_;
  TimeOptimizer<D> optimizer_;
  MinDerivativeProblem<D> problem_;
  std::vector<double> times_;
  int max_segments_ = 0;
  bool ready_ = false;
};

/// One-line convenience (allocates: builds a planner for this call).
template <int D, typename W>
PlanResult<D> plan_min_snap(const Eigen::MatrixBase<W>& waypoints, const PlanSettings& settings = {},
                            const Eigen::Matrix<double, D, Eigen::Dynamic>* start = nullptr,
                            const Eigen::Matrix<double, D, Eigen::Dynamic>* end = nullptr) {
  PlanResult<D> res;
  if (waypoints.rows() != D) {
    res.status = Status::InvalidInput;
    res.message.assign("waypoints has %ld rows, expected %d", static_cast<long>(waypoints.rows()), D);
    return res;
  }
  const auto K = std::max<Eigen::Index>(waypoints.cols() - 1, 1);
  MinSnapPlanner<D> planner;
  if (Result r = planner.setup(settings, static_cast<int>(K)); !r) {
    res.status = r.status;
    res.message = r.message;
    return res;
  }
  res.trajectory.reserve(static_cast<std::size_t>(K));
  const Eigen::Matrix<double, D, Eigen::Dynamic> wp = waypoints;
  planner.plan(wp, res, start, end);
  return res;
}

}  // namespace flytrap::traj
