#pragma once
#if !defined(FLYTRAP_HAS_IPOPT)
#error "link flytrap::ipopt to use this header"
#endif
// The NMPC tracking OCP (flytrap/control/tracking_ocp.hpp) solved by Ipopt, as a sparse NLP in
// multiple-shooting form. Used as an oracle for our RtiSolver and as the "general-purpose NLP
// solver" reference in bench/bench_nmpc.cpp (BM_IpoptSqpEquivalent/N).
//
// API (setup once, solve many times; the Ipopt application object and the TNLP are reused):
//
//   flytrap::nmpc::TrackingOcp ocp(20, 0.1);                 // fill references, bounds, params
//   flytrap::nmpc::IpoptSettings s;                          // tol 1e-10, print_level 0, ...
//   flytrap::nmpc::IpoptOcpSolver ipopt(ocp, s);             // allocates everything here
//   const flytrap::nmpc::RtiInfo& info = ipopt.solve(x0);   // cold: x_k = x0, feed-forward u_k
//   ipopt.solve(x0, rti.states(), rti.inputs());             // primal warm start (any plan)
//   ipopt.solve(x0, xs, us, /*use_last_duals=*/true);        // primal-dual warm start
//   if (!info) { info.status; info.message.c_str(); }        // info.u: finite command, in the box
//   info.{iterations, cost, residual, solve_time_s, active_bounds}
//   ipopt.states(), ipopt.inputs()          // the plan x_0..x_N, u_0..u_{N-1} (as RtiSolver)
//   ipopt.multipliers(), ipopt.soft_multiplier_upper(k, a), ...   // duals of the last solve
//
// Benchmark helpers (bench/bench_nmpc.cpp, BM_IpoptSqpEquivalent/N): see ipopt_sqp_equivalent()
// at the end of this header.
//
// `ocp` is held by reference: its references, parameters, weights and bounds may change between
// solves; its horizon and the set of soft-bounded state components are fixed at construction
// (a change gives Status::InvalidInput, "rebuild the solver").
//
// The NLP (n variables, m constraints), z = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N, s]:
//
//   min  sum_k 1/2 ||h(x_k,u_k) - y_k||^2_W + 1/2 ||x_N[0:6] - y_N||^2_{P_N}
//        + sum_k 1/2 ||u_k - u_{k-1}||^2_{Rd} + sum_{k=1..N} sum_{i soft} rho_i s_{k,i}
//   s.t. x_0 - x0 = 0                                    (NX rows)
//        phi(x_k, u_k, w_k) - x_{k+1} = 0,  k < N        (N NX rows, Jacobian [A_k B_k -I])
//        x_{k,i} - s_{k,i} <= hi_i,  x_{k,i} + s_{k,i} >= lo_i,  s_{k,i} >= 0   (soft bounds)
//        u_min <= u_k <= u_max
//
// With the slacks, the exact L1 penalty of TrackingOcp::cost becomes smooth: at the optimum
// s_{k,i} = max(0, lo_i - x_{k,i}, x_{k,i} - hi_i), so the NLP cost equals TrackingOcp::cost.
// A_k, B_k are the exact sensitivities of the discrete model (QuadrotorModel::step); the Jacobian
// pattern is block sparse (dense 9x9 and 9x3 blocks plus identities): 9 + N (81 + 27 + 9) + 4 N S
// nonzeros for S soft-bounded components.
//
// Hessian: Gauss-Newton, H = sum_k J_k^T W J_k (J_k = d h / d(x_k, u_k), 12 x 12 per stage, dense
// lower triangle) + P_N + the rate penalty's block tridiagonal part. The GN Hessian does not
// change the KKT point (only the rate of convergence): on tracking problems the residuals are
// small and Ipopt still converges in a handful of iterations. The exact Hessian would need second
// derivatives of the RK4 map, which the model does not provide; `IpoptHessian::LimitedMemory`
// switches to Ipopt's L-BFGS instead.
//
// Result: RtiInfo (flytrap/control/rti_solver.hpp), the type RtiSolver returns: SolveInfo plus the
// command u (always finite, in the box), active_bounds and safe_command (true on failure, when u
// is the previous plan's first input or hover); iterations are Ipopt's iterations. `residual`
// is the KKT residual of the NLP at the returned point, max of
//   primal infeasibility ||c(z)||_inf (dynamics and x_0; soft rows by their violation) and
//   stationarity ||grad f + J^T lambda - z_L + z_U||_inf,
// evaluated by this backend from the final iterate and multipliers (Ipopt's scaled error is not
// used). Status: Converged (Solve_Succeeded), MaxIterations, Timeout (max_cpu_time),
// Infeasible, NumericalIssue (restoration failed, NaN in evaluation, too-small steps), or
// InvalidInput (checked before calling Ipopt: NaN state or guess, bad OCP, bad settings).
// Ipopt prints nothing (print_level 0, banner suppressed).

#include <coin/IpIpoptApplication.hpp>
#include <coin/IpSolveStatistics.hpp>
#include <coin/IpTNLP.hpp>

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


enum class IpoptHessian { GaussNewton, LimitedMemory };

