#pragma once
// Our real-time NMPC solver for TrackingOcp (dependency-free; Eigen only).
//
// Method: direct multiple shooting on the OCP's nodes, exact sensitivities of the discrete model
// (QuadrotorModel::step), Gauss-Newton Hessian of the least-squares cost, and one QP per
// iteration solved by a Riccati recursion on the stage structure (detail/riccati.hpp, no
// condensing). The input box is handled exactly by a primal-dual active-set method (the
// semismooth Newton method of Hintermueller, Ito and Kunisch 2002 for box constraints): with the
// active set fixed, the QP is an equality-constrained QP solved by one Riccati sweep in which the
// active input components are fixed at their bounds; then
//   free component whose new value leaves the box        -> fixed at that bound,
//   fixed component whose multiplier has the wrong sign  -> freed,
// and only the stages at or before the last change are re-factorized. Warm-started from the
// previous (shifted) active set it needs one sweep when nothing changes, typically two or three
// when bounds enter or leave. After 8 changes of the set it switches to one change per sweep
// (the largest violation), which avoids the cycling the pure method can show.
//
// Real-time iteration (Diehl et al. 2005): `prepare()` shifts the previous solution by the
// control period (warm start), linearizes every interval around it and factorizes the QP with
// the current active set: everything that does not need the measured state. `feedback(x0)`
// then runs the forward sweep from dx_0 = x0 - x_0 (plus active-set corrections), takes the full
// step and returns the first input. `solve(x0)` iterates (SQP) until the KKT residual of the
// NLP (exact gradients; inf-norm of stationarity, dynamics defects, bound and sign violations)
// is below `kkt_tolerance`, within the iteration and time budgets.
//
// All storage is allocated in the constructor; prepare, feedback and solve allocate nothing.
// Failure (non-finite data, singular reduced Hessian, bad x0) returns a status and a safe command:
// the shifted previous plan's first input if it is finite, else hover; the command is always
// finite and inside the input box.
//
// Input-rate penalty 1/2 ||u_k - u_{k-1}||^2_Rd (u_{-1} = ocp.u_prev): handled exactly by running
// the same Riccati recursion on the augmented state z_k = [dx_k; du_{k-1}] (NX + NU):
//   z_{k+1} = [A_k 0; 0 0] z_k + [B_k; I] du_k + [c_k; 0],   z_0 = [d0; 0]  (u_{-1} is data),
//   stage cost of the QP in (z, du):  Q~ = diag(Q, Rd), S~ = [S, -Rd], R~ = R + Rd,
//   q~ = [q; -Rd d_k], r~ = r + Rd d_k,  d_k = u_k - u_{k-1} (at the linearization point);
// which is the Gauss-Newton model of the rate term, exact since it is already quadratic. The
// un-augmented stage data (qp_stage) stay those of the tracking cost alone; the QP solution
// (dx, du, the costates of the dynamics = the first NX costates of z, and the input gradient g,
// which includes the rate terms) is copied back to them. When the rate weight is zero the plain
// NX recursion is used. In the real-time loop set ocp.u_prev to the last applied command.
//
// Not supported yet by this solver (rejected with InvalidInput, handled by the backends through
// TrackingOcp::cost): the soft state bounds.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <vector>

#include "flytrap/control/detail/riccati.hpp"
#include "flytrap/control/quadrotor_model.hpp"
#include "flytrap/control/tracking_ocp.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::nmpc {

/// Settings of RtiSolver (plain aggregate; defaults for the paper's 100 Hz, 20 x 0.1 s NMPC).
struct RtiSettings {
  int max_sqp_iterations = 30;   ///< SQP mode: Gauss-Newton iterations
  double kkt_tolerance = 1e-9;   ///< SQP mode: stop when the NLP KKT residual (inf-norm) is below
  int max_qp_iterations = 40;    ///< active-set sweeps per QP
  double max_time_s = 0.0;       ///< time budget of feedback / solve (0 = none)
  double shift_fraction = 0.1;   ///< warm-start shift per prepare, in nodes (control period / dt)
  double bound_tolerance = 1e-11;  ///< primal / dual tolerance of the active-set decisions

