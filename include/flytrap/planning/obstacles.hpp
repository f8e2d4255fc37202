#pragma once
// Obstacles of the CHOMP planner: the target UAV (and any other body) as a vertical cylinder that
// may move with constant velocity, the paper's obstacle term, the original CHOMP hinge term, and
// the exact clearance check of a polygonal path against the physical bodies.
//
// Physical body of obstacle j: the vertical cylinder of radius R_p and half height H_p around its
// centre c_j(t) = c_j + v_j t. Its signed distance (negative inside) is
//   a = rho - R_p, b = |dz| - H_p,  D = sqrt(max(a,0)^2 + max(b,0)^2)  if a > 0 or b > 0,
//                                  D = max(a, b)                        otherwise,
// with rho the horizontal and dz the vertical offset from the centre. D is convex in the point, so
// its minimum along a straight piece of path (even against a moving centre, which is affine in the
// piece's parameter) is found exactly by golden-section search: segments between waypoints are
// checked, not only the waypoints (no aliasing).
//
// Paper obstacle cost (Eq. 5, 6) with R = R_p + margin (the cost radius):
//   c_o(x) = r/3 (1 - dist/r)^3 for dist <= r, 0 otherwise,  r = R / cos(atan(dist_z / dist)).
// We read "dist" as the 3-D distance |x - c| (the reading that gives a bounded support pushing the
// path away). With cos(atan t) = 1 / sqrt(1 + t^2): r = R sqrt(1 + dz^2 / dist^2), so the support
// is R wide in the horizontal plane through the centre and R sqrt(2) tall on the axis. Writing
// h = r - dist, c_o = h^3 / (3 r^2); with q = dz^2 / dist^2:
//   grad c_o = (h^2/r^2 - 2 h^3/(3 r^3)) grad r - (h^2/r^2) grad dist,
//   grad dist = e / dist,  grad r = R^2 / (2 r) grad q,  grad q = 2 dz / dist^2 e_z - 2 q / dist^2 e,
// with e = x - c. The cost is C^2 at dist = r (h^3), smooth across the axis (rho = 0, dz != 0),
// and at the centre itself (dist -> 0, direction-dependent limit) it takes R/3 with zero gradient
// (the planner breaks that symmetric saddle before it starts, see `break_symmetry`).
//
// The discrete obstacle functional (paper Eq. 4, f_o = int c_o |xi'| ds) over interior points with
// central differences: f_o = sum_{i=1}^{N-2} c_o(x_i, t_i) |x_{i+1} - x_{i-1}| / 2, whose exact
// gradient is taken (including the dependence of |x'| on the neighbours).

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <span>

#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/planning/cost_term.hpp"

namespace flytrap::chomp {

/// Capacity of an obstacle set (fixed, so updating obstacles in a control loop never allocates).
inline constexpr int kMaxObstacles = 16;

/// One body: a vertical cylinder, optionally moving with constant velocity.
struct Obstacle {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();    ///< centre at t = 0 [m] (world ENU)
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< [m/s]; position(t) = center + v t
  double radius = 1.0;        ///< physical radius R_p [m]
  double half_height = -1.0;  ///< physical half height H_p [m]; < 0 means H_p = R_p

  [[nodiscard]] Eigen::Vector3d position(double t) const noexcept { return center + velocity * t; }
  [[nodiscard]] double body_half_height() const noexcept {
    return half_height < 0.0 ? radius : half_height;
  }
};

/// Signed distance from offset e = x - c to the physical cylinder (R_p, H_p); negative inside.
inline double cylinder_signed_distance(const Eigen::Vector3d& e, double radius,
                                       double half_height) noexcept {
  const double a = std::hypot(e.x(), e.y()) - radius;
  const double b = std::abs(e.z()) - half_height;
  if (a > 0.0 || b > 0.0) return std::hypot(std::max(a, 0.0), std::max(b, 0.0));
  return std::max(a, b);
}

/// A fixed-capacity set of obstacles plus the planner's safety margin and the path timing.
struct ObstacleSet {
  std::array<Obstacle, kMaxObstacles> items{};
  int count = 0;
  /// Safety margin added to the physical radius to get the cost radius:
  /// R = R_p + max(margin, margin_ratio * R_p). The ratio keeps the cost support around the whole
  /// physical cylinder (its rim at height H_p = R_p needs R >= 1.155 R_p) with room for the
  /// cubic cost to have a useful gradient there (0.3: measured on the 1000-scene test).
  double margin = 0.5;
  double margin_ratio = 0.3;
  PathTiming timing{};  ///< when each path point is reached (moving obstacles)

