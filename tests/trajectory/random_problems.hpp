#pragma once
// Seeded random problems in the Challenge 1 arena (100 x 40 x 20 m), shared by the tests.
#include <random>
#include <vector>

#include "flytrap/trajectory/trajectory.hpp"

namespace flytrap::traj::testing {

using Wp3 = Eigen::Matrix<double, 3, Eigen::Dynamic>;

inline Wp3 arena_waypoints(std::mt19937& rng, int M, double min_gap = 1.0) {
  std::uniform_real_distribution<double> ux(0, 100), uy(0, 40), uz(0, 20);
  Wp3 w(3, M);
  for (int j = 0; j < M; ++j) {
    do {
      w.col(j) << ux(rng), uy(rng), uz(rng);
    } while (j > 0 && (w.col(j) - w.col(j - 1)).norm() < min_gap);
  }
  return w;
}

/// Independent check: peak speed / acceleration by dense sampling (never above the exact peak).
template <int D>
void sampled_peaks(const PiecewiseTrajectory<D>& tr, int n, double& v, double& a) {
  v = 0;
  a = 0;
  Eigen::Matrix<double, D, 1> p, vv, aa;
  for (int k = 0; k <= n; ++k) {
    tr.state(tr.duration() * k / n, p, vv, aa);
    v = std::max(v, vv.norm());
    a = std::max(a, aa.norm());
  }
}

}  // namespace flytrap::traj::testing
