#pragma once
// Minimum-derivative trajectories with fixed segment times.
//
// Problem: K segments of odd degree n = 2m - 1 (N = 2m coefficients), durations T_i > 0.
// Each vertex j = 0..K carries the derivatives x_j = (p, p', ..., p^(m-1)) of the trajectory
// (continuous across the vertex); each vertex derivative is either fixed to a given value or free.
// Minimize
//     J = sum_i sum_axes  integral_0^{T_i} (d^r p_i / dt^r)^2 dt          (r = 2, 3 or 4; no 1/2)
// A segment is the Hermite interpolant of its two end states (2m conditions, 2m coefficients),
// so J_i = [x_j; x_{j+1}]^T Q_i [x_j; x_{j+1}] with, in normalised time tau = t / T_i,
//     Q_i = T_i^{1-2r} S_i Qn S_i,   S_i = diag(T_i^q) (q = 0..m-1, both ends),
//     Qn  = An^-T Hn An^-1,  Hn_kl = fall(k,r) fall(l,r) / (k + l - 2r + 1),
// where An maps normalised coefficients to the end derivatives (constant, computed once).
// J is therefore block tridiagonal in (x_0..x_K): the banded solver eliminates the fixed
// derivatives and runs a block Cholesky (Thomas) recursion, O(K m^3), linear in K. This is the
// formulation of Richter, Bry and Roy (2016) solved in linear time (cf. Wang et al., MINCO, 2022).
//
// The dense solver is an independent oracle: all coefficients as unknowns, the fixed values and
// the continuity of derivatives 0..m-1 as equality constraints, one KKT system, LU.
//
// dJ/dT_i is analytic (envelope theorem: the constraints do not depend on T):
//     dJ/dT_i = [x_j; x_{j+1}]^T (dQ_i/dT_i) [x_j; x_{j+1}],
//     (dQ_i/dT_i)_ab = (1 - 2r + q_a + q_b) Qn_ab T_i^{-2r + q_a + q_b}.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <cmath>
#include <cstdint>
#include <vector>

#include "flytrap/core/status.hpp"
#include "flytrap/trajectory/polynomial.hpp"

namespace flytrap::traj {

/// What is minimized and with which polynomials.
struct MinDerivativeSettings {
  int derivative = 4;  ///< r: 2 acceleration, 3 jerk, 4 snap
  int degree = 9;      ///< odd, 2r - 1 <= degree <= 11 (the vertex carries derivatives 0..(degree-1)/2)

  [[nodiscard]] int vertex_derivatives() const noexcept { return (degree + 1) / 2; }
  [[nodiscard]] Result validate() const noexcept {
    if (derivative < 1 || derivative > 5)
      return Result::error(Status::InvalidInput, "derivative must be in 1..5 (got %d)", derivative);
    if (degree < 1 || degree > kMaxCoefficients - 1 || degree % 2 == 0)
      return Result::error(Status::InvalidInput, "degree must be odd and in 1..11 (got %d)", degree);
    if (degree < 2 * derivative - 1)
      return Result::error(Status::InvalidInput,
                           "degree %d too low to minimize derivative %d (needs >= %d)", degree,
                           derivative, 2 * derivative - 1);
    return Result::success();
  }
};

/// Constraints at one vertex: column q of `value` is the fixed value of derivative q (used only
/// where bit q of `fixed` is set). All axes of a derivative are fixed or free together.
template <int D>
struct VertexConstraint {
  using Values = Eigen::Matrix<double, D, kMaxVertexDerivatives>;
  Values value = Values::Zero();
  std::uint32_t fixed = 0;  ///< bit q set: derivative q fixed

  void fix(int q, const Eigen::Matrix<double, D, 1>& v) noexcept {
    value.col(q) = v;
    fixed |= (1u << q);
  }
  void fix_zero(int q) noexcept { fix(q, Eigen::Matrix<double, D, 1>::Zero()); }
  void release(int q) noexcept { fixed &= ~(1u << q); }
  [[nodiscard]] bool is_fixed(int q) const noexcept { return (fixed >> q) & 1u; }
};

/// K segments: K + 1 vertex constraints and K durations.
template <int D>
struct MinDerivativeProblem {
  std::vector<VertexConstraint<D>> vertices;  ///< K + 1
  std::vector<double> durations;              ///< K, seconds, > 0

