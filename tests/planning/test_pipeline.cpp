// Path -> trajectory pipeline: CHOMP path -> waypoints -> paper segment times (f_v) -> min snap
// -> feasibility pass -> check, against independent evaluations.
#include <gtest/gtest.h>

#include <cmath>

#include "flytrap/planning/path_to_trajectory.hpp"
#include "support/planning_scene.hpp"

namespace fc = flytrap::chomp;
using flytrap::Status;

namespace {

using flytrap::test::arena;
using flytrap::test::cylinder;

/// The paper's T_seg, written out independently (f_maxv 6.5, v_max 15, a_max 20).
double tseg(double d, double f_v) {
  return d * (1.0 + 6.5 * 15.0) / (2.0 * 15.0 * f_v * 20.0 * std::exp(-d / (2.0 * 15.0)));
}

/// Fine independent check of a trajectory against bodies (moving on the trajectory's clock).
double fine_clearance(const fc::TrajectoryPipelineResult& r,
                      std::span<const fc::Obstacle> obstacles) {
  const auto& tr = r.plan.trajectory;
  double best = 1e300;
  const int n = 20000;
  for (int k = 0; k <= n; ++k) {
    const double t = tr.duration() * k / n;
    const Eigen::Vector3d p = tr.evaluate(t);
    for (const auto& o : obstacles)
      best = std::min(best, fc::cylinder_signed_distance(p - o.position(t), o.radius,
                                                         o.body_half_height()));
  }
  return best;
}

fc::PaperPlannerSettings no_budget() {
  fc::PaperPlannerSettings s;
  s.chomp.time_budget_s = 0.0;  // statuses independent of machine load
  return s;
}

}  // namespace

TEST(PathToTrajectory, FreeLineUsesPaperSegmentTimes) {
  for (double f_v : {1.0, 4.0}) {
    fc::TrajectoryPipelineSettings ts;
    ts.plan.f_v = f_v;
    fc::PaperTrajectoryPlanner planner(no_budget(), ts);
    const auto& r = planner.plan({10, 20, 10}, {40, 20, 12}, {}, arena());
    ASSERT_EQ(r.status, Status::Ok) << r.message.c_str();
    // Straight 30.07 m path: Douglas-Peucker keeps the ends, the 10 m rule splits it in 4.
    ASSERT_EQ(r.waypoints.cols(), 5);
    ASSERT_EQ(r.plan.segment_times.size(), 4u);
    double total = 0.0;
    for (int i = 0; i < 4; ++i) {
      const double d = (r.waypoints.col(i + 1) - r.waypoints.col(i)).norm();
      EXPECT_NEAR(d, 30.0665 / 4, 0.35);
      EXPECT_NEAR(r.plan.segment_times[i], r.plan.stretch * tseg(d, f_v), 1e-9);
      total += r.plan.segment_times[i];
    }
    EXPECT_LE(r.plan.maxima.speed, 15.0 * (1 + 1e-6));
    EXPECT_LE(r.plan.maxima.acceleration, 20.0 * (1 + 1e-6));
    EXPECT_NEAR(r.duration, total, 1e-9);
    EXPECT_TRUE(r.plan.trajectory.evaluate(0.0).isApprox(Eigen::Vector3d(10, 20, 10), 1e-9));
    EXPECT_TRUE(r.plan.trajectory.evaluate(r.duration).isApprox(Eigen::Vector3d(40, 20, 12), 1e-9));
  }
  // Slow search (f_v = 1) never yields a shorter flight than fast tracking (f_v = 4).
  fc::TrajectoryPipelineSettings slow, fast;
  slow.plan.f_v = 1.0;
  fast.plan.f_v = 4.0;
  fc::PaperTrajectoryPlanner ps(no_budget(), slow), pf(no_budget(), fast);
  const double t_slow = ps.plan({10, 20, 10}, {90, 25, 12}, {}, arena()).duration;
  const double t_fast = pf.plan({10, 20, 10}, {90, 25, 12}, {}, arena()).duration;
  EXPECT_GT(t_slow, t_fast);
}

TEST(PathToTrajectory, AroundACylinderFeasibleAndClear) {
  fc::PaperTrajectoryPlanner planner(no_budget());
  const fc::Obstacle obs[] = {cylinder({50, 20, 10}, 1.0)};
  const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena());
  ASSERT_EQ(r.status, Status::Ok) << r.message.c_str();
  EXPECT_GE(r.waypoints.cols(), 3);
  EXPECT_LE(r.waypoints.cols(), planner.settings().max_waypoints);
  EXPECT_GE(r.min_clearance, 0.0);
  EXPECT_GE(fine_clearance(r, obs), r.min_clearance - 1e-9);  // reported value is a lower bound
  EXPECT_LE(r.plan.maxima.speed, 15.0 * (1 + 1e-6));
  EXPECT_LE(r.plan.maxima.acceleration, 20.0 * (1 + 1e-6));
  // Segment times: the paper's rule on each waypoint distance, times one common stretch.
  for (Eigen::Index i = 0; i + 1 < r.waypoints.cols(); ++i) {
    const double d = (r.waypoints.col(i + 1) - r.waypoints.col(i)).norm();
    EXPECT_NEAR(r.plan.segment_times[i], r.plan.stretch * tseg(d, 4.0), 1e-9 * r.duration);
  }
}

TEST(PathToTrajectory, MovingTargetClearedOnTheTrajectoryClock) {
  fc::PaperTrajectoryPlanner planner(no_budget());
  // Crosses the straight line at about the time the interceptor would be there.
  fc::TrajectoryPipelineSettings ts;
  fc::PaperTrajectoryPlanner probe(no_budget(), ts);
  const double t_line = probe.plan({10, 20, 10}, {90, 20, 10}, {}, arena()).duration;
  const fc::Obstacle obs[] = {cylinder({50, 20 + 0.5 * t_line * 2.0, 10}, 1.0, {0, -2.0, 0})};
  const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena());
  ASSERT_EQ(r.status, Status::Ok) << r.message.c_str();
  EXPECT_GE(r.passes, 1);
  EXPECT_GE(fine_clearance(r, obs), 0.0);
  // The straight-line trajectory would have hit it.
  const fc::Obstacle none[1] = {};
  (void)none;
  const auto& line = probe.plan({10, 20, 10}, {90, 20, 10}, {}, arena());
  double best = 1e300;
  for (int k = 0; k <= 2000; ++k) {
    const double t = line.duration * k / 2000;
    best = std::min(best, fc::cylinder_signed_distance(
                              line.plan.trajectory.evaluate(t) - obs[0].position(t), 1.0, 1.0));
  }
  EXPECT_LT(best, 0.0);
}

TEST(PathToTrajectory, BadInput) {
  fc::PaperTrajectoryPlanner planner(no_budget());
  EXPECT_EQ(planner.plan({std::nan(""), 0, 0}, {1, 1, 1}, {}, arena()).status,
            Status::InvalidInput);
  EXPECT_EQ(planner.plan({5, 5, 5}, {5, 5, 5}, {}, arena()).status, Status::InvalidInput);
  EXPECT_EQ(planner.set_velocity_factor(0.0).status, Status::InvalidInput);
  EXPECT_TRUE(planner.set_velocity_factor(1.0).ok());
  // A colliding CHOMP result is passed through, not turned into a trajectory.
  const fc::Obstacle obs[] = {cylinder({50, 20, 10}, 1.0)};
  const auto& r = planner.plan({50.2, 20, 10}, {90, 20, 10}, obs, arena());
  EXPECT_EQ(r.status, Status::Collision);
}
