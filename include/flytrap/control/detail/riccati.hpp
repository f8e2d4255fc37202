#pragma once
// Riccati recursion for the multiple-shooting QP of one Gauss-Newton iteration, with some input
// components fixed (the active bounds of the primal-dual active-set method in rti_solver.hpp):
//
//   min  sum_k 1/2 [dx;du]^T [Q S^T; S R] [dx;du] + q^T dx + r^T du  + 1/2 dx_N^T Q_N dx_N + q_N^T dx_N
//   s.t. dx_0 = d0,  dx_{k+1} = A_k dx_k + B_k du_k + c_k,  du_k,j = w_k,j  for j in the fixed set F_k.
//
// Backward (cost-to-go V_k(dx) = 1/2 dx^T P_k dx + p_k^T dx + const, P_N = Q_N, p_N = q_N):
//   Huu = R + B^T P B, Hux = S + B^T P A, Hxx = Q + A^T P A,  e = P c + p,
//   hu = r + B^T e, hx = q + A^T e.
//   Free components f: du_f = -(Huu_ff)^-1 (Hux_f dx + hu_f + Huu_fF w_F); fixed: du_F = w_F.
//   So du = K dx + k with K_F = 0, k_F = w_F, and for this (optimal, given F) affine policy
//   P_k = Hxx + K^T Hux + Hux^T K + K^T Huu K,  p_k = hx + K^T hu + Hux^T k + K^T Huu k.
// Forward: dx_0 = d0, du_k = K_k dx_k + k_k, dx_{k+1} = A dx + B du + c; costates
//   lambda_k = P_k dx_k + p_k, and the input gradient g_k = Huu du + Hux dx + hu (zero on free
//   components; minus the bound multiplier on fixed ones).
// Cost per stage O(NX^3); no allocation (fixed-size Eigen types on preallocated stage storage).

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace flytrap::nmpc::detail {

template <int NX, int NU>
struct RiccatiStage {
  using MatXX = Eigen::Matrix<double, NX, NX>;
  using MatXU = Eigen::Matrix<double, NX, NU>;
  using MatUX = Eigen::Matrix<double, NU, NX>;
  using MatUU = Eigen::Matrix<double, NU, NU>;
  using VecX = Eigen::Matrix<double, NX, 1>;
  using VecU = Eigen::Matrix<double, NU, 1>;
  // QP data of the stage (filled by the linearization)
  MatXX A, Q;
  MatXU B;
  MatUX S;
  MatUU R;
  VecX c, q;
  VecU r;
  // active set: 0 free, +1 at upper bound, -1 at lower bound; w = value of du on fixed components
  std::int8_t active[NU] = {};
  VecU w = VecU::Zero();
  // factorization
  MatXX P;  // cost-to-go at this node (P_k)
  VecX p;
  MatUU Huu;
  MatUX Hux, K;
  VecU hu, k;
  // solution
  VecX dx, lambda;
  VecU du, g;
};

/// Terminal node data: Q_N, q_N, and the solution at N.
template <int NX>
struct RiccatiTerminal {
  Eigen::Matrix<double, NX, NX> Q, P;
  Eigen::Matrix<double, NX, 1> q, p, dx, lambda;
};

/// Backward sweep over stages [0, from] (stages above `from` keep their factorization).
/// Returns false if a reduced Huu is not positive definite (numerical issue).
template <int NX, int NU>
bool riccati_backward(RiccatiStage<NX, NU>* st, RiccatiTerminal<NX>& term, int N, int from) {
  using MatXX = Eigen::Matrix<double, NX, NX>;
  using MatXU = Eigen::Matrix<double, NX, NU>;
  using MatUU = Eigen::Matrix<double, NU, NU>;
  using MatUX = Eigen::Matrix<double, NU, NX>;
  using VecX = Eigen::Matrix<double, NX, 1>;
  using VecU = Eigen::Matrix<double, NU, 1>;
  if (from >= N) from = N - 1;
  for (int kk = from; kk >= 0; --kk) {
    RiccatiStage<NX, NU>& s = st[kk];
    const MatXX& Pn = (kk == N - 1) ? term.P : st[kk + 1].P;
    const VecX& pn = (kk == N - 1) ? term.p : st[kk + 1].p;
    MatXX PA;
    PA.noalias() = Pn * s.A;
    MatXU PB;
    PB.noalias() = Pn * s.B;
    VecX e = pn;
    e.noalias() += Pn * s.c;
    s.Huu = s.R;
    s.Huu.noalias() += s.B.transpose() * PB;
    s.Hux = s.S;
    s.Hux.noalias() += s.B.transpose() * PA;
    MatXX Hxx = s.Q;
    Hxx.noalias() += s.A.transpose() * PA;
    s.hu = s.r;
    s.hu.noalias() += s.B.transpose() * e;
    VecX hx = s.q;
    hx.noalias() += s.A.transpose() * e;
    // Reduced system on the free components: M = Huu with fixed rows/columns replaced by identity.
    MatUU M = s.Huu;
    MatUX rhsK = -s.Hux;
    VecU rhsk = -s.hu;
    bool any_fixed = false;
    for (int j = 0; j < NU; ++j)
      if (s.active[j] != 0) {
        any_fixed = true;
        rhsk.noalias() -= s.Huu.col(j) * s.w(j);
      }
    if (any_fixed)
      for (int j = 0; j < NU; ++j)
        if (s.active[j] != 0) {
          M.row(j).setZero();
          M.col(j).setZero();
          M(j, j) = 1.0;
          rhsK.row(j).setZero();
          rhsk(j) = s.w(j);
        }
    const Eigen::LLT<MatUU> llt(M);
    if (llt.info() != Eigen::Success) return false;
    s.K = llt.solve(rhsK);
    s.k = llt.solve(rhsk);
    // P_k = Hxx + K^T Hux + Hux^T K + K^T Huu K  (general affine-policy form; exact for any F)
    MatUX HuuK;
    HuuK.noalias() = s.Huu * s.K;
    MatUX T = s.Hux + HuuK;  // Hux + Huu K
    MatXX Pk = Hxx;
    Pk.noalias() += s.Hux.transpose() * s.K;
    Pk.noalias() += s.K.transpose() * T;
    s.P = 0.5 * (Pk + Pk.transpose());
    // p_k = hx + K^T hu + Hux^T k + K^T Huu k
    VecU Huuk;
    Huuk.noalias() = s.Huu * s.k;
    s.p = hx;
    s.p.noalias() += s.K.transpose() * (s.hu + Huuk);
    s.p.noalias() += s.Hux.transpose() * s.k;
    if (!s.P.allFinite() || !s.p.allFinite()) return false;
  }
  return true;
}

/// Forward sweep from dx_0 = d0: fills dx, du, lambda and the input gradient g of every stage.
template <int NX, int NU>
void riccati_forward(RiccatiStage<NX, NU>* st, RiccatiTerminal<NX>& term, int N,
                     const Eigen::Matrix<double, NX, 1>& d0) {
  Eigen::Matrix<double, NX, 1> dx = d0;
  for (int kk = 0; kk < N; ++kk) {
    RiccatiStage<NX, NU>& s = st[kk];
    s.dx = dx;
    s.du = s.k;
    s.du.noalias() += s.K * dx;
    for (int j = 0; j < NU; ++j)
      if (s.active[j] != 0) s.du(j) = s.w(j);  // exact on the fixed components
    s.lambda = s.p;
    s.lambda.noalias() += s.P * dx;
    s.g = s.hu;
    s.g.noalias() += s.Huu * s.du;
    s.g.noalias() += s.Hux * dx;
    Eigen::Matrix<double, NX, 1> xn = s.c;
    xn.noalias() += s.A * dx;
    xn.noalias() += s.B * s.du;
    dx = xn;
  }
  term.dx = dx;
  term.lambda = term.p;
  term.lambda.noalias() += term.P * dx;
}

}  // namespace flytrap::nmpc::detail
