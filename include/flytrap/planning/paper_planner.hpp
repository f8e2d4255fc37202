#pragma once
// The paper's planner, ready made: PaperChomp = Chomp over the four terms of Eq. 1
// (smoothness w1 = 1, cylinder obstacle w2 = 5, box boundary x,y w3 = 10, altitude band z
// w4 = 15) and PaperPlanner, the one-call entry the mission layer uses in its 10-100 Hz loop:
//
//   flytrap::chomp::PaperPlanner planner;                       // N = 100, paper weights
//   const auto& r = planner.plan(start, goal, obstacles, bounds, /*path_duration=*/2.0);
//   if (r) use(r.path);   // else r.status (Collision, InvalidInput, ...) and r.message say why
//
// Obstacles are physical bodies (radius R_p, optional half height and velocity); the cost radius
// is R = R_p + max(margin, margin_ratio R_p). `path_duration` maps the path to time so moving
// obstacles are avoided where they will be (point i at t = s_i * path_duration); 0 = static.
// `replan` warm-starts from a previous path (same N), for the control loop.

#include <limits>
#include <span>

#include "flytrap/planning/bounds.hpp"
#include "flytrap/planning/chomp.hpp"
#include "flytrap/planning/obstacles.hpp"
#include "flytrap/planning/smoothness.hpp"

namespace flytrap::chomp {

using PaperChomp = Chomp<3, Smoothness<3>, CylinderObstacles, BoxBoundary<3>, AltitudeBand>;

/// Axis-aligned flight volume: x, y through the boundary term, z through the altitude term.
struct Bounds {
  Eigen::Vector3d lower = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
  Eigen::Vector3d upper = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  [[nodiscard]] Result validate() const noexcept { return check_bounds(lower, upper, "bounds"); }
  [[nodiscard]] bool contains(const Eigen::Vector3d& p, double tol = 0.0) const noexcept {
    return ((p - lower).array() >= -tol).all() && ((upper - p).array() >= -tol).all();
  }
};

struct PaperPlannerSettings {
  PaperChomp::Settings chomp{};  ///< N, weights (1, 5, 10, 15), tolerances, budgets
  double margin = 0.5;           ///< safety margin added to every physical radius [m]
  double margin_ratio = 0.3;     ///< ... at least this fraction of the radius
};

class PaperPlanner {
 public:
  using SolveResult = PaperChomp::SolveResult;

  explicit PaperPlanner(const PaperPlannerSettings& settings = {})
      : settings_(settings), chomp_(settings.chomp) {}

  /// Plan start -> goal around `obstacles` inside `bounds`. Allocation-free.
  const SolveResult& plan(const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                          std::span<const Obstacle> obstacles, const Bounds& bounds,
                          double path_duration = 0.0) noexcept {
    if (Result r = configure(obstacles, bounds, path_duration); !r) return chomp_.reject(r);
    return chomp_.solve(start, goal);
  }

  /// Same, with a general path timing (e.g. a per-point time table from a previous trajectory).
  const SolveResult& plan(const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                          std::span<const Obstacle> obstacles, const Bounds& bounds,
                          const PathTiming& timing) noexcept {
    if (Result r = configure(obstacles, bounds, 0.0); !r) return chomp_.reject(r);
    chomp_.term<CylinderObstacles>().set.timing = timing;
    return chomp_.solve(start, goal);
  }

  /// Warm-started re-plan from a previous path (N columns; its ends are start and goal).
  const SolveResult& replan(const Path<3>& initial, std::span<const Obstacle> obstacles,
                            const Bounds& bounds, double path_duration = 0.0) noexcept {
    if (Result r = configure(obstacles, bounds, path_duration); !r) return chomp_.reject(r);
    return chomp_.solve(initial);
  }

  [[nodiscard]] const SolveResult& result() const noexcept { return chomp_.result(); }
  [[nodiscard]] PaperChomp& chomp() noexcept { return chomp_; }
  [[nodiscard]] const PaperPlannerSettings& settings() const noexcept { return settings_; }
  [[nodiscard]] const ObstacleSet& obstacles() const noexcept {
    return chomp_.term<CylinderObstacles>().set;
  }

 private:
  Result configure(std::span<const Obstacle> obstacles, const Bounds& bounds,
                   double path_duration) noexcept {
    if (Result r = first_error({bounds.validate(),
                                check_non_negative(path_duration, "path_duration"),
                                check_non_negative(settings_.margin, "margin"),
                                check_non_negative(settings_.margin_ratio, "margin_ratio")});
        !r)
      return r;
    ObstacleSet& set = chomp_.term<CylinderObstacles>().set;
    if (Result r = set.set(obstacles); !r) return r;
    set.margin = settings_.margin;
    set.margin_ratio = settings_.margin_ratio;
    set.timing = PathTiming{0.0, path_duration};
    chomp_.term<BoxBoundary<3>>() =
        BoxBoundary<3>(bounds.lower.x(), bounds.upper.x(), bounds.lower.y(), bounds.upper.y());
    chomp_.term<AltitudeBand>() = AltitudeBand(bounds.lower.z(), bounds.upper.z());
    return Result::success();
  }

  PaperPlannerSettings settings_;
  PaperChomp chomp_;
};

}  // namespace flytrap::chomp
