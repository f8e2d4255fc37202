#pragma once
// Chomp<Dim, Terms...>: covariant gradient descent (Ratliff et al. 2009) on a weighted sum of cost
// terms, f(xi) = sum_k w_k f_k(xi) (paper Eq. 1: w = 1, 5, 10, 15 for smoothness, obstacle,
// boundary, altitude), over the interior points of a Dim x N path with fixed ends.
//
// Update (one iteration):  d = -A^{-1} grad f,  xi <- xi + alpha d,
// with A = K / ds, K = tridiag(-1, 2, -1) on the N - 2 interior points (the Hessian of the
// unweighted smoothness term f_s), factored once at construction (LDL^T, O(N) memory) so that
// applying A^{-1} is two O(N) sweeps. alpha starts at 1/eta (eta = w1 makes the first trial the
// exact Newton step of the smoothness part) and backtracks until Armijo's condition
// f(xi + alpha d) <= f(xi) + c1 alpha grad^T d holds.
// Stopping: the gradient norm in the A^{-1} metric, |g|_{A^-1} = sqrt(g^T A^{-1} g) = sqrt(-g^T d),
// or the step norm in the A metric, alpha |d|_A = alpha |g|_{A^-1}; both are N-independent because
// every term is scaled by ds (they approximate norms of functions of s). Not the relative change of
// the cost, which the constant smoothness of the straight line dominates.
//
// Robustness: the paper's cost vanishes at the cost radius r, so descent settles inside it. The
// final path (waypoints and the straight pieces between them) is checked against every physical
// body; while it still intersects one, the obstacle weights are multiplied by
// `escalation_factor` (at most `max_escalations` times) and descent continues from the current
// path. A path that still intersects is returned with Status::Collision. The goal is clamped into
// the bound terms (the message says so) and the final interior points are projected into them
// (boxes are convex, so the pieces between points stay inside too).
//
// No allocation after construction: `solve` works in the workspace (tested with the counting
// allocator and Eigen's runtime malloc check).

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/planning/cost_term.hpp"
#include "flytrap/planning/obstacles.hpp"

namespace flytrap::chomp {

/// Settings of a Chomp with K terms (plain aggregate; defaults from the paper where it has them).
template <std::size_t K>
struct ChompSettings {
  int num_points = 100;              ///< N, waypoints including both ends (>= 3)
  std::array<double, K> weights{};   ///< w_k; Chomp fills the paper's defaults
  double eta = 1.0;                  ///< first trial step is 1/eta along -A^{-1} grad
  int max_iterations = 1000;         ///< accepted steps, over all escalation stages
  double time_budget_s = 0.1;        ///< wall-time budget of one solve; <= 0: none
  double step_tolerance = 1e-3;      ///< stop when alpha |d|_A <= this [m]
  double gradient_tolerance = 1e-6;  ///< stop when |grad|_{A^-1} <= this
  double armijo = 1e-4;              ///< c1 of the sufficient-decrease test
  double backtrack = 0.5;            ///< step shrink factor
  int max_backtracks = 40;
  int stage_iterations = 100;        ///< per weight stage: escalate after this many if colliding
  int max_escalations = 6;           ///< obstacle-weight escalations when the path collides
  double escalation_factor = 4.0;
  double clearance_tolerance = 0.0;  ///< required clearance to the physical bodies [m]
  bool break_symmetry = true;        ///< offset paths that run through an obstacle centre