  [[nodiscard]] Result validate() const noexcept {
    if (max_sqp_iterations < 1 || max_qp_iterations < 1)
      return Result::error(Status::InvalidInput, "iteration limits must be >= 1");
    return first_error({check_positive(kkt_tolerance, "kkt_tolerance"),
                        check_non_negative(max_time_s, "max_time_s"),
                        check_in_range(shift_fraction, 0.0, 1.0, "shift_fraction"),
                        check_non_negative(bound_tolerance, "bound_tolerance")});
  }
};

/// Result of feedback / solve: SolveInfo (status, message, iterations = SQP iterations, cost,
/// residual = NLP KKT residual at the linearization point of the last iteration, solve time) plus
/// the command and the QP effort.
struct RtiInfo : SolveInfo {
  Eigen::Vector3d u = Eigen::Vector3d::Zero();  ///< command to apply (always finite, in the box)
  int qp_iterations = 0;       ///< Riccati sweeps in the last call (sum over SQP iterations)
  int active_bounds = 0;       ///< active input bounds in the returned plan
  bool safe_command = false;   ///< true when u is the fallback (shifted plan or hover)
};

class RtiSolver {
 public:
  using Ocp = TrackingOcp;
  static constexpr int NX = Ocp::NX, NU = Ocp::NU;
  using State = Ocp::State;
  using Input = Ocp::Input;
  using Stage = detail::RiccatiStage<NX, NU>;
  using Terminal = detail::RiccatiTerminal<NX>;
  static constexpr int NZ = NX + NU;  ///< augmented state [dx_k; du_{k-1}] of the rate penalty
  using StageAug = detail::RiccatiStage<NZ, NU>;
  using TerminalAug = detail::RiccatiTerminal<NZ>;

  /// Binds to `ocp` (which must outlive the solver; its references and parameters may change
  /// between calls, its horizon may not) and allocates all storage.
  explicit RtiSolver(const TrackingOcp& ocp, const RtiSettings& settings = {})
      : ocp_(&ocp), settings_(settings), N_(ocp.horizon()) {
    const int n = N_ > 0 ? N_ : 1;
    xs_.assign(static_cast<std::size_t>(n + 1), State::Zero());
    us_.assign(static_cast<std::size_t>(n), Input::Zero());
    lam_.assign(static_cast<std::size_t>(n + 1), State::Zero());
    nu_.assign(static_cast<std::size_t>(n), Input::Zero());
    stages_.resize(static_cast<std::size_t>(n));  // filled by linearize() before any use
    aug_.resize(static_cast<std::size_t>(n));     // used only with the rate penalty
    term_aug_.Q.setZero();
    term_aug_.P.setZero();
    term_aug_.q.setZero();
    term_aug_.p.setZero();
    term_aug_.dx.setZero();
    term_aug_.lambda.setZero();
    term_.Q.setZero();
    term_.P.setZero();
    term_.q.setZero();
    term_.p.setZero();
    term_.dx.setZero();
    term_.lambda.setZero();
    setup_ = settings_.validate();
  }

  const RtiSettings& settings() const noexcept { return settings_; }
  int horizon() const noexcept { return N_; }
  bool initialized() const noexcept { return initialized_; }

  /// Guess by rolling the model out from x0 with the reference (feed-forward) inputs, clamped to
  /// the box. Clears the active set and multipliers.
  Result initialize(const State& x0) noexcept {
    if (auto r = check_common(); !r) return r;
    if (auto r = check_finite(x0, "x0"); !r) return r;
    rollout(x0);
    initialized_ = true;
    prepared_ = false;
    fed_back_ = false;
    return Result::success();
  }