/// Ipopt options used by IpoptOcpSolver. Defaults: tight tolerances (the backend is an oracle).
struct IpoptSettings {
  double tol = 1e-9;               ///< Ipopt "tol" (its scaled overall NLP error)
  double constr_viol_tol = 1e-9;   ///< Ipopt "constr_viol_tol" (absolute, unscaled)
  double dual_inf_tol = 1e-8;      ///< Ipopt "dual_inf_tol" (absolute, unscaled)
  double compl_inf_tol = 1e-9;     ///< Ipopt "compl_inf_tol"
  int max_iterations = 500;        ///< Ipopt "max_iter"
  double max_cpu_time_s = 60.0;    ///< Ipopt "max_cpu_time" -> Status::Timeout
  IpoptHessian hessian = IpoptHessian::GaussNewton;
  /// Warm start settings used when duals are supplied (use_last_duals): Ipopt's
  /// warm_start_init_point with small bound pushes and this initial barrier parameter.
  double warm_start_mu = 1e-6;
  double warm_start_bound_push = 1e-9;
  /// Initial barrier parameter for starts without duals (Ipopt's default is 0.1).
  double mu_init = 1e-1;

  [[nodiscard]] Result validate() const noexcept {
    if (auto r = first_error({check_positive(tol, "tol"), check_positive(constr_viol_tol, "constr_viol_tol"),
                              check_positive(dual_inf_tol, "dual_inf_tol"),
                              check_positive(compl_inf_tol, "compl_inf_tol"),
                              check_positive(max_cpu_time_s, "max_cpu_time_s"),
                              check_positive(warm_start_mu, "warm_start_mu"),
                              check_positive(warm_start_bound_push, "warm_start_bound_push"),
                              check_positive(mu_init, "mu_init")});
        !r)
      return r;
    if (max_iterations < 0)
      return Result::error(Status::InvalidInput, "max_iterations must be >= 0 (got %d)", max_iterations);
    return Result::success();
  }
};

namespace detail {

/// Index bookkeeping of the multiple-shooting NLP (see the header comment).
struct OcpLayout {
  static constexpr int NX = TrackingOcp::NX, NU = TrackingOcp::NU;
  static constexpr int NZ = NX + NU;
  int N = 0;                 ///< horizon
  int S = 0;                 ///< number of soft-bounded state components
  int soft_index[NX] = {};   ///< their state indices
  int n_traj = 0, n_slack = 0, n = 0, m_eq = 0, m = 0, nnz_jac = 0, nnz_hess = 0;

  explicit OcpLayout(const TrackingOcp& ocp) {
    N = ocp.horizon() > 0 ? ocp.horizon() : 0;
    for (int i = 0; i < NX; ++i)
      if (ocp.soft_weight(i) > 0.0) soft_index[S++] = i;
    n_traj = N * NZ + NX;
    n_slack = N * S;
    n = n_traj + n_slack;
    m_eq = (N + 1) * NX;
    m = m_eq + 2 * n_slack;
    nnz_jac = NX + N * (NX * NX + NX * NU + NX) + 4 * n_slack;
    nnz_hess = N * (NZ * (NZ + 1) / 2) + 21 + (N > 0 ? (N - 1) * NU : 0);
  }
  bool same_soft_pattern(const TrackingOcp& ocp) const noexcept {
    int c = 0;
    for (int i = 0; i < NX; ++i)
      if (ocp.soft_weight(i) > 0.0) {
        if (c >= S || soft_index[c] != i) return false;
        ++c;
      }
    return c == S;
  }
  int x(int k) const noexcept { return k * NZ; }
  int u(int k) const noexcept { return k * NZ + NX; }
  int slack(int k, int a) const noexcept { return n_traj + (k - 1) * S + a; }  // k in 1..N
  int dyn_row(int k) const noexcept { return NX * (k + 1); }                   // phi_k - x_{k+1}
  int soft_row(int k, int a) const noexcept { return m_eq + 2 * ((k - 1) * S + a); }

  template <typename I>
  void jacobian_structure(I* row, I* col) const {
    int e = 0;
    for (int i = 0; i < NX; ++i) row[e] = i, col[e++] = x(0) + i;
    for (int k = 0; k < N; ++k) {
      const int r0 = dyn_row(k);
      for (int c = 0; c < NX; ++c)
        for (int r = 0; r < NX; ++r) row[e] = r0 + r, col[e++] = x(k) + c;
      for (int c = 0; c < NU; ++c)
        for (int r = 0; r < NX; ++r) row[e] = r0 + r, col[e++] = u(k) + c;
      for (int r = 0; r < NX; ++r) row[e] = r0 + r, col[e++] = x(k + 1) + r;
    }
    for (int k = 1; k <= N; ++k)
      for (int a = 0; a < S; ++a) {
        const int r = soft_row(k, a), xi = x(k) + soft_index[a], si = slack(k, a);
        row[e] = r, col[e++] = xi;
        row[e] = r, col[e++] = si;
        row[e] = r + 1, col[e++] = xi;
        row[e] = r + 1, col[e++] = si;
      }
  }

  /// Lower triangle: per stage the dense 12 x 12 block of (x_k, u_k), the terminal 6 x 6 block
  /// of x_N[0:6], the rate penalty's (u_k, u_{k-1}) diagonal couplings.
  template <typename I>
  void hessian_structure(I* row, I* col) const {
    int e = 0;
    for (int k = 0; k < N; ++k)
      for (int i = 0; i < NZ; ++i)
        for (int j = 0; j <= i; ++j) row[e] = x(k) + i, col[e++] = x(k) + j;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j <= i; ++j) row[e] = x(N) + i, col[e++] = x(N) + j;
    for (int k = 1; k < N; ++k)
      for (int j = 0; j < NU; ++j) row[e] = u(k) + j, col[e++] = u(k - 1) + j;
  }
};

