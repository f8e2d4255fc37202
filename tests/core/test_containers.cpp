#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <deque>

#include "flytrap/core/ring_buffer.hpp"
#include "flytrap/core/time.hpp"
#include "support/alloc_guard.hpp"

using namespace flytrap;

TEST(RingBuffer, BehavesLikeABoundedDeque) {
  RingBuffer<int, 5> rb;
  std::deque<int> ref;
  std::mt19937 rng(3);
  for (int i = 0; i < 5000; ++i) {
    const int op = static_cast<int>(rng() % 4);
    if (op < 2) {
      const bool overwrote = rb.push_back(i);
      ref.push_back(i);
      EXPECT_EQ(overwrote, ref.size() > 5);
      if (ref.size() > 5) ref.pop_front();
    } else if (op == 2) {
      rb.pop_front();
      if (!ref.empty()) ref.pop_front();
    } else {
      rb.pop_back();
      if (!ref.empty()) ref.pop_back();
    }
    ASSERT_EQ(rb.size(), ref.size());
    for (std::size_t k = 0; k < ref.size(); ++k) ASSERT_EQ(rb[k], ref[k]);
    if (!ref.empty()) {
      EXPECT_EQ(rb.front(), ref.front());
      EXPECT_EQ(rb.back(), ref.back());
    }
  }
  rb.clear();
  EXPECT_TRUE(rb.empty());
}

TEST(RingBuffer, NeverAllocates) {
  flytrap::test::AllocationGuard guard;
  RingBuffer<double, 64> rb;
  for (int i = 0; i < 1000; ++i) rb.push_back(i);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_TRUE(rb.full());
  EXPECT_EQ(rb.front(), 1000 - 64);
}

TEST(Time, MonotonicGateRejectsOutOfOrderDuplicatesAndNaN) {
  MonotonicGate gate;
  EXPECT_TRUE(gate.accept(Stamp(1.0)));
  EXPECT_FALSE(gate.accept(Stamp(1.0)));  // duplicate
  EXPECT_FALSE(gate.accept(Stamp(0.5)));  // out of order
  EXPECT_FALSE(gate.accept(Stamp(std::nan(""))));
  EXPECT_FALSE(gate.accept(Stamp(INFINITY)));
  EXPECT_TRUE(gate.accept(Stamp(1.0025)));
  EXPECT_EQ(gate.rejected(), 4);
  EXPECT_DOUBLE_EQ(gate.last().sec, 1.0025);
  EXPECT_DOUBLE_EQ(Stamp(2.0) - Stamp(0.5), 1.5);
  EXPECT_LT(Stamp(1.0), Stamp(1.0) + 1e-9);
}

TEST(Time, StopwatchIsMonotonic) {
  Stopwatch sw;
  const double a = sw.elapsed_s();
  const double b = sw.elapsed_s();
  EXPECT_GE(a, 0.0);
  EXPECT_GE(b, a);
}