  /// Explicit guess xs[0..N], us[0..N-1] (e.g. a previous solution). Clears the active set.
  Result initialize(const State* xs, const Input* us) noexcept {
    if (auto r = check_common(); !r) return r;
    for (int k = 0; k <= N_; ++k)
      if (!xs[k].allFinite()) return Result::error(Status::InvalidInput, "guess x[%d] is not finite", k);
    for (int k = 0; k < N_; ++k)
      if (!us[k].allFinite()) return Result::error(Status::InvalidInput, "guess u[%d] is not finite", k);
    for (int k = 0; k <= N_; ++k) xs_[k] = xs[k];
    for (int k = 0; k < N_; ++k) us_[k] = clamp_input(us[k]);
    clear_duals();
    initialized_ = true;
    prepared_ = false;
    fed_back_ = false;
    return Result::success();
  }

  /// Preparation phase: shift the last solution (if a feedback happened since the last prepare),
  /// linearize, factorize. Needs a prior initialize() or feedback().
  Result prepare() noexcept {
    if (auto r = check_common(); !r) return r;
    if (!initialized_) return Result::error(Status::NotReady, "prepare() before initialize()/feedback()");
    if (fed_back_ && settings_.shift_fraction > 0.0) shift(settings_.shift_fraction);
    fed_back_ = false;
    if (!linearize()) return fail_prepare("non-finite linearization");
    if (!backward(N_ - 1))
      return fail_prepare("Riccati factorization failed (reduced Hessian not positive definite)");
    prepared_ = true;
    return Result::success();
  }

  /// Feedback phase: finish the real-time iteration for the measured state x0 and return the
  /// command. If the solver is not initialized it initializes from x0 and prepares first.
  const RtiInfo& feedback(const State& x0) noexcept {
    Stopwatch watch;
    info_ = RtiInfo{};
    info_.iterations = 1;
    if (!begin_call(x0)) return finish(watch);
    const Status qs = qp_solve(x0 - xs_[0], watch);
    if (qs == Status::NumericalIssue) {
      fail(Status::NumericalIssue, "QP failed (non-finite or singular)", x0);
      return finish(watch);
    }
    apply_step();
    info_.status = (qs == Status::Converged) ? Status::Ok : qs;
    if (qs == Status::MaxIterations) info_.message.assign("active set not settled in %d sweeps", settings_.max_qp_iterations);
    if (qs == Status::Timeout) info_.message.assign("time budget spent in the QP");
    info_.residual = kkt_;
    info_.cost = plan_cost();
    set_command();
    return finish(watch);
  }

  /// SQP mode: Gauss-Newton iterations from the current guess (shifted as in prepare, if a
  /// feedback happened since) until the NLP KKT residual is below kkt_tolerance.
  const RtiInfo& solve(const State& x0) noexcept {
    Stopwatch watch;
    info_ = RtiInfo{};
    if (!begin_call(x0)) return finish(watch);
    Status last_qp = Status::Converged;
    for (int it = 0;; ++it) {
      kkt_ = std::max(kkt_, (xs_[0] - x0).cwiseAbs().maxCoeff());
      info_.residual = kkt_;
      if (kkt_ <= settings_.kkt_tolerance) {
        info_.status = Status::Converged;
        break;
      }
      if (it >= settings_.max_sqp_iterations) {
        info_.status = Status::MaxIterations;
        info_.message.assign("KKT residual %.3g after %d iterations", kkt_, it);
        break;
      }
      if (settings_.max_time_s > 0.0 && watch.elapsed_s() > settings_.max_time_s) {
        info_.status = Status::Timeout;
        info_.message.assign("time budget spent; KKT residual %.3g", kkt_);
        break;
      }
      // (the linearization at this iterate was done after the previous step)
      if (it > 0 && !backward(N_ - 1)) {
        fail(Status::NumericalIssue, "Riccati factorization failed", x0);
        return finish(watch);
      }
      last_qp = qp_solve(x0 - xs_[0], watch);
      if (last_qp == Status::NumericalIssue) {
        fail(Status::NumericalIssue, "QP failed (non-finite or singular)", x0);
        return finish(watch);
      }
      apply_step();
      info_.iterations = it + 1;
      // linearize at the new iterate: QP data for the next iteration and its KKT residual
      if (!linearize()) {
        fail(Status::NumericalIssue, "non-finite linearization", x0);
        return finish(watch);
      }
    }
    info_.cost = plan_cost();
    set_command();
    return finish(watch);
  }