  [[nodiscard]] int num_segments() const noexcept { return static_cast<int>(durations.size()); }

  /// Waypoints (D x M, M >= 2) with interior positions fixed; derivatives 1..k fixed at the
  /// first and last vertex to `start` / `end` columns (zero when null: rest to rest).
  template <typename W>
  static MinDerivativeProblem waypoints(const Eigen::MatrixBase<W>& wp, const std::vector<double>& T,
                                        int end_fixed_up_to,
                                        const Eigen::Matrix<double, D, Eigen::Dynamic>* start = nullptr,
                                        const Eigen::Matrix<double, D, Eigen::Dynamic>* end = nullptr) {
    MinDerivativeProblem pb;
    pb.set_waypoints(wp, T, end_fixed_up_to, start, end);
    return pb;
  }
  /// Same as `waypoints` but reuses this problem's storage (allocation-free at constant size).
  template <typename W>
  void set_waypoints(const Eigen::MatrixBase<W>& wp, const std::vector<double>& T, int end_fixed_up_to,
                     const Eigen::Matrix<double, D, Eigen::Dynamic>* start = nullptr,
                     const Eigen::Matrix<double, D, Eigen::Dynamic>* end = nullptr) {
    const auto M = static_cast<std::size_t>(wp.cols());
    vertices.resize(M);
    durations.assign(T.begin(), T.end());
    for (std::size_t j = 0; j < M; ++j) {
      vertices[j] = VertexConstraint<D>{};
      vertices[j].fix(0, wp.col(static_cast<Eigen::Index>(j)));
    }
    if (M == 0) return;
    for (int q = 1; q <= end_fixed_up_to && q < kMaxVertexDerivatives; ++q) {
      Eigen::Matrix<double, D, 1> s = Eigen::Matrix<double, D, 1>::Zero(), e = s;
      if (start && q - 1 < start->cols()) s = start->col(q - 1);
      if (end && q - 1 < end->cols()) e = end->col(q - 1);
      vertices.front().fix(q, s);
      vertices.back().fix(q, e);
    }
  }
};

/// Validate a problem against settings: sizes, finite data, positive durations, constraint
/// orders the degree supports, no fixed derivative at or above m. (Called by every solver.)
template <int D>
Result validate_problem(const MinDerivativeProblem<D>& pb, const MinDerivativeSettings& s) {
  if (Result r = s.validate(); !r) return r;
  const int K = pb.num_segments();
  if (K < 1) return Result::error(Status::InvalidInput, "need at least 2 waypoints (1 segment)");
  if (static_cast<int>(pb.vertices.size()) != K + 1)
    return Result::error(Status::InvalidInput, "vertices has size %zu, expected K + 1 = %d",
                         pb.vertices.size(), K + 1);
  for (int i = 0; i < K; ++i)
    if (!(std::isfinite(pb.durations[i]) && pb.durations[i] > 0.0))
      return Result::error(Status::InvalidInput, "segment_times[%d] must be finite and > 0 (got %g)",
                           i, pb.durations[i]);
  const int m = s.vertex_derivatives();
  for (int j = 0; j <= K; ++j) {
    const auto& v = pb.vertices[j];
    if ((v.fixed >> m) != 0u) {
      int q = m;
      while (!((v.fixed >> q) & 1u)) ++q;
      return Result::error(Status::InvalidInput,
                           "vertex %d fixes derivative %d but degree %d allows only 0..%d", j, q,
                           s.degree, m - 1);
    }
    for (int q = 0; q < m; ++q)
      if (v.is_fixed(q) && !v.value.col(q).allFinite())
        return Result::error(Status::InvalidInput, "vertex %d derivative %d is not finite", j, q);
  }
  return Result::success();
}

/// The constant normalised Hermite tables for (m, r): An^-1 (2m x 2m) and Qn (2m x 2m).
struct HermiteTables {
  using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxCoefficients, kMaxCoefficients>;
  int m = 0, r = 0;
  Mat An_inv;  ///< normalised end derivatives -> normalised coefficients
  Mat Qn;      ///< normalised cost matrix over [x(0); x(1)]
  Mat Hn;      ///< normalised cost matrix over coefficients

