#pragma once
// Boundary (x, y) and altitude (z) terms of the paper:
//   f_b = c_xmax + c_xmin + c_ymax + c_ymin,   f_a = c_zmax + c_zmin,
//   c_zmax = (z - Z_max)^2 for z >= Z_max (0 otherwise), c_zmin = (z - Z_min)^2 for z <= Z_min.
// Discretized over the interior points so the weights mean the same for any N:
//   f_b = ds * sum_{i=1}^{N-2} sum_{k in {x,y}} (max(0, x_ik - max_k)^2 + max(0, min_k - x_ik)^2).
// (The fixed ends add a constant, which is left out.) Gradient: 2 ds (excess) per coordinate;
// the term is C^1, with a Hessian jump at the bound.

#include <algorithm>
#include <array>

#include "flytrap/planning/cost_term.hpp"

namespace flytrap::chomp {

namespace detail {
/// Squared-excess bound cost over coordinates [First, First + Count) of the interior points.
template <int Dim, int First, int Count>
struct SquaredExcess {
  static_assert(First >= 0 && Count > 0 && First + Count <= Dim, "coordinates out of range");
  std::array<double, Count> lower{};
  std::array<double, Count> upper{};

  SquaredExcess() {
    lower.fill(-1e300);
    upper.fill(1e300);
  }

  struct Data {};
  [[nodiscard]] Data make_data(Eigen::Index /*num_points*/) const noexcept { return {}; }

  [[nodiscard]] double value(const Path<Dim>& x, Data& /*data*/) const noexcept {
    const Eigen::Index n = x.cols();
    double f = 0.0;
    for (Eigen::Index i = 1; i + 1 < n; ++i)
      for (int k = 0; k < Count; ++k) {
        const double v = x(First + k, i);
        const double hi = std::max(0.0, v - upper[k]), lo = std::max(0.0, lower[k] - v);
        f += hi * hi + lo * lo;
      }
    return f * path_spacing(n);
  }

  double add_gradient(const Path<Dim>& x, Data& /*data*/, double weight,
                      Path<Dim>& grad) const noexcept {
    const Eigen::Index n = x.cols();
    const double ds = path_spacing(n);
    const double k2 = 2.0 * weight * ds;
    double f = 0.0;
    for (Eigen::Index i = 1; i + 1 < n; ++i)
      for (int k = 0; k < Count; ++k) {
        const double v = x(First + k, i);
        const double e = std::max(0.0, v - upper[k]) - std::max(0.0, lower[k] - v);
        f += e * e;
        grad(First + k, i) += k2 * e;
      }
    return f * ds;
  }

  /// Clamp a point into the bounds; returns the largest coordinate change.
  double project(Point<Dim>& p) const noexcept {
    double moved = 0.0;
    for (int k = 0; k < Count; ++k) {
      const double v = p(First + k);
      const double c = std::clamp(v, lower[k], upper[k]);
      moved = std::max(moved, std::abs(c - v));
      p(First + k) = c;
    }
    return moved;
  }

  /// Largest distance outside the bounds of a point (0 inside).
  [[nodiscard]] double violation(const Point<Dim>& p) const noexcept {
    double v = 0.0;
    for (int k = 0; k < Count; ++k)
      v = std::max({v, p(First + k) - upper[k], lower[k] - p(First + k)});
    return v;
  }
};
}  // namespace detail

/// Box boundary of the flight area in x and y (paper f_b, weight w3 = 10).
template <int Dim>
struct BoxBoundary : detail::SquaredExcess<Dim, 0, 2> {
  static constexpr std::string_view kName = "boundary";
  static constexpr double kDefaultWeight = 10.0;  ///< w3 (paper)
  BoxBoundary() = default;
  BoxBoundary(double x_min, double x_max, double y_min, double y_max) {
    this->lower = {x_min, y_min};
    this->upper = {x_max, y_max};
  }
};

/// Altitude band in z (paper f_a, weight w4 = 15). 3-D paths only.
struct AltitudeBand : detail::SquaredExcess<3, 2, 1> {
  static constexpr std::string_view kName = "altitude";
  static constexpr double kDefaultWeight = 15.0;  ///< w4 (paper)
  AltitudeBand() = default;
  AltitudeBand(double z_min, double z_max) {
    lower = {z_min};
    upper = {z_max};
  }
};

}  // namespace flytrap::chomp