/// NLP objective at z (equals TrackingOcp::cost when the slacks are at their minimum).
inline double nlp_cost(const TrackingOcp& ocp, const OcpLayout& L, const double* z) {
  using State = TrackingOcp::State;
  using Input = TrackingOcp::Input;
  double f = 0.0;
  for (int k = 0; k < L.N; ++k) {
    const State xk = Eigen::Map<const State>(z + L.x(k));
    const Input uk = Eigen::Map<const Input>(z + L.u(k));
    const TrackingOcp::StageRef r = ocp.stage_residual(k, xk, uk);
    f += 0.5 * r.dot(ocp.stage_weight.cwiseProduct(r));
    const Input du = uk - (k == 0 ? ocp.u_prev : Input(Eigen::Map<const Input>(z + L.u(k - 1))));
    f += 0.5 * du.dot(ocp.rate_weight.cwiseProduct(du));
  }
  const TrackingOcp::TerminalRef rN = ocp.terminal_residual(Eigen::Map<const State>(z + L.x(L.N)));
  f += 0.5 * rN.dot(ocp.terminal_weight * rN);
  for (int k = 1; k <= L.N; ++k)
    for (int a = 0; a < L.S; ++a) f += ocp.soft_weight(L.soft_index[a]) * z[L.slack(k, a)];
  return f;
}

/// Gradient of nlp_cost (n entries).
inline void nlp_gradient(const TrackingOcp& ocp, const OcpLayout& L, const double* z, double* g) {
  using State = TrackingOcp::State;
  using Input = TrackingOcp::Input;
  constexpr int NX = TrackingOcp::NX, NU = TrackingOcp::NU, NY = TrackingOcp::NY;
  std::fill(g, g + L.n, 0.0);
  Eigen::Matrix<double, NY, NX> jx;
  Eigen::Matrix<double, NY, NU> ju;
  for (int k = 0; k < L.N; ++k) {
    const State xk = Eigen::Map<const State>(z + L.x(k));
    const Input uk = Eigen::Map<const Input>(z + L.u(k));
    const TrackingOcp::StageRef r = ocp.stage_residual(k, xk, uk, &jx, &ju);
    const TrackingOcp::StageRef wr = ocp.stage_weight.cwiseProduct(r);
    Eigen::Map<State>(g + L.x(k)) += jx.transpose() * wr;
    Eigen::Map<Input>(g + L.u(k)) += ju.transpose() * wr;
    const Input du = uk - (k == 0 ? ocp.u_prev : Input(Eigen::Map<const Input>(z + L.u(k - 1))));
    const Input rdu = ocp.rate_weight.cwiseProduct(du);
    Eigen::Map<Input>(g + L.u(k)) += rdu;
    if (k > 0) Eigen::Map<Input>(g + L.u(k - 1)) -= rdu;
  }
  const TrackingOcp::TerminalRef rN = ocp.terminal_residual(Eigen::Map<const State>(z + L.x(L.N)));
  Eigen::Map<Eigen::Matrix<double, 6, 1>>(g + L.x(L.N)) += ocp.terminal_weight * rN;
  for (int k = 1; k <= L.N; ++k)
    for (int a = 0; a < L.S; ++a) g[L.slack(k, a)] = ocp.soft_weight(L.soft_index[a]);
}

/// Gauss-Newton Hessian values in the order of OcpLayout::hessian_structure, times obj_factor.
inline void gauss_newton_hessian_values(const TrackingOcp& ocp, const OcpLayout& L, const double* z,
                                        double obj_factor, double* values) {
  using State = TrackingOcp::State;
  using Input = TrackingOcp::Input;
  constexpr int NX = TrackingOcp::NX, NU = TrackingOcp::NU, NY = TrackingOcp::NY;
  constexpr int NZ = NX + NU;
  Eigen::Matrix<double, NY, NZ> J;
  Eigen::Matrix<double, NY, NX> jx;
  Eigen::Matrix<double, NY, NU> ju;
  Eigen::Matrix<double, NZ, NZ> H;
  int e = 0;
  for (int k = 0; k < L.N; ++k) {
    ocp.stage_residual(k, State(Eigen::Map<const State>(z + L.x(k))),
                       Input(Eigen::Map<const Input>(z + L.u(k))), &jx, &ju);
    J << jx, ju;
    H.noalias() = J.transpose() * ocp.stage_weight.asDiagonal() * J;
    // rate penalty: u_k appears in (u_k - u_{k-1}) and, for k < N-1, in (u_{k+1} - u_k)
    H.diagonal().tail<NU>() += ocp.rate_weight;
    if (k + 1 < L.N) H.diagonal().tail<NU>() += ocp.rate_weight;
    for (int i = 0; i < NZ; ++i)
      for (int j = 0; j <= i; ++j) values[e++] = obj_factor * H(i, j);
  }
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j <= i; ++j) values[e++] = obj_factor * ocp.terminal_weight(i, j);
  for (int k = 1; k < L.N; ++k)
    for (int j = 0; j < NU; ++j) values[e++] = -obj_factor * ocp.rate_weight(j);
}

/// The TNLP adapter. Owns the NLP-side buffers; the solver fills x0, the guess and the duals.
class OcpTnlp final : public Ipopt::TNLP {
 public:
  using Index = Ipopt::Index;
  using Number = Ipopt::Number;
  static constexpr int NX = TrackingOcp::NX, NU = TrackingOcp::NU, NY = TrackingOcp::NY;
  static constexpr int NZ = NX + NU;  // stride of one (x_k, u_k) block