  [[nodiscard]] double cost_radius(int j) const noexcept {
    const double rp = items[j].radius;
    return rp + std::max(margin, margin_ratio * rp);
  }
  [[nodiscard]] std::span<const Obstacle> view() const noexcept {
    return {items.data(), static_cast<std::size_t>(count)};
  }

  void clear() noexcept { count = 0; }

  /// Validate and copy obstacles; InvalidInput (set unchanged) when too many or not finite.
  Result set(std::span<const Obstacle> obstacles) noexcept {
    if (obstacles.size() > static_cast<std::size_t>(kMaxObstacles))
      return Result::error(Status::InvalidInput, "%zu obstacles, capacity is %d", obstacles.size(),
                           kMaxObstacles);
    for (std::size_t j = 0; j < obstacles.size(); ++j) {
      const Obstacle& o = obstacles[j];
      if (!o.center.allFinite() || !o.velocity.allFinite())
        return Result::error(Status::InvalidInput, "obstacle %zu: centre or velocity not finite", j);
      if (!(std::isfinite(o.radius) && o.radius > 0.0))
        return Result::error(Status::InvalidInput, "obstacle %zu: radius must be > 0 (got %g)", j,
                             o.radius);
      if (!std::isfinite(o.half_height) || o.half_height == 0.0)
        return Result::error(Status::InvalidInput,
                             "obstacle %zu: half_height must be > 0, or < 0 for = radius", j);
    }
    for (std::size_t j = 0; j < obstacles.size(); ++j) items[j] = obstacles[j];
    count = static_cast<int>(obstacles.size());
    return Result::success();
  }

