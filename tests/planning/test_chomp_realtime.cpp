// No allocation inside solve: counting operator new AND Eigen's runtime malloc check
// (this executable is compiled with EIGEN_RUNTIME_NO_MALLOC).
#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "compile this test with EIGEN_RUNTIME_NO_MALLOC"
#endif
#include <gtest/gtest.h>

#include "flytrap/planning/planning.hpp"
#include "support/alloc_guard.hpp"

namespace fc = flytrap::chomp;

namespace {
struct NoMalloc {
  NoMalloc() { Eigen::internal::set_is_malloc_allowed(false); }
  ~NoMalloc() { Eigen::internal::set_is_malloc_allowed(true); }
};
}  // namespace

TEST(ChompRealtime, SolveAllocatesNothing) {
  for (int n : {50, 100, 400}) {
    fc::PaperPlannerSettings s;
    s.chomp.num_points = n;
    s.chomp.time_budget_s = 0.0;  // statuses independent of machine load
    fc::PaperPlanner planner(s);
    fc::Bounds b;
    b.lower = {0, 0, 0};
    b.upper = {100, 40, 20};
    fc::Obstacle o[2];
    o[0].center = {50, 20, 10};
    o[0].radius = 1.5;
    o[1].center = {30, 25, 10};
    o[1].velocity = {1, -1, 0};
    o[1].radius = 1.0;
    fc::Path<3> warm(3, n);
    {
      // Warm-up call outside the guard (first-touch of nothing: all was allocated at setup).
      planner.plan({10, 20, 10}, {90, 20, 10}, o, b, 5.0);
      warm = planner.result().path;
    }
    flytrap::test::AllocationGuard guard;
    {
      NoMalloc no_malloc;
      const auto& r = planner.plan({10, 20, 10}, {90, 21, 11}, o, b, 5.0);
      EXPECT_TRUE(flytrap::succeeded(r.status)) << r.message.c_str();
      EXPECT_GT(r.iterations, 0);
      const auto& r2 = planner.replan(warm, o, b, 5.0);
      EXPECT_TRUE(flytrap::usable(r2.status)) << r2.message.c_str();
      // Error paths too.
      const auto& r3 = planner.plan({std::nan(""), 0, 0}, {1, 1, 1}, o, b);
      EXPECT_EQ(r3.status, flytrap::Status::InvalidInput);
      const auto& r4 = planner.plan({50.2, 20, 10}, {90, 20, 10}, o, b);  // start in a body
      EXPECT_EQ(r4.status, flytrap::Status::Collision);
    }
    EXPECT_EQ(guard.allocations(), 0u) << "N = " << n;
  }
}

TEST(ChompRealtime, GenericChompAllocatesNothing) {
  using C = fc::Chomp<3, fc::Smoothness<3>, fc::HingeObstacles, fc::AltitudeBand>;
  C::Settings s;
  s.num_points = 64;
  s.time_budget_s = 0.0;
  C chomp(s);
  fc::Obstacle o;
  o.center = {5, 0.2, 2};
  o.radius = 0.8;
  ASSERT_TRUE(chomp.term<fc::HingeObstacles>().set.set(std::span<const fc::Obstacle>(&o, 1)).ok());
  chomp.term<fc::AltitudeBand>() = fc::AltitudeBand(0.5, 5.0);
  flytrap::test::AllocationGuard guard;
  {
    NoMalloc no_malloc;
    const auto& r = chomp.solve(fc::Point<3>(0, 0, 2), fc::Point<3>(10, 0, 2));
    EXPECT_TRUE(flytrap::succeeded(r.status)) << r.message.c_str();
    EXPECT_GT(r.min_clearance[0], 0.0);
  }
  EXPECT_EQ(guard.allocations(), 0u);
}