  /// Shift the guess by `fraction` of a node (linear interpolation between nodes; the last node
  /// is extended by one model step with the last input). fraction = 1 is the classic shift.
  void shift(double fraction) noexcept {
    const double a = std::clamp(fraction, 0.0, 1.0);
    if (a == 0.0 || N_ < 1) return;
    const State xN_ext = ocp_->model.step(xs_[N_], us_[N_ - 1], ocp_->params(N_ - 1), ocp_->dt);
    for (int k = 0; k < N_; ++k) {
      xs_[k] = (1.0 - a) * xs_[k] + a * xs_[k + 1];
      lam_[k] = (1.0 - a) * lam_[k] + a * lam_[k + 1];
    }
    xs_[N_] = (1.0 - a) * xs_[N_] + a * xN_ext;
    for (int k = 0; k + 1 < N_; ++k) {
      us_[k] = (1.0 - a) * us_[k] + a * us_[k + 1];
      nu_[k] = (1.0 - a) * nu_[k] + a * nu_[k + 1];
      if (a >= 0.5)
        for (int j = 0; j < NU; ++j) stages_[k].active[j] = stages_[k + 1].active[j];
    }
    prepared_ = false;
  }

  // ---- inspection -----------------------------------------------------------------------------
  const State& state(int k) const { return xs_[k]; }
  const Input& input(int k) const { return us_[k]; }
  const State* states() const { return xs_.data(); }
  const Input* inputs() const { return us_.data(); }
  /// Costate (multiplier of x_k's defining constraint) and signed input-bound multiplier
  /// (nu > 0 at an active upper bound, < 0 at a lower one).
  const State& costate(int k) const { return lam_[k]; }
  const Input& bound_multiplier(int k) const { return nu_[k]; }
  const RtiInfo& info() const noexcept { return info_; }
  /// NLP KKT residual at the last linearization point.
  double kkt_residual() const noexcept { return kkt_; }

  // ---- QP level (tests and benchmarks) ---------------------------------------------------------
  /// Stage data and QP solution of the last QP (A, B, c, Q, S, R, q, r, dx, du, lambda, g).
  const Stage& qp_stage(int k) const { return stages_[k]; }
  const Terminal& qp_terminal() const { return term_; }
  /// Solve the QP of the current linearization for dx_0 = d0 without taking the step.
  /// Requires prepare(). Returns Converged, MaxIterations, Timeout or NumericalIssue.
  Status solve_qp(const State& d0) noexcept {
    if (!prepared_) return Status::NotReady;
    Stopwatch w;
    return qp_solve(d0, w);
  }

 private:
  Result check_common() const noexcept {
    if (!setup_) return setup_;
    if (N_ < 1) return Result::error(Status::InvalidInput, "horizon N must be >= 1");
    if (ocp_->horizon() != N_)
      return Result::error(Status::InvalidInput, "OCP horizon changed from %d to %d", N_, ocp_->horizon());
    if (ocp_->has_soft_bounds())
      return Result::error(Status::InvalidInput, "RtiSolver does not support soft state bounds yet");
    return ocp_->validate();
  }

  Input clamp_input(const Input& u) const noexcept {
    return u.cwiseMax(ocp_->u_min).cwiseMin(ocp_->u_max);
  }