  /// Check margin and timing.
  [[nodiscard]] Result validate() const noexcept {
    if (timing.table != nullptr)
      for (Eigen::Index i = 0; i < timing.table_size; ++i)
        if (!std::isfinite(timing.table[i]))
          return Result::error(Status::InvalidInput, "timing.table[%ld] is not finite",
                               static_cast<long>(i));
    return first_error({check_non_negative(margin, "margin"),
                        check_non_negative(margin_ratio, "margin_ratio"),
                        check_finite(timing.t0, "timing.t0"),
                        check_non_negative(timing.duration, "timing.duration")});
  }
};

/// Paper cost c_o at offset e = x - c with cost radius R; adds dc/dx * scale into *grad if given.
/// Returns c_o. See the header comment for the formula and the reading of "dist".
inline double paper_cylinder_cost(const Eigen::Vector3d& e, double R, Eigen::Vector3d* grad,
                                  double scale) noexcept {
  const double d2 = e.squaredNorm();
  if (d2 >= 2.0 * R * R) return 0.0;  // outside the largest support radius R sqrt(2)
  const double d = std::sqrt(d2);
  if (d <= 1e-12 * R) return R / 3.0;  // the centre: finite value, zero gradient
  const double dz = e.z();
  const double q = dz * dz / d2;
  const double sq = std::sqrt(1.0 + q);
  const double r = R * sq;
  if (d >= r) return 0.0;
  const double h = r - d;
  const double inv_r = 1.0 / r;
  const double h2r2 = h * h * inv_r * inv_r;
  const double c = h * h2r2 / 3.0;
  if (grad) {
    const double dc_dr = h2r2 - 2.0 / 3.0 * h2r2 * h * inv_r;
    const double dc_dd = -h2r2;
    // grad r = (R / (2 sq)) grad q, grad q = -2 q / d2 e + 2 dz / d2 e_z
    const double k_r = dc_dr * R / (2.0 * sq);
    const double inv_d2 = 1.0 / d2;
    Eigen::Vector3d g = (dc_dd / d - k_r * 2.0 * q * inv_d2) * e;
    g.z() += k_r * 2.0 * dz * inv_d2;
    *grad += scale * g;
  }
  return c;
}

/// Original CHOMP (Ratliff et al. 2009) hinge cost on the signed distance D to the physical body,
/// with clearance margin eps: c = -D + eps/2 (D < 0), (D - eps)^2 / (2 eps) (0 <= D <= eps), 0.
inline double hinge_cylinder_cost(const Eigen::Vector3d& e, double radius, double half_height,
                                  double eps, Eigen::Vector3d* grad, double scale) noexcept {
  const double rho = std::hypot(e.x(), e.y());
  const double a = rho - radius;
  const double b = std::abs(e.z()) - half_height;
  if (a > eps || b > eps) return 0.0;  // D >= max(a, b) > eps
  // D and its gradient.
  Eigen::Vector3d grad_rho = Eigen::Vector3d::Zero();
  if (rho > 1e-12 * radius) grad_rho.head<2>() = e.head<2>() / rho;  // axis: zero (symmetric)
  const Eigen::Vector3d grad_z(0.0, 0.0, e.z() > 0.0 ? 1.0 : (e.z() < 0.0 ? -1.0 : 0.0));
  double D;
  Eigen::Vector3d gD;
  if (a > 0.0 || b > 0.0) {
    const double pa = std::max(a, 0.0), pb = std::max(b, 0.0);
    D = std::hypot(pa, pb);
    gD = (pa * grad_rho + pb * grad_z) / D;
  } else if (a >= b) {
    D = a;
    gD = grad_rho;
  } else {
    D = b;
    gD = grad_z;
  }
  if (D > eps) return 0.0;
  double c, dc;
  if (D < 0.0) {
    c = -D + 0.5 * eps;
    dc = -1.0;
  } else {
    c = (D - eps) * (D - eps) / (2.0 * eps);
    dc = (D - eps) / eps;
  }
  if (grad) *grad += (scale * dc) * gD;
  return c;
}

namespace detail {

/// Fade of obstacle j's cost near a path end that starts inside its cost support: linear from 0 at
/// the end to 1 at the parameter where the initial path left the support.
struct Fades {
  std::array<double, kMaxObstacles> start{};  ///< s-length of the fade at the start (0: none)
  std::array<double, kMaxObstacles> end{};    ///< s-length of the fade at the goal (0: none)
  [[nodiscard]] double at(int j, double s) const noexcept {
    double w = 1.0;
    if (start[j] > 0.0) w *= std::min(1.0, s / start[j]);
    if (end[j] > 0.0) w *= std::min(1.0, (1.0 - s) / end[j]);
    return w;
  }
};

/// f = sum_{i=1}^{N-2} sum_j fade_j(s_i) c(x_i - c_j(t_i)) |x_{i+1} - x_{i-1}| / 2 and its exact
/// gradient; `Cost(j, e, grad*, scale)` evaluates one obstacle's pointwise cost.
template <typename Cost>
double obstacle_integral(const ObstacleSet& set, const Fades& fades, const Path<3>& x,
                         Path<3>* grad, double weight, Cost&& cost) noexcept {
  const Eigen::Index n = x.cols();
  if (set.count == 0 || n < 3) return 0.0;
  const double ds = path_spacing(n);
  double f = 0.0;
  for (Eigen::Index i = 1; i + 1 < n; ++i) {
    const double s = static_cast<double>(i) * ds;
    const double t = set.timing.time_at(s);
    const Eigen::Vector3d xi = x.col(i);
    double ci = 0.0;  // sum_j fade * c_j(x_i)
    Eigen::Vector3d gi = Eigen::Vector3d::Zero();
    for (int j = 0; j < set.count; ++j) {
      const double w = fades.at(j, s);
      if (w <= 0.0) continue;
      const Eigen::Vector3d e = xi - set.items[j].position(t);
      ci += w * cost(j, e, grad ? &gi : nullptr, w);
    }
    if (ci == 0.0) continue;
    const Eigen::Vector3d chord = x.col(i + 1) - x.col(i - 1);
    const double len = chord.norm();
    const double v = 0.5 * len;  // |x'_i| ds
    f += ci * v;
    if (grad) {
      grad->col(i) += (weight * v) * gi;
      if (len > 1e-300) {  // coincident neighbours: |x'| not differentiable, subgradient 0
        const Eigen::Vector3d dv = (weight * ci * 0.5 / len) * chord;
        grad->col(i + 1) += dv;
        grad->col(i - 1) -= dv;
      }
    }
  }
  return f;
}

/// Fade lengths for the path ends that lie inside obstacle j's cost support.
template <typename Inside>
void compute_fades(const ObstacleSet& set, const Path<3>& x, Fades& fades, Inside&& inside) {
  const Eigen::Index n = x.cols();
  const double ds = path_spacing(n);
  fades.start.fill(0.0);
  fades.end.fill(0.0);
  for (int j = 0; j < set.count; ++j) {
    auto in = [&](Eigen::Index i) {
      const double s = static_cast<double>(i) * ds;
      return inside(j, Eigen::Vector3d(x.col(i) - set.items[j].position(set.timing.time_at(s))));
    };
    if (in(0)) {
      Eigen::Index k = 1;
      while (k < n - 1 && in(k)) ++k;
      fades.start[j] = static_cast<double>(k) * ds;
    }
    if (in(n - 1)) {
      Eigen::Index k = n - 2;
      while (k > 0 && in(k)) --k;
      fades.end[j] = static_cast<double>(n - 1 - k) * ds;
    }
  }
}

}  // namespace detail

/// Minimum signed clearance of the polygonal path (waypoints AND the straight pieces between
/// them) to obstacle j's physical cylinder, with the obstacle moving along the path timing.
inline double path_clearance(const Path<3>& x, const ObstacleSet& set, int j) noexcept {
  const Obstacle& o = set.items[j];
  const double rp = o.radius, hp = o.body_half_height();
  const Eigen::Index n = x.cols();
  const double ds = path_spacing(n);
  auto offset = [&](Eigen::Index i, double tau) {
    const double s = (static_cast<double>(i) + tau) * ds;
    const Eigen::Vector3d p = (1.0 - tau) * x.col(i) + tau * x.col(std::min(i + 1, n - 1));
    return Eigen::Vector3d(p - o.position(set.timing.time_at(s)));
  };
  auto dist = [&](Eigen::Index i, double tau) {
    return cylinder_signed_distance(offset(i, tau), rp, hp);
  };
  double best = dist(0, 0.0);
  for (Eigen::Index i = 1; i < n; ++i) best = std::min(best, dist(i, 0.0));
  if (n < 2) return best;
  const double speed = o.velocity.norm();
  for (Eigen::Index i = 0; i + 1 < n; ++i) {
    const double d0 = dist(i, 0.0), d1 = dist(i + 1, 0.0);
    // D is 1-Lipschitz and the relative segment has length <= |dx| + |v| dt: a lower bound.
    const double dt = std::abs(set.timing.time_at(static_cast<double>(i + 1) * ds) -
                               set.timing.time_at(static_cast<double>(i) * ds));
    const double rel_len = (x.col(i + 1) - x.col(i)).norm() + speed * dt;
    if (std::min(d0, d1) - 0.5 * rel_len >= best) continue;
    // Golden-section search of the convex function tau -> D(offset(i, tau)) on [0, 1].
    constexpr double kInvPhi = 0.6180339887498949;
    double lo = 0.0, hi = 1.0;
    double m1 = hi - kInvPhi * (hi - lo), m2 = lo + kInvPhi * (hi - lo);
    double f1 = dist(i, m1), f2 = dist(i, m2);
    for (int it = 0; it < 60 && hi - lo > 1e-10; ++it) {
      if (f1 <= f2) {
        hi = m2;
        m2 = m1;
        f2 = f1;
        m1 = hi - kInvPhi * (hi - lo);
        f1 = dist(i, m1);
      } else {
        lo = m1;
        m1 = m2;
        f1 = f2;
        m2 = lo + kInvPhi * (hi - lo);
        f2 = dist(i, m2);
      }
    }
    best = std::min({best, f1, f2});
  }
  return best;
}

/// Symmetric saddle: when the path's relative motion runs (almost) through an obstacle centre, every
/// obstacle gradient points along the path and descent cannot go round. Offset the points inside
/// the support sideways by 5% of the cost radius: horizontally, to the side the path already leans
/// to, else to the left of the direction of travel (x axis for a vertical path). Deterministic.
/// Returns true when some obstacle needed it.
inline bool break_symmetry(Path<3>& x, const ObstacleSet& set) noexcept {
  const Eigen::Index n = x.cols();
  if (n < 3) return false;
  const double ds = path_spacing(n);
  bool changed = false;
  for (int j = 0; j < set.count; ++j) {
    const double R = set.cost_radius(j);
    const Obstacle& o = set.items[j];
    auto rel = [&](Eigen::Index i) {
      return Eigen::Vector3d(x.col(i) -
                             o.position(set.timing.time_at(static_cast<double>(i) * ds)));
    };
    Eigen::Index best = 1;
    double best_d = rel(1).norm();
    for (Eigen::Index i = 2; i + 1 < n; ++i)
      if (const double d = rel(i).norm(); d < best_d) best = i, best_d = d;
    if (best_d >= std::sqrt(2.0) * R) continue;  // not inside the support
    Eigen::Vector3d w = rel(best + 1) - rel(best - 1);
    if (w.norm() < 1e-12 * R) continue;
    w.normalize();
    const Eigen::Vector3d e = rel(best);
    const Eigen::Vector3d lateral = e - e.dot(w) * w;
    if (lateral.norm() > 0.02 * R) continue;  // not a saddle: the gradient has a side component
    Eigen::Vector3d side(lateral.x(), lateral.y(), 0.0);
    if (side.norm() < 1e-9 * R) {
      side = Eigen::Vector3d(-w.y(), w.x(), 0.0);  // left of travel
      if (side.norm() < 1e-9) side = Eigen::Vector3d::UnitX();
    }
    side.normalize();
    for (Eigen::Index i = 1; i + 1 < n; ++i) {
      const double d = rel(i).norm();
      const double u = d / (std::sqrt(2.0) * R);
      if (u < 1.0) x.col(i) += (0.05 * R * (1.0 - u * u)) * side;
    }
    changed = true;
  }
  return changed;
}

namespace detail {
/// What both cylinder terms share: the obstacle set, the fade data and the integral over the path
/// of Derived's per-point cost (`Derived::Cost`, from its `cost_fn()`).
template <typename Derived>
struct ObstacleTermBase {
  using Data = detail::Fades;

