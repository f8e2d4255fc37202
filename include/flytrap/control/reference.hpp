#pragma once
// Reference trajectories for the NMPC controller: anything that gives position, velocity and
// acceleration (and optionally yaw) at a time.
//
//   flytrap::nmpc::CircleReference circle{.center = {0, 0, 10}, .radius = 25, .speed = 8};
//   static_assert(flytrap::nmpc::ReferenceTrajectory<decltype(circle)>);
//   flytrap::nmpc::ReferenceSample r = flytrap::nmpc::sample_reference(circle, 1.5);
//
// A type models `ReferenceTrajectory` in one of two ways:
//   1. `r.sample(t)` returns something convertible to `ReferenceSample` (p, v, a, optional yaw);
//   2. `r.state(t, p, v, a)` fills 3-vectors (flytrap::traj::PiecewiseTrajectory<3> does), or
//      4-vectors whose last entry is yaw (PiecewiseTrajectory<4>); `TrajectoryReference` wraps a
//      polynomial trajectory by pointer and starts it at a given time.
// `sample_reference(r, t)` samples either kind. None of this allocates.

#include <Eigen/Core>
#include <cmath>
#include <concepts>
#include <type_traits>

namespace flytrap::nmpc {

/// One reference point: position (m), velocity (m/s), acceleration (m/s^2), world ENU; yaw (rad)
/// when `has_yaw` (otherwise the controller keeps its own yaw set-point).
struct ReferenceSample {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  bool has_yaw = false;
};

namespace detail {
template <typename T>
concept SampleReference = requires(const T& r, double t) {
  { r.sample(t) } -> std::convertible_to<ReferenceSample>;
};
template <typename T, int D>
concept StateReference = requires(const T& r, double t, Eigen::Matrix<double, D, 1>& x) {
  r.state(t, x, x, x);
};
}  // namespace detail

/// Anything that samples p, v, a (and optionally yaw) at a time: see the header comment.
template <typename T>
concept ReferenceTrajectory =
    detail::SampleReference<T> || detail::StateReference<T, 3> || detail::StateReference<T, 4>;

/// Sample any ReferenceTrajectory at time t (s).
template <ReferenceTrajectory R>
ReferenceSample sample_reference(const R& r, double t) noexcept {
  if constexpr (detail::SampleReference<R>) {
    return r.sample(t);
  } else if constexpr (detail::StateReference<R, 3>) {
    ReferenceSample s;
    r.state(t, s.p, s.v, s.a);
    return s;
  } else {
    Eigen::Vector4d p, v, a;
    r.state(t, p, v, a);
    ReferenceSample s;
    s.p = p.head<3>();
    s.v = v.head<3>();
    s.a = a.head<3>();
    s.yaw = p(3);
    s.has_yaw = true;
    return s;
  }
}

/// A polynomial trajectory (flytrap::traj::PiecewiseTrajectory<3> or <4>, or anything with
/// `state(t, p, v, a)`) started at `start_time`: sample(t) evaluates the trajectory at
/// t - start_time (it clamps, so it holds its end state). Holds a pointer: the trajectory must
/// outlive the adapter; replanning swaps the pointer (or the trajectory's contents) between calls.
template <typename Traj>
  requires(detail::StateReference<Traj, 3> || detail::StateReference<Traj, 4>)
struct TrajectoryReference {
  const Traj* trajectory = nullptr;
  double start_time = 0.0;

  [[nodiscard]] ReferenceSample sample(double t) const noexcept {
    if (!trajectory) return {};
    return sample_reference(*trajectory, t - start_time);
  }
};

/// Hold a point (and a yaw).
struct HoverReference {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double yaw = 0.0;

  [[nodiscard]] ReferenceSample sample(double /*t*/) const noexcept {
    ReferenceSample s;
    s.p = position;
    s.yaw = yaw;
    s.has_yaw = true;
    return s;
  }
};

/// Horizontal circle at constant speed: p = c + R (cos(w t + phase), sin(w t + phase), 0),
/// w = speed / R (counter-clockwise for speed > 0). Yaw follows the tangent when
/// `yaw_along_track`, else stays at `yaw`.
struct CircleReference {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 25.0;  ///< m
  double speed = 8.0;    ///< m/s
  double phase = 0.0;    ///< rad
  double yaw = 0.0;
  bool yaw_along_track = false;

  [[nodiscard]] ReferenceSample sample(double t) const noexcept {
    const double w = speed / radius;
    const double th = w * t + phase;
    const double c = std::cos(th), s = std::sin(th);
    ReferenceSample r;
    r.p = center + radius * Eigen::Vector3d(c, s, 0);
    r.v = radius * w * Eigen::Vector3d(-s, c, 0);
    r.a = -radius * w * w * Eigen::Vector3d(c, s, 0);
    r.yaw = yaw_along_track ? std::atan2(r.v.y(), r.v.x()) : yaw;
    r.has_yaw = true;
    return r;
  }
};

/// Lemniscate of Gerono (a figure eight) in a horizontal plane:
/// p = c + (A sin(w t), (A/2) sin(2 w t), 0), w = 2 pi / period. Peak speed at the crossing,
/// A w sqrt(2). (The target UAV of MBZIRC Challenge 1 flies a figure eight.)
struct LemniscateReference {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double amplitude = 20.0;  ///< m, half-width A
  double period = 20.0;     ///< s
  double yaw = 0.0;

  [[nodiscard]] ReferenceSample sample(double t) const noexcept {
    const double w = 2.0 * M_PI / period;
    const double s1 = std::sin(w * t), c1 = std::cos(w * t);
    const double s2 = std::sin(2 * w * t), c2 = std::cos(2 * w * t);
    const double A = amplitude;
    ReferenceSample r;
    r.p = center + Eigen::Vector3d(A * s1, 0.5 * A * s2, 0);
    r.v = Eigen::Vector3d(A * w * c1, A * w * c2, 0);
    r.a = Eigen::Vector3d(-A * w * w * s1, -2 * A * w * w * s2, 0);
    r.yaw = yaw;
    r.has_yaw = true;
    return r;
  }
};

static_assert(ReferenceTrajectory<HoverReference>);
static_assert(ReferenceTrajectory<CircleReference>);
static_assert(ReferenceTrajectory<LemniscateReference>);

}  // namespace flytrap::nmpc
