#pragma once
// Summary statistics for campaign tables and logs (not for real-time paths: quantile sorts a copy).
//   quantile(v, q)         the q-quantile, linear between order statistics (NumPy's default);
//   wilson_interval(k, n)  the 95 % Wilson score interval of a success rate k / n.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace flytrap {

/// The q-quantile (q in [0, 1], clamped) of v, interpolated linearly between the order
/// statistics at q * (n - 1): quantile(v, 0.5) is the median, the mean of the middle two for even
/// n. NaN for an empty v or a NaN q. Takes v by value: the caller's order is kept.
[[nodiscard]] inline double quantile(std::vector<double> v, double q) {
  if (v.empty() || std::isnan(q)) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] + f * (v[i + 1] - v[i]) : v[i];
}

struct Interval {
  double lo = NAN, hi = NAN;
};

/// The 95 % Wilson score interval of the rate k / n (z = 1.96): unlike the normal approximation
/// it stays inside [0, 1] and is not empty at k = 0 or k = n. With no trials (n = 0) the rate can
/// be anything: [0, 1]. NaN bounds for n < 0 or k outside [0, n].
[[nodiscard]] inline Interval wilson_interval(long k, long n) {
  if (n == 0 && k == 0) return {0.0, 1.0};
  if (n <= 0 || k < 0 || k > n) return {};
  const double z = 1.959963984540054, nn = static_cast<double>(n), p = static_cast<double>(k) / nn;
  const double d = 1.0 + z * z / nn;
  const double c = (p + z * z / (2.0 * nn)) / d;
  const double h = z * std::sqrt(p * (1.0 - p) / nn + z * z / (4.0 * nn * nn)) / d;
  return {std::max(0.0, c - h), std::min(1.0, c + h)};
}

}  // namespace flytrap
