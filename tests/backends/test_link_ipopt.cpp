#include <gtest/gtest.h>

#include "flytrap/backends/ipopt/link_check.hpp"

TEST(IpoptBackend, Links) {
  EXPECT_FALSE(flytrap::backends::ipopt::version().empty());
  EXPECT_TRUE(flytrap::backends::ipopt::application_initializes());
}
