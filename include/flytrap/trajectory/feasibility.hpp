#pragma once
// Exact feasibility of polynomial trajectories and the least-stretch time-scaling pass.
//
// On segment i, in normalised time tau = t / T_i in [0, 1], the squared norm of the q-th
// derivative f(tau) = ||p_i^(q)(T_i tau)||^2 is a polynomial (degree 2(n - q)). Its maximum is
// attained at tau = 0, tau = 1 or a real root of f'(tau) in (0, 1). The roots are isolated
// with Bernstein coefficients (Descartes' rule of signs on [a, b]: zero sign changes, no root;
// one change, exactly one root, refined by the Illinois method; else split by de Casteljau)
// and f is evaluated at every candidate. No sampling: the result is the maximum to rounding.
//
// Quadrotor inputs (mass-normalised): thrust c(t) = ||a(t) + g e_z||, tilt
// theta(t) = acos((a_z + g) / c). Extremes of c^2 come from the roots of (c^2)'; the tilt is
// largest at a root of u = a_z + g or of 2 u' w - u w' (w = c^2), the numerator of (u^2/w)'.
//
// Time scaling: replacing T_i by lambda T_i (and c_k by c_k / lambda^k) keeps the path and
// divides speed by lambda, acceleration by lambda^2, jerk by lambda^3. The least uniform
// stretch that meets the limits is therefore, exactly,
//     lambda* = max(1, v_peak / v_max, sqrt(a_peak / a_max), cbrt(j_peak / j_max)).
// For rest-to-rest problems (zero fixed derivatives above position) the scaled trajectory is
// also the minimum-derivative solution for the scaled times.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

#include "flytrap/core/status.hpp"
#include "flytrap/trajectory/polynomial.hpp"

namespace flytrap::traj {

namespace detail {

inline constexpr int kMaxPoly = 32;  // coefficients; enough for 2 u' w - u w' at degree 11

/// Polynomial in tau with increasing powers (fixed storage).
struct Poly {
  double c[kMaxPoly] = {};
  int n = 0;  // number of coefficients
  [[nodiscard]] double eval(double x) const noexcept {
    double r = 0.0;
    for (int k = n - 1; k >= 0; --k) r = r * x + c[k];
    return r;
  }
};
inline Poly poly_mul(const Poly& a, const Poly& b) noexcept {
  Poly r;
  if (a.n == 0 || b.n == 0) return r;
  r.n = std::min(a.n + b.n - 1, kMaxPoly);
  for (int i = 0; i < a.n; ++i)
    for (int j = 0; j < b.n && i + j < kMaxPoly; ++j) r.c[i + j] += a.c[i] * b.c[j];
  return r;
}
inline Poly poly_axpy(double alpha, const Poly& a, const Poly& b) noexcept {  // alpha a + b
  Poly r;
  r.n = std::max(a.n, b.n);
  for (int k = 0; k < r.n; ++k) r.c[k] = (k < a.n ? alpha * a.c[k] : 0.0) + (k < b.n ? b.c[k] : 0.0);
  return r;
}
inline Poly poly_deriv(const Poly& a) noexcept {
  Poly r;
  r.n = std::max(a.n - 1, 0);
  for (int k = 1; k < a.n; ++k) r.c[k - 1] = k * a.c[k];
  return r;
}

/// Axis d of the q-th derivative of segment s as a polynomial in tau.
template <int D>
Poly derivative_poly(const PolynomialSegment<D>& s, int q, int d) noexcept {
  Poly r;
  const int N = s.num_coefficients;
  if (q >= N) return r;
  r.n = N - q;
  double Tj = 1.0;
  for (int j = 0; j < r.n; ++j, Tj *= s.duration) r.c[j] = falling_factorial(j + q, q) * s.coefficients(d, j + q) * Tj;
  return r;
}

/// Candidate points: all real roots of g in (0, 1) plus every subdivision point.
class RootFinder {
 public:
  static constexpr int kMaxCandidates = 256;
  double pts[kMaxCandidates];
  int count = 0;

