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
  // QP data of the stage (filled by the linearization). Every member is zero-initialized so that
  // copies of a fresh stage never read indeterminate values (-Wmaybe-uninitialized).
  MatXX A = MatXX::Zero(), Q = MatXX::Zero();
  MatXU B = MatXU::Zero();
  MatUX S = MatUX::Zero();
  MatUU R = MatUU::Zero();
  VecX c = VecX::Zero(), q = VecX::Zero();
  VecU r = VecU::Zero();
  // extra linear term on dx (the soft-bound L1 slopes and kink multipliers; zero without soft bounds)
  VecX qe = VecX::Zero();
  // active set: 0 free, +1 at upper bound, -1 at lower bound; w = value of du on fixed components
  std::int8_t active[NU] = {};
  VecU w = VecU::Zero();
  // factorization
  MatXX P = MatXX::Zero();  // cost-to-go at this node (P_k)
  VecX p = VecX::Zero();
  MatUU Huu = MatUU::Zero();
  MatUU L = MatUU::Identity();  // Cholesky factor (lower) of the reduced Huu (identity on fixed rows / columns)
  MatUX Hux = MatUX::Zero(), K = MatUX::Zero();
  VecU hu = VecU::Zero(), k = VecU::Zero();
  // solution
  VecX dx = VecX::Zero(), lambda = VecX::Zero();
  VecU du = VecU::Zero(), g = VecU::Zero();
};

/// Terminal node data: Q_N, q_N, and the solution at N.
template <int NX>
struct RiccatiTerminal {
  Eigen::Matrix<double, NX, NX> Q = Eigen::Matrix<double, NX, NX>::Zero(), P = Q;
  Eigen::Matrix<double, NX, 1> q = Eigen::Matrix<double, NX, 1>::Zero(), p = q, dx = q, lambda = q;
  Eigen::Matrix<double, NX, 1> qe = Eigen::Matrix<double, NX, 1>::Zero();  ///< extra linear term
};

/// In-place Cholesky factor (lower triangle) of a small fixed-size SPD matrix; false if not PD.
template <int NU>
inline bool small_cholesky(Eigen::Matrix<double, NU, NU>& L) noexcept {
  for (int j = 0; j < NU; ++j) {
    double djj = L(j, j);
    for (int m = 0; m < j; ++m) djj -= L(j, m) * L(j, m);
    if (!(djj > 0.0)) return false;
    const double ljj = std::sqrt(djj);
    L(j, j) = ljj;
    for (int i = j + 1; i < NU; ++i) {
      double lij = L(i, j);
      for (int m = 0; m < j; ++m) lij -= L(i, m) * L(j, m);
      L(i, j) = lij / ljj;
    }
  }
  return true;
}

/// X := L^-1 X (forward substitution, L lower from small_cholesky), X with NU rows.
template <int NU, typename Derived>
inline void small_lower_solve(const Eigen::Matrix<double, NU, NU>& L, Eigen::MatrixBase<Derived>& X) noexcept {
  for (int i = 0; i < NU; ++i) {
    for (int m = 0; m < i; ++m) X.row(i) -= L(i, m) * X.row(m);
    X.row(i) /= L(i, i);
  }
}

/// X := L^-T X (back substitution).
template <int NU, typename Derived>
inline void small_upper_solve(const Eigen::Matrix<double, NU, NU>& L, Eigen::MatrixBase<Derived>& X) noexcept {
  for (int i = NU - 1; i >= 0; --i) {
    for (int m = i + 1; m < NU; ++m) X.row(i) -= L(m, i) * X.row(m);
    X.row(i) /= L(i, i);
  }
}

