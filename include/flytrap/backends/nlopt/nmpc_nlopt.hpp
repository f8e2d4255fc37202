#pragma once
#if !defined(FLYTRAP_HAS_NLOPT)
#error "link flytrap::nlopt to use this header"
#endif
// The NMPC tracking OCP (flytrap/control/tracking_ocp.hpp) solved by NLopt in single-shooting
// form, with exact adjoint gradients through the discrete model. A second, independent oracle for
// our RtiSolver (and BM_NloptSolve/N in bench/bench_nmpc.cpp).
//
// API (setup once, solve many times):
//
//   flytrap::nmpc::NloptSettings s;                      // Auto (L-BFGS / SLSQP), ftol_rel 1e-14
//   flytrap::nmpc::NloptOcpSolver nl(ocp, s);            // sizes buffers, creates the nlopt_opt
//   const flytrap::nmpc::RtiInfo& info = nl.solve(x0);   // guess: feed-forward inputs
//   nl.solve(x0, rti.inputs());                           // warm start (N inputs)
//   info.{status, message, u, iterations (= objective evaluations), cost, residual, solve_time_s}
//   nl.states(), nl.inputs()                              // the plan (as RtiSolver)
//
// Benchmark helper (BM_NloptSolve/N): nlopt_solve_from() at the end of this header.
//   double J = nl.objective(x0, w.data(), grad.data());  // the function NLopt minimizes (tests)
//
// Variables seen by NLopt (n = N NU + N S): w = [z_0, ..., z_{N-1}, s], with the inputs scaled
// to the box, u_k = c + d .* z_k, c = (u_max + u_min) / 2, d = (u_max - u_min) / 2, so
// -1 <= z_k <= 1 (bounds of equal size make the optimizer's steps well conditioned); s are the
// slacks of the S soft-bounded state components at nodes 1..N (s >= 0).
//
//   J(w) = sum_k 1/2 ||h(x_k, u_k) - y_k||^2_W + 1/2 ||x_N[0:6] - y_N||^2_{P_N}
//          + sum_k 1/2 ||u_k - u_{k-1}||^2_{Rd} + sum rho_i s_{k,i},
//   x_0 = x0, x_{k+1} = phi(x_k, u_k, w_k)  (the states are functions of the inputs).
//
// Gradient (adjoint / backward sweep, O(N) model linearizations):
//   lambda_N = [P_N (x_N[0:6] - y_N); 0],
//   dJ/du_k  = Ju_k^T W r_k + Rd (u_k - u_{k-1}) - Rd (u_{k+1} - u_k) + B_k^T lambda_{k+1},
//   lambda_k = Jx_k^T W r_k + A_k^T lambda_{k+1},
// with A_k, B_k the exact sensitivities of QuadrotorModel::step; dJ/dz_k = d .* dJ/du_k.
//
// Soft state bounds become 2 N S inequality constraints x_{k,i}(u) - s_{k,i} <= hi_i and
// lo_i - x_{k,i}(u) - s_{k,i} <= 0, whose gradients come from forward sensitivities
// S_{k+1} = A_k S_k + [0 .. B_k .. 0] (O(N^2) blocks; fine at N <= 40). Algorithms: L-BFGS
// (bounds only; the Auto choice without soft bounds; rejected with InvalidInput when the OCP has
// soft bounds, because the L1 penalty would be non-smooth), SLSQP (bounds and constraints; the
// Auto choice with soft bounds; dense O((n + m)^3) subproblems, so seconds at N = 20 with a soft
// box), MMA (bounds and constraints; slow to converge tightly on this problem).
// The objective is scaled by 1 / max(1, J(guess)) inside the NLopt callbacks (the raw cost is
// O(1e4) with the reference weights; SLSQP's quasi-Newton model starts from the identity).
//
// residual: the KKT residual of the single-shooting problem at the returned inputs, in input
// units: ||u - clip(u - dJ/du, u_min, u_max)||_inf (projected gradient), where for soft-bounded
// components the L1 subgradient is exact away from the bound and, at the bound (within 1e-7), is
// the multiplier in [0, rho] that minimizes the residual (a small box least-squares problem).
// Ipopt and RtiSolver solve the same problem; NLopt's answer is accurate to its tolerances only
// (typically 1e-6 in the inputs), not to 1e-10.
//
// Uses NLopt's C API (nlopt.h) rather than nlopt.hpp: no exceptions, no std::vector copies per
// evaluation. NLopt allocates inside nlopt_optimize; this backend allocates nothing else per solve.

