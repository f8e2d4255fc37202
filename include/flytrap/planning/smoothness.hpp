#pragma once
// Smoothness term (paper Eq. f_s = 1/2 int_0^1 |d xi / ds|^2 ds), discretized with forward
// differences: f_s = 1 / (2 ds) * sum_{i=0}^{N-2} |x_{i+1} - x_i|^2, ds = 1 / (N - 1).
// Exact gradient: d f_s / d x_i = (2 x_i - x_{i-1} - x_{i+1}) / ds (one-sided at the ends).
// Its Hessian on the interior points is A = K / ds, K = tridiag(-1, 2, -1): the CHOMP metric.

#include "flytrap/planning/cost_term.hpp"

namespace flytrap::chomp {

template <int Dim>
struct Smoothness {
  static constexpr std::string_view kName = "smoothness";
  static constexpr double kDefaultWeight = 1.0;  ///< w1 (paper)
  struct Data {};

  [[nodiscard]] Data make_data(Eigen::Index /*num_points*/) const noexcept { return {}; }

  [[nodiscard]] double value(const Path<Dim>& x, Data& /*data*/) const noexcept {
    const Eigen::Index n = x.cols();
    double f = 0.0;
    for (Eigen::Index i = 0; i + 1 < n; ++i) f += (x.col(i + 1) - x.col(i)).squaredNorm();
    return 0.5 * f / path_spacing(n);
  }

  double add_gradient(const Path<Dim>& x, Data& /*data*/, double weight,
                      Path<Dim>& grad) const noexcept {
    const Eigen::Index n = x.cols();
    const double inv_ds = 1.0 / path_spacing(n);
    const double k = weight * inv_ds;
    double f = 0.0;
    for (Eigen::Index i = 0; i + 1 < n; ++i) {
      const Point<Dim> dx = x.col(i + 1) - x.col(i);
      f += dx.squaredNorm();
      grad.col(i) -= k * dx;
      grad.col(i + 1) += k * dx;
    }
    return 0.5 * f * inv_ds;
  }
};

}  // namespace flytrap::chomp