  [[nodiscard]] Result validate() const noexcept {
    if (num_points < 3)
      return Result::error(Status::InvalidInput, "num_points must be >= 3 (got %d)", num_points);
    for (std::size_t k = 0; k < K; ++k)
      if (!(std::isfinite(weights[k]) && weights[k] >= 0.0))
        return Result::error(Status::InvalidInput, "weights[%zu] must be finite and >= 0 (got %g)",
                             k, weights[k]);
    if (max_iterations < 0)
      return Result::error(Status::InvalidInput, "max_iterations must be >= 0");
    if (max_escalations < 0 || max_backtracks < 1 || stage_iterations < 1)
      return Result::error(Status::InvalidInput, "max_escalations / max_backtracks out of range");
    if (std::isnan(time_budget_s))
      return Result::error(Status::InvalidInput, "time_budget_s is NaN");
    return first_error({check_positive(eta, "eta"),
                        check_non_negative(step_tolerance, "step_tolerance"),
                        check_non_negative(gradient_tolerance, "gradient_tolerance"),
                        check_in_range(armijo, 0.0, 0.5, "armijo"),
                        check_in_range(backtrack, 1e-3, 0.99, "backtrack"),
                        check_in_range(escalation_factor, 1.0, 1e6, "escalation_factor"),
                        check_finite(clearance_tolerance, "clearance_tolerance")});
  }
};

/// What a solve returns. `path` is N columns, allocated once at construction.
template <int Dim, std::size_t K>
struct ChompResult {
  Status status = Status::NotReady;
  Message message;                  ///< why it failed, or notes (goal clamped, symmetry broken)
  int iterations = 0;               ///< accepted steps over all stages
  int escalations = 0;              ///< obstacle-weight escalations used
  int evaluations = 0;              ///< cost + gradient evaluations (line-search trials included)
  double cost = 0.0;                ///< sum_k w_k f_k at the returned path
  std::array<double, K> term_costs{};  ///< f_k (unweighted), in template order
  std::array<double, K> weights{};     ///< w_k used in the last stage
  double gradient_norm = 0.0;       ///< |grad|_{A^-1} at the last iterate
  double step_norm = 0.0;           ///< alpha |d|_A of the last step
  double solve_time_s = 0.0;
  int num_obstacles = 0;            ///< obstacles over all obstacle terms
  std::array<double, kMaxObstacles> min_clearance{};  ///< per obstacle [m], signed, physical body
  double min_clearance_all = std::numeric_limits<double>::infinity();
  double max_bound_violation = 0.0;  ///< interior points, before the final projection [m]
  bool goal_clamped = false;
  bool start_out_of_bounds = false;
  bool symmetry_broken = false;
  Path<Dim> path;                   ///< Dim x N

  /// True when the path is usable (converged or budget spent) and clears every body.
  explicit operator bool() const noexcept { return usable(status); }
};

template <int Dim, typename... Terms>
  requires(CostTerm<Terms, Dim> && ...)
class Chomp {
 public:
  static constexpr std::size_t kNumTerms = sizeof...(Terms);
  /// ChompSettings with the terms' default (paper) weights filled in.
  struct Settings : ChompSettings<kNumTerms> {
    Settings() noexcept { this->weights = {static_cast<double>(Terms::kDefaultWeight)...}; }
  };
  using SolveResult = ChompResult<Dim, kNumTerms>;
  using PointType = Point<Dim>;
  using PathType = Path<Dim>;

  /// Default-constructed terms (set their data later through `term<T>()`).
  explicit Chomp(const Settings& settings = Settings{}) : Chomp(settings, Terms{}...) {}

  /// Allocates the workspace for settings.num_points. Throws std::invalid_argument on bad settings
  /// (misuse at setup); everything after this is allocation-free and reports by Status.
  Chomp(const Settings& settings, Terms... terms)
      : settings_(settings), terms_(std::move(terms)...) {
    if (Result r = settings_.validate(); !r) throw std::invalid_argument(r.message.c_str());
    const Eigen::Index n = settings_.num_points;
    data_ = make_data(std::index_sequence_for<Terms...>{}, n);
    x_.setZero(Dim, n);
    trial_.setZero(Dim, n);
    grad_.setZero(Dim, n);
    trial_grad_.setZero(Dim, n);
    dir_.setZero(Dim, n);
    result_.path.setZero(Dim, n);
    // LDL^T of K = tridiag(-1, 2, -1) (n - 2 interior points): d_0 = 2, d_k = 2 - 1 / d_{k-1}
    // = (k + 2) / (k + 1); we store c_k = 1 / d_k.
    inv_diag_.resize(std::max<Eigen::Index>(n - 2, 1));
    for (Eigen::Index k = 0; k < inv_diag_.size(); ++k)
      inv_diag_(k) = static_cast<double>(k + 1) / static_cast<double>(k + 2);
  }

