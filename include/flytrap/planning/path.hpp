#pragma once
// CHOMP path type: a Dim x N matrix of waypoints xi = [x_0 ... x_{N-1}] with fixed ends x_0 (start)
// and x_{N-1} (goal). The path parameter is s_i = i ds with ds = 1 / (N - 1), so every discretized
// cost term approximates the same continuous functional for any N (paper, "Motion Planning
// System": f_s = 1/2 int_0^1 |xi'(s)|^2 ds, f_o = int_0^1 c_o(xi(s)) |xi'(s)| ds).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace flytrap::chomp {

/// Dim x N waypoints, column i is x_i. Columns 0 and N-1 are fixed by the planner.
template <int Dim>
using Path = Eigen::Matrix<double, Dim, Eigen::Dynamic>;

template <int Dim>
using Point = Eigen::Matrix<double, Dim, 1>;

/// ds = 1 / (N - 1), the path-parameter spacing.
constexpr double path_spacing(Eigen::Index num_points) noexcept {
  return num_points > 1 ? 1.0 / static_cast<double>(num_points - 1) : 1.0;
}

/// Fill `path` (already N columns) with the straight line from `start` to `goal`, uniformly in s.
template <int Dim>
void straight_line(const Point<Dim>& start, const Point<Dim>& goal, Path<Dim>& path) noexcept {
  const Eigen::Index n = path.cols();
  const double ds = path_spacing(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double s = static_cast<double>(i) * ds;
    path.col(i) = (1.0 - s) * start + s * goal;
  }
  path.col(n - 1) = goal;  // exact end, no rounding
}

/// Polygonal length sum |x_{i+1} - x_i|.
template <int Dim>
double path_length(const Path<Dim>& path) noexcept {
  double len = 0.0;
  for (Eigen::Index i = 0; i + 1 < path.cols(); ++i) len += (path.col(i + 1) - path.col(i)).norm();
  return len;
}

/// How the path maps to time, for moving obstacles: point i is reached at
/// t_i = t0 + s_i * duration (seconds, on the obstacles' clock; t0 = 0 is "now"), or, when a
/// table is given, at t_i = table[i] (linear in between), e.g. the times at which a previous
/// trajectory passed each point. The table is caller-owned memory of `table_size` entries.
struct PathTiming {
  double t0 = 0.0;        ///< time of the start point [s]
  double duration = 0.0;  ///< time to fly the whole path [s]; 0 treats every obstacle as static
  const double* table = nullptr;  ///< optional per-point times (size table_size >= 2)
  Eigen::Index table_size = 0;

  [[nodiscard]] double time_at(double s) const noexcept {
    if (table == nullptr || table_size < 2) return t0 + s * duration;
    const double u = std::clamp(s, 0.0, 1.0) * static_cast<double>(table_size - 1);
    const Eigen::Index i = std::min<Eigen::Index>(static_cast<Eigen::Index>(u), table_size - 2);
    const double f = u - static_cast<double>(i);
    return (1.0 - f) * table[i] + f * table[i + 1];
  }
};

}  // namespace flytrap::chomp
