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
// Soft state bounds (TrackingOcp::soft_lower/upper/weight, nodes 1..N), exact L1 penalties
// rho_i max(0, lo_i - x_k,i, x_k,i - hi_i): handled exactly inside the same primal-dual active-set
// loop. The QP of one iteration has the piecewise-linear penalty of the linearized state
// x_k,i + dx_k,i, and each (node, component) has a regime:
//   inside  (0): no term;     outside (+-2): the linear term +-rho dx_k,i (the penalty's slope);
//   kink   (+-1): the equality dx_k,i = bound - x_k,i with multiplier mu (the subgradient),
//                 mu in [0, rho] at the upper bound, [-rho, 0] at the lower bound.
// The slopes and multipliers enter the Riccati recursion as an extra linear term qe on dx
// (RiccatiStage::qe). The m kink equalities are imposed exactly on the current factorization by a
// Schur complement: unit linear terms at the kinks give, through one vector backward sweep (the
// stored K, Cholesky factors) and one forward sweep each, the m x m matrix S = -G H^-1 G^T of the
// reduced QP; dmu = S^-1 (target - current) by a dense Cholesky of -S, then one re-solve.
// Regime updates (semismooth Newton for the penalty, as for the box):
//   inside  -> kink when x + dx leaves [lo, hi];   outside -> kink when x + dx comes back;
//   kink    -> outside when |mu| > rho;            kink -> inside when mu has the wrong sign.
// A kink that cannot be imposed independently (dependent on the others or on fixed inputs, e.g.
// a state the inputs cannot move; Cholesky pivot below 1e-12 of the largest) is moved to its
// outside regime; at most NU N kinks (one per input degree of freedom). This is the exact penalty
// itself, not a smoothing: for rho above the multiplier the bound holds exactly. (Why not slacks
// in the Riccati: a slack s >= 0 with x - s <= hi is a mixed state/slack inequality whose
// both-active case is again the state equality; the Schur complement on the few kinks is the
// cheapest exact treatment, and costs nothing when no soft bound is at a kink.)
// The NLP KKT residual includes the soft multipliers in the costate equations and the natural
// residual |x - prox_phi(x + gamma)| of gamma in the subdifferential of the penalty. Storage for
// the kink system (NU N x NU N) is allocated at construction; nothing allocates in the loop.
//
// Speed (see docs/control.md): the linearization uses detail/fast_step.hpp (the same map as
// QuadrotorModel::step, with the structure of the attitude response exploited), and the Riccati
// sweeps use fixed-size coefficient-based products and an unrolled 3 x 3 Cholesky.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "flytrap/control/detail/fast_step.hpp"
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
  int soft_kinks = 0;          ///< soft state bounds held exactly at their bound (kinks) in the plan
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
    gamma_.assign(static_cast<std::size_t>(n + 1), State::Zero());
    soft_reg_.assign(static_cast<std::size_t>(n + 1), SoftRegimes{});
    // kink equalities of the soft bounds: at most one per input degree of freedom (NU N)
    m_max_ = NU * n;
    cnode_.assign(static_cast<std::size_t>(m_max_), 0);
    ccomp_.assign(static_cast<std::size_t>(m_max_), 0);
    schur_.assign(static_cast<std::size_t>(m_max_) * static_cast<std::size_t>(m_max_), 0.0);
    schur_rhs_.assign(static_cast<std::size_t>(m_max_), 0.0);
    kbuf_.assign(static_cast<std::size_t>(n), Input::Zero());
    zx_.assign(static_cast<std::size_t>(n + 1), State::Zero());
    zu_.assign(static_cast<std::size_t>(n), Input::Zero());
    stages_.resize(static_cast<std::size_t>(n));  // filled by linearize() before any use
    aug_.resize(static_cast<std::size_t>(n));     // used only with the rate penalty
    term_aug_ = TerminalAug{};  // zero-initialized (detail::RiccatiTerminal)
    term_ = Terminal{};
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
      gamma_[k] = (1.0 - a) * gamma_[k] + a * gamma_[k + 1];
      if (a >= 0.5) soft_reg_[k] = soft_reg_[k + 1];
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
  /// Soft-bound multiplier of node k (1..N): the subgradient of the L1 penalty at the solution
  /// (+-rho outside, in [0, rho] / [-rho, 0] at the upper / lower bound, 0 inside).
  const State& soft_multiplier(int k) const { return gamma_[k]; }
  /// Soft regime of node k, component i: 0 inside, +-1 held at the upper / lower bound,
  /// +-2 beyond the upper / lower bound (penalized).
  int soft_regime(int k, int i) const { return soft_reg_[k][i]; }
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
    for (auto& g : gamma_) g.setZero();
    for (auto& r : soft_reg_) r = SoftRegimes{};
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
    step_consts_.update(o.model.params, o.dt);
    const bool soft = o.has_soft_bounds();
    soft_ = soft;
    if (soft) sync_soft_multipliers();
    for (int k = 0; k < N_; ++k) {
      Stage& s = stages_[k];
      const State& x = xs_[k];
      const Input& u = us_[k];
      double trig[4];  // cos / sin of roll and pitch at x (from the linearization)
      const State xn = detail::fast_step(o.model.params, step_consts_, x, u, o.params(k), s.A, s.B, trig);
      s.c = xn - xs_[k + 1];
      // Gauss-Newton terms of 1/2 ||h - y||_W^2 (structured: h is the identity on x(0..7), u(0..1)
      // and h_10 = cos(pitch) cos(roll) T - g).
      const auto& y = o.stage_reference(k);
      const double cr = trig[0], sr = trig[1], cp = trig[2], sp = trig[3];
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
      ru.noalias() += s.B.transpose().lazyProduct(lam_[k + 1]);
      ru += nu_[k];
      if (rate) {
        const Input d = u - (k == 0 ? o.u_prev : us_[k - 1]);
        ru += Rd.cwiseProduct(d);
        if (k + 1 < N_) ru -= Rd.cwiseProduct(us_[k + 1] - u);
        fill_augmented(k, d);
      }
      kkt = std::max(kkt, ru.cwiseAbs().maxCoeff());
      if (k > 0) {
        State rx = s.q + gamma_[k] - lam_[k];
        rx.noalias() += s.A.transpose().lazyProduct(lam_[k + 1]);
        kkt = std::max(kkt, rx.cwiseAbs().maxCoeff());
      }
      kkt = std::max(kkt, s.c.cwiseAbs().maxCoeff());
      if (soft && k > 0) kkt = std::max(kkt, soft_residual(x, gamma_[k]));
      if (soft) s.qe = k > 0 ? gamma_[k] : State::Zero();
      else s.qe.setZero();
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
    term_.qe = soft ? gamma_[N_] : State::Zero();
    if (soft) kkt = std::max(kkt, soft_residual(xs_[N_], gamma_[N_]));
    kkt = std::max(kkt, (term_.q + term_.qe - lam_[N_]).cwiseAbs().maxCoeff());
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
  // Input box: fixed components (w); soft state bounds: per (node, component) a regime
  //   0 inside (no term), +-2 outside above / below (linear term +-rho in qe),
  //   +-1 at the kink hi / lo (equality x = bound, multiplier mu in qe, mu in [0, rho] / [-rho, 0]),
  // the kink equalities being imposed by kink_correct (Schur complement on the Riccati factors).
  Status qp_solve(const State& d0, const Stopwatch& watch) noexcept {
    if (soft_) return qp_solve_soft(d0, watch);
    const Ocp& o = *ocp_;
    const double tol = settings_.bound_tolerance;
    int sweeps = 0, changes_total = 0;
    Status st = Status::MaxIterations;
    for (int it = 0; it < settings_.max_qp_iterations; ++it) {
      forward(d0);
      ++sweeps;
      if (!term_.dx.allFinite()) return Status::NumericalIssue;
      int last_changed = -1;
      if (soft_) {
        const int kc = kink_correct(d0, &sweeps);
        if (kc == -1) return Status::NumericalIssue;
        if (kc >= 0) {  // a dependent kink was released: refactorize and redo the sweep
          ++changes_total;
          if (!backward(std::min(kc, N_ - 1))) return Status::NumericalIssue;
          continue;
        }
      }
      const bool one_at_a_time = changes_total >= 8;
      int worst_k = -1, worst_j = -1;
      double worst = 0.0;
      std::int8_t worst_new = 0;
      bool worst_soft = false;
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
            if (viol > worst) { worst = viol; worst_k = k; worst_j = j; worst_new = next; worst_soft = false; }
          } else {
            set_active(k, j, next);
            last_changed = std::max(last_changed, k);
          }
        }
      }
      if (soft_) {
        for (int k = 1; k <= N_; ++k) {
          const State& dx = k < N_ ? stages_[k].dx : term_.dx;
          const State& qe = k < N_ ? stages_[k].qe : term_.qe;
          for (int i = 0; i < NX; ++i) {
            const double rho = o.soft_weight(i);
            if (!(rho > 0.0)) continue;
            const std::int8_t cur = soft_reg_[k][i];
            const double xn = xs_[k](i) + dx(i), lo = o.soft_lower(i), hi = o.soft_upper(i);
            const double dtol = tol * (1.0 + rho);
            std::int8_t next = cur;
            double viol = 0.0;
            switch (cur) {
              case 0:
                if (xn > hi + tol) { next = 1; viol = xn - hi; }
                else if (xn < lo - tol) { next = -1; viol = lo - xn; }
                break;
              case 2:
                if (xn < hi - tol) { next = 1; viol = hi - xn; }
                break;
              case -2:
                if (xn > lo + tol) { next = -1; viol = xn - lo; }
                break;
              case 1:
                if (qe(i) > rho + dtol) { next = 2; viol = qe(i) - rho; }
                else if (qe(i) < -dtol) { next = 0; viol = -qe(i); }
                break;
              default:  // -1
                if (qe(i) < -rho - dtol) { next = -2; viol = -rho - qe(i); }
                else if (qe(i) > dtol) { next = 0; viol = qe(i); }
                break;
            }
            if (next == cur) continue;
            if (one_at_a_time) {
              if (viol > worst) { worst = viol; worst_k = k; worst_j = i; worst_new = next; worst_soft = true; }
            } else {
              set_soft(k, i, next);
              last_changed = std::max(last_changed, std::min(k, N_ - 1));
            }
          }
        }
      }
      if (one_at_a_time && worst_k >= 0) {
        if (worst_soft) set_soft(worst_k, worst_j, worst_new);
        else set_active(worst_k, worst_j, worst_new);
        last_changed = std::min(worst_k, N_ - 1);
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
      if (soft_ && kink_correct(d0, &sweeps) == -1) return Status::NumericalIssue;
    }
    info_.qp_iterations += sweeps;
    return st;
  }

  // QP with soft state bounds: a primal active-set method on the convex piecewise-quadratic
  // problem (the QP objective plus the L1 penalties of the linearized states, subject to the
  // linearized dynamics and the input box), monotone and finitely convergent (unlike the
  // semismooth Newton loop above, which can cycle on the strongly coupled position kinks).
  //   z^0: du = 0 on free inputs (u is in the box), the fixed inputs on their bounds, dx from the
  //        linearized dynamics; soft regimes from z^0 (inside / outside), no kink.
  //   repeat: z^ = Newton point of the working set (Riccati sweep + kink_correct);
  //           ratio test along z -> z^ (a free input reaching its bound, a soft component reaching
  //           a bound it must not cross in its regime); step; the blocking one joins the working
  //           set (input fixed / kink). At z = z^ the multipliers decide: all signs right ->
  //           optimal; else release the most violating one (fixed input -> free; kink -> outside
  //           if |mu| > rho, inside if mu has the wrong sign).
  // Iteration cap: max_qp_iterations plus two per soft slot and input (every change is one sweep).
  Status qp_solve_soft(const State& d0, const Stopwatch& watch) noexcept {
    const Ocp& o = *ocp_;
    int sweeps = 0;
    // Warm start: the Newton point of the previous working set (regimes, kinks with their
    // multipliers, fixed inputs; factorized by the caller) if it is feasible for that set.
    if (warm_soft_point(d0, &sweeps)) {
      for (int k = 0; k < N_; ++k) {
        zx_[k] = stages_[k].dx;
        zu_[k] = stages_[k].du;
      }
      zx_[N_] = term_.dx;
      return qp_soft_loop(d0, watch, sweeps);
    }
    // z^0
    State dx = d0;
    for (int k = 0; k < N_; ++k) {
      Stage& s = stages_[k];
      zx_[k] = dx;
      for (int j = 0; j < NU; ++j) zu_[k](j) = s.active[j] != 0 ? s.w(j) : 0.0;
      State xn = s.c;
      xn.noalias() += s.A.lazyProduct(dx);
      xn.noalias() += s.B.lazyProduct(zu_[k]);
      dx = xn;
    }
    zx_[N_] = dx;
    for (int k = 1; k <= N_; ++k)
      for (int i = 0; i < NX; ++i) {
        if (!(o.soft_weight(i) > 0.0)) {
          soft_reg_[k][i] = 0;
          continue;
        }
        const double xz = xs_[k](i) + zx_[k](i);
        set_soft(k, i, xz > o.soft_upper(i) ? 2 : (xz < o.soft_lower(i) ? -2 : 0));
      }
    if (!backward(N_ - 1)) return Status::NumericalIssue;
    return qp_soft_loop(d0, watch, sweeps);
  }

  // Newton point of the current working set, and whether it is feasible for it.
  bool warm_soft_point(const State& d0, int* sweeps) noexcept {
    const Ocp& o = *ocp_;
    const double tol = 1e-9;
    bool any = false;
    for (int k = 1; k <= N_ && !any; ++k)
      for (int i = 0; i < NX; ++i) any = any || soft_reg_[k][i] != 0;
    if (!any) return false;  // nothing to warm start (the cold start is as good)
    forward(d0);
    ++*sweeps;
    if (!term_.dx.allFinite()) return false;
    if (kink_correct(d0, sweeps) != -2) return false;
    for (int k = 0; k < N_; ++k)
      for (int j = 0; j < NU; ++j) {
        if (stages_[k].active[j] != 0) continue;
        const double u = us_[k](j) + stages_[k].du(j);
        if (u > o.u_max(j) + tol || u < o.u_min(j) - tol) return false;
      }
    for (int k = 1; k <= N_; ++k) {
      const State& dxh = k < N_ ? stages_[k].dx : term_.dx;
      for (int i = 0; i < NX; ++i) {
        if (!(o.soft_weight(i) > 0.0)) continue;
        const double x = xs_[k](i) + dxh(i);
        const std::int8_t r = soft_reg_[k][i];
        if (r == 0 && (x > o.soft_upper(i) + tol || x < o.soft_lower(i) - tol)) return false;
        if (r == 2 && x < o.soft_upper(i) - tol) return false;
        if (r == -2 && x > o.soft_lower(i) + tol) return false;
      }
    }
    return true;
  }

  Status qp_soft_loop(const State& d0, const Stopwatch& watch, int sweeps) noexcept {
    const Ocp& o = *ocp_;
    const double tol = settings_.bound_tolerance;
    int n_soft = 0;
    for (int i = 0; i < NX; ++i) n_soft += o.soft_weight(i) > 0.0;
    const int cap = settings_.max_qp_iterations + 2 * (n_soft * N_ + NU * N_);
    Status st = Status::MaxIterations;
    for (int it = 0; it < cap; ++it) {
      forward(d0);
      ++sweeps;
      if (!term_.dx.allFinite()) return Status::NumericalIssue;
      const int kc = kink_correct(d0, &sweeps);
      if (kc == -1) return Status::NumericalIssue;
      if (kc >= 0) {  // a dependent kink was released to its outside regime
        if (!backward(std::min(kc, N_ - 1))) return Status::NumericalIssue;
        continue;
      }
      // ratio test along z -> z^
      double alpha = 1.0;
      int bk = -1, bj = -1;
      bool b_soft = false;
      std::int8_t b_new = 0;
      for (int k = 0; k < N_; ++k) {
        const Stage& s = stages_[k];
        for (int j = 0; j < NU; ++j) {
          if (s.active[j] != 0) continue;
          const double uz = us_[k](j) + zu_[k](j), uh = us_[k](j) + s.du(j);
          double a = 2.0;
          std::int8_t nb = 0;
          if (uh > o.u_max(j) + tol) { a = (o.u_max(j) - uz) / (uh - uz); nb = 1; }
          else if (uh < o.u_min(j) - tol) { a = (o.u_min(j) - uz) / (uh - uz); nb = -1; }
          if (a < alpha) { alpha = std::max(a, 0.0); bk = k; bj = j; b_soft = false; b_new = nb; }
        }
      }
      for (int k = 1; k <= N_; ++k) {
        const State& dxh = k < N_ ? stages_[k].dx : term_.dx;
        for (int i = 0; i < NX; ++i) {
          const std::int8_t r = soft_reg_[k][i];
          if (!(o.soft_weight(i) > 0.0) || r == 1 || r == -1) continue;
          const double xz = xs_[k](i) + zx_[k](i), xh = xs_[k](i) + dxh(i);
          const double lo = o.soft_lower(i), hi = o.soft_upper(i);
          double a = 2.0;
          std::int8_t nb = 0;
          if (r == 0 && xh > hi + tol) { a = (hi - xz) / (xh - xz); nb = 1; }
          else if (r == 0 && xh < lo - tol) { a = (lo - xz) / (xh - xz); nb = -1; }
          else if (r == 2 && xh < hi - tol) { a = (xz - hi) / (xz - xh); nb = 1; }
          else if (r == -2 && xh > lo + tol) { a = (lo - xz) / (xh - xz); nb = -1; }
          if (a < alpha) { alpha = std::max(a, 0.0); bk = k; bj = i; b_soft = true; b_new = nb; }
        }
      }
      // step z += alpha (z^ - z)
      for (int k = 0; k < N_; ++k) {
        zx_[k] += alpha * (stages_[k].dx - zx_[k]);
        zu_[k] += alpha * (stages_[k].du - zu_[k]);
      }
      zx_[N_] += alpha * (term_.dx - zx_[N_]);
      if (bk >= 0) {  // blocked: the constraint joins the working set
        if (b_soft) {
          soft_reg_[bk][bj] = b_new;  // kink; its multiplier starts from the current slope
          zx_[bk](bj) = (b_new > 0 ? o.soft_upper(bj) : o.soft_lower(bj)) - xs_[bk](bj);
          if (!backward(std::min(bk, N_ - 1))) return Status::NumericalIssue;
        } else {
          set_active(bk, bj, b_new);
          zu_[bk](bj) = stages_[bk].w(bj);
          if (!backward(bk)) return Status::NumericalIssue;
        }
      } else {  // at the Newton point: multipliers
        double worst = 0.0;
        int wk = -1, wj = -1;
        bool w_soft = false;
        std::int8_t w_new = 0;
        for (int k = 0; k < N_; ++k) {
          const Stage& s = stages_[k];
          for (int j = 0; j < NU; ++j) {
            const double v = s.active[j] > 0 ? s.g(j) : (s.active[j] < 0 ? -s.g(j) : 0.0);
            if (v > tol && v > worst) { worst = v; wk = k; wj = j; w_soft = false; w_new = 0; }
          }
        }
        for (int k = 1; k <= N_; ++k) {
          const State& qe = k < N_ ? stages_[k].qe : term_.qe;
          for (int i = 0; i < NX; ++i) {
            const std::int8_t r = soft_reg_[k][i];
            if (r != 1 && r != -1) continue;
            const double rho = o.soft_weight(i), dtol = tol * (1.0 + rho);
            const double mu = r > 0 ? qe(i) : -qe(i);  // in [0, rho] when right
            double v = 0.0;
            std::int8_t nr = r;
            if (mu > rho + dtol) { v = (mu - rho) / (1.0 + rho); nr = static_cast<std::int8_t>(2 * r); }
            else if (mu < -dtol) { v = -mu / (1.0 + rho); nr = 0; }
            if (nr != r && v > worst) { worst = v; wk = k; wj = i; w_soft = true; w_new = nr; }
          }
        }
        if (wk < 0) {
          st = Status::Converged;
          break;
        }
        if (w_soft) {
          set_soft(wk, wj, w_new);
          if (!backward(std::min(wk, N_ - 1))) return Status::NumericalIssue;
        } else {
          set_active(wk, wj, 0);
          if (!backward(wk)) return Status::NumericalIssue;
        }
      }
      if (settings_.max_time_s > 0.0 && watch.elapsed_s() > settings_.max_time_s) {
        st = Status::Timeout;
        break;
      }
    }
    if (st != Status::Converged) {
      // return the last (feasible) iterate z as the step; duals of the last Newton point
      for (int k = 0; k < N_; ++k) {
        stages_[k].dx = zx_[k];
        stages_[k].du = zu_[k];
      }
      term_.dx = zx_[N_];
    }
    info_.qp_iterations += sweeps;
    return st;
  }

  // Soft regime change of (node k, component i); the linear term qe follows the regime (a new
  // kink keeps its current value as the starting multiplier: kink_correct computes it).
  void set_soft(int k, int i, std::int8_t next) noexcept {
    soft_reg_[k][i] = next;
    State& qe = k < N_ ? stages_[k].qe : term_.qe;
    const double rho = ocp_->soft_weight(i);
    if (next == 0) qe(i) = 0.0;
    else if (next == 2) qe(i) = rho;
    else if (next == -2) qe(i) = -rho;
  }

  // Impose the kink equalities x_k,i + dx_k,i = bound exactly on the current factorization:
  // dx(mu + dmu) = dx(mu) + S dmu with S_jl the response of kink j to a unit linear term at kink l
  // (detail::riccati_unit_response), S = -G H^-1 G^T (negative definite for independent kinks);
  // solve the small dense system by Cholesky of -S, add dmu to qe, one vector-exact re-solve
  // (backward from the highest kink node, forward). Returns -2 when done (or no kink), -1 on a
  // numerical failure, or the node whose kink was released (dependent on the others or on the fixed
  // inputs: e.g. a state the inputs cannot move), which is then given its outside regime.
  int kink_correct(const State& d0, int* sweeps) noexcept {
    const Ocp& o = *ocp_;
    int m = 0, top = 0;
    for (int k = 1; k <= N_; ++k)
      for (int i = 0; i < NX; ++i) {
        const std::int8_t r = soft_reg_[k][i];
        if (r != 1 && r != -1) continue;
        if (m >= m_max_) {  // more kinks than input degrees of freedom: release this one
          set_soft(k, i, static_cast<std::int8_t>(2 * r));
          return k;
        }
        cnode_[m] = k;
        ccomp_[m] = i;
        top = std::max(top, k);
        ++m;
      }
    if (m == 0) return -2;
    double* S = schur_.data();
    for (int l = 0; l < m; ++l) {
      double* col = S + static_cast<std::size_t>(l) * m;
      if (rate_)
        detail::riccati_unit_response<NZ, NU>(aug_.data(), N_, cnode_[l], ccomp_[l], kbuf_.data(),
                                              cnode_.data(), ccomp_.data(), m, col);
      else
        detail::riccati_unit_response<NX, NU>(stages_.data(), N_, cnode_[l], ccomp_[l], kbuf_.data(),
                                              cnode_.data(), ccomp_.data(), m, col);
    }
    // M = -(S + S^T) / 2 (column-major m x m), rhs = -(bound - x - dx)
    double scale = 0.0;
    for (int j = 0; j < m; ++j) {
      const int k = cnode_[j], i = ccomp_[j];
      const State& dx = k < N_ ? stages_[k].dx : term_.dx;
      const double bound = soft_reg_[k][i] > 0 ? o.soft_upper(i) : o.soft_lower(i);
      schur_rhs_[j] = -(bound - xs_[k](i) - dx(i));
      scale = std::max(scale, -S[static_cast<std::size_t>(j) * m + j]);
    }
    for (int l = 0; l < m; ++l)
      for (int j = l; j < m; ++j) {
        const double v = -0.5 * (S[static_cast<std::size_t>(l) * m + j] + S[static_cast<std::size_t>(j) * m + l]);
        S[static_cast<std::size_t>(l) * m + j] = v;
        S[static_cast<std::size_t>(j) * m + l] = v;
      }
    // in-place Cholesky (lower, column-major); a pivot below 1e-12 of the largest diagonal marks
    // a kink that cannot be imposed independently: release it
    for (int j = 0; j < m; ++j) {
      double d = S[static_cast<std::size_t>(j) * m + j];
      for (int q = 0; q < j; ++q) d -= S[static_cast<std::size_t>(q) * m + j] * S[static_cast<std::size_t>(q) * m + j];
      if (!(d > 1e-12 * scale) || !std::isfinite(d)) {
        if (!std::isfinite(d)) return -1;
        const int k = cnode_[j], i = ccomp_[j];
        set_soft(k, i, static_cast<std::int8_t>(2 * soft_reg_[k][i]));
        return k;
      }
      const double ljj = std::sqrt(d);
      S[static_cast<std::size_t>(j) * m + j] = ljj;
      for (int r = j + 1; r < m; ++r) {
        double v = S[static_cast<std::size_t>(j) * m + r];
        for (int q = 0; q < j; ++q) v -= S[static_cast<std::size_t>(q) * m + r] * S[static_cast<std::size_t>(q) * m + j];
        S[static_cast<std::size_t>(j) * m + r] = v / ljj;
      }
    }
    double* y = schur_rhs_.data();  // (-S) dmu = -(target - current): dmu = L^-T L^-1 rhs
    for (int j = 0; j < m; ++j) {
      double v = y[j];
      for (int q = 0; q < j; ++q) v -= S[static_cast<std::size_t>(q) * m + j] * y[q];
      y[j] = v / S[static_cast<std::size_t>(j) * m + j];
    }
    for (int j = m - 1; j >= 0; --j) {
      double v = y[j];
      for (int q = j + 1; q < m; ++q) v -= S[static_cast<std::size_t>(j) * m + q] * y[q];
      y[j] = v / S[static_cast<std::size_t>(j) * m + j];
    }
    for (int j = 0; j < m; ++j) {
      const int k = cnode_[j];
      State& qe = k < N_ ? stages_[k].qe : term_.qe;
      qe(ccomp_[j]) += y[j];
      if (!std::isfinite(qe(ccomp_[j]))) return -1;
    }
    if (!backward(std::min(top, N_ - 1))) return -1;
    forward(d0);
    ++*sweeps;
    if (!term_.dx.allFinite()) return -1;
    return -2;
  }

  // Soft regimes and multipliers of the NLP point consistent with the current OCP weights:
  // outside regimes carry +-rho, inside 0, kinks their last multiplier; unweighted components 0.
  void sync_soft_multipliers() noexcept {
    const Ocp& o = *ocp_;
    for (int k = 1; k <= N_; ++k)
      for (int i = 0; i < NX; ++i) {
        const double rho = o.soft_weight(i);
        std::int8_t& r = soft_reg_[k][i];
        if (!(rho > 0.0)) r = 0;
        if (r == 0) gamma_[k](i) = 0.0;
        else if (r == 2) gamma_[k](i) = rho;
        else if (r == -2) gamma_[k](i) = -rho;
        else gamma_[k](i) = std::clamp(gamma_[k](i), r > 0 ? 0.0 : -rho, r > 0 ? rho : 0.0);
      }
  }

  // NLP optimality of the soft terms at x with multiplier g: the natural residual
  // |x - prox_phi(x + g)| of g in the subdifferential of phi = rho max(0, lo - x, x - hi)
  // (zero iff the inclusion holds), and the sign/size condition |g| <= rho.
  double soft_residual(const State& x, const State& g) const noexcept {
    const Ocp& o = *ocp_;
    double res = 0.0;
    for (int i = 0; i < NX; ++i) {
      const double rho = o.soft_weight(i);
      if (!(rho > 0.0)) continue;
      const double y = x(i) + g(i), lo = o.soft_lower(i), hi = o.soft_upper(i);
      double pr = y;  // prox of the L1 penalty at y (lo < hi)
      if (y > hi + rho) pr = y - rho;
      else if (y >= hi) pr = hi;
      else if (y < lo - rho) pr = y + rho;
      else if (y <= lo) pr = lo;
      res = std::max(res, std::abs(x(i) - pr));
    }
    return res;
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
    // A's structure (detail/fast_step.hpp): position columns are unit vectors, attitude rows
    // (and the rate rows of the augmented A, all zero) are diagonal
    if (!rate_) return detail::riccati_backward<NX, NU, 3, 6>(stages_.data(), term_, N_, from);
    const int f = std::min(from, N_ - 1);
    for (int k = 0; k <= f; ++k) {
      for (int j = 0; j < NU; ++j) aug_[k].active[j] = stages_[k].active[j];
      aug_[k].w = stages_[k].w;
      aug_[k].qe.template head<NX>() = stages_[k].qe;
    }
    term_aug_.qe.template head<NX>() = term_.qe;
    return detail::riccati_backward<NZ, NU, 3, 6>(aug_.data(), term_aug_, N_, from);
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
    if (soft_) {
      int kinks = 0;
      for (int k = 1; k <= N_; ++k) {
        gamma_[k] = k < N_ ? stages_[k].qe : term_.qe;
        for (int i = 0; i < NX; ++i) kinks += soft_reg_[k][i] == 1 || soft_reg_[k][i] == -1;
      }
      info_.soft_kinks = kinks;
    } else {
      for (auto& g : gamma_) g.setZero();
    }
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
  bool soft_ = false;  // soft state bounds on at the last linearization
  using SoftRegimes = std::array<std::int8_t, NX>;
  std::vector<State> gamma_;            // soft-bound multipliers (subgradients) per node
  std::vector<SoftRegimes> soft_reg_;   // soft regimes per node (node 0 unused)
  int m_max_ = 0;                       // capacity of the kink system
  std::vector<int> cnode_, ccomp_;
  std::vector<double> schur_, schur_rhs_;
  std::vector<Input> kbuf_;
  std::vector<State> zx_;  // primal iterate of the soft-bound QP (dx, du)
  std::vector<Input> zu_;
  detail::StepConstants step_consts_;
  RtiInfo info_;
  double kkt_ = 0.0;
  bool initialized_ = false, prepared_ = false, fed_back_ = false;
};

}  // namespace flytrap::nmpc
