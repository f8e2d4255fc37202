#include <gtest/gtest.h>

#include "flytrap/backends/nlopt/link_check.hpp"

TEST(NloptBackend, Links) {
  const auto v = flytrap::backends::nlopt_link::version();
  EXPECT_GE(v[0], 2);
  EXPECT_NEAR(flytrap::backends::nlopt_link::minimize_quadratic(), 3.0, 1e-8);
}
