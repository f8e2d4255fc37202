// CHOLMOD solver against the banded and dense solvers and the reference data.
#include <gtest/gtest.h>

#include <filesystem>

#include "flytrap/backends/suitesparse/min_snap_cholmod.hpp"
#include "random_problems.hpp"

namespace {
using namespace flytrap::traj;
using flytrap::traj::testing::arena_waypoints;

TEST(TrajectoryCholmod, AgreesWithBandedAndDense) {
  std::mt19937 rng(51);
  std::uniform_real_distribution<double> u(-2, 2);
  for (int trial = 0; trial < 30; ++trial) {
    const int K = 1 + trial % 9;
    auto w = arena_waypoints(rng, K + 1);
    std::vector<double> T;
    ASSERT_TRUE(segment_times(w, TimeAllocation::Heuristic, SegmentTimeSettings{10, 5, 1, 6.5}, T).ok());
    const int degree = trial % 2 ? 9 : 7;
    MinDerivativeSettings s{trial % 3 == 0 ? 3 : (degree == 9 ? 4 : 3), degree};
    auto pb = MinDerivativeProblem<3>::waypoints(w, T, 2 + trial % 2);
    if (K >= 3 && trial % 4 == 0) pb.vertices[1].release(0);              // pass-near point
    if (K >= 2 && trial % 5 == 0) pb.vertices[1].fix(1, Eigen::Vector3d(u(rng), u(rng), u(rng)));
    suitesparse::CholmodMinDerivativeSolver<3> ch;
    ASSERT_TRUE(ch.setup(s).ok());
    BandedMinDerivativeSolver<3> bd(s, K);
    PiecewiseTrajectory<3> a, b, c;
    auto ia = ch.solve(pb, a);
    auto ib = bd.solve(pb, b);
    auto ic = solve_dense(pb, s, c);
    ASSERT_TRUE(ia) << ia.message.c_str();
    ASSERT_TRUE(ib && ic);
    EXPECT_NEAR(ia.cost, ib.cost, 1e-8 * ib.cost) << trial;
    EXPECT_NEAR(ia.cost, ic.cost, 1e-8 * ic.cost) << trial;
    for (int k = 0; k <= 100; ++k) {
      const double t = a.duration() * k / 100;
      EXPECT_LT((a.evaluate(t) - b.evaluate(t)).norm(), 1e-6);
      EXPECT_LT((a.evaluate(t, 2) - b.evaluate(t, 2)).norm(), 1e-6);
    }
    // a second solve with the same pattern reuses the symbolic analysis
    auto ia2 = ch.solve(pb, a);
    ASSERT_TRUE(ia2);
    EXPECT_NEAR(ia2.cost, ia.cost, 1e-12 * ia.cost);
  }
}

TEST(TrajectoryCholmod, LargeKMatchesBanded) {
  std::mt19937 rng(52);
  auto w = arena_waypoints(rng, 1001);
  std::vector<double> T;
  ASSERT_TRUE(segment_times(w, TimeAllocation::Heuristic, SegmentTimeSettings{10, 5, 1, 6.5}, T).ok());
  auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
  MinDerivativeSettings s{4, 9};
  suitesparse::CholmodMinDerivativeSolver<3> ch;
  ASSERT_TRUE(ch.setup(s).ok());
  BandedMinDerivativeSolver<3> bd(s, 1000);
  PiecewiseTrajectory<3> a, b;
  auto ia = ch.solve(pb, a);
  auto ib = bd.solve(pb, b);
  ASSERT_TRUE(ia && ib);
  EXPECT_NEAR(ia.cost, ib.cost, 1e-8 * ib.cost);
  double err = 0;
  for (int k = 0; k <= 5000; ++k) {
    const double t = a.duration() * k / 5000;
    err = std::max(err, (a.evaluate(t) - b.evaluate(t)).norm());
  }
  EXPECT_LT(err, 1e-6);
}

TEST(TrajectoryCholmod, BadInputAndUnderConstrained) {
  suitesparse::CholmodMinDerivativeSolver<3> ch;
  PiecewiseTrajectory<3> tr;
  Eigen::Matrix<double, 3, Eigen::Dynamic> w(3, 3);
  w << 0, 1, 2, 0, 1, 2, 0, 1, 2;
  auto pb = MinDerivativeProblem<3>::waypoints(w, {1.0, 1.0}, 3);
  EXPECT_EQ(ch.solve(pb, tr).status, flytrap::Status::NotReady);
  ASSERT_TRUE(ch.setup({4, 9}).ok());
  auto bad = MinDerivativeProblem<3>::waypoints(w, {1.0, -1.0}, 3);
  EXPECT_EQ(ch.solve(bad, tr).status, flytrap::Status::InvalidInput);
  auto under = MinDerivativeProblem<3>::waypoints(w, {1.0, 1.0}, 0);
  EXPECT_EQ(ch.solve(under, tr).status, flytrap::Status::NumericalIssue);
}

}  // namespace