  Input hover_command() const noexcept {
    const auto& w = ocp_->params(0);
    Input u = Input::Zero();
    const double s = (std::isfinite(w(3)) && w(3) > 1e-3) ? w(3) : 1.0;
    const double az = std::isfinite(w(2)) ? w(2) : 0.0;
    u(2) = (ocp_->model.params.gravity - az) / s;
    if (!std::isfinite(u(2))) u(2) = ocp_->model.params.gravity;
    // a bound that is NaN cannot occur after validation; clamp defensively anyway
    for (int j = 0; j < NU; ++j) {
      if (std::isfinite(ocp_->u_min(j))) u(j) = std::max(u(j), ocp_->u_min(j));
      if (std::isfinite(ocp_->u_max(j))) u(j) = std::min(u(j), ocp_->u_max(j));
      if (!std::isfinite(u(j))) u(j) = 0.0;
    }
    return u;
  }

  void clear_duals() noexcept {
    for (auto& l : lam_) l.setZero();
    for (auto& n : nu_) n.setZero();
    for (auto& s : stages_)
      for (int j = 0; j < NU; ++j) s.active[j] = 0;
  }

  void rollout(const State& x0) noexcept {
    xs_[0] = x0;
    for (int k = 0; k < N_; ++k) {
      us_[k] = clamp_input(ocp_->reference_input(k));
      xs_[k + 1] = ocp_->model.step(xs_[k], us_[k], ocp_->params(k), ocp_->dt);
    }
    clear_duals();
  }

  Result fail_prepare(const char* what) noexcept {
    prepared_ = false;
    return Result::error(Status::NumericalIssue, "%s", what);
  }

  // Common entry of feedback/solve: validate, make sure the QP is prepared.
  // The OCP is validated by prepare(); a call on a prepared solver only checks x0.
  bool begin_call(const State& x0) noexcept {
    if (auto r = prepared_ ? Result::success() : check_common(); !r) {
      info_.set(r);
      info_.u = safe_input();
      info_.safe_command = true;
      return false;
    }
    if (auto r = check_finite(x0, "x0"); !r) {
      info_.set(r);
      info_.u = safe_input();
      info_.safe_command = true;
      return false;
    }
    if (!initialized_) {
      rollout(x0);
      initialized_ = true;
      fed_back_ = false;
      prepared_ = false;
    }
    if (!prepared_) {
      if (auto r = prepare(); !r) {
        fail(r.status, r.message.c_str(), x0);
        return false;
      }
    }
    prepared_ = false;  // consumed by this call
    fed_back_ = true;
    return true;
  }

