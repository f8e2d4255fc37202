#include <gtest/gtest.h>

#include "flytrap/sim/world.hpp"

using namespace flytrap;
using namespace flytrap::sim;

TEST(SimWorld, ResetsAndSteps) {
  Scenario sc;
  World w;
  ASSERT_TRUE(w.reset(sc)) << w.reset(sc).message.c_str();
  Command cmd;
  for (int i = 0; i < 400; ++i) ASSERT_TRUE(w.step(0.01, cmd));
  EXPECT_NEAR(w.time(), 4.0, 1e-12);
  EXPECT_TRUE(w.interceptor().on_ground);
}
