// 1000 random feasible scenes in the 100 x 40 x 20 m arena (label: slow). The default settings
// must return a path that clears every physical cylinder and stays in the bounds, or a status that
// says it could not: never NaN, never a silently colliding path. Clearance is re-checked here by
// dense sampling of every straight piece (independent of the planner's golden-section check).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "flytrap/planning/planning.hpp"

namespace fc = flytrap::chomp;
using flytrap::Status;

namespace {

struct Scene {
  Eigen::Vector3d start, goal;
  std::vector<fc::Obstacle> obstacles;
  fc::Bounds bounds;
  double duration = 0.0;
};

Scene random_scene(std::mt19937& rng, const fc::PaperPlannerSettings& ps) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  auto u = [&](double a, double b) { return a + (b - a) * u01(rng); };
  Scene sc;
  sc.bounds.lower = {0.0, 0.0, u(0.0, 2.0)};
  sc.bounds.upper = {100.0, 40.0, u(15.0, 20.0)};
  for (;;) {
    sc.obstacles.clear();
    const Eigen::Vector3d lo = sc.bounds.lower + Eigen::Vector3d(1, 1, 1);
    const Eigen::Vector3d hi = sc.bounds.upper - Eigen::Vector3d(1, 1, 1);
    auto rnd_point = [&] {
      return Eigen::Vector3d(u(lo.x(), hi.x()), u(lo.y(), hi.y()), u(lo.z(), hi.z()));
    };
    sc.start = rnd_point();
    sc.goal = rnd_point();
    const double len = (sc.goal - sc.start).norm();
    if (len < 15.0) continue;
    sc.duration = u01(rng) < 0.5 ? 0.0 : len / u(3.0, 10.0);
    const int k = 1 + static_cast<int>(rng() % 3);
    bool ok = true;
    for (int j = 0; j < k && ok; ++j) {
      fc::Obstacle o;
      o.radius = u(0.4, 2.5);
      const double s = u(0.25, 0.75);
      const Eigen::Vector3d on_line = sc.start + s * (sc.goal - sc.start);
      const Eigen::Vector3d off(u(-1, 1), u(-1, 1), u(-0.5, 0.5));
      const bool moving = u01(rng) < 0.3 && sc.duration > 0.0;
      o.velocity = moving ? Eigen::Vector3d(u(-3, 3), u(-3, 3), 0.0) : Eigen::Vector3d::Zero();
      // Centre where the path point at s will be met (at t = s * duration).
      o.center = on_line + o.radius * off - o.velocity * (s * sc.duration);
      // Feasible: ends clear of the cost support at all times; the body inside the bounds with
      // room to pass (at t = 0 and at the meeting time).
      const double R = o.radius + std::max(ps.margin, ps.margin_ratio * o.radius);
      for (double t : {0.0, s * sc.duration, sc.duration}) {
        const Eigen::Vector3d c = o.position(t);
        if ((sc.start - c).norm() < 1.6 * R || (sc.goal - c).norm() < 1.6 * R) ok = false;
      }
      const Eigen::Vector3d cm = o.position(s * sc.duration);
      for (int a = 0; a < 3; ++a)
        if (cm(a) - sc.bounds.lower(a) < 2.0 * R + 1.0 && sc.bounds.upper(a) - cm(a) < 2.0 * R + 1.0)
          ok = false;
      sc.obstacles.push_back(o);
    }
    if (ok) return sc;
  }
}

double dense_clearance(const fc::Path<3>& x, const fc::ObstacleSet& set, int j) {
  const fc::Obstacle& o = set.items[j];
  const int n = static_cast<int>(x.cols());
  double best = 1e300;
  for (int i = 0; i + 1 < n; ++i)
    for (int k = 0; k <= 400; ++k) {
      const double tau = k / 400.0;
      const double s = (i + tau) / (n - 1);
      const Eigen::Vector3d p = (1 - tau) * x.col(i) + tau * x.col(i + 1);
      best = std::min(best, fc::cylinder_signed_distance(p - o.position(set.timing.time_at(s)),
                                                         o.radius, o.body_half_height()));
    }
  return best;
}

}  // namespace

TEST(ChompScenes, ThousandRandomScenes) {
  std::mt19937 rng(20260613);
  fc::PaperPlannerSettings ps;
  ps.chomp.time_budget_s = 0.0;  // deterministic: iteration budget only
  fc::PaperPlanner planner(ps);
  fc::PaperPlanner twin(ps);
  int ok = 0, collision = 0, other = 0, max_it = 0;
  double total_time = 0.0, worst_time = 0.0;
  for (int k = 0; k < 1000; ++k) {
    const Scene sc = random_scene(rng, ps);
    const auto& r = planner.plan(sc.start, sc.goal, sc.obstacles, sc.bounds, sc.duration);
    ASSERT_TRUE(r.path.allFinite()) << k;
    ASSERT_TRUE(std::isfinite(r.cost)) << k;
    total_time += r.solve_time_s;
    worst_time = std::max(worst_time, r.solve_time_s);
    max_it = std::max(max_it, r.iterations);
    if (flytrap::usable(r.status)) {
      // Claimed clear: verify independently, and inside the bounds.
      for (int j = 0; j < r.num_obstacles; ++j) {
        const double dc = dense_clearance(r.path, planner.obstacles(), j);
        ASSERT_GE(dc, -1e-9) << "scene " << k << " obstacle " << j << ": silent collision";
        ASSERT_LE(r.min_clearance[j], dc + 1e-9) << k;
      }
      for (int i = 0; i < r.path.cols(); ++i)
        ASSERT_TRUE(sc.bounds.contains(r.path.col(i), 1e-12)) << "scene " << k << " point " << i;
      ++ok;
    } else if (r.status == Status::Collision) {
      ASSERT_LT(r.min_clearance_all, 0.0) << k;
      ++collision;
      if (std::getenv("FLYTRAP_SCENE_DEBUG"))
        std::printf("scene %d: %s it %d esc %d clear %.3f n_obs %d len %.1f dur %.1f R0 %.2f\n", k,
                    r.message.c_str(), r.iterations, r.escalations, r.min_clearance_all,
                    r.num_obstacles, (sc.goal - sc.start).norm(), sc.duration,
                    sc.obstacles[0].radius);
    } else {
      ++other;
      ADD_FAILURE() << "scene " << k << ": " << flytrap::to_string(r.status) << " "
                    << r.message.c_str();
    }
    // Reproducible: a second planner gives the identical path.
    if (k % 10 == 0) {
      const auto& r2 = twin.plan(sc.start, sc.goal, sc.obstacles, sc.bounds, sc.duration);
      ASSERT_EQ(r2.status, r.status) << k;
      ASSERT_TRUE((r2.path.array() == planner.result().path.array()).all()) << k;
    }
  }
  std::printf("scenes: %d clear, %d collision reported, %d other; max iterations %d; mean %.3f ms, "
              "worst %.3f ms\n",
              ok, collision, other, max_it, total_time / 1000.0 * 1e3, worst_time * 1e3);
  EXPECT_GE(ok, 985);  // the planner solves (nearly) all feasible scenes (measured: 996)
}