  HermiteTables() = default;
  HermiteTables(int m_, int r_) { init(m_, r_); }
  void init(int m_, int r_) {
    m = m_;
    r = r_;
    const int N = 2 * m;
    Mat A = Mat::Zero(N, N);
    for (int q = 0; q < m; ++q) {
      A(q, q) = falling_factorial(q, q);
      for (int k = q; k < N; ++k) A(m + q, k) = falling_factorial(k, q);
    }
    An_inv = A.fullPivLu().inverse();
    Hn = Mat::Zero(N, N);
    for (int k = r; k < N; ++k)
      for (int l = r; l < N; ++l)
        Hn(k, l) = falling_factorial(k, r) * falling_factorial(l, r) / static_cast<double>(k + l - 2 * r + 1);
    Qn = An_inv.transpose() * Hn * An_inv;
    Qn = 0.5 * (Qn + Qn.transpose()).eval();
  }
};

namespace detail {
/// Derivative order of Hermite variable a (start block 0..m-1, end block m..2m-1).
inline int hermite_order(int a, int m) noexcept { return a < m ? a : a - m; }

/// Fill a segment from its end states xs, xe (m x D, physical units) and duration T.
template <int D, typename XS, typename XE>
void hermite_to_segment(const HermiteTables& tb, double T, const XS& xs, const XE& xe,
                        PolynomialSegment<D>& seg) noexcept {
  const int m = tb.m, N = 2 * m;
  Eigen::Matrix<double, Eigen::Dynamic, D, 0, kMaxCoefficients, D> xn(N, D);
  double tq = 1.0;
  for (int q = 0; q < m; ++q, tq *= T) {
    xn.row(q) = tq * xs.row(q);
    xn.row(m + q) = tq * xe.row(q);
  }
  Eigen::Matrix<double, Eigen::Dynamic, D, 0, kMaxCoefficients, D> cn(N, D);
  cn.noalias() = tb.An_inv.topLeftCorner(N, N) * xn;
  seg.coefficients.setZero();
  const double invT = 1.0 / T;
  double s = 1.0;
  for (int k = 0; k < N; ++k, s *= invT) seg.coefficients.col(k) = s * cn.row(k).transpose();
  seg.num_coefficients = N;
  seg.duration = T;
}
}  // namespace detail

/// Output of a fixed-time solve.
struct MinDerivativeInfo {
  Status status = Status::NotReady;
  Message message;
  double cost = 0.0;  ///< J (sum over segments and axes, no 1/2)
  explicit operator bool() const noexcept { return succeeded(status); }
  void set(const Result& r) { status = r.status; message = r.message; }
};

/// The default solver: block-tridiagonal elimination, O(K) time and memory.
///
/// setup(settings, max_segments) allocates the workspace; solve(...) for K <= max_segments then
/// allocates nothing (the output trajectory must have capacity >= K: `reserve`). After a solve
/// the vertex states x_j (m x D) are available through `vertex_state(j)`, and the analytic
/// gradient dJ/dT through `cost_gradient`.
template <int D>
class BandedMinDerivativeSolver {
 public:
  static constexpr int kM = kMaxVertexDerivatives;
  using Block = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kM, kM>;
  using Rhs = Eigen::Matrix<double, Eigen::Dynamic, D, 0, kM, D>;

  BandedMinDerivativeSolver() = default;
  BandedMinDerivativeSolver(const MinDerivativeSettings& s, int max_segments) { setup(s, max_segments); }

  /// Validate settings, build the Hermite tables, allocate for up to max_segments segments.
  Result setup(const MinDerivativeSettings& s, int max_segments) {
    if (Result r = s.validate(); !r) return r;
    if (max_segments < 1) return Result::error(Status::InvalidInput, "max_segments must be >= 1");
    settings_ = s;
    tables_.init(s.vertex_derivatives(), s.derivative);
    const auto V = static_cast<std::size_t>(max_segments + 1);
    diag_.resize(V);
    off_.resize(V);
    W_.resize(V);
    llt_.resize(V);
    rhs_.resize(V);
    orig_diag_.resize(V);
    jac_.resize(V);
    x_.resize(V);
    fixedv_.resize(V);
    scale_.resize(V);
    capacity_ = max_segments;
    ready_ = true;
    return Result::success();
  }
  [[nodiscard]] const MinDerivativeSettings& settings() const noexcept { return settings_; }
  [[nodiscard]] const HermiteTables& tables() const noexcept { return tables_; }
  [[nodiscard]] int capacity() const noexcept { return capacity_; }

