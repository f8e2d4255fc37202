// Chomp<Dim, Terms...>: metric solve against a dense oracle, the weighted fold against finite
// differences, convergence, N-independence, determinism and the robustness list of issue 4.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Dense>

#include "flytrap/planning/planning.hpp"
#include "support/finite_diff.hpp"
#include "support/planning_scene.hpp"

namespace fc = flytrap::chomp;
using flytrap::Status;

namespace {

using flytrap::test::arena;
using flytrap::test::cylinder;

/// Settings without the wall-time budget: statuses must not depend on machine load (sanitizer
/// builds, shared CI cores). The budget itself is tested in ChompRobust.TimeBudgetRespected.
fc::PaperPlannerSettings with_n(int n) {
  fc::PaperPlannerSettings s;
  s.chomp.num_points = n;
  s.chomp.time_budget_s = 0.0;
  return s;
}
fc::PaperPlannerSettings no_budget() { return with_n(100); }

}  // namespace

TEST(Chomp, DefaultSettingsArePaperWeights) {
  fc::PaperChomp::Settings s;
  EXPECT_EQ(s.weights[0], 1.0);
  EXPECT_EQ(s.weights[1], 5.0);
  EXPECT_EQ(s.weights[2], 10.0);
  EXPECT_EQ(s.weights[3], 15.0);
  EXPECT_TRUE(s.validate().ok());
  s.num_points = 2;
  EXPECT_EQ(s.validate().status, Status::InvalidInput);
  EXPECT_THROW(fc::PaperChomp{s}, std::invalid_argument);
}

TEST(Chomp, CovariantDirectionMatchesDenseSolve) {
  for (int n : {3, 4, 10, 57}) {
    fc::PaperChomp::Settings s;
    s.num_points = n;
    fc::PaperChomp chomp(s);
    const fc::Path<3> g = fc::Path<3>::Random(3, n);
    fc::Path<3> d(3, n);
    chomp.covariant_direction(g, d);
    const int m = n - 2;
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(m, m);
    for (int k = 0; k < m; ++k) {
      A(k, k) = 2.0 * (n - 1);
      if (k > 0) A(k, k - 1) = A(k - 1, k) = -1.0 * (n - 1);
    }
    const Eigen::MatrixXd ref = -A.ldlt().solve(g.middleCols(1, m).transpose()).transpose();
    EXPECT_LT((d.middleCols(1, m) - ref).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + ref.norm())) << n;
    EXPECT_EQ(d.col(0).norm(), 0.0);
    EXPECT_EQ(d.col(n - 1).norm(), 0.0);
  }
}

TEST(Chomp, WeightedFoldGradientMatchesFiniteDifferences) {
  fc::PaperPlanner planner(with_n(30));
  const fc::Obstacle obs[] = {cylinder({20, 10, 5}, 1.5), cylinder({12, 6, 4}, 1.0, {1, 0, 0})};
  fc::Bounds b;
  b.lower = {1, 1, 3};
  b.upper = {30, 15, 6};
  // Configure through a zero-iteration plan, then evaluate an arbitrary path.
  auto& chomp = planner.chomp();
  auto s = chomp.settings();
  s.max_iterations = 0;
  ASSERT_TRUE(chomp.set_settings(s).ok());
  planner.plan({0, 0, 2}, {40, 20, 7}, obs, b, 3.0);
  std::mt19937 rng(11);
  std::normal_distribution<double> nd(0.0, 0.4);
  fc::Path<3> x(3, 30);
  fc::straight_line<3>(Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(40, 20, 7), x);
  for (int i = 1; i < 29; ++i) x.col(i) += Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
  fc::Path<3> g = fc::Path<3>::Zero(3, 30);
  const double f = chomp.evaluate(x, &g);
  EXPECT_NEAR(f, chomp.evaluate(x), 1e-10 * f);
  auto fv = [&](const Eigen::VectorXd& v) {
    return chomp.evaluate(Eigen::Map<const fc::Path<3>>(v.data(), 3, 30));
  };
  const Eigen::VectorXd gfd =
      flytrap::test::gradient_fd(fv, Eigen::Map<const Eigen::VectorXd>(x.data(), x.size()));
  EXPECT_LT(flytrap::test::relative_error(Eigen::Map<const Eigen::VectorXd>(g.data(), g.size()),
                                          gfd),
            1e-6);
}

