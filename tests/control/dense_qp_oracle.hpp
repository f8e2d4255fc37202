#pragma once
// Dense KKT oracle of the QP of one Gauss-Newton iteration of nmpc::RtiSolver, shared by the
// QP and soft-bound tests. Independent of the solver's Riccati / active-set code: it reads only
// the OCP (rate and soft-bound data) and the solver's linearization (stage data A, B, c, Q, S, R,
// q, r, the terminal Q, q, the point x_k, u_k) and its final working set (the fixed inputs and
// the soft regimes), assembles the QP in the stacked primal z = [dx_0..N, du_0..N-1] and solves
//     [H E^T] [z]   [-g]
//     [E  0 ] [y] = [ e]
// by full-pivot LU, the working set imposed as equalities:
//   cost:        stage and terminal quadratics, plus the input-rate penalty
//                1/2 ||u_k + du_k - u_{k-1} - du_{k-1}||^2_Rd (u_{-1} = ocp.u_prev, du_{-1} = 0),
//                whose coupling blocks between du_k and du_{k-1} the oracle builds itself;
//   equalities:  dx_0 = d0; dx_{k+1} = A_k dx_k + B_k du_k + c_k; du_k,j = w_k,j on fixed inputs.
// Soft state bounds (exact L1 penalties), a separate extension (add_soft_slopes, add_kink_rows):
// outside regimes (+-2) add their slope +-rho to the gradient of dx_k,i; kinks (+-1) are
// equalities dx_k,i = bound - x_k,i. Without soft bounds all regimes are 0 and these add nothing.
// Row order of y: dynamics (NX (N + 1)), fixed inputs (k, j), kinks (k, i).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cstdlib>

#include "flytrap/control/rti_solver.hpp"

namespace flytrap::test {

struct DenseQpSolution {
  Eigen::VectorXd z;  // primal [dx_0..N, du_0..N-1]
  Eigen::VectorXd y;  // multipliers of the equality rows (order above)
  int fixed_inputs = 0, kinks = 0, outside = 0;
  int kink_row = 0;  // first kink row in y
  double residual = 0.0;  // max |K sol - rhs|
  /// Multipliers of the kink rows, in order (k, i).
  Eigen::VectorXd kink_mu() const { return y.segment(kink_row, kinks); }
};

namespace dense_qp_detail {

constexpr int NX = nmpc::RtiSolver::State::RowsAtCompileTime;
constexpr int NU = nmpc::RtiSolver::Input::RowsAtCompileTime;

// Stage and terminal quadratics of the tracking cost plus the input-rate penalty.
inline void add_tracking_cost(const nmpc::RtiSolver& s, const nmpc::TrackingOcp& ocp, Eigen::MatrixXd& H,
                              Eigen::VectorXd& g) {
  const int N = s.horizon(), nxz = NX * (N + 1);
  auto xi = [&](int k) { return NX * k; };
  auto ui = [&](int k) { return nxz + NU * k; };
  for (int k = 0; k < N; ++k) {
    const auto& st = s.qp_stage(k);
    H.block(xi(k), xi(k), NX, NX) = st.Q;
    H.block(ui(k), ui(k), NU, NU) = st.R;
    H.block(ui(k), xi(k), NU, NX) = st.S;
    H.block(xi(k), ui(k), NX, NU) = st.S.transpose();
    g.segment(xi(k), NX) = st.q;
    g.segment(ui(k), NU) = st.r;
  }
  // input-rate penalty 1/2 ||u_k + du_k - u_{k-1} - du_{k-1}||^2_Rd, u_{-1} = ocp.u_prev (du_{-1} = 0)
  const Eigen::Matrix<double, NU, NU> Rd = ocp.rate_weight.asDiagonal();
  for (int k = 0; k < N; ++k) {
    const Eigen::Matrix<double, NU, 1> d = s.input(k) - (k == 0 ? ocp.u_prev : s.input(k - 1));
    H.block(ui(k), ui(k), NU, NU) += Rd;
    g.segment(ui(k), NU) += Rd * d;
    if (k > 0) {
      H.block(ui(k - 1), ui(k - 1), NU, NU) += Rd;
      H.block(ui(k), ui(k - 1), NU, NU) -= Rd;
      H.block(ui(k - 1), ui(k), NU, NU) -= Rd;
      g.segment(ui(k - 1), NU) -= Rd * d;
    }
  }
  H.block(xi(N), xi(N), NX, NX) = s.qp_terminal().Q;
  g.segment(xi(N), NX) = s.qp_terminal().q;
}

// Initial-state and dynamics rows (0 .. NX (N + 1) - 1), then the fixed-input rows from row r.
// Returns the next free row.
inline int add_dynamics_and_fixed_inputs(const nmpc::RtiSolver& s, const nmpc::RtiSolver::State& d0,
                                         Eigen::MatrixXd& E, Eigen::VectorXd& e) {
  const int N = s.horizon(), nxz = NX * (N + 1);
  auto xi = [&](int k) { return NX * k; };
  auto ui = [&](int k) { return nxz + NU * k; };
  E.block(0, 0, NX, NX).setIdentity();
  e.head(NX) = d0;
  for (int k = 0; k < N; ++k) {
    const auto& st = s.qp_stage(k);
    const int r = NX * (k + 1);
    E.block(r, xi(k + 1), NX, NX).setIdentity();
    E.block(r, xi(k), NX, NX) = -st.A;
    E.block(r, ui(k), NX, NU) = -st.B;
    e.segment(r, NX) = st.c;
  }
  int r = NX * (N + 1);
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < NU; ++j)
      if (s.qp_stage(k).active[j] != 0) {
        E(r, ui(k) + j) = 1.0;
        e(r++) = s.qp_stage(k).w(j);
      }
  return r;
}

// ---- soft state bounds (L1) extension ----------------------------------------------------------
// Outside regimes: the linear term +-rho dx_k,i of the penalty.
inline void add_soft_slopes(const nmpc::RtiSolver& s, const nmpc::TrackingOcp& ocp, Eigen::VectorXd& g) {
  for (int k = 1; k <= s.horizon(); ++k)
    for (int i = 0; i < NX; ++i) {
      const int r = s.soft_regime(k, i);
      if (r == 2) g(NX * k + i) += ocp.soft_weight(i);
      if (r == -2) g(NX * k + i) -= ocp.soft_weight(i);
    }
}

// Kinks: x_k,i + dx_k,i held at the bound, rows from r (order k, i). Returns the next free row.
inline int add_kink_rows(const nmpc::RtiSolver& s, const nmpc::TrackingOcp& ocp, int r, Eigen::MatrixXd& E,
                         Eigen::VectorXd& e) {
  for (int k = 1; k <= s.horizon(); ++k)
    for (int i = 0; i < NX; ++i) {
      const int reg = s.soft_regime(k, i);
      if (std::abs(reg) != 1) continue;
      E(r, NX * k + i) = 1.0;
      e(r++) = (reg > 0 ? ocp.soft_upper(i) : ocp.soft_lower(i)) - s.state(k)(i);
    }
  return r;
}

}  // namespace dense_qp_detail