  [[nodiscard]] const Settings& settings() const noexcept { return settings_; }
  /// Change settings that do not change N (weights, tolerances, budgets).
  Result set_settings(const Settings& s) noexcept {
    if (Result r = s.validate(); !r) return r;
    if (s.num_points != settings_.num_points)
      return Result::error(Status::InvalidInput, "num_points is fixed at construction (%d)",
                           settings_.num_points);
    settings_ = s;
    obstacle_scale_ = 1.0;
    return Result::success();
  }

  template <std::size_t I>
  [[nodiscard]] auto& term() noexcept { return std::get<I>(terms_); }
  template <std::size_t I>
  [[nodiscard]] const auto& term() const noexcept { return std::get<I>(terms_); }
  template <typename T>
  [[nodiscard]] T& term() noexcept { return std::get<T>(terms_); }
  template <typename T>
  [[nodiscard]] const T& term() const noexcept { return std::get<T>(terms_); }

  [[nodiscard]] const SolveResult& result() const noexcept { return result_; }
  [[nodiscard]] Eigen::Index num_points() const noexcept { return settings_.num_points; }

  /// Plan from the straight line start -> goal (N points).
  const SolveResult& solve(const PointType& start, const PointType& goal) noexcept {
    Stopwatch watch;
    reset_result();
    if (Result r = first_error({check_finite(start, "start"), check_finite(goal, "goal")}); !r)
      return fail(r, watch);
    PointType g = goal;
    clamp_goal(g);
    straight_line<Dim>(start, g, x_);
    return run(watch, false);
  }

  /// Warm start from a given path (N columns; its first and last columns are the fixed ends).
  /// Starts at the obstacle-weight escalation the previous solve ended with.
  const SolveResult& solve(const PathType& initial) noexcept {
    Stopwatch watch;
    reset_result();
    if (Result r = first_error({check_size(initial.cols(), num_points(), "initial path columns"),
                                check_finite(initial, "initial path")});
        !r)
      return fail(r, watch);
    x_ = initial;
    PointType g = x_.col(num_points() - 1);
    clamp_goal(g);
    x_.col(num_points() - 1) = g;
    return run(watch, true);
  }

  /// Record a failure found by a caller before solving (e.g. bad obstacles) as the result.
  const SolveResult& reject(const Result& r) noexcept {
    reset_result();
    Stopwatch watch;
    return fail(r, watch);
  }

  /// f(xi) = sum_k w_k f_k with the current weights; adds the gradient into *grad when given.
  /// (For tests and diagnostics; the solver uses the same fold.)
  double evaluate(const PathType& x, PathType* grad = nullptr) noexcept {
    std::array<double, kNumTerms> per{};
    if (grad) return eval_gradient(x, *grad, per, settings_.weights);
    return eval_value(x, per, settings_.weights);
  }

  /// Apply out = -A^{-1} g on the interior columns (zero at the ends), O(N). Public for tests.
  void covariant_direction(const PathType& g, PathType& out) const noexcept {
    const Eigen::Index n = g.cols();
    const Eigen::Index m = n - 2;
    out.col(0).setZero();
    out.col(n - 1).setZero();
    if (m <= 0) return;
    // Forward: y_0 = g_0, y_k = g_k + c_{k-1} y_{k-1}; backward: z_k = c_k (y_k + z_{k+1});
    // out = -ds z (A^{-1} = ds K^{-1}). Raw loops over the Dim components of each point.
    const double* gp = g.data() + Dim;  // interior point 0 = column 1
    double* op = out.data() + Dim;
    const double* c = inv_diag_.data();
    for (int d = 0; d < Dim; ++d) op[d] = gp[d];
    for (Eigen::Index k = 1; k < m; ++k)
      for (int d = 0; d < Dim; ++d) op[k * Dim + d] = gp[k * Dim + d] + c[k - 1] * op[(k - 1) * Dim + d];
    const double neg_ds = -path_spacing(n);
    for (int d = 0; d < Dim; ++d) op[(m - 1) * Dim + d] *= c[m - 1];
    for (Eigen::Index k = m - 2; k >= 0; --k)
      for (int d = 0; d < Dim; ++d) op[k * Dim + d] = c[k] * (op[k * Dim + d] + op[(k + 1) * Dim + d]);
    for (Eigen::Index k = 0; k < m * Dim; ++k) op[k] *= neg_ds;
  }