  // Linearize all intervals at (xs_, us_): QP data, NLP KKT residual with the current duals.
  bool linearize() noexcept {
    const Ocp& o = *ocp_;
    const auto& W = o.stage_weight;
    const double g = o.model.params.gravity;
    double kkt = 0.0;
    const bool rate = o.has_rate_penalty();
    const Input& Rd = o.rate_weight;
    rate_ = rate;
    for (int k = 0; k < N_; ++k) {
      Stage& s = stages_[k];
      const State& x = xs_[k];
      const Input& u = us_[k];
      const State xn = o.model.step(x, u, o.params(k), o.dt, &s.A, &s.B, nullptr);
      s.c = xn - xs_[k + 1];
      // Gauss-Newton terms of 1/2 ||h - y||_W^2 (structured: h is the identity on x(0..7), u(0..1)
      // and h_10 = cos(pitch) cos(roll) T - g).
      const auto& y = o.stage_reference(k);
      const double cr = std::cos(x(6)), sr = std::sin(x(6)), cp = std::cos(x(7)), sp = std::sin(x(7));
      const double j6 = -cp * sr * u(2), j7 = -sp * cr * u(2), jT = cp * cr;
      const double r10 = cp * cr * u(2) - g - y(10);
      s.Q.setZero();
      s.q.setZero();
      for (int i = 0; i < 8; ++i) {
        s.Q(i, i) = W(i);
        s.q(i) = W(i) * (x(i) - y(i));
      }
      s.Q(6, 6) += W(10) * j6 * j6;
      s.Q(7, 7) += W(10) * j7 * j7;
      s.Q(6, 7) += W(10) * j6 * j7;
      s.Q(7, 6) += W(10) * j6 * j7;
      s.q(6) += W(10) * r10 * j6;
      s.q(7) += W(10) * r10 * j7;
      s.S.setZero();
      s.S(2, 6) = W(10) * jT * j6;
      s.S(2, 7) = W(10) * jT * j7;
      s.R.setZero();
      s.R(0, 0) = W(8);
      s.R(1, 1) = W(9);
      s.R(2, 2) = W(10) * jT * jT;
      s.r << W(8) * (u(0) - y(8)), W(9) * (u(1) - y(9)), W(10) * r10 * jT;
      // active components: du fixed so that u + du is on the bound
      for (int j = 0; j < NU; ++j) {
        if (s.active[j] > 0) s.w(j) = o.u_max(j) - u(j);
        if (s.active[j] < 0) s.w(j) = o.u_min(j) - u(j);
      }
      // KKT residual of the NLP at (xs_, us_, lam_, nu_)
      Input ru = s.r;
      ru.noalias() += s.B.transpose() * lam_[k + 1];
      ru += nu_[k];
      if (rate) {
        const Input d = u - (k == 0 ? o.u_prev : us_[k - 1]);
        ru += Rd.cwiseProduct(d);
        if (k + 1 < N_) ru -= Rd.cwiseProduct(us_[k + 1] - u);
        fill_augmented(k, d);
      }
      kkt = std::max(kkt, ru.cwiseAbs().maxCoeff());
      if (k > 0) {
        State rx = s.q - lam_[k];
        rx.noalias() += s.A.transpose() * lam_[k + 1];
        kkt = std::max(kkt, rx.cwiseAbs().maxCoeff());
      }
      kkt = std::max(kkt, s.c.cwiseAbs().maxCoeff());
      for (int j = 0; j < NU; ++j) {
        kkt = std::max({kkt, u(j) - o.u_max(j), o.u_min(j) - u(j)});
        if (s.active[j] > 0) kkt = std::max(kkt, -nu_[k](j));
        else if (s.active[j] < 0) kkt = std::max(kkt, nu_[k](j));
        else kkt = std::max(kkt, std::abs(nu_[k](j)));
      }
      if (!s.A.allFinite() || !s.B.allFinite() || !s.c.allFinite() || !s.q.allFinite() ||
          !s.r.allFinite() || !s.R.allFinite())
        return false;
    }
    // terminal: 1/2 ||[p; v] - y_N||^2_{P_N}
    term_.Q.setZero();
    term_.Q.template topLeftCorner<6, 6>() = o.terminal_weight;
    term_.q.setZero();
    term_.q.template head<6>() = o.terminal_weight * o.terminal_residual(xs_[N_]);
    term_.P = term_.Q;
    term_.p = term_.q;
    kkt = std::max(kkt, (term_.q - lam_[N_]).cwiseAbs().maxCoeff());
    if (rate) {
      term_aug_.Q.setZero();
      term_aug_.Q.template topLeftCorner<NX, NX>() = term_.Q;
      term_aug_.q.setZero();
      term_aug_.q.template head<NX>() = term_.q;
      term_aug_.P = term_aug_.Q;
      term_aug_.p = term_aug_.q;
    }
    kkt_ = kkt;
    return term_.q.allFinite() && std::isfinite(kkt);
  }