/// Backward sweep over stages [0, from] (stages above `from` keep their factorization).
/// Returns false if a reduced Huu is not positive definite (numerical issue).
///
/// Implementation notes (speed; same mathematics as the header comment): every product is a
/// fixed-size coefficient-based (lazy) product, so no GEMM kernel, packing or blocking runs for
/// these 9..12-sized matrices; the reduced Huu is factorized by an unrolled Cholesky
/// L L^T = M, and with Y = L^-1 (-rhsK) (zero on the fixed rows),
///   K = -L^-T Y  and  P_k = Hxx + Hux^T K = Hxx - Y^T Y,
/// because K^T (Hux + Huu K) = 0 for the optimal policy (its free rows vanish, K's fixed rows are
/// zero), so the affine-policy form of the header reduces to this symmetric update.
///
/// Optional structure of A (exact zeros the caller guarantees; defaults: dense): the first LI
/// columns of A are the unit vectors e_0..e_{LI-1}, and the rows from DF on are diagonal
/// (A(r, c) = 0 for r >= DF, c != r). The quadrotor's A (position columns: identity; attitude
/// rows: the exponential response) has LI = 3, DF = 6, and so has the rate-augmented one. The
/// two NX^3 products P A and A^T (P A) then cost NX (NX - LI) DF each.
template <int NX, int NU, int LI = 0, int DF = NX>
bool riccati_backward(RiccatiStage<NX, NU>* st, RiccatiTerminal<NX>& term, int N, int from) {
  static_assert(LI >= 0 && LI <= DF && DF <= NX, "structure: 0 <= LI <= DF <= NX");
  constexpr int NR = NX - LI;  // columns of A that are not unit vectors
  using MatXX = Eigen::Matrix<double, NX, NX>;
  using MatXU = Eigen::Matrix<double, NX, NU>;
  using MatUU = Eigen::Matrix<double, NU, NU>;
  using MatUX = Eigen::Matrix<double, NU, NX>;
  using VecX = Eigen::Matrix<double, NX, 1>;
  using VecU = Eigen::Matrix<double, NU, 1>;
  if (from >= N) from = N - 1;
  if (from == N - 1) term.p = term.q + term.qe;
  for (int kk = from; kk >= 0; --kk) {
    RiccatiStage<NX, NU>& s = st[kk];
    const MatXX& Pn = (kk == N - 1) ? term.P : st[kk + 1].P;
    const VecX& pn = (kk == N - 1) ? term.p : st[kk + 1].p;
    MatXX PA;
    if constexpr (LI == 0 && DF == NX) {
      PA.noalias() = Pn.lazyProduct(s.A);
    } else {
      PA.template leftCols<LI>() = Pn.template leftCols<LI>();
      PA.template rightCols<NR>().noalias() =
          Pn.template leftCols<DF>().lazyProduct(s.A.template block<DF, NR>(0, LI));
      for (int r = DF; r < NX; ++r) PA.col(r) += Pn.col(r) * s.A(r, r);
    }
    MatXU PB;
    PB.noalias() = Pn.lazyProduct(s.B);
    VecX e = pn;
    e.noalias() += Pn.lazyProduct(s.c);
    s.Huu = s.R;
    s.Huu.noalias() += s.B.transpose().lazyProduct(PB);
    s.Hux = s.S;
    s.Hux.noalias() += s.B.transpose().lazyProduct(PA);
    MatXX Hxx = s.Q;
    if constexpr (LI == 0 && DF == NX) {
      Hxx.noalias() += s.A.transpose().lazyProduct(PA);
    } else {
      Hxx.template topRows<LI>() += PA.template topRows<LI>();
      Hxx.template bottomRows<NR>().noalias() +=
          s.A.template block<DF, NR>(0, LI).transpose().lazyProduct(PA.template topRows<DF>());
      for (int r = DF; r < NX; ++r) Hxx.row(r) += s.A(r, r) * PA.row(r);
    }
    s.hu = s.r;
    s.hu.noalias() += s.B.transpose().lazyProduct(e);
    VecX hx = s.q + s.qe;
    hx.noalias() += s.A.transpose().lazyProduct(e);
    // Reduced system on the free components: M = Huu with fixed rows/columns replaced by identity.
    MatUU M = s.Huu;
    MatUX Y = s.Hux;  // becomes L^-1 Hux (fixed rows zero)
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
          Y.row(j).setZero();
          rhsk(j) = s.w(j);
        }
    if (!small_cholesky<NU>(M)) return false;
    small_lower_solve<NU>(M, Y);
    small_lower_solve<NU>(M, rhsk);
    s.K = -Y;
    small_upper_solve<NU>(M, s.K);
    small_upper_solve<NU>(M, rhsk);
    s.k = rhsk;
    s.L = M;
    MatXX Pk = Hxx;
    Pk.noalias() -= Y.transpose().lazyProduct(Y);
    s.P = 0.5 * (Pk + Pk.transpose());
    // p_k = hx + K^T hu + Hux^T k + K^T Huu k
    VecU t = s.hu;
    t.noalias() += s.Huu.lazyProduct(s.k);
    s.p = hx;
    s.p.noalias() += s.K.transpose().lazyProduct(t);
    s.p.noalias() += s.Hux.transpose().lazyProduct(s.k);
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
    s.du.noalias() += s.K.lazyProduct(dx);
    for (int j = 0; j < NU; ++j)
      if (s.active[j] != 0) s.du(j) = s.w(j);  // exact on the fixed components
    s.lambda = s.p;
    s.lambda.noalias() += s.P.lazyProduct(dx);
    s.g = s.hu;
    s.g.noalias() += s.Huu.lazyProduct(s.du);
    s.g.noalias() += s.Hux.lazyProduct(dx);
    Eigen::Matrix<double, NX, 1> xn = s.c;
    xn.noalias() += s.A.lazyProduct(dx);
    xn.noalias() += s.B.lazyProduct(s.du);
    dx = xn;
  }
  term.dx = dx;
  term.lambda = term.p;
  term.lambda.noalias() += term.P.lazyProduct(dx);
}

