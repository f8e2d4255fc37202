#pragma once
// Segment-time optimization with hard velocity / acceleration limits, dependency-free.
//
//   minimize_T  F(T) = J(T) + rho sum_i T_i   subject to  max_t ||v|| <= v_max, max_t ||a|| <= a_max
//
// J(T) is the minimum-derivative cost for times T (banded solve); dJ/dT is analytic (envelope
// theorem, see min_derivative.hpp). The variables are y = log T (T stays positive).
//  1. Smooth phase: L-BFGS with Armijo backtracking on F(y), grad_y F = T .* (dJ/dT + rho).
//  2. Projection: stretch T by the least factor that meets the limits (exact peaks; for
//     rest-to-rest problems one stretch is exact, otherwise re-solve and repeat). Every
//     returned trajectory comes out of this projection: feasible by construction.
//  3. Feasible descent: from the projected point, steps along -grad F followed by the
//     projection, accepted only when F decreases (the feasible set is closed under stretching,
//     so the projection is always defined).
// The returned durations are written back into the problem.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <vector>

#include "flytrap/core/status.hpp"
#include "flytrap/trajectory/feasibility.hpp"
#include "flytrap/trajectory/min_derivative.hpp"

namespace flytrap::traj {

/// Settings of the time optimizers (core and NLopt).
struct TimeOptimizationSettings {
  double rho = 1.0;                 ///< weight of the total time (J units per second)
  KinematicLimits limits{};         ///< hard limits (jerk optional)
  int max_iterations = 60;          ///< smooth-phase iterations
  int max_feasible_steps = 8;       ///< feasible-descent iterations after the projection
  double tolerance = 1e-7;          ///< stop when ||grad_y F||_inf <= tolerance * (1 + |F|)
  double min_duration = 1e-3;       ///< s, lower clamp on any T_i

  [[nodiscard]] Result validate() const noexcept {
    if (!(std::isfinite(rho) && rho > 0)) return Result::error(Status::InvalidInput, "rho must be finite and > 0 (got %g)", rho);
    if (Result r = limits.validate(); !r) return r;
    if (max_iterations < 0 || max_feasible_steps < 0) return Result::error(Status::InvalidInput, "iteration budgets must be >= 0");
    if (!(min_duration > 0)) return Result::error(Status::InvalidInput, "min_duration must be > 0");
    return Result::success();
  }
};

/// What the optimizer did.
struct TimeOptimizationInfo {
  Status status = Status::NotReady;
  Message message;
  int iterations = 0;          ///< smooth-phase iterations
  int evaluations = 0;         ///< banded solves
  double objective = 0.0;      ///< F at the returned (feasible) point
  double cost = 0.0;           ///< J at the returned point
  double total_time = 0.0;     ///< sum T
  double stretch = 1.0;        ///< last projection factor applied
  TrajectoryMaxima maxima;     ///< exact peaks of the returned trajectory
  explicit operator bool() const noexcept { return succeeded(status); }
};

/// True when every fixed derivative above position is zero: then J(lambda T) = lambda^{1-2r} J(T)
/// and the optimal trajectory for lambda T is the time-scaled one.
template <int D>
bool is_rest_to_rest(const MinDerivativeProblem<D>& pb) noexcept {
  for (const auto& v : pb.vertices)
    for (int q = 1; q < kMaxVertexDerivatives; ++q)
      if (v.is_fixed(q) && !v.value.col(q).isZero(0.0)) return false;
  return true;
}

namespace detail {
/// Shared machinery of the core and NLopt optimizers: evaluation, projection, feasible descent.
template <int D>
class TimeOptimizationCore {
 public:
  Result setup(const MinDerivativeSettings& s, int max_segments) {
    if (Result r = solver_.setup(s, max_segments); !r) return r;
    const auto K = static_cast<std::size_t>(max_segments);
    T_.resize(K);
    gJ_.resize(K);
    work_.reserve(K);
    trial_.reserve(K);
    y_.resize(K); g_.resize(K); yn_.resize(K); gn_.resize(K); d_.resize(K);
    for (auto& v : s_) v.resize(K);
    for (auto& v : z_) v.resize(K);
    ready_ = true;
    return Result::success();
  }
  [[nodiscard]] bool ready() const noexcept { return ready_; }
  BandedMinDerivativeSolver<D>& solver() noexcept { return solver_; }