TEST(Chomp, FreeLineConvergesImmediately) {
  fc::PaperPlanner planner(no_budget());
  const auto& r = planner.plan({1, 1, 5}, {60, 30, 10}, {}, arena());
  EXPECT_EQ(r.status, Status::Converged) << r.message.c_str();
  EXPECT_LE(r.iterations, 1);
  EXPECT_NEAR(r.term_costs[0], 0.5 * (59.0 * 59 + 29 * 29 + 25), 1e-6);
  EXPECT_EQ(r.num_obstacles, 0);
}

TEST(Chomp, AvoidsCylinderOnTheLine) {
  fc::PaperPlanner planner(no_budget());
  const fc::Obstacle obs[] = {cylinder({50, 20, 10}, 1.0)};
  const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena());
  ASSERT_TRUE(flytrap::succeeded(r.status)) << r.message.c_str();
  EXPECT_TRUE(r.symmetry_broken);
  EXPECT_EQ(r.num_obstacles, 1);
  EXPECT_GT(r.min_clearance[0], 0.0);
  EXPECT_DOUBLE_EQ(r.min_clearance[0], fc::path_clearance(r.path, planner.obstacles(), 0));
  EXPECT_TRUE(r.path.allFinite());
  EXPECT_EQ(r.path.col(0), Eigen::Vector3d(10, 20, 10));
  EXPECT_EQ(r.path.col(99), Eigen::Vector3d(90, 20, 10));
  // Deterministic side: left of the direction of travel (+x), i.e. +y, and horizontal.
  EXPECT_GT(r.path(1, 50), 20.5);
  EXPECT_NEAR(r.path(2, 50), 10.0, 1e-6);
  // Converged: the A^{-1}-norm of the gradient or the A-norm of the step is below tolerance.
  const auto& s = planner.chomp().settings();
  EXPECT_TRUE(r.gradient_norm <= s.gradient_tolerance || r.step_norm <= s.step_tolerance);
  // Cost bookkeeping.
  double total = 0.0;
  for (std::size_t k = 0; k < 4; ++k) total += r.weights[k] * r.term_costs[k];
  EXPECT_NEAR(total, r.cost, 1e-9 * r.cost);
}

TEST(Chomp, IterationCountIndependentOfN) {
  const fc::Obstacle obs[] = {cylinder({50, 21, 10}, 1.5)};
  int its[3];
  const int ns[3] = {50, 100, 400};
  for (int k = 0; k < 3; ++k) {
    fc::PaperPlannerSettings s = with_n(ns[k]);
    s.chomp.time_budget_s = 0.0;
    fc::PaperPlanner planner(s);
    const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena());
    EXPECT_EQ(r.status, Status::Converged) << ns[k] << ": " << r.message.c_str();
    its[k] = r.iterations;
  }
  // Within a factor 1.5 of each other (and not growing with N).
  const int lo = std::min({its[0], its[1], its[2]}), hi = std::max({its[0], its[1], its[2]});
  EXPECT_LE(hi, 1.5 * lo + 5) << its[0] << " " << its[1] << " " << its[2];
  EXPECT_LE(its[2], 1.5 * its[0] + 5);
}

TEST(Chomp, Deterministic) {
  const fc::Obstacle obs[] = {cylinder({50, 20, 10}, 1.0), cylinder({30, 18, 9}, 2.0, {1, 0.5, 0})};
  fc::PaperPlanner a(no_budget()), b(no_budget());
  const auto& ra = a.plan({10, 20, 10}, {90, 22, 12}, obs, arena(), 4.0);
  const auto& rb = b.plan({10, 20, 10}, {90, 22, 12}, obs, arena(), 4.0);
  ASSERT_EQ(ra.status, rb.status);
  EXPECT_EQ(ra.iterations, rb.iterations);
  EXPECT_TRUE((ra.path.array() == rb.path.array()).all());
  // Repeated runs of the same object too.
  const fc::Path<3> first = ra.path;
  const auto& ra2 = a.plan({10, 20, 10}, {90, 22, 12}, obs, arena(), 4.0);
  EXPECT_TRUE((ra2.path.array() == first.array()).all());
}