  void find(const Poly& g) noexcept {
    count = 0;
    int n = g.n;
    double scale = 0.0;
    for (int k = 0; k < n; ++k) scale = std::max(scale, std::abs(g.c[k]));
    if (n < 2 || !(scale > 0.0) || !std::isfinite(scale)) return;
    g_ = g;
    for (int k = 0; k < n; ++k) g_.c[k] /= scale;
    // Deflate roots at the interval ends (rest-to-rest ends make f' vanish there exactly; their
    // rounding noise would otherwise attract the bracketing iteration). The ends are always
    // candidates of the caller, so nothing is lost.
    for (int pass = 0; pass < 4 && n >= 2; ++pass) {
      double sum = 0.0, at1 = 0.0;
      for (int k = 0; k < n; ++k) { sum += std::abs(g_.c[k]); at1 += g_.c[k]; }
      if (std::abs(g_.c[0]) <= 1e-11 * sum) {  // root at 0: divide by tau
        for (int k = 0; k + 1 < n; ++k) g_.c[k] = g_.c[k + 1];
        g_.c[--n] = 0.0;
      } else if (std::abs(at1) <= 1e-11 * sum) {  // root at 1: divide by (tau - 1)
        double q[kMaxPoly];
        q[n - 2] = g_.c[n - 1];
        for (int k = n - 2; k >= 1; --k) q[k - 1] = g_.c[k] + q[k];
        for (int k = 0; k < n - 1; ++k) g_.c[k] = q[k];
        g_.c[--n] = 0.0;
      } else {
        break;
      }
    }
    g_.n = n;
    if (n < 2) return;
    const int deg = n - 1;
    double b[kMaxPoly];
    // monomial -> Bernstein on [0, 1]: b_i = sum_{k<=i} C(i,k)/C(deg,k) a_k
    for (int i = 0; i <= deg; ++i) {
      double s = 0.0;
      for (int k = 0; k <= i; ++k) s += binom(i, k) / binom(deg, k) * g_.c[k];
      b[i] = s;
    }
    isolate(b, deg, 0.0, 1.0, 0);
  }