#include <nlopt.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "flytrap/control/rti_solver.hpp"
#include "flytrap/control/tracking_ocp.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::nmpc {


/// Auto: L-BFGS (bounds only, fastest here) when the OCP has no soft bounds, else SLSQP.
enum class NloptAlgorithm { Auto, Slsqp, Mma, Lbfgs };

/// NLopt settings. Stopping: relative change of J below ftol_rel, or of w below xtol_rel, or the
/// evaluation / time budget.
struct NloptSettings {
  NloptAlgorithm algorithm = NloptAlgorithm::Auto;
  double ftol_rel = 1e-14;
  double xtol_rel = 1e-10;
  double constraint_tol = 1e-10;  ///< tolerance of each soft-bound inequality
  int max_evaluations = 5000;     ///< -> Status::MaxIterations
  double max_time_s = 30.0;       ///< -> Status::Timeout
  int lbfgs_memory = 20;          ///< L-BFGS vector storage

  [[nodiscard]] Result validate() const noexcept {
    if (auto r = first_error({check_non_negative(ftol_rel, "ftol_rel"), check_non_negative(xtol_rel, "xtol_rel"),
                              check_non_negative(constraint_tol, "constraint_tol"),
                              check_positive(max_time_s, "max_time_s")});
        !r)
      return r;
    if (max_evaluations < 1)
      return Result::error(Status::InvalidInput, "max_evaluations must be >= 1 (got %d)", max_evaluations);
    if (lbfgs_memory < 1)
      return Result::error(Status::InvalidInput, "lbfgs_memory must be >= 1 (got %d)", lbfgs_memory);
    return Result::success();
  }
};

/// NLopt on the single-shooting problem of the header comment.
class NloptOcpSolver {
 public:
  using State = TrackingOcp::State;
  using Input = TrackingOcp::Input;
  using MatXX = TrackingOcp::Model::MatXX;
  using MatXU = TrackingOcp::Model::MatXU;
  static constexpr int NX = TrackingOcp::NX, NU = TrackingOcp::NU, NY = TrackingOcp::NY;

  /// Setup: sizes every buffer for ocp.horizon() and its soft-bounded components; creates the
  /// NLopt object. The OCP is held by reference (data may change; horizon and soft pattern not).
  explicit NloptOcpSolver(const TrackingOcp& ocp, const NloptSettings& settings = {})
      : ocp_(ocp), settings_(settings) {
    N_ = ocp.horizon() > 0 ? ocp.horizon() : 0;
    for (int i = 0; i < NX; ++i)
      if (ocp.soft_weight(i) > 0.0) soft_index_[S_++] = i;
    n_ = N_ * NU + N_ * S_;
    mc_ = 2 * N_ * S_;
    w_.assign(static_cast<std::size_t>(n_), 0.0);
    w_cache_.assign(static_cast<std::size_t>(n_), NAN);
    lb_.assign(static_cast<std::size_t>(n_), 0.0);
    ub_.assign(static_cast<std::size_t>(n_), 0.0);
    grad_.assign(static_cast<std::size_t>(n_), 0.0);
    ctol_.assign(static_cast<std::size_t>(mc_ > 0 ? mc_ : 1), settings.constraint_tol);
    xs_.resize(static_cast<std::size_t>(N_ + 1));
    us_.resize(static_cast<std::size_t>(N_));
    A_.resize(static_cast<std::size_t>(N_));
    B_.resize(static_cast<std::size_t>(N_));
    guess_.resize(static_cast<std::size_t>(N_));
    gu_.resize(static_cast<std::size_t>(N_));
    free_.reserve(static_cast<std::size_t>(N_ * S_));
    gtot_.resize(N_ * NU);
    if (S_ > 0) sens_.resize(NX * (N_ + 1), N_ * NU);
    plan_x_.assign(static_cast<std::size_t>(N_ + 1), State::Zero());
    plan_u_.assign(static_cast<std::size_t>(N_ > 0 ? N_ : 1), Input::Zero());
    create();
  }
  ~NloptOcpSolver() {
    if (opt_) nlopt_destroy(opt_);
  }
  NloptOcpSolver(const NloptOcpSolver&) = delete;
  NloptOcpSolver& operator=(const NloptOcpSolver&) = delete;