  /// Solve, fill `out` (K segments) and return status and J. No allocation when
  /// K <= capacity() and out.capacity() >= K. Fails with InvalidInput on bad data and
  /// NumericalIssue when the constraints leave the cost without a unique minimum.
  MinDerivativeInfo solve(const MinDerivativeProblem<D>& pb, PiecewiseTrajectory<D>& out) {
    MinDerivativeInfo info;
    if (!ready_) {
      info.status = Status::NotReady;
      info.message = "call setup() first";
      return info;
    }
    if (Result r = validate_problem(pb, settings_); !r) {
      info.set(r);
      return info;
    }
    const int K = pb.num_segments();
    if (K > capacity_) {
      info.set(Result::error(Status::InvalidInput, "K = %d exceeds the capacity %d set up", K, capacity_));
      return info;
    }
    if (Result r = solve_states(pb); !r) {
      info.set(r);
      return info;
    }
    info.cost = cost(pb.durations);
    out.resize(static_cast<std::size_t>(K));
    const int m = tables_.m;
    for (int i = 0; i < K; ++i)
      detail::hermite_to_segment<D>(tables_, pb.durations[i], x_[i].topRows(m), x_[i + 1].topRows(m),
                                    out.segment(static_cast<std::size_t>(i)));
    out.finalize();
    if (!std::isfinite(info.cost)) {
      info.set(Result::error(Status::NumericalIssue, "non-finite cost"));
      return info;
    }
    info.status = Status::Ok;
    return info;
  }