 private:
  template <std::size_t... I>
  auto make_data(std::index_sequence<I...>, Eigen::Index n) const {
    return std::tuple<typename Terms::Data...>{std::get<I>(terms_).make_data(n)...};
  }

  void reset_result() noexcept {
    result_.status = Status::NotReady;
    result_.message = Message();
    result_.iterations = 0;
    result_.escalations = 0;
    result_.evaluations = 0;
    result_.cost = 0.0;
    result_.term_costs.fill(0.0);
    result_.weights = settings_.weights;
    result_.gradient_norm = result_.step_norm = 0.0;
    result_.num_obstacles = 0;
    result_.min_clearance.fill(std::numeric_limits<double>::infinity());
    result_.min_clearance_all = std::numeric_limits<double>::infinity();
    result_.max_bound_violation = 0.0;
    result_.goal_clamped = result_.start_out_of_bounds = result_.symmetry_broken = false;
  }

  const SolveResult& fail(const Result& r, const Stopwatch& watch) noexcept {
    result_.status = r.status;
    result_.message = r.message;
    result_.solve_time_s = watch.elapsed_s();
    return result_;
  }

  void clamp_goal(PointType& g) noexcept {
    double moved = 0.0;
    auto one = [&](const auto& t) {
      if constexpr (BoundTerm<std::decay_t<decltype(t)>, Dim>) moved = std::max(moved, t.project(g));
    };
    std::apply([&](const auto&... t) { (one(t), ...); }, terms_);
    result_.goal_clamped = moved > 0.0;
    clamp_moved_ = moved;
  }

  template <std::size_t... I>
  double eval_value_impl(const PathType& x, std::array<double, kNumTerms>& per,
                         const std::array<double, kNumTerms>& w,
                         std::index_sequence<I...>) noexcept {
    double f = 0.0;
    ((per[I] = std::get<I>(terms_).value(x, std::get<I>(data_)), f += w[I] * per[I]), ...);
    return f;
  }
  double eval_value(const PathType& x, std::array<double, kNumTerms>& per,
                    const std::array<double, kNumTerms>& w) noexcept {
    return eval_value_impl(x, per, w, std::index_sequence_for<Terms...>{});
  }

  template <std::size_t... I>
  double eval_gradient_impl(const PathType& x, PathType& g, std::array<double, kNumTerms>& per,
                            const std::array<double, kNumTerms>& w,
                            std::index_sequence<I...>) noexcept {
    double f = 0.0;
    ((per[I] = std::get<I>(terms_).add_gradient(x, std::get<I>(data_), w[I], g),
      f += w[I] * per[I]),
     ...);
    return f;
  }
  double eval_gradient(const PathType& x, PathType& g, std::array<double, kNumTerms>& per,
                       const std::array<double, kNumTerms>& w) noexcept {
    ++result_.evaluations;
    g.setZero();
    return eval_gradient_impl(x, g, per, w, std::index_sequence_for<Terms...>{});
  }

  /// Per-obstacle clearance over every obstacle term; returns the minimum.
  double compute_clearance() noexcept {
    int idx = 0;
    double all = std::numeric_limits<double>::infinity();
    auto one = [&](const auto& t) {
      if constexpr (ObstacleTerm<std::decay_t<decltype(t)>, Dim>) {
        const ObstacleSet& set = t.obstacles();
        for (int j = 0; j < set.count && idx < kMaxObstacles; ++j, ++idx) {
          result_.min_clearance[idx] = path_clearance(x_, set, j);
          all = std::min(all, result_.min_clearance[idx]);
        }
      }
    };
    std::apply([&](const auto&... t) { (one(t), ...); }, terms_);
    result_.num_obstacles = idx;
    result_.min_clearance_all = all;
    return all;
  }