  const NloptSettings& settings() const noexcept { return settings_; }
  void set_settings(const NloptSettings& s) {
    settings_ = s;
    std::fill(ctol_.begin(), ctol_.end(), s.constraint_tol);
    create();
  }
  /// Number of NLopt variables (N NU inputs + N S slacks).
  int num_variables() const noexcept { return n_; }
  int num_soft() const noexcept { return S_; }
  /// The algorithm in use (Auto resolved at construction).
  NloptAlgorithm algorithm() const noexcept { return algorithm_; }

  /// Cold start: the feed-forward input of each node, clipped to the box.
  const RtiInfo& solve(const State& x0) {
    if (ocp_.horizon() == N_)
      for (int k = 0; k < N_; ++k) {
        const Input u = ocp_.reference_input(k);
        guess_[k] = u.allFinite() ? clamp(u) : ocp_.model.hover_input();
      }
    return solve(x0, guess_.data());
  }

  /// Warm start from N inputs (clipped to the box); slacks start at the guess's violation.
  const RtiInfo& solve(const State& x0, const Input* us_guess) {
    Stopwatch clock;
    if (Result r = check(x0); !r) return fail(r, clock);
    if (us_guess == nullptr) return fail(Result::error(Status::InvalidInput, "null input guess"), clock);
    for (int k = 0; k < N_; ++k)
      if (!us_guess[k].allFinite())
        return fail(Result::error(Status::InvalidInput, "input guess us[%d] is not finite", k), clock);
    update_scaling();
    for (int k = 0; k < N_; ++k) {
      const Input u = us_guess[k].cwiseMax(ocp_.u_min).cwiseMin(ocp_.u_max);
      for (int j = 0; j < NU; ++j) w_[k * NU + j] = d_(j) > 0.0 ? (u(j) - c_(j)) / d_(j) : 0.0;
    }
    x0_ = x0;
    // slacks at the violation of the guess's trajectory
    simulate(w_.data(), false);
    for (int k = 1; k <= N_; ++k)
      for (int a = 0; a < S_; ++a) {
        const int i = soft_index_[a];
        w_[slack(k, a)] = std::max({0.0, ocp_.soft_lower(i) - xs_[k](i), xs_[k](i) - ocp_.soft_upper(i)});
      }
    for (int q = 0; q < N_ * NU; ++q) {
      lb_[q] = -1.0;
      ub_[q] = 1.0;
    }
    for (int q = N_ * NU; q < n_; ++q) {
      lb_[q] = 0.0;
      ub_[q] = HUGE_VAL;
    }
    nlopt_set_lower_bounds(opt_, lb_.data());
    nlopt_set_upper_bounds(opt_, ub_.data());
    std::fill(w_cache_.begin(), w_cache_.end(), NAN);
    // Objective scaling: NLopt sees J / max(1, J(guess)), so its quasi-Newton model starts from a
    // unit-scale problem (the raw cost is O(1e4) with the reference weights).
    const double J0 = eval_objective(w_.data(), nullptr);
    f_scale_ = std::isfinite(J0) ? 1.0 / std::max(1.0, std::abs(J0)) : 1.0;
    evaluations_ = 0;
    double f = 0.0;
    const nlopt_result res = nlopt_optimize(opt_, w_.data(), &f);

    info_ = RtiInfo{};
    map_status(res, info_);
    simulate(w_.data(), false);
    bool finite = true;
    for (int k = 0; k <= N_; ++k) finite = finite && xs_[k].allFinite();
    if (!finite)
      return fail(Result::error(Status::NumericalIssue, "NLopt returned a non-finite trajectory (%d)",
                                static_cast<int>(res)), clock);
    for (int k = 0; k <= N_; ++k) plan_x_[k] = xs_[k];
    for (int k = 0; k < N_; ++k) plan_u_[k] = us_[k];
    info_.iterations = evaluations_;
    info_.cost = ocp_.cost(plan_x_.data(), plan_u_.data());
    info_.residual = kkt_residual();
    info_.u = clamp(plan_u_[0]);
    for (int k = 0; k < N_; ++k)
      for (int j = 0; j < NU; ++j)
        info_.active_bounds += (plan_u_[k](j) <= ocp_.u_min(j) + 1e-9 || plan_u_[k](j) >= ocp_.u_max(j) - 1e-9);
    last_plan_ok_ = usable(info_.status);
    info_.solve_time_s = clock.elapsed_s();
    return info_;
  }