  explicit OcpTnlp(const TrackingOcp& ocp) : ocp_(ocp), layout_(ocp) {
    const int n = layout_.n, m = layout_.m;
    z_guess_.assign(static_cast<std::size_t>(n), 0.0);
    z_sol_.assign(static_cast<std::size_t>(n), 0.0);
    zl_.assign(static_cast<std::size_t>(n), 0.0);
    zu_.assign(static_cast<std::size_t>(n), 0.0);
    lambda_.assign(static_cast<std::size_t>(m), 0.0);
    g_sol_.assign(static_cast<std::size_t>(m), 0.0);
    A_.resize(static_cast<std::size_t>(layout_.N));
    B_.resize(static_cast<std::size_t>(layout_.N));
    xnext_.resize(static_cast<std::size_t>(layout_.N));
    grad_.assign(static_cast<std::size_t>(n), 0.0);
    jac_.assign(static_cast<std::size_t>(layout_.nnz_jac), 0.0);
  }

  const OcpLayout& layout() const noexcept { return layout_; }
  TrackingOcp::State x0 = TrackingOcp::State::Zero();
  bool have_duals = false;  ///< zl_, zu_, lambda_ hold a usable dual guess

  std::vector<double>& guess() noexcept { return z_guess_; }
  const std::vector<double>& solution() const noexcept { return z_sol_; }
  const std::vector<double>& lambda() const noexcept { return lambda_; }
  const std::vector<double>& z_lower() const noexcept { return zl_; }
  const std::vector<double>& z_upper() const noexcept { return zu_; }
  Ipopt::SolverReturn last_return = Ipopt::UNASSIGNED;
  double final_cost = 0.0;
  double last_stat = 0.0, last_prim = 0.0;  ///< the two parts of kkt_residual()

