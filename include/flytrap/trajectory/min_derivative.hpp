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

/// Fixed-size version for M = m (the hot path of the banded solver). The first M rows of An^-1
/// are diag(1 / q!) (the start conditions), so those coefficients are x_s(q) / q! directly and
/// only the last M rows need the product: M x 2M times 2M x D.
template <int M, int D, typename XS, typename XE>
void hermite_to_segment_fixed(const HermiteTables& tb, double T, const XS& xs, const XE& xe,
                              PolynomialSegment<D>& seg) noexcept {
  Eigen::Matrix<double, 2 * M, D> xn;
  double tq = 1.0;
  for (int q = 0; q < M; ++q, tq *= T) {
    xn.row(q) = tq * xs.row(q);
    xn.row(M + q) = tq * xe.row(q);
  }
  const Eigen::Matrix<double, M, D> top =
      (tb.An_inv.template block<M, 2 * M>(M, 0)).lazyProduct(xn);
  seg.coefficients.template rightCols<kMaxCoefficients - 2 * M>().setZero();
  double fact = 1.0;
  for (int k = 0; k < M; ++k) {
    if (k > 0) fact *= k;
    seg.coefficients.col(k) = xs.row(k).transpose() / fact;
  }
  const double invT = 1.0 / T;
  double s = 1.0;
  for (int k = 0; k < M; ++k) s *= invT;
  for (int k = 0; k < M; ++k, s *= invT) seg.coefficients.col(M + k) = s * top.row(k).transpose();
  seg.num_coefficients = 2 * M;
  seg.duration = T;
}

