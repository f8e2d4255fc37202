#pragma once
// Central finite differences for checking analytic gradients and Jacobians.
//
//   auto J_fd = flytrap::test::jacobian_fd(f, x);           // f: VectorXd -> VectorXd
//   auto g_fd = flytrap::test::gradient_fd(fs, x);          // fs: VectorXd -> double
//   EXPECT_LT(flytrap::test::relative_error(J, J_fd), 1e-6);
//
// Step h_i = step * max(1, |x_i|); error O(h^2) plus O(eps/h): step 1e-6 gives ~1e-9 relative
// error on smooth functions scaled to O(1).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace flytrap::test {

template <typename F>
Eigen::MatrixXd jacobian_fd(F&& f, const Eigen::VectorXd& x, double step = 1e-6) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd J(f0.size(), x.size());
  Eigen::VectorXd xp = x, xm = x;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double h = step * std::max(1.0, std::abs(x(i)));
    xp(i) = x(i) + h;
    xm(i) = x(i) - h;
    J.col(i) = (f(xp) - f(xm)) / (2.0 * h);
    xp(i) = xm(i) = x(i);
  }
  return J;
}

template <typename F>
Eigen::VectorXd gradient_fd(F&& f, const Eigen::VectorXd& x, double step = 1e-6) {
  Eigen::VectorXd g(x.size());
  Eigen::VectorXd xp = x, xm = x;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double h = step * std::max(1.0, std::abs(x(i)));
    xp(i) = x(i) + h;
    xm(i) = x(i) - h;
    g(i) = (f(xp) - f(xm)) / (2.0 * h);
    xp(i) = xm(i) = x(i);
  }
  return g;
}

/// ||a - b||_max / max(1, ||b||_max): relative for large entries, absolute near zero.
template <typename A, typename B>
double relative_error(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  const double scale = std::max(1.0, b.cwiseAbs().maxCoeff());
  return (a - b).cwiseAbs().maxCoeff() / scale;
}

}  // namespace flytrap::test