  // ---- TNLP -----------------------------------------------------------------------------------
  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac, Index& nnz_h, IndexStyleEnum& style) override {
    n = layout_.n;
    m = layout_.m;
    nnz_jac = layout_.nnz_jac;
    nnz_h = layout_.nnz_hess;
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* xl, Number* xu, Index m, Number* gl, Number* gu) override {
    constexpr double inf = 1e20;
    for (Index i = 0; i < n; ++i) {
      xl[i] = -inf;
      xu[i] = inf;
    }
    const int N = layout_.N;
    for (int k = 0; k < N; ++k)
      for (int j = 0; j < NU; ++j) {
        xl[layout_.u(k) + j] = ocp_.u_min(j);
        xu[layout_.u(k) + j] = ocp_.u_max(j);
      }
    for (int q = 0; q < layout_.n_slack; ++q) xl[layout_.n_traj + q] = 0.0;
    for (Index r = 0; r < layout_.m_eq; ++r) gl[r] = gu[r] = 0.0;
    for (int k = 1; k <= N; ++k)
      for (int a = 0; a < layout_.S; ++a) {
        const int i = layout_.soft_index[a];
        const int r = layout_.soft_row(k, a);
        const double lo = ocp_.soft_lower(i), hi = ocp_.soft_upper(i);
        gl[r] = -inf;  // x - s <= hi
        gu[r] = std::isfinite(hi) ? hi : inf;
        gl[r + 1] = std::isfinite(lo) ? lo : -inf;  // x + s >= lo
        gu[r + 1] = inf;
      }
    (void)m;
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* z_L, Number* z_U,
                          Index m, bool init_lambda, Number* lambda) override {
    if (init_x) std::copy(z_guess_.begin(), z_guess_.end(), x);
    if (init_z) {
      if (!have_duals) return false;
      std::copy(zl_.begin(), zl_.end(), z_L);
      std::copy(zu_.begin(), zu_.end(), z_U);
    }
    if (init_lambda) {
      if (!have_duals) return false;
      std::copy(lambda_.begin(), lambda_.end(), lambda);
    }
    (void)n;
    (void)m;
    return true;
  }

  bool eval_f(Index, const Number* z, bool, Number& f) override {
    f = nlp_cost(ocp_, layout_, z);
    return std::isfinite(f);
  }

  bool eval_grad_f(Index, const Number* z, bool, Number* g) override {
    nlp_gradient(ocp_, layout_, z, g);
    return true;
  }

  bool eval_g(Index, const Number* z, bool new_x, Index, Number* g) override {
    if (new_x || !lin_valid_) linearize(z);
    const int N = layout_.N;
    Eigen::Map<const TrackingOcp::State> x0v(z + layout_.x(0));
    Eigen::Map<TrackingOcp::State> g0(g);
    g0 = x0v - x0;
    for (int k = 0; k < N; ++k)
      Eigen::Map<TrackingOcp::State>(g + layout_.dyn_row(k)) =
          xnext_[k] - Eigen::Map<const TrackingOcp::State>(z + layout_.x(k + 1));
    for (int k = 1; k <= N; ++k)
      for (int a = 0; a < layout_.S; ++a) {
        const int r = layout_.soft_row(k, a);
        const double xi = z[layout_.x(k) + layout_.soft_index[a]];
        const double s = z[layout_.slack(k, a)];
        g[r] = xi - s;
        g[r + 1] = xi + s;
      }
    return eval_ok_;
  }

  bool eval_jac_g(Index, const Number* z, bool new_x, Index, Index nele, Index* iRow, Index* jCol,
                  Number* values) override {
    if (values == nullptr) {
      layout_.jacobian_structure(iRow, jCol);
      return true;
    }
    if (new_x || !lin_valid_) linearize(z);
    int e = 0;
    for (int i = 0; i < NX; ++i) values[e++] = 1.0;
    for (int k = 0; k < layout_.N; ++k) {
      for (int c = 0; c < NX; ++c)
        for (int r = 0; r < NX; ++r) values[e++] = A_[k](r, c);
      for (int c = 0; c < NU; ++c)
        for (int r = 0; r < NX; ++r) values[e++] = B_[k](r, c);
      for (int r = 0; r < NX; ++r) values[e++] = -1.0;
    }
    for (int q = 0; q < layout_.n_slack; ++q) {
      values[e++] = 1.0;   // x in row a
      values[e++] = -1.0;  // s in row a
      values[e++] = 1.0;   // x in row b
      values[e++] = 1.0;   // s in row b
    }
    (void)nele;
    return eval_ok_;
  }

  bool eval_h(Index, const Number* z, bool, Number obj_factor, Index, const Number*, bool, Index,
              Index* iRow, Index* jCol, Number* values) override {
    if (values == nullptr) {
      layout_.hessian_structure(iRow, jCol);
      return true;
    }
    gauss_newton_hessian_values(ocp_, layout_, z, obj_factor, values);
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* z, const Number* z_L,
                         const Number* z_U, Index m, const Number* g, const Number* lambda,
                         Number obj_value, const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    last_return = status;
    std::copy(z, z + n, z_sol_.begin());
    std::copy(z_L, z_L + n, zl_.begin());
    std::copy(z_U, z_U + n, zu_.begin());
    std::copy(lambda, lambda + m, lambda_.begin());
    std::copy(g, g + m, g_sol_.begin());
    final_cost = obj_value;
  }

  /// KKT residual of the NLP at the stored solution and multipliers (see the header comment).
  double kkt_residual() {
    const double* z = z_sol_.data();
    linearize(z);
    const int n = layout_.n;
    nlp_gradient(ocp_, layout_, z, grad_.data());
    // grad_L = grad f + J^T lambda - z_L + z_U
    std::vector<double>& gl = grad_;
    for (int i = 0; i < n; ++i) gl[i] += -zl_[i] + zu_[i];
    const double* lam = lambda_.data();
    for (int i = 0; i < NX; ++i) gl[layout_.x(0) + i] += lam[i];
    for (int k = 0; k < layout_.N; ++k) {
      Eigen::Map<const TrackingOcp::State> lk(lam + layout_.dyn_row(k));
      Eigen::Map<TrackingOcp::State>(gl.data() + layout_.x(k)) += A_[k].transpose() * lk;
      Eigen::Map<TrackingOcp::Input>(gl.data() + layout_.u(k)) += B_[k].transpose() * lk;
      Eigen::Map<TrackingOcp::State>(gl.data() + layout_.x(k + 1)) -= lk;
    }
    for (int k = 1; k <= layout_.N; ++k)
      for (int a = 0; a < layout_.S; ++a) {
        const int r = layout_.soft_row(k, a);
        gl[layout_.x(k) + layout_.soft_index[a]] += lam[r] + lam[r + 1];
        gl[layout_.slack(k, a)] += -lam[r] + lam[r + 1];
      }
    double stat = 0.0;
    for (int i = 0; i < n; ++i) stat = std::max(stat, std::abs(gl[i]));
    // primal: equality rows and the violation of the soft rows and of the bounds
    double prim = 0.0;
    Eigen::Map<const TrackingOcp::State> x0v(z + layout_.x(0));
    prim = (x0v - x0).cwiseAbs().maxCoeff();
    for (int k = 0; k < layout_.N; ++k)
      prim = std::max(prim, (xnext_[k] - Eigen::Map<const TrackingOcp::State>(z + layout_.x(k + 1)))
                                .cwiseAbs()
                                .maxCoeff());
    for (int k = 1; k <= layout_.N; ++k)
      for (int a = 0; a < layout_.S; ++a) {
        const int i = layout_.soft_index[a];
        const double xi = z[layout_.x(k) + i], s = z[layout_.slack(k, a)];
        prim = std::max({prim, xi - s - ocp_.soft_upper(i), ocp_.soft_lower(i) - xi - s, -s});
      }
    for (int k = 0; k < layout_.N; ++k)
      for (int j = 0; j < NU; ++j) {
        const double u = z[layout_.u(k) + j];
        prim = std::max({prim, ocp_.u_min(j) - u, u - ocp_.u_max(j)});
      }
    last_stat = stat; last_prim = prim;
    if (!std::isfinite(stat) || !std::isfinite(prim)) return INFINITY;
    return std::max(stat, prim);
  }

  void invalidate() noexcept { lin_valid_ = false; }

 private:
  void linearize(const Number* z) {
    eval_ok_ = true;
    for (int k = 0; k < layout_.N; ++k) {
      Eigen::Map<const TrackingOcp::State> xk(z + layout_.x(k));
      Eigen::Map<const TrackingOcp::Input> uk(z + layout_.u(k));
      xnext_[k] = ocp_.model.step(xk, uk, ocp_.params(k), ocp_.dt, &A_[k], &B_[k]);
      if (!xnext_[k].allFinite()) eval_ok_ = false;
    }
    lin_valid_ = true;
  }

  const TrackingOcp& ocp_;
  OcpLayout layout_;
  std::vector<double> z_guess_, z_sol_, zl_, zu_, lambda_, g_sol_, grad_, jac_;
  std::vector<TrackingOcp::Model::MatXX> A_;
  std::vector<TrackingOcp::Model::MatXU> B_;
  std::vector<TrackingOcp::State> xnext_;
  bool lin_valid_ = false;
  bool eval_ok_ = true;
};

}  // namespace detail

