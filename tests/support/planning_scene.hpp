#pragma once
// Scene helpers shared by the planning tests: the Challenge 1 arena and a cylinder obstacle.
#include <Eigen/Core>

#include "flytrap/planning/paper_planner.hpp"

namespace flytrap::test {

/// The 100 x 40 x 20 m arena.
inline chomp::Bounds arena() {
  chomp::Bounds b;
  b.lower = {0.0, 0.0, 0.0};
  b.upper = {100.0, 40.0, 20.0};
  return b;
}

/// A cylinder body of radius r centred at c, moving at v.
inline chomp::Obstacle cylinder(const Eigen::Vector3d& c, double r, const Eigen::Vector3d& v = {0, 0, 0}) {
  chomp::Obstacle o;
  o.center = c;
  o.radius = r;
  o.velocity = v;
  return o;
}

}  // namespace flytrap::test