  /// F and grad_y F at y (log durations). Returns +inf when the solve fails.
  double eval(MinDerivativeProblem<D>& pb, const double* y, double* grad, double rho, double min_T) {
    const int K = pb.num_segments();
    for (int i = 0; i < K; ++i) pb.durations[i] = std::max(std::exp(y[i]), min_T);
    ++evaluations_;
    if (!solver_.solve_states(pb)) return std::numeric_limits<double>::infinity();
    const double J = solver_.cost(pb.durations);
    double F = J;
    for (int i = 0; i < K; ++i) F += rho * pb.durations[i];
    if (grad) {
      solver_.cost_gradient(pb.durations, gJ_.data());
      for (int i = 0; i < K; ++i) grad[i] = pb.durations[i] * (gJ_[i] + rho);
    }
    return std::isfinite(F) ? F : std::numeric_limits<double>::infinity();
  }

  /// Project durations in pb onto the feasible set by least stretch; fills out and maxima.
  /// Returns the objective F at the projected point (inf on failure).
  double project(MinDerivativeProblem<D>& pb, const TimeOptimizationSettings& st, PiecewiseTrajectory<D>& out,
                 TrajectoryMaxima& mx, double& stretch) {
    const bool homogeneous = is_rest_to_rest(pb);
    stretch = 1.0;
    for (int pass = 0; pass < 30; ++pass) {
      auto info = solver_.solve(pb, out);
      ++evaluations_;
      if (!info) return std::numeric_limits<double>::infinity();
      mx = trajectory_maxima(out);
      double lambda = least_stretch(mx, st.limits);
      if (!std::isfinite(lambda)) return std::numeric_limits<double>::infinity();
      if (lambda <= 1.0 && within_limits(mx, st.limits, 0.0)) {
        double F = info.cost;
        for (double T : pb.durations) F += st.rho * T;
        return F;
      }
      lambda = std::max(lambda, 1.0) * (1.0 + 1e-12);
      stretch *= lambda;
      for (double& T : pb.durations) T *= lambda;
      if (homogeneous) {
        // exact: the optimal trajectory for lambda T is the time-scaled one
        scale_time(out, lambda);
        mx = trajectory_maxima(out);
        if (within_limits(mx, st.limits, 0.0)) {
          double F = trajectory_cost(out, solver_.settings().derivative);
          for (double T : pb.durations) F += st.rho * T;
          return F;
        }
      }
    }
    return std::numeric_limits<double>::infinity();
  }