/// Ipopt on the multiple-shooting NLP of the header comment. Same result type (RtiInfo) and plan
/// accessors (states(), inputs()) as RtiSolver.
class IpoptOcpSolver {
 public:
  using State = TrackingOcp::State;
  using Input = TrackingOcp::Input;
  static constexpr int NX = TrackingOcp::NX, NU = TrackingOcp::NU;

  /// Setup: sizes every buffer for ocp.horizon() and the soft components with weight > 0,
  /// creates and initializes the Ipopt application with `settings`. Invalid settings or OCP are
  /// reported by the first solve().
  explicit IpoptOcpSolver(const TrackingOcp& ocp, const IpoptSettings& settings = {})
      : ocp_(ocp), settings_(settings), setup_status_(settings.validate()) {
    nlp_ = new detail::OcpTnlp(ocp);
    N_ = nlp_->layout().N;
    xs_.assign(static_cast<std::size_t>(N_ + 1), State::Zero());
    us_.assign(static_cast<std::size_t>(N_ > 0 ? N_ : 1), Input::Zero());
    guess_x_.assign(static_cast<std::size_t>(N_ + 1), State::Zero());
    guess_u_.assign(static_cast<std::size_t>(N_ > 0 ? N_ : 1), Input::Zero());
    app_ = IpoptApplicationFactory();
    auto opts = app_->Options();
    opts->SetIntegerValue("print_level", 0);
    opts->SetStringValue("sb", "yes");
    opts->SetStringValue("print_user_options", "no");
    opts->SetIntegerValue("acceptable_iter", 0);  // never stop at the "acceptable" level
    // No bound relaxation: the returned point satisfies the input box exactly, so the KKT
    // residual evaluated here is the one of the original problem.
    opts->SetNumericValue("bound_relax_factor", 0.0);
    if (setup_status_) apply_settings();
    if (setup_status_) {
      const Ipopt::ApplicationReturnStatus st = app_->Initialize();
      if (st != Ipopt::Solve_Succeeded)
        setup_status_ = Result::error(Status::NotReady, "Ipopt failed to initialize (%d)", static_cast<int>(st));
    }
  }

  const IpoptSettings& settings() const noexcept { return settings_; }
  /// Change the settings (validated here and at the next solve).
  void set_settings(const IpoptSettings& s) {
    settings_ = s;
    setup_status_ = s.validate();
    if (setup_status_) apply_settings();
  }
  int horizon() const noexcept { return N_; }

  /// Cold start: x_k = x0, u_k = the node's feed-forward input clipped to the box.
  const RtiInfo& solve(const State& x0) {
    if (N_ < 1 || ocp_.horizon() != N_) return solve(x0, guess_x_.data(), guess_u_.data(), false);
    for (int k = 0; k <= N_; ++k) guess_x_[k] = x0;
    for (int k = 0; k < N_; ++k) {
      const Input u = ocp_.reference_input(k);
      guess_u_[k] = u.allFinite() ? u.cwiseMax(ocp_.u_min).cwiseMin(ocp_.u_max) : ocp_.model.hover_input();
    }
    return solve(x0, guess_x_.data(), guess_u_.data(), false);
  }