  /// Solve for the vertex states only (no trajectory output). Requires a validated problem.
  Result solve_states(const MinDerivativeProblem<D>& pb) {
    const int K = pb.num_segments();
    const int m = tables_.m;
    const int r = tables_.r;
    K_ = K;
    // vertex scaling s_j (mean adjacent duration) keeps the blocks well conditioned
    for (int j = 0; j <= K; ++j) {
      double s = 0.0;
      int c = 0;
      if (j > 0) { s += pb.durations[j - 1]; ++c; }
      if (j < K) { s += pb.durations[j]; ++c; }
      scale_[j] = s / c;
    }
    for (int j = 0; j <= K; ++j) {
      diag_[j].setZero(m, m);
      off_[j].setZero(m, m);
      fixedv_[j].setZero(m, D);
      const auto& vc = pb.vertices[j];
      double sq = 1.0;
      for (int q = 0; q < m; ++q, sq *= scale_[j])
        if (vc.is_fixed(q)) fixedv_[j].row(q) = sq * vc.value.col(q).transpose();
    }
    // assemble: segment i couples vertices i, i+1
    for (int i = 0; i < K; ++i) {
      const double T = pb.durations[i];
      const double c = std::pow(T, 1 - 2 * r);
      double ps[kM], pe[kM];
      double a = 1.0, b = 1.0;
      const double rs = T / scale_[i], re = T / scale_[i + 1];
      for (int q = 0; q < m; ++q, a *= rs, b *= re) { ps[q] = a; pe[q] = b; }
      for (int p = 0; p < m; ++p)
        for (int q = 0; q < m; ++q) {
          diag_[i](p, q) += c * ps[p] * ps[q] * tables_.Qn(p, q);
          diag_[i + 1](p, q) += c * pe[p] * pe[q] * tables_.Qn(m + p, m + q);
          off_[i](p, q) = c * ps[p] * pe[q] * tables_.Qn(p, m + q);
        }
    }
    // eliminate fixed derivatives: move them to the right-hand side, pin their rows
    for (int j = 0; j <= K; ++j) {
      rhs_[j].noalias() = -diag_[j] * fixedv_[j];
      if (j > 0) rhs_[j].noalias() -= off_[j - 1].transpose() * fixedv_[j - 1];
      if (j < K) rhs_[j].noalias() -= off_[j] * fixedv_[j + 1];
    }
    for (int j = 0; j <= K; ++j) {
      const auto& vc = pb.vertices[j];
      // pinned rows get a diagonal of the block's own magnitude (keeps the pivots comparable)
      double pin = diag_[j].diagonal().cwiseAbs().maxCoeff();
      if (!(pin > 0.0)) pin = 1.0;
      for (int q = 0; q < m; ++q) {
        if (!vc.is_fixed(q)) continue;
        diag_[j].row(q).setZero();
        diag_[j].col(q).setZero();
        diag_[j](q, q) = pin;
        rhs_[j].row(q) = pin * fixedv_[j].row(q);
        off_[j].row(q).setZero();               // row q of vertex j in block (j, j+1)
        if (j > 0) off_[j - 1].col(q).setZero();  // column q of vertex j in block (j-1, j)
      }
    }
    // Jacobi equilibration (unit diagonal): D_j <- S_j D_j S_j, B_j <- S_j B_j S_{j+1}, b <- S b.
    // Segment weights T^{1-2r} differ by many orders between short and long segments; this
    // keeps the elimination accurate.
    for (int j = 0; j <= K; ++j) {
      for (int q = 0; q < m; ++q) {
        const double d = diag_[j](q, q);
        jac_[j](q) = d > 0.0 ? 1.0 / std::sqrt(d) : 1.0;
      }
    }
    for (int j = 0; j <= K; ++j) {
      const auto Sj = jac_[j].head(m).asDiagonal();
      diag_[j] = (Sj * diag_[j] * Sj).eval();
      rhs_[j] = (Sj * rhs_[j]).eval();
      if (j < K) off_[j] = (Sj * off_[j] * jac_[j + 1].head(m).asDiagonal()).eval();
    }
    for (int j = 0; j <= K; ++j) orig_diag_[j].head(m) = diag_[j].diagonal();
    // block Cholesky / Thomas: S_0 = D_0; W_j = S_j^-1 B_j; S_{j+1} = D_{j+1} - B_j^T W_j
    for (int j = 0; j <= K; ++j) {
      // pivot test relative to the variable's own diagonal entry before elimination:
      // invariant under any diagonal scaling of the unknowns
      const auto d0 = orig_diag_[j].head(m);
      llt_[j].compute(diag_[j]);
      if (llt_[j].info() != Eigen::Success || !pivots_ok(llt_[j], d0))
        return Result::error(Status::NumericalIssue,
                             "cost has no unique minimum at vertex %d: fix more derivatives", j);
      if (j < K) {
        W_[j] = llt_[j].solve(off_[j]);
        diag_[j + 1].noalias() -= off_[j].transpose() * W_[j];
        rhs_[j + 1].noalias() -= W_[j].transpose() * rhs_[j];
      }
    }
    x_[K] = llt_[K].solve(rhs_[K]);
    for (int j = K - 1; j >= 0; --j) {
      x_[j] = llt_[j].solve(rhs_[j]);
      x_[j].noalias() -= W_[j] * x_[j + 1];
    }
    // unscale: x_q = jac_q z_q / s^q
    for (int j = 0; j <= K; ++j) {
      x_[j] = (jac_[j].head(m).asDiagonal() * x_[j]).eval();
      double inv = 1.0;
      for (int q = 0; q < m; ++q, inv /= scale_[j]) x_[j].row(q) *= inv;
      // fixed values exactly as given (the pinned rows reproduce them up to rounding)
      const auto& vc = pb.vertices[j];
      for (int q = 0; q < m; ++q)
        if (vc.is_fixed(q)) x_[j].row(q) = vc.value.col(q).transpose();
    }
    return Result::success();
  }

  /// x_j (m x D): derivatives 0..m-1 of the solution at vertex j (after a successful solve).
  [[nodiscard]] const Rhs& vertex_state(int j) const noexcept { return x_[j]; }

  /// J of the last solution for durations T.
  [[nodiscard]] double cost(const std::vector<double>& T) const noexcept {
    double J = 0.0;
    for (int i = 0; i < K_; ++i) J += segment_cost(i, T[i], 0);
    return J;
  }

  /// dJ/dT_i of the last solution (analytic, envelope theorem), written to grad[0..K-1].
  void cost_gradient(const std::vector<double>& T, double* grad) const noexcept {
    for (int i = 0; i < K_; ++i) grad[i] = segment_cost(i, T[i], 1);
  }