  // Primal-dual active-set loop around the Riccati sweeps. Assumes stages factorized.
  Status qp_solve(const State& d0, const Stopwatch& watch) noexcept {
    const Ocp& o = *ocp_;
    const double tol = settings_.bound_tolerance;
    int sweeps = 0, changes_total = 0;
    Status st = Status::MaxIterations;
    for (int it = 0; it < settings_.max_qp_iterations; ++it) {
      forward(d0);
      ++sweeps;
      if (!term_.dx.allFinite()) return Status::NumericalIssue;
      const bool one_at_a_time = changes_total >= 8;
      int last_changed = -1, worst_k = -1, worst_j = -1;
      double worst = 0.0;
      std::int8_t worst_new = 0;
      for (int k = 0; k < N_; ++k) {
        Stage& s = stages_[k];
        for (int j = 0; j < NU; ++j) {
          const double unew = us_[k](j) + s.du(j);
          double viol = 0.0;
          std::int8_t next = s.active[j];
          if (s.active[j] == 0) {
            if (unew > o.u_max(j) + tol) { next = 1; viol = unew - o.u_max(j); }
            else if (unew < o.u_min(j) - tol) { next = -1; viol = o.u_min(j) - unew; }
          } else if (s.active[j] > 0 && s.g(j) > tol) {
            next = 0; viol = s.g(j);
          } else if (s.active[j] < 0 && s.g(j) < -tol) {
            next = 0; viol = -s.g(j);
          }
          if (next == s.active[j]) continue;
          if (one_at_a_time) {
            if (viol > worst) { worst = viol; worst_k = k; worst_j = j; worst_new = next; }
          } else {
            set_active(k, j, next);
            last_changed = k;
          }
        }
      }
      if (one_at_a_time && worst_k >= 0) {
        set_active(worst_k, worst_j, worst_new);
        last_changed = worst_k;
      }
      if (last_changed < 0) {
        st = Status::Converged;
        break;
      }
      ++changes_total;
      if (settings_.max_time_s > 0.0 && watch.elapsed_s() > settings_.max_time_s) {
        st = Status::Timeout;
        break;
      }
      if (!backward(last_changed)) return Status::NumericalIssue;
    }
    if (st != Status::Converged) {
      // the last sweep is from a changed set: redo the forward sweep so the plan is consistent
      forward(d0);
      ++sweeps;
      if (!term_.dx.allFinite()) return Status::NumericalIssue;
    }
    info_.qp_iterations += sweeps;
    return st;
  }

  // Augmented stage k of the rate penalty from the plain stage data (d = u_k - u_{k-1}).
  void fill_augmented(int k, const Input& d) noexcept {
    const Stage& s = stages_[k];
    StageAug& a = aug_[k];
    const Input& Rd = ocp_->rate_weight;
    a.A.setZero();
    a.A.template topLeftCorner<NX, NX>() = s.A;
    a.B.template topRows<NX>() = s.B;
    a.B.template bottomRows<NU>().setIdentity();
    a.c.template head<NX>() = s.c;
    a.c.template tail<NU>().setZero();
    a.Q.setZero();
    a.Q.template topLeftCorner<NX, NX>() = s.Q;
    a.Q.template bottomRightCorner<NU, NU>() = Rd.asDiagonal();
    a.q.template head<NX>() = s.q;
    a.q.template tail<NU>() = -Rd.cwiseProduct(d);
    a.S.template leftCols<NX>() = s.S;
    a.S.template rightCols<NU>() = -Eigen::Matrix<double, NU, NU>(Rd.asDiagonal());
    a.R = s.R;
    a.R.diagonal() += Rd;
    a.r = s.r + Rd.cwiseProduct(d);
  }

  // Backward sweep of stages [0, from] on the plain or the augmented (rate penalty) structure;
  // the active set lives in stages_ and is copied to the augmented stages it concerns.
  bool backward(int from) noexcept {
    if (!rate_) return detail::riccati_backward<NX, NU>(stages_.data(), term_, N_, from);
    const int f = std::min(from, N_ - 1);
    for (int k = 0; k <= f; ++k) {
      for (int j = 0; j < NU; ++j) aug_[k].active[j] = stages_[k].active[j];
      aug_[k].w = stages_[k].w;
    }
    return detail::riccati_backward<NZ, NU>(aug_.data(), term_aug_, N_, from);
  }