  const RtiInfo& info() const noexcept { return info_; }
  const State& state(int k) const { return plan_x_[k]; }
  const Input& input(int k) const { return plan_u_[k]; }
  const State* states() const { return plan_x_.data(); }
  const Input* inputs() const { return plan_u_.data(); }

  /// The objective NLopt minimizes at w (num_variables() entries) from x0, and its gradient when
  /// `grad` is non-null. For tests (finite differences) and tools; uses the current OCP data.
  double objective(const State& x0, const double* w, double* grad) {
    update_scaling();
    x0_ = x0;
    std::fill(w_cache_.begin(), w_cache_.end(), NAN);
    return eval_objective(w, grad);
  }
  /// The soft-bound constraint values (2 N S) and their Jacobian (row-major 2NS x n) at w.
  void constraints(const State& x0, const double* w, double* c, double* jac) {
    update_scaling();
    x0_ = x0;
    std::fill(w_cache_.begin(), w_cache_.end(), NAN);
    eval_constraints(w, c, jac);
  }

 private:
  int slack(int k, int a) const noexcept { return N_ * NU + (k - 1) * S_ + a; }

  Result check(const State& x0) const {
    if (Result r = settings_.validate(); !r) return r;
    if (!opt_) return Result::error(Status::NotReady, "NLopt object could not be created");
    if (Result r = ocp_.validate(); !r) return r;
    if (ocp_.horizon() != N_)
      return Result::error(Status::InvalidInput, "OCP horizon changed (%d -> %d): rebuild the solver", N_,
                           ocp_.horizon());
    int c = 0;
    for (int i = 0; i < NX; ++i)
      if (ocp_.soft_weight(i) > 0.0 && (c >= S_ || soft_index_[c++] != i))
        return Result::error(Status::InvalidInput, "OCP soft-bound components changed: rebuild the solver");
    if (c != S_) return Result::error(Status::InvalidInput, "OCP soft-bound components changed: rebuild the solver");
    if (S_ > 0 && algorithm_ == NloptAlgorithm::Lbfgs)
      return Result::error(Status::InvalidInput,
                           "L-BFGS handles bounds only: the OCP has soft state bounds (use SLSQP or MMA)");
    return check_finite(x0, "x0");
  }