  ObstacleSet set;

  [[nodiscard]] Data make_data(Eigen::Index /*num_points*/) const noexcept { return {}; }
  [[nodiscard]] const ObstacleSet& obstacles() const noexcept { return set; }

  [[nodiscard]] double value(const Path<3>& x, Data& data) const noexcept {
    return detail::obstacle_integral(set, data, x, nullptr, 0.0, self().cost_fn());
  }
  double add_gradient(const Path<3>& x, Data& data, double weight, Path<3>& grad) const noexcept {
    return detail::obstacle_integral(set, data, x, &grad, weight, self().cost_fn());
  }

 private:
  [[nodiscard]] const Derived& self() const noexcept { return static_cast<const Derived&>(*this); }
};
}  // namespace detail

/// The paper's cylinder obstacle term f_o (weight w2 = 5), any number of (moving) obstacles.
struct CylinderObstacles : detail::ObstacleTermBase<CylinderObstacles> {
  static constexpr std::string_view kName = "obstacle";
  static constexpr double kDefaultWeight = 5.0;  ///< w2 (paper)
  /// Fade the cost out near an end that starts inside the cost support.
  void prepare(const Path<3>& x, Data& data) const noexcept {
    detail::compute_fades(set, x, data, [this](int j, const Eigen::Vector3d& e) {
      return paper_cylinder_cost(e, set.cost_radius(j), nullptr, 0.0) > 0.0;
    });
  }