TEST(Chomp, WarmStartKeepsASolvedPath) {
  const fc::Obstacle obs[] = {cylinder({50, 20, 10}, 1.0)};
  fc::PaperPlanner planner(no_budget());
  const fc::Path<3> p = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena()).path;
  const int cold_its = planner.result().iterations;
  const auto& r = planner.replan(p, obs, arena());
  EXPECT_TRUE(flytrap::succeeded(r.status));
  EXPECT_LT(r.iterations, std::max(3, cold_its / 4));
  EXPECT_GT(r.min_clearance[0], 0.0);
  // Wrong size is rejected.
  const fc::Path<3> small = fc::Path<3>::Zero(3, 10);
  EXPECT_EQ(planner.replan(small, obs, arena()).status, Status::InvalidInput);
}

TEST(Chomp, MovingTargetAvoidedWhereItWillBe) {
  // The target crosses the path: at t = 0 it is 10 m to the side, it reaches the line when the
  // interceptor gets there (path of 80 m flown in 8 s, crossing at s = 0.5, t = 4 s).
  const fc::Obstacle obs[] = {cylinder({50, 30, 10}, 1.0, {0, -2.5, 0})};
  fc::PaperPlanner planner(no_budget());
  const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena(), 8.0);
  ASSERT_TRUE(flytrap::succeeded(r.status)) << r.message.c_str();
  EXPECT_GT(r.min_clearance[0], 0.0);
  // Planning against the static position would not avoid it.
  const auto& rs = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena(), 0.0);
  ASSERT_TRUE(flytrap::succeeded(rs.status));
  fc::ObstacleSet moving = planner.obstacles();
  moving.timing.duration = 8.0;
  EXPECT_LT(fc::path_clearance(rs.path, moving, 0), 0.0);
}

// ---- robustness -------------------------------------------------------------------------------

TEST(ChompRobust, NanInputRejected) {
  fc::PaperPlanner planner(no_budget());
  const double nan = std::nan("");
  EXPECT_EQ(planner.plan({nan, 0, 1}, {5, 5, 5}, {}, arena()).status, Status::InvalidInput);
  EXPECT_EQ(planner.plan({1, 1, 1}, {5, nan, 5}, {}, arena()).status, Status::InvalidInput);
  const fc::Obstacle bad[] = {cylinder({nan, 0, 0}, 1.0)};
  const auto& r = planner.plan({1, 1, 1}, {5, 5, 5}, bad, arena());
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_FALSE(r.message.empty());
  fc::Bounds inverted = arena();
  inverted.lower.x() = 200;
  EXPECT_EQ(planner.plan({1, 1, 1}, {5, 5, 5}, {}, inverted).status, Status::InvalidInput);
  EXPECT_EQ(planner.plan({1, 1, 1}, {5, 5, 5}, {}, arena(), -1.0).status, Status::InvalidInput);
  fc::Path<3> p = fc::Path<3>::Zero(3, 100);
  p(1, 7) = nan;
  EXPECT_EQ(planner.replan(p, {}, arena()).status, Status::InvalidInput);
}

TEST(ChompRobust, WaypointExactlyOnTheAxis) {
  // Vertical climb through the axis above the obstacle centre: points exactly on the axis.
  const fc::Obstacle obs[] = {cylinder({50, 20, 5}, 1.0)};
  fc::PaperPlanner planner(with_n(21));
  const auto& r = planner.plan({50, 20, 5.5 + 1.9}, {50, 20, 19}, obs, arena());
  EXPECT_TRUE(r.path.allFinite());
  EXPECT_TRUE(std::isfinite(r.cost));
  EXPECT_TRUE(flytrap::usable(r.status) || r.status == Status::Collision) << r.message.c_str();
  // And a path straight through the centre, vertical (symmetric in every horizontal direction).
  const auto& r2 = planner.plan({50, 20, 1}, {50, 20, 9}, obs, arena());
  EXPECT_TRUE(r2.path.allFinite());
  ASSERT_TRUE(flytrap::succeeded(r2.status)) << r2.message.c_str();
  EXPECT_GT(r2.min_clearance[0], 0.0);
}