 private:
  static double binom(int n, int k) noexcept {
    double r = 1.0;
    for (int i = 1; i <= k; ++i) r = r * (n - k + i) / i;
    return r;
  }
  void push(double x) noexcept {
    if (count < kMaxCandidates) pts[count++] = x;
  }
  void isolate(const double* b, int deg, double lo, double hi, int depth) noexcept {
    int changes = 0;
    double prev = 0.0;
    double mag = 0.0;
    for (int i = 0; i <= deg; ++i) mag = std::max(mag, std::abs(b[i]));
    const double tiny = 1e-300;
    for (int i = 0; i <= deg; ++i) {
      if (std::abs(b[i]) <= tiny) continue;
      if (prev != 0.0 && (b[i] > 0) != (prev > 0)) ++changes;
      prev = b[i];
    }
    if (changes == 0 || mag == 0.0) return;
    if (changes == 1 && b[0] != 0.0 && b[deg] != 0.0 && (b[0] > 0) != (b[deg] > 0)) {
      push(refine(lo, hi));
      return;
    }
    const double mid = 0.5 * (lo + hi);
    if (depth >= 48 || hi - lo < 1e-13) {
      push(mid);
      return;
    }
    push(mid);
    // de Casteljau at 1/2
    double left[kMaxPoly], right[kMaxPoly], w[kMaxPoly];
    for (int i = 0; i <= deg; ++i) w[i] = b[i];
    for (int r = 0; r <= deg; ++r) {
      left[r] = w[0];
      right[deg - r] = w[deg - r];
      for (int i = 0; i < deg - r; ++i) w[i] = 0.5 * (w[i] + w[i + 1]);
    }
    isolate(left, deg, lo, mid, depth + 1);
    isolate(right, deg, mid, hi, depth + 1);
  }
  // Illinois regula falsi on g_ in [lo, hi] with a sign change
  [[nodiscard]] double refine(double lo, double hi) const noexcept {
    double flo = g_.eval(lo), fhi = g_.eval(hi);
    if (flo == 0.0) return lo;
    if (fhi == 0.0) return hi;
    int side = 0;
    double x = 0.5 * (lo + hi);
    for (int it = 0; it < 120 && hi - lo > 1e-15; ++it) {
      // a few bisections first (robust), then Illinois (fast)
      x = it < 8 ? 0.5 * (lo + hi) : (lo * fhi - hi * flo) / (fhi - flo);
      if (!(x > lo && x < hi)) x = 0.5 * (lo + hi);
      const double fx = g_.eval(x);
      if (fx == 0.0) return x;
      if ((fx > 0) == (fhi > 0)) {
        hi = x;
        fhi = fx;
        if (side == -1) flo *= 0.5;
        side = -1;
      } else {
        lo = x;
        flo = fx;
        if (side == 1) fhi *= 0.5;
        side = 1;
      }
    }
    return x;
  }
  Poly g_;
};

}  // namespace detail

/// Exact maximum of ||d^q p / dt^q|| over one segment; `where` receives the local time.
template <int D>
double segment_max_norm(const PolynomialSegment<D>& s, int q, double* where = nullptr) noexcept {
  detail::Poly f;
  for (int d = 0; d < D; ++d) {
    const auto e = detail::derivative_poly(s, q, d);
    f = detail::poly_axpy(1.0, detail::poly_mul(e, e), f);
  }
  detail::RootFinder rf;
  rf.find(detail::poly_deriv(f));
  double best = s.evaluate(0.0, q).squaredNorm(), tbest = 0.0;
  auto consider = [&](double tau) {
    const double t = tau * s.duration;
    const double v = s.evaluate(t, q).squaredNorm();
    if (v > best) { best = v; tbest = t; }
  };
  consider(1.0);
  for (int k = 0; k < rf.count; ++k) consider(rf.pts[k]);
  if (where) *where = tbest;
  return std::sqrt(best);
}

/// Peak values over a whole trajectory (exact).
struct TrajectoryMaxima {
  double speed = 0.0, acceleration = 0.0, jerk = 0.0;
  double t_speed = 0.0, t_acceleration = 0.0, t_jerk = 0.0;  ///< global times of the peaks
};

/// Exact peak speed, acceleration and jerk norms.
template <int D>
TrajectoryMaxima trajectory_maxima(const PiecewiseTrajectory<D>& tr) noexcept {
  TrajectoryMaxima m;
  for (std::size_t i = 0; i < tr.size(); ++i) {
    const auto& s = tr.segment(i);
    double w;
    double v = segment_max_norm(s, 1, &w);
    if (v > m.speed) { m.speed = v; m.t_speed = tr.segment_start(i) + w; }
    v = segment_max_norm(s, 2, &w);
    if (v > m.acceleration) { m.acceleration = v; m.t_acceleration = tr.segment_start(i) + w; }
    v = segment_max_norm(s, 3, &w);
    if (v > m.jerk) { m.jerk = v; m.t_jerk = tr.segment_start(i) + w; }
  }
  return m;
}

/// Kinematic limits (norms). Infinity disables a limit.
struct KinematicLimits {
  double v_max = 15.0;                                      ///< m/s (the paper's)
  double a_max = 20.0;                                      ///< m/s^2 (the paper's)
  double j_max = std::numeric_limits<double>::infinity();   ///< m/s^3
  [[nodiscard]] Result validate() const noexcept {
    if (!(v_max > 0) || std::isnan(v_max)) return Result::error(Status::InvalidInput, "v_max must be > 0 (got %g)", v_max);
    if (!(a_max > 0) || std::isnan(a_max)) return Result::error(Status::InvalidInput, "a_max must be > 0 (got %g)", a_max);
    if (!(j_max > 0) || std::isnan(j_max)) return Result::error(Status::InvalidInput, "j_max must be > 0 (got %g)", j_max);
    return Result::success();
  }
};

/// True when the exact peaks respect the limits (relative slack `tol`).
inline bool within_limits(const TrajectoryMaxima& m, const KinematicLimits& l, double tol = 1e-9) noexcept {
  return m.speed <= l.v_max * (1 + tol) && m.acceleration <= l.a_max * (1 + tol) &&
         m.jerk <= l.j_max * (1 + tol);
}

/// The least uniform stretch lambda >= 1 that makes peaks `m` respect `l` (see header).
inline double least_stretch(const TrajectoryMaxima& m, const KinematicLimits& l) noexcept {
  double lambda = 1.0;
  lambda = std::max(lambda, m.speed / l.v_max);
  lambda = std::max(lambda, std::sqrt(m.acceleration / l.a_max));
  if (std::isfinite(l.j_max)) lambda = std::max(lambda, std::cbrt(m.jerk / l.j_max));
  return lambda;
}

/// Stretch time uniformly by lambda > 0 in place (T_i *= lambda, c_k /= lambda^k). No allocation.
template <int D>
void scale_time(PiecewiseTrajectory<D>& tr, double lambda) noexcept {
  for (std::size_t i = 0; i < tr.size(); ++i) {
    auto& s = tr.segment(i);
    s.duration *= lambda;
    double f = 1.0;
    for (int k = 0; k < s.num_coefficients; ++k, f /= lambda) s.coefficients.col(k) *= f;
  }
  tr.finalize();
}

/// Outcome of the time-scaling pass.
struct TimeScalingInfo {
  Status status = Status::NotReady;
  Message message;
  double stretch = 1.0;          ///< lambda applied (1 when already feasible)
  TrajectoryMaxima before, after;
  explicit operator bool() const noexcept { return succeeded(status); }
};

/// Make `tr` feasible with the least uniform stretch (exact peaks; a 1e-12 relative margin
/// absorbs rounding so the result satisfies the limits as computed afterwards).
template <int D>
TimeScalingInfo time_scale_to_limits(PiecewiseTrajectory<D>& tr, const KinematicLimits& l) noexcept {
  TimeScalingInfo info;
  if (Result r = l.validate(); !r) {
    info.status = r.status;
    info.message = r.message;
    return info;
  }
  if (tr.empty()) {
    info.status = Status::InvalidInput;
    info.message = "empty trajectory";
    return info;
  }
  info.before = trajectory_maxima(tr);
  double lambda = least_stretch(info.before, l);
  if (!std::isfinite(lambda)) {
    info.status = Status::NumericalIssue;
    info.message = "non-finite peak values";
    return info;
  }
  if (lambda > 1.0) {
    lambda *= 1.0 + 1e-12;
    scale_time(tr, lambda);
  }
  info.stretch = lambda;
  info.after = lambda > 1.0 ? trajectory_maxima(tr) : info.before;
  info.status = Status::Ok;
  return info;
}

/// Mass-normalised quadrotor input limits: thrust c = ||a + g e_z|| in [thrust_min, thrust_max]
/// and tilt (angle between body z and world z) <= tilt_max.
struct QuadrotorLimits {
  double thrust_min = 2.0;   ///< m/s^2
  double thrust_max = 30.0;  ///< m/s^2
  double tilt_max = 0.9;     ///< rad
  double gravity = 9.81;     ///< m/s^2
};

/// Exact thrust and tilt extremes over a 3-D trajectory, and whether they meet the limits.
struct QuadrotorCheck {
  Status status = Status::NotReady;
  Message message;
  double thrust_min = 0.0, thrust_max = 0.0, tilt_max = 0.0;
  bool feasible = false;
};

template <int D>
QuadrotorCheck check_quadrotor_inputs(const PiecewiseTrajectory<D>& tr, const QuadrotorLimits& l) noexcept {
  static_assert(D == 3, "the quadrotor input check needs a 3-D trajectory");
  QuadrotorCheck out;
  if (tr.empty()) {
    out.status = Status::InvalidInput;
    out.message = "empty trajectory";
    return out;
  }
  out.thrust_min = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < tr.size(); ++i) {
    const auto& s = tr.segment(i);
    const double T = s.duration;
    // a(t) in tau (d/dt = d/dtau / T: scale by 1/T^2)
    detail::Poly ax = detail::derivative_poly(s, 2, 0), ay = detail::derivative_poly(s, 2, 1),
                 az = detail::derivative_poly(s, 2, 2);
    if (az.n == 0) az.n = 1;
    az.c[0] += l.gravity;  // u = a_z + g
    const detail::Poly w =
        detail::poly_axpy(1.0, detail::poly_mul(ax, ax),
                          detail::poly_axpy(1.0, detail::poly_mul(ay, ay), detail::poly_mul(az, az)));
    // numerator of (u^2 / w)': u (2 u' w - u w'); its roots bound the tilt extremes
    const detail::Poly num2 =
        detail::poly_axpy(2.0, detail::poly_mul(detail::poly_deriv(az), w),
                          detail::poly_axpy(-1.0, detail::poly_mul(az, detail::poly_deriv(w)), detail::Poly{}));
    auto consider = [&](double tau) {
      const Eigen::Matrix<double, D, 1> a = s.evaluate(tau * T, 2);
      const double ux = a(0), uy = a(1), uz = a(2) + l.gravity;
      const double c = std::sqrt(ux * ux + uy * uy + uz * uz);
      out.thrust_max = std::max(out.thrust_max, c);
      out.thrust_min = std::min(out.thrust_min, c);
      const double tilt = c > 0 ? std::acos(std::clamp(uz / c, -1.0, 1.0)) : M_PI;
      out.tilt_max = std::max(out.tilt_max, tilt);
    };
    consider(0.0);
    consider(1.0);
    detail::RootFinder rf;
    rf.find(detail::poly_deriv(w));
    for (int k = 0; k < rf.count; ++k) consider(rf.pts[k]);
    rf.find(az);
    for (int k = 0; k < rf.count; ++k) consider(rf.pts[k]);
    rf.find(num2);
    for (int k = 0; k < rf.count; ++k) consider(rf.pts[k]);
  }
  out.feasible = out.thrust_min >= l.thrust_min && out.thrust_max <= l.thrust_max && out.tilt_max <= l.tilt_max;
  out.status = out.feasible ? Status::Ok : Status::Infeasible;
  if (!out.feasible)
    out.message.assign("thrust in [%.3f, %.3f] m/s^2 (limits [%.3f, %.3f]), tilt %.3f rad (limit %.3f)",
                       out.thrust_min, out.thrust_max, l.thrust_min, l.thrust_max, out.tilt_max, l.tilt_max);
  return out;
}

}  // namespace flytrap::traj