  /// One descent stage with weights w; returns Converged, MaxIterations, Timeout or
  /// NumericalIssue.
  Status descend(const std::array<double, kNumTerms>& w, const Stopwatch& watch,
                 bool& stage_capped) noexcept {
    const Eigen::Index n = num_points();
    const int stage_end = result_.iterations + settings_.stage_iterations;
    stage_capped = false;
    const Eigen::Index m = n - 2;
    double f = eval_gradient(x_, grad_, per_, w);
    if (!std::isfinite(f)) return Status::NumericalIssue;
    const double alpha_max = 1.0 / settings_.eta;
    double alpha = alpha_max;
    int streak = 0;
    for (;;) {
      covariant_direction(grad_, dir_);
      const double gtd = (grad_.middleCols(1, m).array() * dir_.middleCols(1, m).array()).sum();
      const double gnorm = std::sqrt(std::max(0.0, -gtd));
      result_.gradient_norm = gnorm;
      if (gnorm <= settings_.gradient_tolerance) return Status::Converged;
      if (result_.iterations >= settings_.max_iterations) return Status::MaxIterations;
      if (result_.iterations >= stage_end) {
        stage_capped = true;
        return Status::MaxIterations;
      }
      if (settings_.time_budget_s > 0.0 && watch.elapsed_s() > settings_.time_budget_s)
        return Status::Timeout;
      // Try the last accepted step; grow it (x2, up to 1/eta) only after three steps in a row
      // were accepted at the first trial, so a settled step size costs one evaluation.
      double a = streak >= 3 ? std::min(alpha_max, 2.0 * alpha) : alpha;
      if (a > alpha) streak = 0;
      bool accepted = false;
      double ft = 0.0;
      trial_.col(0) = x_.col(0);
      trial_.col(n - 1) = x_.col(n - 1);
      int bt = 0;
      for (; bt < settings_.max_backtracks; ++bt) {
        trial_.middleCols(1, m) = x_.middleCols(1, m) + a * dir_.middleCols(1, m);
        ft = eval_gradient(trial_, trial_grad_, trial_per_, w);
        if (std::isfinite(ft) && ft <= f + settings_.armijo * a * gtd) {
          accepted = true;
          break;
        }
        a *= settings_.backtrack;
      }
      streak = bt == 0 ? streak + 1 : 0;
      if (!accepted) return Status::Converged;  // no decrease along -A^{-1} g: roundoff floor
      x_.swap(trial_);
      grad_.swap(trial_grad_);
      per_ = trial_per_;
      f = ft;
      alpha = a;
      ++result_.iterations;
      result_.step_norm = a * gnorm;
      if (result_.step_norm <= settings_.step_tolerance) return Status::Converged;
    }
  }

