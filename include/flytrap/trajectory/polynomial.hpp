#pragma once
// Polynomial segments and piecewise polynomial trajectories in D dimensions.
//
// A segment i is p_i(t) = sum_k c_{i,k} t^k on local time t in [0, T_i], k = 0..N-1, N <= 12
// (degree <= 11). The piecewise trajectory concatenates segments; global time t maps to segment
// i with t_i <= t < t_{i+1}, t_i = T_0 + ... + T_{i-1}. Evaluation is Horner's rule, a few fused
// multiply-adds per coefficient, and never allocates.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace flytrap::traj {

/// Largest number of coefficients per segment (degree 11).
inline constexpr int kMaxCoefficients = 12;
/// Largest number of vertex derivatives (0..5) a degree-11 Hermite segment carries.
inline constexpr int kMaxVertexDerivatives = kMaxCoefficients / 2;

/// Falling factorial k (k-1) ... (k-q+1): the factor d^q/dt^q t^k = fall(k,q) t^{k-q}.
constexpr double falling_factorial(int k, int q) noexcept {
  double f = 1.0;
  for (int i = 0; i < q; ++i) f *= static_cast<double>(k - i);
  return f;
}

/// One polynomial segment: coefficients (D x kMaxCoefficients, column k multiplies t^k; columns
/// >= num_coefficients are zero) and its duration T > 0. Plain value type, copies never allocate.
template <int D>
struct PolynomialSegment {
  using Vec = Eigen::Matrix<double, D, 1>;
  using Coefficients = Eigen::Matrix<double, D, kMaxCoefficients>;

  Coefficients coefficients = Coefficients::Zero();
  int num_coefficients = 0;  ///< N = degree + 1
  double duration = 0.0;     ///< T, seconds

  [[nodiscard]] int degree() const noexcept { return num_coefficients - 1; }

  /// d^q p / dt^q at local time t (no clamping). Derivatives above the degree are zero.
  [[nodiscard]] Vec evaluate(double t, int derivative = 0) const noexcept {
    Vec r = Vec::Zero();
    const int n = num_coefficients;
    if (derivative >= n || derivative < 0) return r;
    for (int k = n - 1; k >= derivative; --k)
      r = r * t + falling_factorial(k, derivative) * coefficients.col(k);
    return r;
  }

  /// p, v, a at local time t in one Horner pass (three FMAs per coefficient per axis).
  void evaluate_pva(double t, Vec& p, Vec& v, Vec& a) const noexcept {
    using Arr = Eigen::Array<double, D, 1>;
    Arr pp = Arr::Zero(), vv = Arr::Zero(), aa = Arr::Zero();
    for (int k = num_coefficients - 1; k >= 0; --k) {
      aa = aa * t + vv;
      vv = vv * t + pp;
      pp = pp * t + coefficients.col(k).array();
    }
    p = pp.matrix();
    v = vv.matrix();
    a = (2.0 * aa).matrix();
  }
};

/// A piecewise polynomial trajectory: K segments back to back, starting at t = 0.
///
/// Storage is two std::vectors whose capacity is reserved once (`reserve(K)`); after that,
/// `resize(k <= capacity)`, copy-assignment from a trajectory with at most `capacity()`
/// segments (`assign`/`operator=`), evaluation and sampling allocate nothing. Copy-constructing
/// a new trajectory allocates (it must create storage); keep one per consumer and assign into it.
///
/// Lookup: `evaluate(t)` is a binary search over the segment start times, O(log K);
/// `sample(times)` walks forward from the previous segment, O(1) amortized for sorted times.
/// Times outside [0, duration()] are clamped: the trajectory holds its end states.
template <int D>
class PiecewiseTrajectory {
 public:
  using Vec = Eigen::Matrix<double, D, 1>;
  using Segment = PolynomialSegment<D>;

  PiecewiseTrajectory() = default;
  PiecewiseTrajectory(const PiecewiseTrajectory&) = default;
  PiecewiseTrajectory(PiecewiseTrajectory&&) noexcept = default;
  PiecewiseTrajectory& operator=(PiecewiseTrajectory&&) noexcept = default;
  /// Copy-assignment reuses this object's capacity: no allocation if other.size() <= capacity().
  PiecewiseTrajectory& operator=(const PiecewiseTrajectory& other) {
    if (this != &other) assign(other);
    return *this;
  }

  /// Reserve storage for up to `max_segments` segments (the only allocating call).
  void reserve(std::size_t max_segments) {
    segments_.reserve(max_segments);
    starts_.reserve(max_segments + 1);
  }
  [[nodiscard]] std::size_t capacity() const noexcept { return segments_.capacity(); }

