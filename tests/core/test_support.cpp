// The test utilities are themselves tested: a guard that never fires or a finite-difference
// checker that always agrees would make every other test meaningless.
#include <gtest/gtest.h>
#include <gtest/gtest-spi.h>

#include <memory>
#include <vector>

#include "support/alloc_guard.hpp"
#include "support/eigen_matchers.hpp"
#include "support/finite_diff.hpp"

using namespace flytrap::test;

TEST(AllocationGuard, CountsAllocationsInsideTheScope) {
  AllocationGuard guard;
  EXPECT_EQ(guard.allocations(), 0u);
  auto v = std::make_unique<std::vector<int>>(100);
  EXPECT_GE(guard.allocations(), 2u);  // the vector object and its buffer
}

TEST(AllocationGuard, MacroFailsATestThatAllocates) {
  EXPECT_NONFATAL_FAILURE(FLYTRAP_EXPECT_NO_ALLOCATION({ std::vector<double> v(10); (void)v; }),
                          "allocated in");
  FLYTRAP_EXPECT_NO_ALLOCATION({ double a[10] = {}; (void)a; });
}

TEST(FiniteDiff, GradientAndJacobianOfKnownFunctions) {
  auto f = [](const Eigen::VectorXd& x) { return std::sin(x(0)) * x(1) + x(1) * x(1) * x(1); };
  Eigen::VectorXd x(2);
  x << 0.7, -1.3;
  Eigen::VectorXd g(2);
  g << std::cos(x(0)) * x(1), std::sin(x(0)) + 3 * x(1) * x(1);
  EXPECT_LT(relative_error(gradient_fd(f, x), g), 1e-8);
  auto F = [](const Eigen::VectorXd& x) {
    Eigen::VectorXd y(2);
    y << x(0) * x(1), std::exp(x(0));
    return y;
  };
  Eigen::MatrixXd J(2, 2);
  J << x(1), x(0), std::exp(x(0)), 0;
  EXPECT_LT(relative_error(jacobian_fd(F, x), J), 1e-8);
  // and it detects a wrong Jacobian
  Eigen::MatrixXd Jbad = J;
  Jbad(1, 1) = 1e-3;
  EXPECT_GT(relative_error(jacobian_fd(F, x), Jbad), 1e-4);
}

TEST(EigenNear, MatchesAndRejects) {
  const Eigen::Vector3d a(1, 2, 3);
  EXPECT_THAT(a, EigenNear(Eigen::Vector3d(1, 2, 3 + 1e-10), 1e-9));
  EXPECT_THAT(a, ::testing::Not(EigenNear(Eigen::Vector3d(1, 2, 3.1), 1e-3)));
  EXPECT_THAT(a, ::testing::Not(EigenNear(Eigen::Vector3d(1, 2, std::nan("")), 1e-3)));
}