 private:
  // which = 0: J_i; which = 1: dJ_i/dT_i
  [[nodiscard]] double segment_cost(int i, double T, int which) const noexcept {
    const int m = tables_.m, r = tables_.r;
    double pw[2 * kM];  // T^q for q = 0..2m-2 relative powers
    double tp = 1.0;
    for (int q = 0; q < 2 * m - 1; ++q, tp *= T) pw[q] = tp;
    const double base = std::pow(T, 1 - 2 * r);
    double J = 0.0;
    for (int a = 0; a < 2 * m; ++a) {
      const int qa = detail::hermite_order(a, m);
      const auto xa = (a < m ? x_[i].row(qa) : x_[i + 1].row(qa));
      for (int b = 0; b < 2 * m; ++b) {
        const int qb = detail::hermite_order(b, m);
        const auto xb = (b < m ? x_[i].row(qb) : x_[i + 1].row(qb));
        double f = tables_.Qn(a, b) * base * pw[qa + qb];
        if (which == 1) f *= static_cast<double>(1 - 2 * r + qa + qb) / T;
        J += f * xa.dot(xb);
      }
    }
    return J;
  }
  template <typename L, typename V>
  static bool pivots_ok(const L& llt, const V& d0) noexcept {
    const auto& Lm = llt.matrixLLT();
    for (Eigen::Index k = 0; k < Lm.rows(); ++k) {
      const double d = Lm(k, k);
      if (!std::isfinite(d) || !(d * d > 1e-11 * d0(k))) return false;
    }
    return true;
  }