/// Dense KKT solve of the QP the solver last solved (solve_qp), with its final input active set
/// and soft regimes imposed. Asserts (gtest) that the dense system is solved to 1e-8.
inline DenseQpSolution dense_qp_solve(const nmpc::RtiSolver& s, const nmpc::TrackingOcp& ocp,
                                      const nmpc::RtiSolver::State& d0) {
  using namespace dense_qp_detail;
  const int N = s.horizon();
  const int nxz = NX * (N + 1), nz = nxz + NU * N;
  DenseQpSolution out;
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < NU; ++j) out.fixed_inputs += s.qp_stage(k).active[j] != 0;
  for (int k = 1; k <= N; ++k)
    for (int i = 0; i < NX; ++i) {
      out.kinks += std::abs(s.soft_regime(k, i)) == 1;
      out.outside += std::abs(s.soft_regime(k, i)) == 2;
    }
  const int ne = NX * (N + 1) + out.fixed_inputs + out.kinks;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(nz, nz), E = Eigen::MatrixXd::Zero(ne, nz);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(nz), e = Eigen::VectorXd::Zero(ne);
  add_tracking_cost(s, ocp, H, g);
  add_soft_slopes(s, ocp, g);
  out.kink_row = add_dynamics_and_fixed_inputs(s, d0, E, e);
  const int rows = add_kink_rows(s, ocp, out.kink_row, E, e);
  EXPECT_EQ(rows, ne);
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(nz + ne, nz + ne);
  K.topLeftCorner(nz, nz) = H;
  K.topRightCorner(nz, ne) = E.transpose();
  K.bottomLeftCorner(ne, nz) = E;
  Eigen::VectorXd rhs(nz + ne);
  rhs << -g, e;
  const Eigen::VectorXd sol = K.fullPivLu().solve(rhs);
  out.residual = (K * sol - rhs).cwiseAbs().maxCoeff();
  EXPECT_LT(out.residual, 1e-8);
  out.z = sol.head(nz);
  out.y = sol.tail(ne);
  return out;
}

/// Largest deviation of the solver's QP primal (dx_0..N, du_0..N-1) from the oracle's, relative
/// to max(1, max |du|).
inline double relative_primal_error(const nmpc::RtiSolver& s, const DenseQpSolution& dq) {
  using dense_qp_detail::NU;
  using dense_qp_detail::NX;
  const int N = s.horizon(), nxz = NX * (N + 1);
  double err = 0.0, scale = 1.0;
  for (int k = 0; k < N; ++k) {
    err = std::max(err, (s.qp_stage(k).dx - dq.z.segment(NX * k, NX)).cwiseAbs().maxCoeff());
    err = std::max(err, (s.qp_stage(k).du - dq.z.segment(nxz + NU * k, NU)).cwiseAbs().maxCoeff());
    scale = std::max(scale, s.qp_stage(k).du.cwiseAbs().maxCoeff());
  }
  err = std::max(err, (s.qp_terminal().dx - dq.z.segment(NX * N, NX)).cwiseAbs().maxCoeff());
  return err / scale;
}

}  // namespace flytrap::test