  /// Warm start from a primal guess xs[0..N], us[0..N-1] (e.g. RtiSolver's states()/inputs());
  /// with `use_last_duals` the multipliers of this object's previous solve are the dual guess
  /// (Ipopt's warm_start_init_point). Slacks start at the guess's violation.
  const RtiInfo& solve(const State& x0, const State* xs, const Input* us, bool use_last_duals = false) {
    Stopwatch clock;
    info_ = RtiInfo{};
    if (!setup_status_) return fail(setup_status_, clock);
    if (N_ < 1) return fail(Result::error(Status::InvalidInput, "horizon N must be >= 1 (got %d)", N_), clock);
    if (ocp_.horizon() != N_)
      return fail(Result::error(Status::InvalidInput, "OCP horizon changed (%d -> %d): rebuild the solver", N_,
                                ocp_.horizon()), clock);
    if (Result r = ocp_.validate(); !r) return fail(r, clock);
    if (!nlp_->layout().same_soft_pattern(ocp_))
      return fail(Result::error(Status::InvalidInput, "OCP soft-bound components changed: rebuild the solver"), clock);
    if (Result r = check_finite(x0, "x0"); !r) return fail(r, clock);
    if (xs == nullptr || us == nullptr) return fail(Result::error(Status::InvalidInput, "null guess"), clock);
    for (int k = 0; k <= N_; ++k)
      if (!xs[k].allFinite()) return fail(Result::error(Status::InvalidInput, "guess xs[%d] is not finite", k), clock);
    for (int k = 0; k < N_; ++k)
      if (!us[k].allFinite()) return fail(Result::error(Status::InvalidInput, "guess us[%d] is not finite", k), clock);

    const detail::OcpLayout& L = nlp_->layout();
    std::vector<double>& z = nlp_->guess();
    for (int k = 0; k <= N_; ++k) {
      Eigen::Map<State> zx(z.data() + L.x(k));
      zx = xs[k];
    }
    for (int k = 0; k < N_; ++k) {
      Eigen::Map<Input> zu(z.data() + L.u(k));
      zu = us[k].cwiseMax(ocp_.u_min).cwiseMin(ocp_.u_max);
    }
    for (int k = 1; k <= N_; ++k)
      for (int a = 0; a < L.S; ++a) {
        const int i = L.soft_index[a];
        z[L.slack(k, a)] = std::max({0.0, ocp_.soft_lower(i) - xs[k](i), xs[k](i) - ocp_.soft_upper(i)});
      }
    nlp_->x0 = x0;
    nlp_->invalidate();
    const bool warm = use_last_duals && nlp_->have_duals;
    auto opts = app_->Options();
    opts->SetStringValue("warm_start_init_point", warm ? "yes" : "no");
    opts->SetNumericValue("mu_init", warm ? settings_.warm_start_mu : settings_.mu_init);

    Ipopt::ApplicationReturnStatus st = Ipopt::Internal_Error;
    try {
      st = app_->OptimizeTNLP(nlp_);
    } catch (...) {
      nlp_->have_duals = false;
      return fail(Result::error(Status::NumericalIssue, "Ipopt threw an exception"), clock);
    }
    info_.iterations = Ipopt::IsValid(app_->Statistics()) ? app_->Statistics()->IterationCount() : 0;
    const std::vector<double>& zs = nlp_->solution();
    bool finite = true;
    for (int k = 0; k <= N_; ++k) {
      xs_[k] = Eigen::Map<const State>(zs.data() + L.x(k));
      finite = finite && xs_[k].allFinite();
    }
    for (int k = 0; k < N_; ++k) {
      us_[k] = Eigen::Map<const Input>(zs.data() + L.u(k));
      finite = finite && us_[k].allFinite();
    }
    map_status(st, info_);
    if (!finite) {
      nlp_->have_duals = false;
      return fail(Result::error(Status::NumericalIssue, "Ipopt returned a non-finite iterate (code %d)",
                                static_cast<int>(st)), clock);
    }
    nlp_->have_duals = usable(info_.status);
    info_.cost = ocp_.cost(xs_.data(), us_.data());
    info_.residual = nlp_->kkt_residual();
    info_.u = us_[0].cwiseMax(ocp_.u_min).cwiseMin(ocp_.u_max);
    info_.active_bounds = count_active();
    last_plan_ok_ = usable(info_.status);
    info_.solve_time_s = clock.elapsed_s();
    return info_;
  }

  // ---- the plan and its multipliers (last solve) -----------------------------------------------
  const RtiInfo& info() const noexcept { return info_; }
  const State& state(int k) const { return xs_[k]; }
  const Input& input(int k) const { return us_[k]; }
  const State* states() const { return xs_.data(); }
  const Input* inputs() const { return us_.data(); }
  /// KKT residual of the last solve (max of stationarity and primal infeasibility, see the header).
  double kkt_residual() const noexcept { return info_.residual; }
  double stationarity() const noexcept { return nlp_->last_stat; }
  double primal_infeasibility() const noexcept { return nlp_->last_prim; }
  /// Equality and soft-row multipliers (m, Ipopt's convention L = f + lambda^T c): rows
  /// layout().dyn_row(k) .. +NX are the multiplier of phi_k - x_{k+1} = 0 (= -costate of x_{k+1}
  /// in the RtiSolver convention up to sign; see docs/control-backends.md).
  const std::vector<double>& multipliers() const noexcept { return nlp_->lambda(); }
  /// Bound multipliers z_L, z_U (n, >= 0).
  const std::vector<double>& bound_multipliers_lower() const noexcept { return nlp_->z_lower(); }
  const std::vector<double>& bound_multipliers_upper() const noexcept { return nlp_->z_upper(); }
  /// Soft-bound multiplier of node k (1..N), soft slot a: mu_hi of x - s <= hi and mu_lo of
  /// x + s >= lo, both >= 0 at a KKT point and mu_hi + mu_lo <= rho.
  double soft_multiplier_upper(int k, int a) const { return nlp_->lambda()[nlp_->layout().soft_row(k, a)]; }
  double soft_multiplier_lower(int k, int a) const { return -nlp_->lambda()[nlp_->layout().soft_row(k, a) + 1]; }
  /// NLP index bookkeeping (variables, rows, soft slots).
  const detail::OcpLayout& layout() const noexcept { return nlp_->layout(); }

 private:
  void apply_settings() {
    auto opts = app_->Options();
    opts->SetNumericValue("tol", settings_.tol);
    opts->SetNumericValue("constr_viol_tol", settings_.constr_viol_tol);
    opts->SetNumericValue("dual_inf_tol", settings_.dual_inf_tol);
    opts->SetNumericValue("compl_inf_tol", settings_.compl_inf_tol);
    opts->SetIntegerValue("max_iter", settings_.max_iterations);
    opts->SetNumericValue("max_cpu_time", settings_.max_cpu_time_s);
    opts->SetStringValue("hessian_approximation",
                         settings_.hessian == IpoptHessian::GaussNewton ? "exact" : "limited-memory");
    opts->SetNumericValue("warm_start_bound_push", settings_.warm_start_bound_push);
    opts->SetNumericValue("warm_start_mult_bound_push", settings_.warm_start_bound_push);
    opts->SetNumericValue("warm_start_slack_bound_push", settings_.warm_start_bound_push);
  }