  // Forward sweep; with the rate penalty the solution is copied back to the plain stages.
  void forward(const State& d0) noexcept {
    if (!rate_) {
      detail::riccati_forward<NX, NU>(stages_.data(), term_, N_, d0);
      return;
    }
    Eigen::Matrix<double, NZ, 1> z0;
    z0 << d0, Input::Zero();  // u_{-1} = ocp.u_prev is data: du_{-1} = 0
    detail::riccati_forward<NZ, NU>(aug_.data(), term_aug_, N_, z0);
    for (int k = 0; k < N_; ++k) {
      Stage& s = stages_[k];
      const StageAug& a = aug_[k];
      s.dx = a.dx.template head<NX>();
      s.du = a.du;
      s.lambda = a.lambda.template head<NX>();
      s.g = a.g;
    }
    term_.dx = term_aug_.dx.template head<NX>();
    term_.lambda = term_aug_.lambda.template head<NX>();
  }

  void set_active(int k, int j, std::int8_t a) noexcept {
    Stage& s = stages_[k];
    s.active[j] = a;
    if (a > 0) s.w(j) = ocp_->u_max(j) - us_[k](j);
    if (a < 0) s.w(j) = ocp_->u_min(j) - us_[k](j);
  }

  // Full step; duals from the QP; inputs clamped (exact on active bounds already).
  void apply_step() noexcept {
    int active = 0;
    for (int k = 0; k < N_; ++k) {
      Stage& s = stages_[k];
      xs_[k] += s.dx;
      us_[k] = clamp_input(us_[k] + s.du);
      lam_[k] = s.lambda;
      for (int j = 0; j < NU; ++j) {
        nu_[k](j) = s.active[j] != 0 ? -s.g(j) : 0.0;
        active += s.active[j] != 0;
      }
    }
    xs_[N_] += term_.dx;
    lam_[N_] = term_.lambda;
    info_.active_bounds = active;
  }

  double plan_cost() const noexcept { return ocp_->cost(xs_.data(), us_.data()); }

  Input safe_input() const noexcept {
    if (initialized_ && N_ >= 1 && us_[0].allFinite()) return clamp_input(us_[0]);
    return hover_command();
  }

  void set_command() noexcept {
    const Input u = us_[0];
    if (u.allFinite()) {
      info_.u = clamp_input(u);
    } else {
      info_.u = hover_command();
      info_.safe_command = true;
      info_.status = Status::NumericalIssue;
      info_.message.assign("non-finite command replaced by hover");
    }
  }

  // Failure: safe command from the (shifted) previous plan, and a fresh guess for the next call.
  void fail(Status s, const char* what, const State& x0) noexcept {
    info_.status = s;
    info_.message.assign("%s", what);
    info_.u = safe_input();
    info_.safe_command = true;
    if (x0.allFinite()) {
      rollout(x0);
      initialized_ = true;
    } else {
      initialized_ = false;
    }
    prepared_ = false;
    fed_back_ = false;
  }

  const RtiInfo& finish(const Stopwatch& watch) noexcept {
    if (!info_.u.allFinite()) {
      info_.u = hover_command();
      info_.safe_command = true;
    }
    info_.solve_time_s = watch.elapsed_s();
    return info_;
  }

  const TrackingOcp* ocp_;
  RtiSettings settings_;
  int N_;
  Result setup_;
  std::vector<State> xs_;
  std::vector<Input> us_;
  std::vector<State> lam_;
  std::vector<Input> nu_;
  std::vector<Stage> stages_;
  Terminal term_;
  std::vector<StageAug> aug_;
  TerminalAug term_aug_;
  bool rate_ = false;  // rate penalty on at the last linearization
  RtiInfo info_;
  double kkt_ = 0.0;
  bool initialized_ = false, prepared_ = false, fed_back_ = false;
};

}  // namespace flytrap::nmpc