/// Response of the factorized QP to a unit linear term on component `comp` of dx at node `node`
/// (1..N), all other data homogeneous (c = 0, q = r = 0, fixed inputs du = 0, dx_0 = 0): writes
/// col[j] = dx_{cnode[j]}(ccomp[j]) for j < m. One vector backward sweep from `node` (the
/// matrices K, L, Huu, Hux of the last factorization are reused) and one forward sweep; `kbuf`
/// holds N feed-forward vectors. Used for the kink equalities of the soft state bounds.
template <int NX, int NU>
void riccati_unit_response(const RiccatiStage<NX, NU>* st, int N, int node, int comp,
                           Eigen::Matrix<double, NU, 1>* kbuf, const int* cnode, const int* ccomp,
                           int m, double* col) {
  using VecX = Eigen::Matrix<double, NX, 1>;
  using VecU = Eigen::Matrix<double, NU, 1>;
  VecX p = VecX::Zero();
  if (node == N) p(comp) = 1.0;
  const int top = node < N ? node : N - 1;
  for (int kk = N - 1; kk > top; --kk) kbuf[kk].setZero();
  for (int kk = top; kk >= 0; --kk) {
    const RiccatiStage<NX, NU>& s = st[kk];
    VecU hu;
    hu.noalias() = s.B.transpose().lazyProduct(p);
    VecX hx;
    hx.noalias() = s.A.transpose().lazyProduct(p);
    if (kk == node) hx(comp) += 1.0;
    VecU kv = -hu;
    for (int j = 0; j < NU; ++j)
      if (s.active[j] != 0) kv(j) = 0.0;
    small_lower_solve<NU>(s.L, kv);
    small_upper_solve<NU>(s.L, kv);
    kbuf[kk] = kv;
    VecU t = hu;
    t.noalias() += s.Huu.lazyProduct(kv);
    p = hx;
    p.noalias() += s.K.transpose().lazyProduct(t);
    p.noalias() += s.Hux.transpose().lazyProduct(kv);
  }
  for (int j = 0; j < m; ++j) col[j] = 0.0;
  VecX dx = VecX::Zero();
  for (int kk = 0; kk < N; ++kk) {
    const RiccatiStage<NX, NU>& s = st[kk];
    VecU du = kbuf[kk];
    du.noalias() += s.K.lazyProduct(dx);
    VecX xn;
    xn.noalias() = s.A.lazyProduct(dx);
    xn.noalias() += s.B.lazyProduct(du);
    dx = xn;
    for (int j = 0; j < m; ++j)
      if (cnode[j] == kk + 1) col[j] = dx(ccomp[j]);
  }
}

}  // namespace flytrap::nmpc::detail