/// J of one segment from its normalised coefficients, J = T^{1-2r} sum_axes cn^T Hn cn (Hn is zero
/// in the rows and columns k < r). A sum of per-segment PSD forms: no cancellation.
template <int M, int D>
double segment_cost_normalised(const HermiteTables& tb, double T, const PolynomialSegment<D>& seg) noexcept {
  const int r = tb.r;
  double J = 0.0;
  Eigen::Matrix<double, D, 2 * M> cn;  // normalised coefficients c~_k = T^k c_k
  double tk = 1.0;
  for (int k = 0; k < 2 * M; ++k, tk *= T) cn.col(k) = tk * seg.coefficients.col(k);
  for (int k = r; k < 2 * M; ++k) {
    double row = 0.5 * tb.Hn(k, k) * cn.col(k).squaredNorm();
    for (int l = k + 1; l < 2 * M; ++l) row += tb.Hn(k, l) * cn.col(k).dot(cn.col(l));
    J += 2.0 * row;
  }
  double c = 1.0;
  for (int k = 0; k < 2 * r - 1; ++k) c *= T;
  return J / c;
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

namespace detail {
/// The prelude every solver's solve() shares: set up, and a valid problem. False: `info` says why.
template <int D>
bool ready_and_valid(bool ready, const MinDerivativeProblem<D>& pb, const MinDerivativeSettings& s,
                     MinDerivativeInfo& info) {
  if (!ready) {
    info.status = Status::NotReady;
    info.message = "call setup() first";
    return false;
  }
  if (Result r = validate_problem(pb, s); !r) {
    info.set(r);
    return false;
  }
  return true;
}
}  // namespace detail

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
    rhs_.resize(V);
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
    if (!detail::ready_and_valid(ready_, pb, settings_, info)) return info;
    const int K = pb.num_segments();
    if (K > capacity_) {
      info.set(Result::error(Status::InvalidInput, "K = %d exceeds the capacity %d set up", K, capacity_));
      return info;
    }
    if (Result r = solve_states(pb); !r) {
      info.set(r);
      return info;
    }
    out.resize(static_cast<std::size_t>(K));
    switch (tables_.m) {
      case 1: info.cost = output_fixed<1>(pb, out); break;
      case 2: info.cost = output_fixed<2>(pb, out); break;
      case 3: info.cost = output_fixed<3>(pb, out); break;
      case 4: info.cost = output_fixed<4>(pb, out); break;
      case 5: info.cost = output_fixed<5>(pb, out); break;
      default: info.cost = output_fixed<6>(pb, out); break;
    }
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
    switch (tables_.m) {
      case 1: return solve_fixed<1>(pb);
      case 2: return solve_fixed<2>(pb);
      case 3: return solve_fixed<3>(pb);
      case 4: return solve_fixed<4>(pb);
      case 5: return solve_fixed<5>(pb);
      default: return solve_fixed<6>(pb);
    }
  }

  /// x_j (m x D): derivatives 0..m-1 of the solution at vertex j (after a successful solve).
  [[nodiscard]] const Rhs& vertex_state(int j) const noexcept { return x_[j]; }

  /// J of the last solution for durations T.
  [[nodiscard]] double cost(const std::vector<double>& T) const noexcept {
    double J = 0.0, g = 0.0;
    for (int i = 0; i < K_; ++i) {
      segment_cost(i, T[i], J, g, false);
    }
    return J;
  }

  /// dJ/dT_i of the last solution (analytic, envelope theorem), written to grad[0..K-1].
  void cost_gradient(const std::vector<double>& T, double* grad) const noexcept {
    for (int i = 0; i < K_; ++i) {
      double J = 0.0, g = 0.0;
      segment_cost(i, T[i], J, g, true);
      grad[i] = g;
    }
  }

 private:
  static double ipow(double x, int n) noexcept {
    double r = 1.0;
    for (int k = 0; k < n; ++k) r *= x;
    return r;
  }

  // J_i = c sum_ab Qn_ab X~_a . X~_b with X~_a = T^{q_a} x_a, c = T^{1-2r};
  // dJ_i/dT = ((1 - 2r) J_i + 2 c sum_ab q_a Qn_ab X~_a . X~_b) / T.
  void segment_cost(int i, double T, double& J, double& g, bool grad) const noexcept {
    switch (tables_.m) {
      case 1: segment_cost_fixed<1>(i, T, J, g, grad); break;
      case 2: segment_cost_fixed<2>(i, T, J, g, grad); break;
      case 3: segment_cost_fixed<3>(i, T, J, g, grad); break;
      case 4: segment_cost_fixed<4>(i, T, J, g, grad); break;
      case 5: segment_cost_fixed<5>(i, T, J, g, grad); break;
      default: segment_cost_fixed<6>(i, T, J, g, grad); break;
    }
  }
  template <int M>
  void segment_cost_fixed(int i, double T, double& J, double& g, bool grad) const noexcept {
    const int r = tables_.r;
    Eigen::Matrix<double, 2 * M, D> X;
    double tq = 1.0;
    for (int q = 0; q < M; ++q, tq *= T) {
      X.row(q) = tq * x_[i].row(q);
      X.row(M + q) = tq * x_[i + 1].row(q);
    }
    const Eigen::Matrix<double, 2 * M, D> QX =
        tables_.Qn.template topLeftCorner<2 * M, 2 * M>().lazyProduct(X);
    const double c = 1.0 / ipow(T, 2 * r - 1);
    const double Ji = c * X.cwiseProduct(QX).sum();
    J += Ji;
    if (grad) {
      double s = 0.0;
      for (int a = 0; a < 2 * M; ++a) s += (a < M ? a : a - M) * X.row(a).dot(QX.row(a));
      g = ((1 - 2 * r) * Ji + 2.0 * c * s) / T;
    }
  }

  // Segments from the vertex states, and J, in one pass.
  template <int M>
  double output_fixed(const MinDerivativeProblem<D>& pb, PiecewiseTrajectory<D>& out) const noexcept {
    double J = 0.0;
    for (int i = 0; i < K_; ++i) {
      const double T = pb.durations[i];
      const Eigen::Map<const Eigen::Matrix<double, M, D>> xs(x_[i].data()), xe(x_[i + 1].data());
      auto& seg = out.segment(static_cast<std::size_t>(i));
      detail::hermite_to_segment_fixed<M, D>(tables_, T, xs, xe, seg);
      J += detail::segment_cost_normalised<M, D>(tables_, T, seg);
    }
    return J;
  }

  // L X = B in place (L lower triangular M x M, B with C columns), inv_diag = 1 / diag(L).
  template <int M, typename L, typename B>
  static void lower_solve(const L& l, const double* inv_diag, B& b) noexcept {
    for (int c = 0; c < b.cols(); ++c)
      for (int i = 0; i < M; ++i) {
        double t = b(i, c);
        for (int k = 0; k < i; ++k) t -= l(i, k) * b(k, c);
        b(i, c) = t * inv_diag[i];
      }
  }
  // L^T X = B in place.
  template <int M, typename L, typename B>
  static void upper_solve_t(const L& l, const double* inv_diag, B& b) noexcept {
    for (int c = 0; c < b.cols(); ++c)
      for (int i = M - 1; i >= 0; --i) {
        double t = b(i, c);
        for (int k = i + 1; k < M; ++k) t -= l(k, i) * b(k, c);
        b(i, c) = t * inv_diag[i];
      }
  }

  template <int M>
  Result solve_fixed(const MinDerivativeProblem<D>& pb) {
    using MM = Eigen::Matrix<double, M, M>;
    using MD = Eigen::Matrix<double, M, D>;
    using VM = Eigen::Matrix<double, M, 1>;
    const int K = pb.num_segments();
    const int r = tables_.r;
    K_ = K;
    const MM Qss = tables_.Qn.topLeftCorner(M, M);
    const MM Qse = tables_.Qn.block(0, M, M, M);
    const MM Qee = tables_.Qn.block(M, M, M, M);
    auto Dm = [&](int j) { return Eigen::Map<MM>(diag_[j].data()); };
    auto Bm = [&](int j) { return Eigen::Map<MM>(off_[j].data()); };
    auto Wm = [&](int j) { return Eigen::Map<MM>(W_[j].data()); };
    auto Rm = [&](int j) { return Eigen::Map<MD>(rhs_[j].data()); };
    auto Fm = [&](int j) { return Eigen::Map<MD>(fixedv_[j].data()); };
    auto Xm = [&](int j) { return Eigen::Map<MD>(x_[j].data()); };
    // vertex scaling s_j (mean adjacent duration) and scaled fixed values z = s^q x
    for (int j = 0; j <= K; ++j) {
      double s = 0.0;
      int c = 0;
      if (j > 0) { s += pb.durations[j - 1]; ++c; }
      if (j < K) { s += pb.durations[j]; ++c; }
      scale_[j] = s / c;
      diag_[j].resize(M, M);
      off_[j].resize(M, M);
      W_[j].resize(M, M);
      rhs_[j].resize(M, D);
      fixedv_[j].resize(M, D);
      x_[j].resize(M, D);
      Dm(j).setZero();
      const auto& vc = pb.vertices[j];
      auto F = Fm(j);
      double sq = 1.0;
      for (int q = 0; q < M; ++q, sq *= scale_[j])
        F.row(q) = vc.is_fixed(q) ? Eigen::Matrix<double, 1, D>(sq * vc.value.col(q).transpose())
                                  : Eigen::Matrix<double, 1, D>::Zero();
    }
    // assemble: segment i couples vertices i, i+1
    for (int i = 0; i < K; ++i) {
      const double T = pb.durations[i];
      const double c = 1.0 / ipow(T, 2 * r - 1);
      VM ps, pe;
      double a = 1.0, b = 1.0;
      const double rs = T / scale_[i], re = T / scale_[i + 1];
      for (int q = 0; q < M; ++q, a *= rs, b *= re) { ps(q) = a; pe(q) = b; }
      Dm(i).noalias() += c * (ps * ps.transpose()).cwiseProduct(Qss);
      Dm(i + 1).noalias() += c * (pe * pe.transpose()).cwiseProduct(Qee);
      Bm(i).noalias() = c * (ps * pe.transpose()).cwiseProduct(Qse);
    }
    // fixed derivatives to the right-hand side; pin their rows (unit diagonal)
    // (only the fixed rows of F are non-zero: one rank-1 update per fixed derivative)
    for (int j = 0; j <= K; ++j) {
      auto R = Rm(j);
      R.setZero();
      for (int q = 0; q < M; ++q) {
        if (pb.vertices[j].is_fixed(q)) R.noalias() -= Dm(j).col(q) * Fm(j).row(q);
        if (j > 0 && pb.vertices[j - 1].is_fixed(q)) R.noalias() -= Bm(j - 1).row(q).transpose() * Fm(j - 1).row(q);
        if (j < K && pb.vertices[j + 1].is_fixed(q)) R.noalias() -= Bm(j).col(q) * Fm(j + 1).row(q);
      }
    }
    for (int j = 0; j <= K; ++j) {
      const std::uint32_t mask = pb.vertices[j].fixed;
      auto Dj = Dm(j);
      auto R = Rm(j);
      for (int q = 0; q < M; ++q) {
        if (!((mask >> q) & 1u)) continue;
        Dj.row(q).setZero();
        Dj.col(q).setZero();
        Dj(q, q) = 1.0;
        R.row(q) = Fm(j).row(q);
        if (j < K) Bm(j).row(q).setZero();
        if (j > 0) Bm(j - 1).col(q).setZero();
      }
    }
    // Jacobi equilibration (unit diagonal): segment weights T^{1-2r} differ by orders of
    // magnitude between short and long segments; the pivot test below is then scale-free.
    for (int j = 0; j <= K; ++j) {
      for (int q = 0; q < M; ++q) {
        const double d = Dm(j)(q, q);
        if (!(d > 0.0) || !std::isfinite(d))
          return Result::error(Status::NumericalIssue,
                               "cost has no unique minimum at vertex %d (derivative %d does not enter J)", j, q);
        jac_[j](q) = 1.0 / std::sqrt(d);
      }
    }
    for (int j = 0; j <= K; ++j) {
      const auto Sj = jac_[j].template head<M>().asDiagonal();
      Dm(j) = Sj * Dm(j) * Sj;
      Rm(j) = Sj * Rm(j);
      if (j < K) Bm(j) = Sj * Bm(j) * jac_[j + 1].template head<M>().asDiagonal();
    }
    // block Cholesky / Thomas: S_0 = D_0; W_j = S_j^-1 B_j; S_{j+1} = D_{j+1} - B_j^T W_j
    for (int j = 0; j <= K; ++j) {
      auto L = Dm(j);
      double* inv_diag = jac_[j].data() + kM;  // 1 / L_qq, kept for the back substitution
      if (!chol_inplace<M>(L, inv_diag))
        return Result::error(Status::NumericalIssue,
                             "cost has no unique minimum at vertex %d: fix more derivatives", j);
      auto R = Rm(j);
      lower_solve<M>(L, inv_diag, R);  // y_j = L_j^-1 rhs_j (forward half)
      if (j < K) {
        auto W = Wm(j);
        W = Bm(j);
        lower_solve<M>(L, inv_diag, W);  // W = L^-1 B  (so B^T S^-1 B = W^T W)
        auto Dn = Dm(j + 1);  // only the lower triangle is read by the next Cholesky
        for (int b = 0; b < M; ++b)
          for (int a = b; a < M; ++a) Dn(a, b) -= W.col(a).dot(W.col(b));
        Rm(j + 1).noalias() -= W.transpose().lazyProduct(R);
      }
    }
    // back substitution: L_j^T x_j = y_j - W_j x_{j+1}
    for (int j = K; j >= 0; --j) {
      auto X = Xm(j);
      X = Rm(j);
      if (j < K) X.noalias() -= Wm(j).lazyProduct(Xm(j + 1));
      upper_solve_t<M>(Dm(j), jac_[j].data() + kM, X);
    }
    // unscale: x_q = jac_q z_q / s^q; fixed values exactly as given
    for (int j = 0; j <= K; ++j) {
      auto X = Xm(j);
      const auto& vc = pb.vertices[j];
      double inv = 1.0;
      for (int q = 0; q < M; ++q, inv /= scale_[j]) {
        if (vc.is_fixed(q)) X.row(q) = vc.value.col(q).transpose();
        else X.row(q) *= jac_[j](q) * inv;
      }
      if (!X.allFinite()) return Result::error(Status::NumericalIssue, "non-finite vertex state at %d", j);
    }
    return Result::success();
  }

  // In-place lower Cholesky of a unit-diagonal SPD block; fails when a pivot drops below 1e-11
  // of its (unit) original diagonal: the cost is then (numerically) not strictly convex.
  template <int M, typename A>
  static bool chol_inplace(A& a, double* inv_diag) noexcept {
    for (int j = 0; j < M; ++j) {
      double s = a(j, j);
      for (int k = 0; k < j; ++k) s -= a(j, k) * a(j, k);
      if (!(s > 1e-11) || !std::isfinite(s)) return false;
      const double l = std::sqrt(s);
      a(j, j) = l;
      const double il = 1.0 / l;
      inv_diag[j] = il;
      for (int i = j + 1; i < M; ++i) {
        double t = a(i, j);
        for (int k = 0; k < j; ++k) t -= a(i, k) * a(j, k);
        a(i, j) = t * il;
      }
    }
    return true;
  }

  MinDerivativeSettings settings_{};
  HermiteTables tables_;
  std::vector<Block> diag_, off_, W_;
  std::vector<Rhs> rhs_, x_, fixedv_;
  std::vector<Eigen::Matrix<double, 2 * kM, 1>> jac_;  ///< [Jacobi scale; 1 / diag(L)] per vertex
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
