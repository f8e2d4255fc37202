// Core time optimizer: objective decrease, stationarity, feasibility by construction.
#include <gtest/gtest.h>

#include "random_problems.hpp"
#include "support/alloc_guard.hpp"

namespace {
using namespace flytrap::traj;
using flytrap::traj::testing::arena_waypoints;

double objective(const MinDerivativeProblem<3>& pb, const MinDerivativeSettings& s, double rho) {
  BandedMinDerivativeSolver<3> solver(s, pb.num_segments());
  EXPECT_TRUE(solver.solve_states(pb).ok());
  double F = solver.cost(pb.durations);
  for (double T : pb.durations) F += rho * T;
  return F;
}

TEST(TrajectoryTimeOptimization, UnconstrainedOptimumIsStationary) {
  std::mt19937 rng(31);
  auto w = arena_waypoints(rng, 6);
  std::vector<double> T;
  ASSERT_TRUE(segment_times(w, TimeAllocation::Heuristic, SegmentTimeSettings{10, 5, 1, 6.5}, T).ok());
  MinDerivativeSettings s{4, 9};
  auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
  TimeOptimizationSettings st;
  st.rho = 100.0;
  st.limits = {1e6, 1e6};  // inactive
  st.max_iterations = 200;
  TimeOptimizer<3> opt;
  ASSERT_TRUE(opt.setup(s, 5).ok());
  PiecewiseTrajectory<3> tr;
  tr.reserve(5);
  const double F0 = objective(pb, s, st.rho);
  auto info = opt.optimize(pb, st, tr);
  ASSERT_TRUE(info) << info.message.c_str();
  EXPECT_LT(info.objective, F0);
  EXPECT_NEAR(info.objective, objective(pb, s, st.rho), 1e-9 * info.objective);
  // stationarity: dF/dT = dJ/dT + rho = 0 (relative to rho)
  BandedMinDerivativeSolver<3> solver(s, 5);
  ASSERT_TRUE(solver.solve_states(pb).ok());
  std::vector<double> g(5);
  solver.cost_gradient(pb.durations, g.data());
  for (int i = 0; i < 5; ++i) EXPECT_LT(std::abs(g[i] + st.rho), 1e-4 * st.rho) << i;
  // scale law for rest to rest: at the optimum (2r - 1) J = rho sum T
  EXPECT_NEAR(7.0 * info.cost, st.rho * info.total_time, 1e-4 * st.rho * info.total_time);
}

TEST(TrajectoryTimeOptimization, ActiveLimitsFeasibleAndBetterThanScaledStart) {
  std::mt19937 rng(32);
  MinDerivativeSettings s{4, 9};
  TimeOptimizer<3> opt;
  ASSERT_TRUE(opt.setup(s, 10).ok());
  for (int trial = 0; trial < 10; ++trial) {
    auto w = arena_waypoints(rng, 11);
    std::vector<double> T;
    ASSERT_TRUE(paper_segment_times(w, SegmentTimeSettings{}, T).ok());
    auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
    TimeOptimizationSettings st;
    st.rho = 1e4;  // aggressive: the limits bind
    st.limits = {15.0, 20.0};
    // baseline: the start times, stretched to the limits
    BandedMinDerivativeSolver<3> solver(s, 10);
    PiecewiseTrajectory<3> base;
    ASSERT_TRUE(solver.solve(pb, base));
    auto sc = time_scale_to_limits(base, st.limits);
    ASSERT_TRUE(sc);
    const double Fbase = trajectory_cost(base, 4) + st.rho * base.duration();
    PiecewiseTrajectory<3> tr;
    tr.reserve(10);
    auto info = opt.optimize(pb, st, tr);
    ASSERT_TRUE(info) << info.message.c_str();
    const auto m = trajectory_maxima(tr);
    EXPECT_LE(m.speed, 15.0 * (1 + 1e-6));
    EXPECT_LE(m.acceleration, 20.0 * (1 + 1e-6));
    EXPECT_LE(info.objective, Fbase * (1 + 1e-12));
    EXPECT_NEAR(info.objective, trajectory_cost(tr, 4) + st.rho * tr.duration(), 1e-9 * info.objective);
  }
}

TEST(TrajectoryTimeOptimization, OptimizeAllocatesNothingAfterSetup) {
  std::mt19937 rng(33);
  auto w = arena_waypoints(rng, 11);
  std::vector<double> T;
  ASSERT_TRUE(paper_segment_times(w, SegmentTimeSettings{}, T).ok());
  auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
  TimeOptimizer<3> opt;
  ASSERT_TRUE(opt.setup({4, 9}, 10).ok());
  PiecewiseTrajectory<3> tr;
  tr.reserve(10);
  TimeOptimizationSettings st;
  st.rho = 1e3;
  auto pb2 = pb;
  flytrap::test::AllocationGuard guard;
  auto info = opt.optimize(pb2, st, tr);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_TRUE(info) << info.message.c_str();
}

TEST(TrajectoryTimeOptimization, BadInputAndInfeasibleBoundary) {
  TimeOptimizer<3> opt;
  PiecewiseTrajectory<3> tr;
  Eigen::Matrix<double, 3, Eigen::Dynamic> w(3, 3);
  w << 0, 10, 20, 0, 0, 0, 0, 0, 0;
  auto pb = MinDerivativeProblem<3>::waypoints(w, {2.0, 2.0}, 3);
  TimeOptimizationSettings st;
  EXPECT_EQ(opt.optimize(pb, st, tr).status, flytrap::Status::NotReady);
  ASSERT_TRUE(opt.setup({4, 9}, 2).ok());
  st.rho = -1;
  EXPECT_EQ(opt.optimize(pb, st, tr).status, flytrap::Status::InvalidInput);
  st.rho = 1;
  st.limits.v_max = 0;
  EXPECT_EQ(opt.optimize(pb, st, tr).status, flytrap::Status::InvalidInput);
  // a fixed start velocity above v_max can never be feasible
  st.limits.v_max = 15;
  pb.vertices[0].fix(1, Eigen::Vector3d(20, 0, 0));
  auto info = opt.optimize(pb, st, tr);
  EXPECT_EQ(info.status, flytrap::Status::Infeasible);
  EXPECT_FALSE(info.message.empty());
}

TEST(TrajectoryPlanner, OneCallPipelineIsFeasible) {
  std::mt19937 rng(34);
  auto w = arena_waypoints(rng, 8);
  for (auto rule : {TimeAllocation::Paper, TimeAllocation::Heuristic, TimeAllocation::Ramp, TimeAllocation::Optimize}) {
    PlanSettings s;
    s.time_allocation = rule;
    s.rho = 1e3;
    auto r = plan_min_snap<3>(w, s);
    ASSERT_TRUE(r) << r.message.c_str();
    const auto m = trajectory_maxima(r.trajectory);
    EXPECT_LE(m.speed, s.v_max * (1 + 1e-6));
    EXPECT_LE(m.acceleration, s.a_max * (1 + 1e-6));
    EXPECT_NEAR(r.cost, trajectory_cost(r.trajectory, 4), 1e-9 * r.cost);
    EXPECT_LT((r.trajectory.evaluate(r.trajectory.duration()) - w.col(7)).norm(), 1e-6);
  }
  // nonzero start velocity (e.g. replanning in flight) is kept exactly
  PlanSettings s;
  Eigen::Matrix<double, 3, Eigen::Dynamic> sv(3, 1);
  sv << 3.0, -1.0, 0.5;
  auto r = plan_min_snap<3>(w, s, &sv);
  ASSERT_TRUE(r) << r.message.c_str();
  EXPECT_LT((r.trajectory.evaluate(0.0, 1) - sv.col(0)).norm(), 1e-9);
  EXPECT_LE(r.maxima.speed, s.v_max * (1 + 1e-6));
  // given times
  PlanSettings g;
  g.time_allocation = TimeAllocation::Given;
  g.enforce_limits = false;
  g.segment_times.assign(7, 3.0);
  auto rg = plan_min_snap<3>(w, g);
  ASSERT_TRUE(rg);
  EXPECT_NEAR(rg.trajectory.duration(), 21.0, 1e-12);
  g.segment_times.assign(6, 3.0);
  EXPECT_EQ(plan_min_snap<3>(w, g).status, flytrap::Status::InvalidInput);
}

}  // namespace