  const SolveResult& run(const Stopwatch& watch, bool warm) noexcept {
    const Eigen::Index n = num_points();
    // Start outside the bounds (cannot move it): note it.
    {
      PointType s = x_.col(0);
      double moved = 0.0;
      auto one = [&](const auto& t) {
        if constexpr (BoundTerm<std::decay_t<decltype(t)>, Dim>)
          moved = std::max(moved, t.project(s));
      };
      std::apply([&](const auto&... t) { (one(t), ...); }, terms_);
      result_.start_out_of_bounds = moved > 0.0;
    }
    // Validate obstacle sets (margins, timing) once.
    Result bad = Result::success();
    auto check = [&](const auto& t) {
      if constexpr (ObstacleTerm<std::decay_t<decltype(t)>, Dim>)
        if (bad) bad = t.obstacles().validate();
    };
    std::apply([&](const auto&... t) { (check(t), ...); }, terms_);
    if (!bad) return fail(bad, watch);

    apply_symmetry_break();
    prepare_terms(std::index_sequence_for<Terms...>{});

    // Warm starts begin at the obstacle-weight scale the previous solve ended with.
    if (!warm) obstacle_scale_ = 1.0;
    std::array<double, kNumTerms> w = scaled_weights(obstacle_scale_);
    Status stage = Status::Converged;
    bool rebroken = false;
    for (;;) {
      bool capped = false;
      stage = descend(w, watch, capped);
      if (stage == Status::NumericalIssue) break;
      const double clear = compute_clearance();
      if (clear >= settings_.clearance_tolerance) {
        if (capped) continue;  // clear but the stage cap hit: keep descending, same weights
        break;
      }
      // Out of the global iteration or time budget: stop. A converged (or per-stage capped)
      // colliding path gets heavier obstacle weights.
      if (stage != Status::Converged && !capped) break;
      // Descent can straighten a path onto an obstacle centre (e.g. from bunched waypoints):
      // break that saddle once before escalating.
      if (!rebroken) {
        rebroken = true;
        if (apply_symmetry_break()) continue;
      }
      if (result_.escalations >= settings_.max_escalations) break;
      ++result_.escalations;
      obstacle_scale_ *= settings_.escalation_factor;
      w = scaled_weights(obstacle_scale_);
    }
    result_.weights = w;

    // Project the interior points into the bounds (convex boxes: pieces stay inside too).
    double violation = 0.0;
    for (Eigen::Index i = 1; i + 1 < n; ++i) {
      PointType p = x_.col(i);
      auto proj = [&](const auto& t) {
        if constexpr (BoundTerm<std::decay_t<decltype(t)>, Dim>)
          violation = std::max(violation, t.project(p));
      };
      std::apply([&](const auto&... t) { (proj(t), ...); }, terms_);
      x_.col(i) = p;
    }
    result_.max_bound_violation = violation;

    result_.path = x_;
    result_.cost = eval_value(x_, result_.term_costs, w);
    const double clear = compute_clearance();
    result_.solve_time_s = watch.elapsed_s();
    if (stage == Status::NumericalIssue || !std::isfinite(result_.cost) || !x_.allFinite()) {
      result_.status = Status::NumericalIssue;
      result_.message = "non-finite cost or path during descent";
      return result_;
    }
    if (clear < settings_.clearance_tolerance) {
      const bool budget_spent = stage == Status::Timeout ||
                                result_.iterations >= settings_.max_iterations;
      int worst = 0;
      for (int j = 1; j < result_.num_obstacles; ++j)
        if (result_.min_clearance[j] < result_.min_clearance[worst]) worst = j;
      result_.status = Status::Collision;
      result_.message.assign("path intersects obstacle %d (clearance %.3f m) after %d weight "
                             "escalations%s",
                             worst, result_.min_clearance[worst], result_.escalations,
                             budget_spent ? " (budget spent)" : "");
      return result_;
    }
    result_.status = stage;
    if (result_.goal_clamped || result_.start_out_of_bounds || result_.symmetry_broken)
      result_.message.assign("%s%s%s", result_.goal_clamped ? "goal clamped into the bounds; " : "",
                             result_.start_out_of_bounds ? "start is outside the bounds; " : "",
                             result_.symmetry_broken ? "symmetric saddle broken; "
                                                     : "");
    return result_;
  }

  /// Settings weights with every obstacle term's weight multiplied by `scale`.
  std::array<double, kNumTerms> scaled_weights(double scale) const noexcept {
    std::array<double, kNumTerms> w = settings_.weights;
    scale_obstacles(w, scale, std::index_sequence_for<Terms...>{});
    return w;
  }
  template <std::size_t... I>
  void scale_obstacles(std::array<double, kNumTerms>& w, double scale,
                       std::index_sequence<I...>) const noexcept {
    ((ObstacleTerm<Terms, Dim> ? (void)(w[I] *= scale) : (void)0), ...);
  }

  bool apply_symmetry_break() noexcept {
    bool changed = false;
    if constexpr (Dim == 3) {
      if (settings_.break_symmetry) {
        auto brk = [&](const auto& t) {
          if constexpr (ObstacleTerm<std::decay_t<decltype(t)>, Dim>)
            changed |= break_symmetry(x_, t.obstacles());
        };
        std::apply([&](const auto&... t) { (brk(t), ...); }, terms_);
      }
    }
    result_.symmetry_broken |= changed;
    return changed;
  }

  template <std::size_t... I>
  void prepare_terms(std::index_sequence<I...>) noexcept {
    auto one = [&](const auto& t, auto& d) {
      if constexpr (PreparedTerm<std::decay_t<decltype(t)>, Dim>) t.prepare(x_, d);
    };
    (one(std::get<I>(terms_), std::get<I>(data_)), ...);
  }

  Settings settings_;
  std::tuple<Terms...> terms_;
  std::tuple<typename Terms::Data...> data_;
  PathType x_, trial_, grad_, trial_grad_, dir_;  // Dim x N each
  Eigen::VectorXd inv_diag_;                      // (N - 2): 1 / d_k of K = L D L^T
  std::array<double, kNumTerms> per_{}, trial_per_{};
  double clamp_moved_ = 0.0;
  double obstacle_scale_ = 1.0;  // escalation reached by the last solve (warm starts reuse it)
  SolveResult result_;
};

}  // namespace flytrap::chomp