  void create() {
    if (opt_) nlopt_destroy(opt_);
    opt_ = nullptr;
    if (n_ == 0) return;
    algorithm_ = settings_.algorithm;
    if (algorithm_ == NloptAlgorithm::Auto) algorithm_ = S_ > 0 ? NloptAlgorithm::Slsqp : NloptAlgorithm::Lbfgs;
    nlopt_algorithm alg = NLOPT_LD_SLSQP;
    if (algorithm_ == NloptAlgorithm::Mma) alg = NLOPT_LD_MMA;
    if (algorithm_ == NloptAlgorithm::Lbfgs) alg = NLOPT_LD_LBFGS;
    opt_ = nlopt_create(alg, static_cast<unsigned>(n_));
    if (!opt_) return;
    nlopt_set_min_objective(opt_, &NloptOcpSolver::objective_cb, this);
    if (mc_ > 0 && algorithm_ != NloptAlgorithm::Lbfgs)
      nlopt_add_inequality_mconstraint(opt_, static_cast<unsigned>(mc_), &NloptOcpSolver::constraint_cb, this,
                                       ctol_.data());
    nlopt_set_ftol_rel(opt_, settings_.ftol_rel);
    nlopt_set_xtol_rel(opt_, settings_.xtol_rel);
    nlopt_set_maxeval(opt_, settings_.max_evaluations);
    nlopt_set_maxtime(opt_, settings_.max_time_s);
    if (algorithm_ == NloptAlgorithm::Lbfgs)
      nlopt_set_vector_storage(opt_, static_cast<unsigned>(settings_.lbfgs_memory));
  }

  void update_scaling() {
    c_ = 0.5 * (ocp_.u_max + ocp_.u_min);
    d_ = 0.5 * (ocp_.u_max - ocp_.u_min);
  }

  static double objective_cb(unsigned, const double* w, double* grad, void* data) {
    auto* self = static_cast<NloptOcpSolver*>(data);
    ++self->evaluations_;
    const double f = self->eval_objective(w, grad);
    if (!std::isfinite(f)) nlopt_force_stop(self->opt_);
    if (grad)
      for (int i = 0; i < self->n_; ++i) grad[i] *= self->f_scale_;
    return f * self->f_scale_;
  }
  static void constraint_cb(unsigned, double* c, unsigned, const double* w, double* grad, void* data) {
    static_cast<NloptOcpSolver*>(data)->eval_constraints(w, c, grad);
  }

  // Forward simulation (states, and A_k, B_k when `lin`) at w; cached on w.
  void simulate(const double* w, bool lin) {
    if (lin && lin_cached_ && std::memcmp(w, w_cache_.data(), sizeof(double) * N_ * NU) == 0) return;
    xs_[0] = x0_;
    for (int k = 0; k < N_; ++k) {
      us_[k] = c_ + d_.cwiseProduct(Eigen::Map<const Input>(w + k * NU));
      xs_[k + 1] = lin ? ocp_.model.step(xs_[k], us_[k], ocp_.params(k), ocp_.dt, &A_[k], &B_[k])
                       : ocp_.model.step(xs_[k], us_[k], ocp_.params(k), ocp_.dt);
    }
    if (lin) {
      std::memcpy(w_cache_.data(), w, sizeof(double) * N_ * NU);
      lin_cached_ = true;
      sens_valid_ = false;
    } else {
      lin_cached_ = false;
    }
  }