  /// Phase 1 with the built-in L-BFGS (memory 5). y holds log T on entry and exit.
  int lbfgs(MinDerivativeProblem<D>& pb, const TimeOptimizationSettings& st, double& F) {
    const int K = pb.num_segments();
    constexpr int kMem = 5;
    double rhos[kMem], alphas[kMem];
    int stored = 0, head = 0;
    F = eval(pb, y_.data(), g_.data(), st.rho, st.min_duration);
    if (!std::isfinite(F)) return 0;
    int it = 0;
    for (; it < st.max_iterations; ++it) {
      double gmax = 0.0;
      for (int i = 0; i < K; ++i) gmax = std::max(gmax, std::abs(g_[i]));
      if (gmax <= st.tolerance * (1.0 + std::abs(F))) break;
      // two-loop recursion: d = -H g
      for (int i = 0; i < K; ++i) d_[i] = -g_[i];
      for (int k = 0; k < stored; ++k) {
        const int idx = (head - 1 - k + kMem) % kMem;
        double a = 0.0;
        for (int i = 0; i < K; ++i) a += s_[idx][i] * d_[i];
        a *= rhos[idx];
        alphas[idx] = a;
        for (int i = 0; i < K; ++i) d_[i] -= a * z_[idx][i];
      }
      if (stored > 0) {
        const int last = (head - 1 + kMem) % kMem;
        double sy = 0.0, yy = 0.0;
        for (int i = 0; i < K; ++i) { sy += s_[last][i] * z_[last][i]; yy += z_[last][i] * z_[last][i]; }
        const double gamma = sy / yy;
        for (int i = 0; i < K; ++i) d_[i] *= gamma;
      } else {
        // first step: at most 0.3 in log T (30 % change)
        double dm = 0.0;
        for (int i = 0; i < K; ++i) dm = std::max(dm, std::abs(d_[i]));
        if (dm > 0.3) for (int i = 0; i < K; ++i) d_[i] *= 0.3 / dm;
      }
      for (int k = stored - 1; k >= 0; --k) {
        const int idx = (head - 1 - k + kMem) % kMem;
        double b = 0.0;
        for (int i = 0; i < K; ++i) b += z_[idx][i] * d_[i];
        b *= rhos[idx];
        for (int i = 0; i < K; ++i) d_[i] += s_[idx][i] * (alphas[idx] - b);
      }
      double slope = 0.0;
      for (int i = 0; i < K; ++i) slope += g_[i] * d_[i];
      if (!(slope < 0.0)) {  // not a descent direction: restart with steepest descent
        stored = 0;
        for (int i = 0; i < K; ++i) d_[i] = -g_[i];
        slope = 0.0;
        for (int i = 0; i < K; ++i) slope += g_[i] * d_[i];
        double dm = 0.0;
        for (int i = 0; i < K; ++i) dm = std::max(dm, std::abs(d_[i]));
        if (dm > 0.3) { for (int i = 0; i < K; ++i) d_[i] *= 0.3 / dm; slope *= 0.3 / dm; }
      }
      // cap the step at 1.0 in log T
      double dm = 0.0;
      for (int i = 0; i < K; ++i) dm = std::max(dm, std::abs(d_[i]));
      double alpha = dm > 1.0 ? 1.0 / dm : 1.0;
      double Fn = F;
      bool accepted = false;
      for (int ls = 0; ls < 30; ++ls, alpha *= 0.5) {
        for (int i = 0; i < K; ++i) yn_[i] = y_[i] + alpha * d_[i];
        Fn = eval(pb, yn_.data(), gn_.data(), st.rho, st.min_duration);
        if (Fn <= F + 1e-4 * alpha * slope) { accepted = true; break; }
      }
      if (!accepted) break;
      double sy = 0.0;
      for (int i = 0; i < K; ++i) {
        s_[head][i] = yn_[i] - y_[i];
        z_[head][i] = gn_[i] - g_[i];
        sy += s_[head][i] * z_[head][i];
      }
      if (sy > 1e-16) {
        rhos[head] = 1.0 / sy;
        head = (head + 1) % kMem;
        stored = std::min(stored + 1, kMem);
      }
      const double dF = F - Fn;
      for (int i = 0; i < K; ++i) { y_[i] = yn_[i]; g_[i] = gn_[i]; }
      F = Fn;
      if (dF <= 1e-14 * (1.0 + std::abs(F))) { ++it; break; }
    }
    // leave pb.durations consistent with y
    for (int i = 0; i < K; ++i) pb.durations[i] = std::max(std::exp(y_[i]), st.min_duration);
    return it;
  }