 private:
  struct Cost {
    const ObstacleSet* set;
    double operator()(int j, const Eigen::Vector3d& e, Eigen::Vector3d* g,
                      double scale) const noexcept {
      return paper_cylinder_cost(e, set->cost_radius(j), g, scale);
    }
  };
  [[nodiscard]] Cost cost_fn() const noexcept { return Cost{&set}; }
  friend struct detail::ObstacleTermBase<CylinderObstacles>;
};

/// The original CHOMP hinge obstacle term on the signed distance to the physical cylinder, with
/// clearance margin eps = the set's safety margin (R - R_p). An alternative to the paper's term.
struct HingeObstacles : detail::ObstacleTermBase<HingeObstacles> {
  static constexpr std::string_view kName = "hinge_obstacle";
  static constexpr double kDefaultWeight = 5.0;
  void prepare(const Path<3>& x, Data& data) const noexcept {
    detail::compute_fades(set, x, data, [this](int j, const Eigen::Vector3d& e) {
      const Obstacle& o = set.items[j];
      return cylinder_signed_distance(e, o.radius, o.body_half_height()) <
             set.cost_radius(j) - o.radius;
    });
  }

 private:
  struct Cost {
    const ObstacleSet* set;
    double operator()(int j, const Eigen::Vector3d& e, Eigen::Vector3d* g,
                      double scale) const noexcept {
      const Obstacle& o = set->items[j];
      return hinge_cylinder_cost(e, o.radius, o.body_half_height(),
                                 set->cost_radius(j) - o.radius, g, scale);
    }
  };
  [[nodiscard]] Cost cost_fn() const noexcept { return Cost{&set}; }
  friend struct detail::ObstacleTermBase<HingeObstacles>;
};

}  // namespace flytrap::chomp
