#pragma once
// Input validation at the API boundary. Each helper returns Status::InvalidInput with a message
// naming the offending field (and the first bad index), or success. The hot paths trust inputs
// checked here once.

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <initializer_list>

#include "flytrap/core/status.hpp"

namespace flytrap {

/// Finite scalar.
inline Result check_finite(double value, const char* name) noexcept {
  if (std::isfinite(value)) return Result::success();
  return Result::error(Status::InvalidInput, "%s is not finite (%g)", name, value);
}

/// Every coefficient finite; the message names the first bad (row, col).
template <typename Derived>
Result check_finite(const Eigen::DenseBase<Derived>& x, const char* name) noexcept {
  for (Eigen::Index j = 0; j < x.cols(); ++j)
    for (Eigen::Index i = 0; i < x.rows(); ++i)
      if (!std::isfinite(static_cast<double>(x(i, j)))) {
        if (x.cols() == 1)
          return Result::error(Status::InvalidInput, "%s[%ld] is not finite (%g)", name,
                               static_cast<long>(i), static_cast<double>(x(i, j)));
        return Result::error(Status::InvalidInput, "%s(%ld,%ld) is not finite (%g)", name,
                             static_cast<long>(i), static_cast<long>(j),
                             static_cast<double>(x(i, j)));
      }
  return Result::success();
}

/// Exact size match.
inline Result check_size(std::ptrdiff_t actual, std::ptrdiff_t expected, const char* name) noexcept {
  if (actual == expected) return Result::success();
  return Result::error(Status::InvalidInput, "%s has size %td, expected %td", name, actual,
                       expected);
}

/// Size at least `minimum`.
inline Result check_min_size(std::ptrdiff_t actual, std::ptrdiff_t minimum,
                             const char* name) noexcept {
  if (actual >= minimum) return Result::success();
  return Result::error(Status::InvalidInput, "%s has size %td, needs at least %td", name, actual,
                       minimum);
}

/// Finite and strictly positive.
inline Result check_positive(double value, const char* name) noexcept {
  if (std::isfinite(value) && value > 0.0) return Result::success();
  return Result::error(Status::InvalidInput, "%s must be finite and > 0 (got %g)", name, value);
}

/// Finite and >= 0.
inline Result check_non_negative(double value, const char* name) noexcept {
  if (std::isfinite(value) && value >= 0.0) return Result::success();
  return Result::error(Status::InvalidInput, "%s must be finite and >= 0 (got %g)", name, value);
}

/// Finite and inside [lo, hi].
inline Result check_in_range(double value, double lo, double hi, const char* name) noexcept {
  if (std::isfinite(value) && value >= lo && value <= hi) return Result::success();
  return Result::error(Status::InvalidInput, "%s must be in [%g, %g] (got %g)", name, lo, hi,
                       value);
}

/// Finite bounds with lo <= hi.
inline Result check_bounds(double lo, double hi, const char* name) noexcept {
  if (!std::isfinite(lo) && !std::isinf(lo))
    return Result::error(Status::InvalidInput, "%s lower bound is NaN", name);
  if (!std::isfinite(hi) && !std::isinf(hi))
    return Result::error(Status::InvalidInput, "%s upper bound is NaN", name);
  if (lo <= hi) return Result::success();
  return Result::error(Status::InvalidInput, "%s bounds are inconsistent: min %g > max %g", name,
                       lo, hi);
}

/// Element-wise lo <= hi for vectors of equal size (NaN rejected, +-Inf allowed).
template <typename A, typename B>
Result check_bounds(const Eigen::DenseBase<A>& lo, const Eigen::DenseBase<B>& hi,
                    const char* name) noexcept {
  if (lo.size() != hi.size())
    return Result::error(Status::InvalidInput, "%s bounds have sizes %ld and %ld", name,
                         static_cast<long>(lo.size()), static_cast<long>(hi.size()));
  for (Eigen::Index i = 0; i < lo.size(); ++i) {
    const double l = lo.derived().coeff(i), h = hi.derived().coeff(i);
    if (std::isnan(l) || std::isnan(h))
      return Result::error(Status::InvalidInput, "%s bound [%ld] is NaN", name,
                           static_cast<long>(i));
    if (l > h)
      return Result::error(Status::InvalidInput,
                           "%s bounds are inconsistent at [%ld]: min %g > max %g", name,
                           static_cast<long>(i), l, h);
  }
  return Result::success();
}

/// Chain checks: returns the first failure. Usage: `if (auto r = first_error(a, b, c); !r) ...`
inline Result first_error(std::initializer_list<Result> results) noexcept {
  for (const Result& r : results)
    if (!r) return r;
  return Result::success();
}

}  // namespace flytrap