  /// Phases 2 and 3: projection and feasible descent. pb.durations holds the start point.
  TimeOptimizationInfo finish(MinDerivativeProblem<D>& pb, const TimeOptimizationSettings& st,
                              PiecewiseTrajectory<D>& out, int iterations) {
    TimeOptimizationInfo info;
    info.iterations = iterations;
    const int K = pb.num_segments();
    TrajectoryMaxima mx;
    double stretch = 1.0;
    double F = project(pb, st, out, mx, stretch);
    if (!std::isfinite(F)) {
      info.status = Status::Infeasible;
      info.message = "no stretch of the segment times meets the limits (fixed boundary derivatives too large?)";
      info.evaluations = evaluations_;
      return info;
    }
    info.stretch = stretch;
    // feasible descent from the projected point
    for (int k = 0; k < K; ++k) T_[k] = pb.durations[k];
    double step = 0.2;
    for (int it = 0; it < st.max_feasible_steps; ++it) {
      for (int i = 0; i < K; ++i) y_[i] = std::log(T_[i]);
      eval(pb, y_.data(), g_.data(), st.rho, st.min_duration);
      double gmax = 0.0;
      for (int i = 0; i < K; ++i) gmax = std::max(gmax, std::abs(g_[i]));
      if (!(gmax > 0.0)) break;
      bool improved = false;
      for (int ls = 0; ls < 4 && !improved; ++ls, step *= 0.5) {
        for (int i = 0; i < K; ++i) pb.durations[i] = std::max(T_[i] * std::exp(-step * g_[i] / gmax), st.min_duration);
        TrajectoryMaxima m2;
        double s2 = 1.0;
        const double Fn = project(pb, st, trial_, m2, s2);
        if (Fn < F) {
          F = Fn;
          mx = m2;
          info.stretch = s2;
          for (int i = 0; i < K; ++i) T_[i] = pb.durations[i];
          out.assign(trial_);
          improved = true;
        }
      }
      if (!improved) break;
      step *= 4.0;  // undo the last halving and grow
    }
    for (int i = 0; i < K; ++i) pb.durations[i] = T_[i];
    // `out` holds the best projected trajectory; recompute cost exactly from it
    info.cost = trajectory_cost(out, solver_.settings().derivative);
    info.total_time = out.duration();
    info.objective = info.cost + st.rho * info.total_time;
    info.maxima = mx;
    info.evaluations = evaluations_;
    info.status = within_limits(mx, st.limits, 0.0) ? Status::Converged : Status::Infeasible;
    if (info.status == Status::Infeasible) info.message = "projection failed to meet the limits";
    return info;
  }

  void reset_counters() noexcept { evaluations_ = 0; }
  std::vector<double>& y() noexcept { return y_; }

 private:
  BandedMinDerivativeSolver<D> solver_;
  std::vector<double> T_, gJ_, y_, g_, yn_, gn_, d_;
  std::vector<double> s_[5], z_[5];
  PiecewiseTrajectory<D> work_, trial_;
  int evaluations_ = 0;
  bool ready_ = false;
};
}  // namespace detail

/// Dependency-free time optimizer (L-BFGS + projection + feasible descent).
/// setup() allocates; optimize() for K <= max_segments allocates nothing (out must have capacity).
template <int D>
class TimeOptimizer {
 public:
  Result setup(const MinDerivativeSettings& s, int max_segments) { return core_.setup(s, max_segments); }

  /// pb.durations: initial guess on entry, optimized (feasible) times on exit.
  TimeOptimizationInfo optimize(MinDerivativeProblem<D>& pb, const TimeOptimizationSettings& st,
                                PiecewiseTrajectory<D>& out) {
    TimeOptimizationInfo info;
    if (!core_.ready()) { info.status = Status::NotReady; info.message = "call setup() first"; return info; }
    if (Result r = st.validate(); !r) { info.status = r.status; info.message = r.message; return info; }
    if (Result r = validate_problem(pb, core_.solver().settings()); !r) { info.status = r.status; info.message = r.message; return info; }
    if (pb.num_segments() > core_.solver().capacity()) {
      info.status = Status::InvalidInput;
      info.message.assign("K = %d exceeds the capacity %d set up", pb.num_segments(), core_.solver().capacity());
      return info;
    }
    core_.reset_counters();
    auto& y = core_.y();
    for (int i = 0; i < pb.num_segments(); ++i) y[i] = std::log(pb.durations[i]);
    double F = 0.0;
    const int it = core_.lbfgs(pb, st, F);
    return core_.finish(pb, st, out, it);
  }

 private:
  detail::TimeOptimizationCore<D> core_;
};

}  // namespace flytrap::traj