TEST(ChompRobust, SymmetricSaddleBrokenDeterministically) {
  const fc::Obstacle obs[] = {cylinder({50, 20, 10}, 2.0)};
  fc::PaperPlanner planner(no_budget());
  // Travel in -x: left of travel is -y.
  const auto& r = planner.plan({90, 20, 10}, {10, 20, 10}, obs, arena());
  ASSERT_TRUE(flytrap::succeeded(r.status)) << r.message.c_str();
  EXPECT_TRUE(r.symmetry_broken);
  EXPECT_LT(r.path(1, 50), 18.0);
  // A path that already leans to one side keeps that side (no saddle, no offset).
  const auto& r2 = planner.plan({10, 19.5, 10}, {90, 19.5, 10}, obs, arena());
  ASSERT_TRUE(flytrap::succeeded(r2.status)) << r2.message.c_str();
  EXPECT_FALSE(r2.symmetry_broken);
  EXPECT_LT(r2.path(1, 50), 18.0);
}

TEST(ChompRobust, AliasingCaughtBySegmentCheck) {
  // 5 points over 80 m: spacing 20 m >> R. The obstacle sits between two waypoints, so no
  // waypoint sees any cost, but the straight piece crosses the body: never a silent collision.
  fc::PaperPlannerSettings s = with_n(5);
  fc::PaperPlanner planner(s);
  const fc::Obstacle obs[] = {cylinder({40, 20.3, 10}, 1.0)};
  const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena());
  EXPECT_EQ(r.status, Status::Collision) << r.message.c_str();
  EXPECT_LT(r.min_clearance[0], 0.0);
}

TEST(ChompRobust, StartInsideMarginFadesAndExits) {
  // Start 1.2 m from the axis of a 1 m body (inside the 1.5 m cost radius, outside the body).
  const fc::Obstacle obs[] = {cylinder({50, 20, 10}, 1.0)};
  fc::PaperPlanner planner(no_budget());
  const auto& r = planner.plan({51.2, 20, 10}, {90, 20, 10}, obs, arena());
  EXPECT_TRUE(flytrap::succeeded(r.status)) << r.message.c_str();
  EXPECT_GT(r.min_clearance[0], 0.0);
  // Goal inside the margin (the catch point under the target): also fine.
  const auto& r2 = planner.plan({10, 20, 10}, {50, 20, 10 - 1.2}, obs, arena());
  EXPECT_TRUE(flytrap::succeeded(r2.status)) << r2.message.c_str();
  EXPECT_GT(r2.min_clearance[0], 0.0);
  // Start inside the physical body: cannot be clear, and the result says so.
  const auto& r3 = planner.plan({50.5, 20, 10}, {90, 20, 10}, obs, arena());
  EXPECT_EQ(r3.status, Status::Collision);
  EXPECT_TRUE(r3.path.allFinite());
}

TEST(ChompRobust, GoalOutsideBoundsClamped) {
  fc::PaperPlanner planner(no_budget());
  const auto& r = planner.plan({10, 20, 10}, {120, 50, 25}, {}, arena());
  EXPECT_TRUE(flytrap::succeeded(r.status)) << r.message.c_str();
  EXPECT_TRUE(r.goal_clamped);
  EXPECT_NE(std::string(r.message.c_str()).find("goal clamped"), std::string::npos);
  EXPECT_EQ(r.path.col(99), Eigen::Vector3d(100, 40, 20));
}