  MinDerivativeSettings settings_{};
  HermiteTables tables_;
  std::vector<Block> diag_, off_, W_;
  std::vector<Eigen::LLT<Block>> llt_;
  std::vector<Rhs> rhs_, x_, fixedv_;
  std::vector<Eigen::Matrix<double, kM, 1>> orig_diag_, jac_;
  std::vector<double> scale_;
  int capacity_ = 0;
  int K_ = 0;
  bool ready_ = false;
};

/// Dense reference solver (oracle): KKT system over all normalised coefficients.
/// Unknowns per axis: c~_{i,k} (p_i(t) = sum_k c~_{i,k} (t/T_i)^k). Cost sum_i T_i^{1-2r}
/// c~_i^T Hn c~_i; constraints: fixed vertex derivatives, continuity of derivatives 0..m-1.
/// O((K m)^3) time and O((K m)^2) memory: for tests and small K only (allocates).
template <int D>
MinDerivativeInfo solve_dense(const MinDerivativeProblem<D>& pb, const MinDerivativeSettings& s,
                              PiecewiseTrajectory<D>& out) {
  MinDerivativeInfo info;
  if (Result r = validate_problem(pb, s); !r) {
    info.set(r);
    return info;
  }
  const HermiteTables tb(s.vertex_derivatives(), s.derivative);
  const int K = pb.num_segments(), m = tb.m, N = 2 * m, r = s.derivative;
  // constraint rows
  int nc = 0;
  for (int j = 0; j <= K; ++j)
    for (int q = 0; q < m; ++q) nc += pb.vertices[j].is_fixed(q) ? 1 : 0;
  nc += (K - 1) * m;
  const int nv = K * N;
  Eigen::MatrixXd KKT = Eigen::MatrixXd::Zero(nv + nc, nv + nc);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nv + nc, D);
  // cost block 2 * H (gradient of c^T H c); scaled per segment
  for (int i = 0; i < K; ++i) {
    const double w = std::pow(pb.durations[i], 1 - 2 * r);
    KKT.block(i * N, i * N, N, N) = 2.0 * w * tb.Hn.topLeftCorner(N, N);
  }
  auto deriv_row = [&](int q, double tau, Eigen::Ref<Eigen::RowVectorXd> row) {
    // d^q/dtau^q of tau^k, evaluated at tau (0 or 1)
    row.setZero();
    for (int k = q; k < N; ++k) row(k) = falling_factorial(k, q) * (k == q ? 1.0 : std::pow(tau, k - q));
  };
  Eigen::RowVectorXd row(N);
  int c = nv;
  for (int j = 0; j <= K; ++j)
    for (int q = 0; q < m; ++q) {
      if (!pb.vertices[j].is_fixed(q)) continue;
      const int seg = j < K ? j : K - 1;
      const double tau = j < K ? 0.0 : 1.0;
      deriv_row(q, tau, row);
      KKT.block(c, seg * N, 1, N) = row;
      rhs.row(c) = std::pow(pb.durations[seg], q) * pb.vertices[j].value.col(q).transpose();
      ++c;
    }
  Eigen::RowVectorXd row0(N);
  for (int j = 1; j < K; ++j)
    for (int q = 0; q < m; ++q) {
      // T_{j-1}^-q p~^(q)_{j-1}(1) = T_j^-q p~^(q)_j(0), scaled by T_{j-1}^q
      deriv_row(q, 1.0, row);
      deriv_row(q, 0.0, row0);
      KKT.block(c, (j - 1) * N, 1, N) = row;
      KKT.block(c, j * N, 1, N) = -std::pow(pb.durations[j - 1] / pb.durations[j], q) * row0;
      ++c;
    }
  // equilibrate: one global factor on the cost (does not move the minimizer) and each
  // constraint row by its largest entry (same constraint), so the LU sees O(1) entries
  {
    const double hmax = KKT.topLeftCorner(nv, nv).cwiseAbs().maxCoeff();
    if (hmax > 0) KKT.topLeftCorner(nv, nv) /= hmax;
    for (int k = nv; k < nv + nc; ++k) {
      const double rmax = KKT.block(k, 0, 1, nv).cwiseAbs().maxCoeff();
      if (rmax > 0) {
        KKT.block(k, 0, 1, nv) /= rmax;
        rhs.row(k) /= rmax;
      }
    }
  }
  KKT.bottomLeftCorner(nc, nv) = KKT.block(nv, 0, nc, nv);
  KKT.topRightCorner(nv, nc) = KKT.block(nv, 0, nc, nv).transpose();
  KKT.bottomRightCorner(nc, nc).setZero();
  // full pivoting (rank-revealing) for small systems; blocked partial pivoting beyond, with
  // the same relative pivot test (the KKT rows and the cost are equilibrated above)
  Eigen::MatrixXd sol;
  if (nv + nc <= 600) {
    Eigen::FullPivLU<Eigen::MatrixXd> lu(KKT);
    lu.setThreshold(1e-13);
    if (!lu.isInvertible()) {
      info.set(Result::error(Status::NumericalIssue, "KKT matrix singular: fix more derivatives"));
      return info;
    }
    sol = lu.solve(rhs);
  } else {
    Eigen::PartialPivLU<Eigen::MatrixXd> lu(KKT);
    const auto U = lu.matrixLU().diagonal().cwiseAbs();
    if (!(U.minCoeff() > 1e-13 * U.maxCoeff())) {
      info.set(Result::error(Status::NumericalIssue, "KKT matrix singular: fix more derivatives"));
      return info;
    }
    sol = lu.solve(rhs);
  }
  out.resize(static_cast<std::size_t>(K));
  double J = 0.0;
  for (int i = 0; i < K; ++i) {
    const double T = pb.durations[i];
    const Eigen::MatrixXd cn = sol.block(i * N, 0, N, D);  // N x D
    J += std::pow(T, 1 - 2 * r) * (cn.transpose() * tb.Hn.topLeftCorner(N, N) * cn).trace();
    auto& seg = out.segment(static_cast<std::size_t>(i));
    seg.coefficients.setZero();
    for (int k = 0; k < N; ++k) seg.coefficients.col(k) = std::pow(T, -k) * cn.row(k).transpose();
    seg.num_coefficients = N;
    seg.duration = T;
  }
  out.finalize();
  info.cost = J;
  if (!std::isfinite(J) || !sol.allFinite()) {
    info.set(Result::error(Status::NumericalIssue, "non-finite solution"));
    return info;
  }
  info.status = Status::Ok;
  return info;
}

/// J of any trajectory for derivative r, computed from its coefficients (exact polynomial
/// integration; no 1/2). Independent of how the trajectory was produced.
template <int D>
double trajectory_cost(const PiecewiseTrajectory<D>& traj, int r) noexcept {
  double J = 0.0;
  for (std::size_t i = 0; i < traj.size(); ++i) {
    const auto& s = traj.segment(i);
    const int N = s.num_coefficients;
    const double T = s.duration;
    for (int k = r; k < N; ++k)
      for (int l = r; l < N; ++l) {
        const int e = k + l - 2 * r + 1;
        J += falling_factorial(k, r) * falling_factorial(l, r) * std::pow(T, e) / e *
             s.coefficients.col(k).dot(s.coefficients.col(l));
      }
  }
  return J;
}

}  // namespace flytrap::traj
