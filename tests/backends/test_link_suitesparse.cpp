#include <gtest/gtest.h>

#include "flytrap/backends/suitesparse/link_check.hpp"

TEST(SuiteSparseBackend, CholmodSolves) {
  const double r = flytrap::backends::suitesparse::poisson_residual(1000);
  EXPECT_GE(r, 0.0);
  EXPECT_LT(r, 1e-9);
}