  double eval_objective(const double* w, double* grad) {
    simulate(w, grad != nullptr);
    double f = 0.0;
    Eigen::Matrix<double, NY, NX> jx;
    Eigen::Matrix<double, NY, NU> ju;
    for (int k = 0; k < N_; ++k) {
      const TrackingOcp::StageRef r = ocp_.stage_residual(k, xs_[k], us_[k]);
      f += 0.5 * r.dot(ocp_.stage_weight.cwiseProduct(r));
      const Input du = us_[k] - (k == 0 ? ocp_.u_prev : us_[k - 1]);
      f += 0.5 * du.dot(ocp_.rate_weight.cwiseProduct(du));
    }
    const TrackingOcp::TerminalRef rN = ocp_.terminal_residual(xs_[N_]);
    f += 0.5 * rN.dot(ocp_.terminal_weight * rN);
    for (int k = 1; k <= N_; ++k)
      for (int a = 0; a < S_; ++a) f += ocp_.soft_weight(soft_index_[a]) * w[slack(k, a)];
    if (grad) {
      State lam = State::Zero();
      lam.head<6>() = ocp_.terminal_weight * rN;
      for (int k = N_ - 1; k >= 0; --k) {
        const TrackingOcp::StageRef r = ocp_.stage_residual(k, xs_[k], us_[k], &jx, &ju);
        const TrackingOcp::StageRef wr = ocp_.stage_weight.cwiseProduct(r);
        Input gu = ju.transpose() * wr + B_[k].transpose() * lam;
        gu += ocp_.rate_weight.cwiseProduct(us_[k] - (k == 0 ? ocp_.u_prev : us_[k - 1]));
        if (k + 1 < N_) gu -= ocp_.rate_weight.cwiseProduct(us_[k + 1] - us_[k]);
        gu_[k] = gu;
        Eigen::Map<Input>(grad + k * NU) = d_.cwiseProduct(gu);
        lam = (jx.transpose() * wr + A_[k].transpose() * lam).eval();
      }
      for (int k = 1; k <= N_; ++k)
        for (int a = 0; a < S_; ++a) grad[slack(k, a)] = ocp_.soft_weight(soft_index_[a]);
    }
    return f;
  }

  // S_k = dx_k / du (unscaled inputs), rows NX k .. NX k + 8.
  void sensitivities() {
    if (sens_valid_) return;
    sens_.setZero();
    for (int k = 0; k < N_; ++k) {
      if (k > 0)
        sens_.block(NX * (k + 1), 0, NX, k * NU).noalias() = A_[k] * sens_.block(NX * k, 0, NX, k * NU);
      sens_.block<NX, NU>(NX * (k + 1), k * NU) = B_[k];
    }
    sens_valid_ = true;
  }

  void eval_constraints(const double* w, double* c, double* jac) {
    simulate(w, true);
    if (jac) {
      sensitivities();
      std::fill(jac, jac + static_cast<std::size_t>(mc_) * n_, 0.0);
    }
    for (int k = 1; k <= N_; ++k)
      for (int a = 0; a < S_; ++a) {
        const int i = soft_index_[a];
        const int row = 2 * ((k - 1) * S_ + a);
        const double x = xs_[k](i), s = w[slack(k, a)];
        const double hi = ocp_.soft_upper(i), lo = ocp_.soft_lower(i);
        const bool has_hi = std::isfinite(hi), has_lo = std::isfinite(lo);
        c[row] = has_hi ? x - s - hi : -1.0 - s;
        c[row + 1] = has_lo ? lo - x - s : -1.0 - s;
        if (jac) {
          double* j0 = jac + static_cast<std::size_t>(row) * n_;
          double* j1 = j0 + n_;
          for (int q = 0; q < (k)*NU; ++q) {
            const double dx = sens_(NX * k + i, q) * d_(q % NU);
            if (has_hi) j0[q] = dx;
            if (has_lo) j1[q] = -dx;
          }
          j0[slack(k, a)] = -1.0;
          j1[slack(k, a)] = -1.0;
        }
      }
  }

