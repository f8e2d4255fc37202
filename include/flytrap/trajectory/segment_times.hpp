#pragma once
// Segment-time rules: from waypoint distances d to durations T.
//
// 1. The paper's rule, exactly as printed (Sec. planning, equation for T_seg):
//        T_seg = d (1 + f_maxv v_max) / (2 v_max f_v a_max exp(-d / (2 v_max)))
//    with f_maxv = 6.5, f_v = 4 (fast tracking) or 1 (slow, precise), v_max = 15 m/s,
//    a_max = 20 m/s^2. With these numbers T_seg = 0.0410 d exp(d/30) for f_v = 4: the mean speed
//    d / T_seg = 24.4 exp(-d/30) m/s exceeds v_max = 15 for d < 14.6 m (and any polynomial's
//    peak speed is higher still), so a feasibility pass must follow. With f_v = 1 the mean
//    speed is 6.1 exp(-d/30) m/s.
// 2. The heuristic it descends from (mav_trajectory_generation's estimateSegmentTimes):
//        T = 2 d / v_max (1 + 6.5 (v_max / a_max) exp(-2 d / v_max)).
//    Short segments get T -> 2d/v (1 + 6.5 v/a), long ones T -> 2d/v (half the top speed mean).
// 3. A trapezoidal velocity ramp (rest to rest, accelerate at a_max to v_max, cruise, brake):
//        T = d / v_max + v_max / a_max          if d >= v_max^2 / a_max,
//        T = 2 sqrt(d / a_max)                   otherwise (triangular profile).

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "flytrap/core/status.hpp"

namespace flytrap::traj {

/// Which rule turns distances into segment times.
enum class TimeAllocation { Given, Paper, Heuristic, Ramp, Optimize };

/// Limits and the paper's factors (defaults: the paper's real-flight values).
struct SegmentTimeSettings {
  double v_max = 15.0;   ///< m/s
  double a_max = 20.0;   ///< m/s^2
  double f_v = 4.0;      ///< velocity factor from mission control: 4 fast tracking, 1 slow
  double f_maxv = 6.5;   ///< maximum velocity factor (the paper's 6.5)

  [[nodiscard]] Result validate() const noexcept {
    if (!(std::isfinite(v_max) && v_max > 0)) return Result::error(Status::InvalidInput, "v_max must be finite and > 0 (got %g)", v_max);
    if (!(std::isfinite(a_max) && a_max > 0)) return Result::error(Status::InvalidInput, "a_max must be finite and > 0 (got %g)", a_max);
    if (!(std::isfinite(f_v) && f_v > 0)) return Result::error(Status::InvalidInput, "f_v must be finite and > 0 (got %g)", f_v);
    if (!(std::isfinite(f_maxv) && f_maxv >= 0)) return Result::error(Status::InvalidInput, "f_maxv must be finite and >= 0 (got %g)", f_maxv);
    return Result::success();
  }
};

/// The paper's T_seg as printed.
inline double paper_segment_time(double d, const SegmentTimeSettings& s) noexcept {
  return d * (1.0 + s.f_maxv * s.v_max) / (2.0 * s.v_max * s.f_v * s.a_max * std::exp(-d / (2.0 * s.v_max)));
}
/// The 6.5-constant heuristic (f_v and f_maxv unused; the 6.5 is fixed by the heuristic).
inline double heuristic_segment_time(double d, const SegmentTimeSettings& s) noexcept {
  return 2.0 * d / s.v_max * (1.0 + 6.5 * s.v_max / s.a_max * std::exp(-2.0 * d / s.v_max));
}
/// Trapezoidal (or triangular) rest-to-rest velocity ramp.
inline double ramp_segment_time(double d, const SegmentTimeSettings& s) noexcept {
  if (d >= s.v_max * s.v_max / s.a_max) return d / s.v_max + s.v_max / s.a_max;
  return 2.0 * std::sqrt(d / s.a_max);
}

/// Segment times for waypoints (D x M). Fails (InvalidInput) on fewer than 2 waypoints,
/// non-finite coordinates, coincident consecutive waypoints (d < 1e-9 m), bad settings or
/// rule Given/Optimize (those have no closed form). `out` is resized to M - 1.
template <typename W>
Result segment_times(const Eigen::MatrixBase<W>& waypoints, TimeAllocation rule,
                     const SegmentTimeSettings& s, std::vector<double>& out) {
  if (Result r = s.validate(); !r) return r;
  const Eigen::Index M = waypoints.cols();
  if (M < 2) return Result::error(Status::InvalidInput, "need at least 2 waypoints (got %ld)", static_cast<long>(M));
  if (!waypoints.allFinite()) return Result::error(Status::InvalidInput, "waypoints contain a non-finite value");
  if (rule == TimeAllocation::Given || rule == TimeAllocation::Optimize)
    return Result::error(Status::InvalidInput, "segment_times: rule has no closed form");
  out.resize(static_cast<std::size_t>(M - 1));
  for (Eigen::Index j = 0; j + 1 < M; ++j) {
    const double d = (waypoints.col(j + 1) - waypoints.col(j)).norm();
    if (!(d > 1e-9))
      return Result::error(Status::InvalidInput, "waypoints %ld and %ld coincide (distance %g m)",
                           static_cast<long>(j), static_cast<long>(j + 1), d);
    double T = 0.0;
    switch (rule) {
      case TimeAllocation::Paper: T = paper_segment_time(d, s); break;
      case TimeAllocation::Heuristic: T = heuristic_segment_time(d, s); break;
      default: T = ramp_segment_time(d, s); break;
    }
    if (!(std::isfinite(T) && T > 0.0))
      return Result::error(Status::InvalidInput, "segment %ld: time %g not finite/positive (d = %g m)",
                           static_cast<long>(j), T, d);
    out[static_cast<std::size_t>(j)] = T;
  }
  return Result::success();
}

/// The paper's rule over waypoints: `paper_segment_times(wp, {v_max, a_max, f_v}, T)`.
template <typename W>
Result paper_segment_times(const Eigen::MatrixBase<W>& waypoints, const SegmentTimeSettings& s,
                           std::vector<double>& out) {
  return segment_times(waypoints, TimeAllocation::Paper, s, out);
}

}  // namespace flytrap::traj