  static void map_status(Ipopt::ApplicationReturnStatus st, SolveInfo& info) {
    using A = Ipopt::ApplicationReturnStatus;
    switch (st) {
      case A::Solve_Succeeded:
        info.set(Result::success());
        info.status = Status::Converged;
        break;
      case A::Solved_To_Acceptable_Level:
        info.set(Result::error(Status::MaxIterations, "Ipopt stopped at the acceptable level"));
        break;
      case A::Maximum_Iterations_Exceeded:
        info.set(Result::error(Status::MaxIterations, "Ipopt: maximum iterations exceeded"));
        break;
      case A::Maximum_CpuTime_Exceeded:
        info.set(Result::error(Status::Timeout, "Ipopt: maximum CPU time exceeded"));
        break;
      case A::Infeasible_Problem_Detected:
        info.set(Result::error(Status::Infeasible, "Ipopt: infeasible problem detected"));
        break;
      case A::Invalid_Number_Detected:
        info.set(Result::error(Status::NumericalIssue, "Ipopt: invalid number in an evaluation"));
        break;
      default:
        info.set(Result::error(Status::NumericalIssue, "Ipopt failed (return code %d)", static_cast<int>(st)));
        break;
    }
  }

  int count_active() const {
    int c = 0;
    for (int k = 0; k < N_; ++k)
      for (int j = 0; j < NU; ++j)
        c += (us_[k](j) <= ocp_.u_min(j) + 1e-9 || us_[k](j) >= ocp_.u_max(j) - 1e-9);
    return c;
  }

  // Failure: status + message, and a finite command inside the box (the first input of the
  // previous plan when it is finite, else hover); the plan is reset to hold the command.
  const RtiInfo& fail(const Result& r, const Stopwatch& clock) {
    info_ = RtiInfo{};
    info_.set(r);
    info_.u = safe_command();
    info_.safe_command = true;
    last_plan_ok_ = false;
    info_.solve_time_s = clock.elapsed_s();
    return info_;
  }
  Input safe_command() const {
    if (last_plan_ok_ && N_ >= 1 && us_[0].allFinite()) return clamp(us_[0]);
    Input u = ocp_.model.hover_input();
    const auto& w = ocp_.params(0);
    if (w.allFinite() && w(3) > 1e-3) u = ocp_.model.hover_input(w);
    return clamp(u);
  }
  Input clamp(Input u) const {
    for (int j = 0; j < NU; ++j) {
      if (std::isfinite(ocp_.u_min(j))) u(j) = std::max(u(j), ocp_.u_min(j));
      if (std::isfinite(ocp_.u_max(j))) u(j) = std::min(u(j), ocp_.u_max(j));
      if (!std::isfinite(u(j))) u(j) = 0.0;
    }
    return u;
  }

  const TrackingOcp& ocp_;
  IpoptSettings settings_;
  Result setup_status_;
  int N_ = 0;
  Ipopt::SmartPtr<detail::OcpTnlp> nlp_;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app_;
  RtiInfo info_;
  std::vector<State> xs_, guess_x_;
  std::vector<Input> us_, guess_u_;
  bool last_plan_ok_ = false;
};

// ---- benchmark helpers (bench/bench_nmpc.cpp: BM_IpoptSqpEquivalent/N) --------------------------
//
//   // fixture: the same TrackingOcp, x0 and warm start (xs_warm, us_warm) as BM_NmpcSqpWarm/N
//   flytrap::nmpc::IpoptOcpSolver ipopt(ocp, flytrap::nmpc::ipopt_settings_for_kkt(1e-9));
//   for (auto _ : state) {
//     const auto& info = flytrap::nmpc::ipopt_sqp_equivalent(ipopt, x0, xs_warm, us_warm);
//     benchmark::DoNotOptimize(info.u);
//   }
//   state.counters["iterations"] = ipopt.info().iterations;
//   state.counters["kkt"] = ipopt.info().residual;   // same definition as RtiSolver's
//
// Ipopt restarts its barrier from the primal guess each call (mu_init 1e-1, the usual choice for
// a primal-only warm start); pass use_last_duals to ipopt.solve for a primal-dual warm start.

/// Ipopt settings that stop at the KKT tolerance our SQP uses (its `kkt_tolerance`, inf-norm of
/// stationarity and constraint violation): tol, constr_viol_tol, dual_inf_tol and compl_inf_tol
/// all set to `kkt_tolerance`.
inline IpoptSettings ipopt_settings_for_kkt(double kkt_tolerance) {
  IpoptSettings s;
  s.tol = kkt_tolerance;
  s.constr_viol_tol = kkt_tolerance;
  s.dual_inf_tol = kkt_tolerance;
  s.compl_inf_tol = kkt_tolerance;
  return s;
}

/// One BM_IpoptSqpEquivalent iteration: Ipopt from the primal warm start (xs[0..N], us[0..N-1])
/// that our SQP starts from. Returns the RtiInfo of the solve (status, iterations, residual).
inline const RtiInfo& ipopt_sqp_equivalent(IpoptOcpSolver& solver, const TrackingOcp::State& x0,
                                           const TrackingOcp::State* xs, const TrackingOcp::Input* us) {
  return solver.solve(x0, xs, us, /*use_last_duals=*/false);
}

}  // namespace flytrap::nmpc