TEST(ChompRobust, PathIsProjectedIntoBounds) {
  // Obstacle right at the wall: descent pushes points outside, the final projection clamps them.
  const fc::Obstacle obs[] = {cylinder({50, 39.0, 10}, 1.5)};
  fc::PaperPlanner planner(no_budget());
  const auto& r = planner.plan({10, 38.5, 10}, {90, 38.5, 10}, obs, arena());
  for (int i = 0; i < 100; ++i) EXPECT_TRUE(arena().contains(r.path.col(i))) << i;
  EXPECT_TRUE(r.status == Status::Collision || r.min_clearance[0] >= 0.0);
}

TEST(ChompRobust, CoincidentPoints) {
  fc::PaperPlanner planner(no_budget());
  const auto& r = planner.plan({10, 20, 10}, {10, 20, 10}, {}, arena());
  EXPECT_TRUE(flytrap::succeeded(r.status));
  EXPECT_TRUE(r.path.allFinite());
  const fc::Obstacle obs[] = {cylinder({10, 21.0, 10}, 0.5)};
  const auto& r2 = planner.plan({10, 20, 10}, {10, 20, 10}, obs, arena());
  EXPECT_TRUE(r2.path.allFinite());
  EXPECT_TRUE(std::isfinite(r2.cost));
  // Warm start with duplicated waypoints.
  fc::Path<3> p(3, 100);
  fc::straight_line<3>(Eigen::Vector3d(10, 20, 10), Eigen::Vector3d(90, 20, 10), p);
  for (int i = 40; i < 60; ++i) p.col(i) = p.col(40);
  const fc::Obstacle obs3[] = {cylinder({50, 20, 10}, 1.0)};
  const auto& r3 = planner.replan(p, obs3, arena());
  EXPECT_TRUE(r3.path.allFinite());
  EXPECT_TRUE(flytrap::succeeded(r3.status)) << r3.message.c_str();
}

TEST(ChompRobust, CollisionReportedAfterBoundedEscalation) {
  // A wall of a body across the whole altitude band and width (box pins the path): no way round.
  fc::Bounds narrow = arena();
  narrow.lower.y() = 18.0;
  narrow.upper.y() = 22.0;
  narrow.lower.z() = 8.0;
  narrow.upper.z() = 12.0;
  const fc::Obstacle obs[] = {cylinder({50, 20, 10}, 6.0)};
  fc::PaperPlanner planner(no_budget());
  const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, narrow);
  EXPECT_EQ(r.status, Status::Collision) << r.message.c_str();
  EXPECT_LE(r.escalations, planner.chomp().settings().max_escalations);
  EXPECT_GE(r.escalations, 1);
  EXPECT_LT(r.min_clearance[0], 0.0);
  EXPECT_TRUE(r.path.allFinite());
}

TEST(ChompRobust, TimeBudgetRespected) {
  fc::PaperPlannerSettings s = with_n(400);
  s.chomp.time_budget_s = 1e-5;
  s.chomp.step_tolerance = 0.0;
  s.chomp.gradient_tolerance = 0.0;
  fc::PaperPlanner planner(s);
  const fc::Obstacle obs[] = {cylinder({50, 20, 10}, 1.0)};
  const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena());
  EXPECT_TRUE(r.status == Status::Timeout || r.status == Status::Collision) << r.message.c_str();
  EXPECT_LT(r.solve_time_s, 0.5);  // budget check + final checks; generous for sanitizer builds
  EXPECT_LT(r.iterations, 1000);
}

TEST(Chomp, GenericDimensionTwo) {
  using Chomp2 = fc::Chomp<2, fc::Smoothness<2>, fc::BoxBoundary<2>>;
  Chomp2::Settings s;
  s.num_points = 20;
  s.time_budget_s = 0.0;
  Chomp2 chomp(s, fc::Smoothness<2>{}, fc::BoxBoundary<2>(0, 10, 0, 10));
  const auto& r = chomp.solve(fc::Point<2>(1, 1), fc::Point<2>(12, 5));
  EXPECT_TRUE(flytrap::succeeded(r.status));
  EXPECT_TRUE(r.goal_clamped);
  EXPECT_NEAR(r.path(0, 19), 10.0, 0.0);
}