  /// Copy `other` into this trajectory (no allocation when other.size() <= capacity()).
  void assign(const PiecewiseTrajectory& other) {
    segments_.assign(other.segments_.begin(), other.segments_.end());
    starts_.assign(other.starts_.begin(), other.starts_.end());
  }

  /// Set the number of segments (allocation-free within capacity); call `finalize()` after
  /// filling the segments to recompute the start times.
  void resize(std::size_t k) {
    segments_.resize(k);
    starts_.resize(k + 1);
  }
  void clear() noexcept {
    segments_.clear();
    starts_.clear();
  }
  [[nodiscard]] Segment& segment(std::size_t i) noexcept { return segments_[i]; }
  [[nodiscard]] const Segment& segment(std::size_t i) const noexcept { return segments_[i]; }
  [[nodiscard]] std::size_t size() const noexcept { return segments_.size(); }
  [[nodiscard]] bool empty() const noexcept { return segments_.empty(); }

  /// Recompute cumulative start times after the segment durations changed.
  void finalize() noexcept {
    if (starts_.size() != segments_.size() + 1) return;
    double t = 0.0;
    for (std::size_t i = 0; i < segments_.size(); ++i) {
      starts_[i] = t;
      t += segments_[i].duration;
    }
    starts_[segments_.size()] = t;
  }

  /// Total duration sum T_i (0 for an empty trajectory).
  [[nodiscard]] double duration() const noexcept { return starts_.empty() ? 0.0 : starts_.back(); }
  /// Global start time of segment i (i == size() gives duration()).
  [[nodiscard]] double segment_start(std::size_t i) const noexcept { return starts_[i]; }

  /// Index of the segment containing t (clamped to [0, K-1]), binary search.
  [[nodiscard]] std::size_t find_segment(double t) const noexcept {
    const std::size_t k = segments_.size();
    if (k <= 1 || !(t > starts_[1])) return 0;
    if (t >= starts_[k - 1]) return k - 1;
    auto it = std::upper_bound(starts_.begin() + 1, starts_.begin() + static_cast<long>(k), t);
    return static_cast<std::size_t>(it - starts_.begin()) - 1;
  }

  /// d^q p / dt^q at global time t (clamped to [0, duration()]); zero vector if empty.
  [[nodiscard]] Vec evaluate(double t, int derivative = 0) const noexcept {
    if (segments_.empty()) return Vec::Zero();
    const std::size_t i = find_segment(t);
    return segments_[i].evaluate(local_time(i, t), derivative);
  }

  /// Position, velocity and acceleration at global time t in one call.
  void state(double t, Vec& p, Vec& v, Vec& a) const noexcept {
    if (segments_.empty()) {
      p.setZero(); v.setZero(); a.setZero();
      return;
    }
    const std::size_t i = find_segment(t);
    segments_[i].evaluate_pva(local_time(i, t), p, v, a);
  }

  /// Sample p, v, a at `n` times (any order; sorted times are O(1) amortized per point).
  /// Outputs are D x n matrices (or any writable Eigen expressions of that size); a null
  /// pointer skips that output. Allocation-free.
  template <typename P, typename V, typename A>
  void sample(const double* times, std::size_t n, P* positions, V* velocities,
              A* accelerations) const noexcept {
    if (segments_.empty()) return;
    std::size_t i = find_segment(times[0]);
    const std::size_t k = segments_.size();
    Vec p, v, a;
    for (std::size_t s = 0; s < n; ++s) {
      const double t = times[s];
      // walk forward (sorted times) or fall back to the binary search
      if (t < starts_[i]) {
        i = find_segment(t);
      } else {
        while (i + 1 < k && t >= starts_[i + 1]) ++i;
      }
      segments_[i].evaluate_pva(local_time(i, t), p, v, a);
      const auto col = static_cast<Eigen::Index>(s);
      if (positions) positions->col(col) = p;
      if (velocities) velocities->col(col) = v;
      if (accelerations) accelerations->col(col) = a;
    }
  }

 private:
  [[nodiscard]] double local_time(std::size_t i, double t) const noexcept {
    double tl = t - starts_[i];
    const double T = segments_[i].duration;
    if (!(tl > 0.0)) tl = 0.0;  // also maps NaN to 0
    if (tl > T) tl = T;
    return tl;
  }

  std::vector<Segment> segments_;
  std::vector<double> starts_;
};

}  // namespace flytrap::traj