  // Projected-gradient KKT residual of the single-shooting problem (see the header comment).
  double kkt_residual() {
    // gradient of the smooth part at the solution inputs (unscaled): gu_
    std::fill(w_cache_.begin(), w_cache_.end(), NAN);
    lin_cached_ = false;
    eval_objective(w_.data(), grad_.data());
    constexpr double kOnBound = 1e-7;
    if (S_ > 0) sensitivities();
    // Soft terms: fixed subgradient where differentiable; free multipliers at the bound.
    Eigen::Matrix<double, Eigen::Dynamic, 1>& g = gtot_;
    for (int k = 0; k < N_; ++k) g.segment<NU>(k * NU) = gu_[k];
    free_.clear();
    for (int k = 1; k <= N_; ++k)
      for (int a = 0; a < S_; ++a) {
        const int i = soft_index_[a];
        const double x = xs_[k](i), rho = ocp_.soft_weight(i);
        const double hi = ocp_.soft_upper(i), lo = ocp_.soft_lower(i);
        double sign = 0.0;
        if (x > hi + kOnBound) sign = 1.0;
        else if (x < lo - kOnBound) sign = -1.0;
        else if (std::abs(x - hi) <= kOnBound) free_.push_back({k, i, 1.0, rho});
        else if (std::abs(x - lo) <= kOnBound) free_.push_back({k, i, -1.0, rho});
        if (sign != 0.0) g.head(k * NU) += sign * rho * sens_.row(NX * k + i).head(k * NU).transpose();
      }
    // Minimize the squared projected gradient over the free multipliers mu in [0, rho] by
    // coordinate descent on the components that are not at an input bound.
    auto free_mask = [&](int q, double gq) {
      const int j = q % NU;
      const double u = us_[q / NU](j);
      const bool at_lo = u <= ocp_.u_min(j) + 1e-12, at_hi = u >= ocp_.u_max(j) - 1e-12;
      return !((at_lo && gq > 0.0) || (at_hi && gq < 0.0));
    };
    for (int sweep = 0; sweep < 50 && !free_.empty(); ++sweep) {
      for (auto& fm : free_) {
        double num = 0.0, den = 0.0;
        for (int q = 0; q < fm.k * NU; ++q) {
          const double a = fm.sign * sens_(NX * fm.k + fm.i, q);
          if (!free_mask(q, g(q))) continue;
          num += a * g(q);
          den += a * a;
        }
        if (den <= 0.0) continue;
        const double mu_new = std::clamp(fm.mu - num / den, 0.0, fm.rho);
        const double dmu = mu_new - fm.mu;
        if (dmu != 0.0) {
          g.head(fm.k * NU) += dmu * fm.sign * sens_.row(NX * fm.k + fm.i).head(fm.k * NU).transpose();
          fm.mu = mu_new;
        }
      }
    }
    double r = 0.0;
    for (int q = 0; q < N_ * NU; ++q) {
      const int j = q % NU;
      const double u = us_[q / NU](j);
      const double p = std::clamp(u - g(q), ocp_.u_min(j), ocp_.u_max(j));
      r = std::max(r, std::abs(u - p));
    }
    // primal feasibility of the slack problem is implied (slacks are re-minimized by the cost);
    return std::isfinite(r) ? r : INFINITY;
  }

  static void map_status(nlopt_result res, SolveInfo& info) {
    switch (res) {
      case NLOPT_SUCCESS:
      case NLOPT_FTOL_REACHED:
      case NLOPT_XTOL_REACHED:
      case NLOPT_STOPVAL_REACHED:
        info.set(Result::success());
        info.status = Status::Converged;
        break;
      case NLOPT_MAXEVAL_REACHED:
        info.set(Result::error(Status::MaxIterations, "NLopt: evaluation budget reached"));
        break;
      case NLOPT_MAXTIME_REACHED:
        info.set(Result::error(Status::Timeout, "NLopt: time budget reached"));
        break;
      case NLOPT_ROUNDOFF_LIMITED:
        info.set(Result::error(Status::MaxIterations, "NLopt: roundoff limited (best iterate returned)"));
        break;
      case NLOPT_INVALID_ARGS:
        info.set(Result::error(Status::InvalidInput, "NLopt: invalid arguments"));
        break;
      case NLOPT_FORCED_STOP:
        info.set(Result::error(Status::NumericalIssue, "NLopt stopped: non-finite objective"));
        break;
      default:
        info.set(Result::error(Status::NumericalIssue, "NLopt failed (%d)", static_cast<int>(res)));
        break;
    }
  }

