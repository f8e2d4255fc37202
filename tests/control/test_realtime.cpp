// No heap allocation in prepare / feedback / solve (operator new counted by the allocation guard,
// Eigen's malloc forbidden with EIGEN_RUNTIME_NO_MALLOC), including the failure paths.
#include <gtest/gtest.h>

#include "closed_loop.hpp"
#include "flytrap/control/rti_solver.hpp"
#include "support/alloc_guard.hpp"

namespace {

using flytrap::nmpc::NodeReference;
using flytrap::nmpc::RtiSolver;
using flytrap::nmpc::TrackingOcp;
using State = RtiSolver::State;

void set_refs(TrackingOcp& ocp, double t) {
  for (int k = 0; k < ocp.horizon(); ++k) {
    const auto r = flytrap::test::circle(t + 0.1 * k, 10.0, 8.0);  // bounds active
    ocp.set_reference(k, NodeReference{r.p, r.v, r.a, 0.0});
  }
  const auto r = flytrap::test::circle(t + 0.1 * ocp.horizon(), 10.0, 8.0);
  ocp.set_terminal_reference(NodeReference{r.p, r.v, r.a, 0.0});
}

void run_loop_without_allocation(TrackingOcp& ocp, bool rate, bool soft = false) {
  RtiSolver solver(ocp);
  State x = State::Zero();
  x(0) = 10.0;
  set_refs(ocp, 0.0);
  solver.feedback(x);  // first call initializes
  int failures = 0, active = 0, kinks = 0;
  flytrap::test::AllocationGuard guard;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int i = 1; i < 200; ++i) {
    const double t = 0.01 * i;
    set_refs(ocp, t);
    solver.prepare();
    const auto& info = (i % 10 == 0) ? solver.solve(x) : solver.feedback(x);
    failures += !flytrap::usable(info.status);
    active += info.active_bounds;
    kinks += info.soft_kinks;
    x = ocp.model.step(x, info.u, ocp.params(0), 0.01);
    if (rate) ocp.u_prev = info.u;
  }
  // failure paths: NaN state, then recovery
  State bad = x;
  bad(2) = std::nan("");
  solver.feedback(bad);
  solver.solve(bad);
  solver.prepare();
  solver.feedback(x);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(failures, 0);
  EXPECT_GT(active, 0);  // the bound handling was exercised
  if (soft) {
    EXPECT_GT(kinks, 0);  // the soft bounds were held at their bounds (kink system)
  }
}

TEST(RtiRealtime, PrepareFeedbackAndSqpDoNotAllocate) {
  TrackingOcp ocp;
  run_loop_without_allocation(ocp, false);
}

TEST(RtiRealtime, WithRatePenaltyDoNotAllocate) {
  TrackingOcp ocp;
  ocp.rate_weight << 20.0, 20.0, 1.0;
  ocp.u_prev << 0.0, 0.0, ocp.model.params.gravity;
  run_loop_without_allocation(ocp, true);
}

TEST(RtiRealtime, WithSoftStateBoundsDoNotAllocate) {
  TrackingOcp ocp;
  // arena wall inside the R = 10 m circle and an altitude band above the reference altitude
  ocp.set_soft_position_box(Eigen::Vector3d(-9.0, -100.0, -100.0), Eigen::Vector3d(9.0, 100.0, 100.0), 300.0);
  ocp.set_soft_altitude_band(0.02, 5.0, 300.0);
  run_loop_without_allocation(ocp, false, true);
  ocp.rate_weight << 20.0, 20.0, 1.0;
  ocp.u_prev << 0.0, 0.0, ocp.model.params.gravity;
  run_loop_without_allocation(ocp, true, true);
}

}  // namespace