  // Failure: status + message and a finite command inside the box (the previous plan's first
  // input when it is finite, else hover).
  const RtiInfo& fail(const Result& r, const Stopwatch& clock) {
    info_ = RtiInfo{};
    info_.set(r);
    Input u = ocp_.model.hover_input();
    if (last_plan_ok_ && N_ >= 1 && plan_u_[0].allFinite()) u = plan_u_[0];
    else if (N_ >= 1 && ocp_.params(0).allFinite() && ocp_.params(0)(3) > 1e-3) u = ocp_.model.hover_input(ocp_.params(0));
    info_.u = clamp(u);
    info_.safe_command = true;
    last_plan_ok_ = false;
    info_.solve_time_s = clock.elapsed_s();
    return info_;
  }
  Input clamp(Input u) const {
    for (int j = 0; j < NU; ++j) {
      if (std::isfinite(ocp_.u_min(j))) u(j) = std::max(u(j), ocp_.u_min(j));
      if (std::isfinite(ocp_.u_max(j))) u(j) = std::min(u(j), ocp_.u_max(j));
      if (!std::isfinite(u(j))) u(j) = 0.0;
    }
    return u;
  }

  struct FreeMultiplier {
    int k, i;
    double sign, rho, mu = 0.0;
  };

  const TrackingOcp& ocp_;
  NloptSettings settings_;
  NloptAlgorithm algorithm_ = NloptAlgorithm::Slsqp;  ///< the one in use (Auto resolved)
  nlopt_opt opt_ = nullptr;
  int N_ = 0, S_ = 0, n_ = 0, mc_ = 0;
  int soft_index_[NX] = {};
  int evaluations_ = 0;
  double f_scale_ = 1.0;
  State x0_ = State::Zero();
  Input c_ = Input::Zero(), d_ = Input::Ones();
  std::vector<double> w_, w_cache_, lb_, ub_, grad_, ctol_;
  std::vector<State> xs_;
  std::vector<Input> us_, guess_;
  std::vector<Input> gu_ = {};
  std::vector<MatXX> A_;
  std::vector<MatXU> B_;
  Eigen::MatrixXd sens_;
  Eigen::VectorXd gtot_;
  std::vector<FreeMultiplier> free_;
  bool lin_cached_ = false, sens_valid_ = false;
  RtiInfo info_;
  std::vector<State> plan_x_;
  std::vector<Input> plan_u_;
  bool last_plan_ok_ = false;
};

// ---- benchmark helper (bench/bench_nmpc.cpp: BM_NloptSolve/N) ---------------------------------
//
//   // fixture: the same TrackingOcp, x0 and warm start as BM_NmpcSqpWarm/N
//   flytrap::nmpc::NloptOcpSolver nl(ocp);                       // Auto: L-BFGS with bounds
//   for (auto _ : state) {
//     const auto& info = flytrap::nmpc::nlopt_solve_from(nl, x0, us_warm);
//     benchmark::DoNotOptimize(info.u);
//   }
//   state.counters["evals"] = nl.info().iterations;  // objective + gradient evaluations
//
// us_warm: the warm-start inputs (e.g. the shifted previous plan, rti.inputs() before solve), or
// nullptr for the cold start (feed-forward inputs). NLopt's stopping rule is its own (ftol_rel
// 1e-14, xtol_rel 1e-10), so the answer matches the SQP optimum to about 1e-7 in cost and 1e-4
// in the inputs, not to a KKT tolerance of 1e-9; report its residual beside the time.
inline const RtiInfo& nlopt_solve_from(NloptOcpSolver& solver, const TrackingOcp::State& x0,
                                       const TrackingOcp::Input* us_warm) {
  return us_warm ? solver.solve(x0, us_warm) : solver.solve(x0);
}

}  // namespace flytrap::nmpc
