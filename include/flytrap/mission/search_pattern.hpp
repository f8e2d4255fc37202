#pragma once
// The SEARCH trajectory (paper, Mission Control System): a slow semi-ellipse close to a long
// border of the arena, centred on the middle of that border, at low altitude, with the camera
// pitched 10 degrees up so the detectors see the target against the sky. Because the target's
// figure eight covers ~80 % of the arena, its centre is near the arena's centre and the ellipse
// keeps that area in the field of view.
//
//   p(theta) = c + a cos(theta) e_x + b sin(theta) e_in,   theta in [0, pi]  (and back)
// with c the middle of the long border moved `border_margin` inside, e_in pointing into the arena.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::mission {

/// Axis-aligned arena box (world ENU). The long axis is x.
struct Arena {
  Eigen::Vector3d min{-50.0, -20.0, 0.0};
  Eigen::Vector3d max{50.0, 20.0, 20.0};
  [[nodiscard]] Eigen::Vector3d centre() const { return 0.5 * (min + max); }
  [[nodiscard]] bool contains(const Eigen::Vector3d& p, double margin = 0.0) const {
    return (p.array() >= min.array() + margin).all() && (p.array() <= max.array() - margin).all();
  }
};

struct SearchSettings {
  double semi_axis_along = 20.0;   ///< a [m], along the long border
  double semi_axis_inward = 8.0;   ///< b [m], into the arena
  double border_margin = 3.0;      ///< distance of the ellipse's centre from the border [m]
  double altitude = 3.0;           ///< low altitude [m] (camera looks at the sky)
  double speed = 2.0;              ///< slow, for sharp images [m/s]
  double camera_pitch_up_deg = 10.0;
  bool lower_border = true;        ///< use the y = min border (else y = max)

  [[nodiscard]] Result validate() const {
    return first_error({check_positive(semi_axis_along, "semi_axis_along"),
                        check_positive(semi_axis_inward, "semi_axis_inward"),
                        check_non_negative(border_margin, "border_margin"), check_positive(altitude, "altitude"),
                        check_positive(speed, "speed"), check_in_range(camera_pitch_up_deg, -90.0, 90.0, "camera_pitch_up_deg")});
  }
};

/// A semi-ellipse flown back and forth at constant speed, parametrised by time.
class SearchPattern {
 public:
  SearchPattern() = default;
  SearchPattern(const Arena& arena, const SearchSettings& s) : arena_(arena), s_(s) {}

  [[nodiscard]] Result validate() const {
    if (Result r = s_.validate(); !r) return Result::error(r.status, "search.%s", r.message.c_str());
    if (!(s_.altitude > arena_.min.z() && s_.altitude < arena_.max.z()))
      return Result::error(Status::InvalidInput, "search.altitude outside the arena");
    return Result::success();
  }

  [[nodiscard]] Eigen::Vector3d centre() const {
    const double y = s_.lower_border ? arena_.min.y() + s_.border_margin
                                     : arena_.max.y() - s_.border_margin;
    return {0.5 * (arena_.min.x() + arena_.max.x()), y, s_.altitude};
  }
  [[nodiscard]] double inward_sign() const { return s_.lower_border ? 1.0 : -1.0; }

  /// Point at angle theta in [0, pi].
  [[nodiscard]] Eigen::Vector3d point(double theta) const {
    Eigen::Vector3d c = centre();
    return c + Eigen::Vector3d(s_.semi_axis_along * std::cos(theta),
                               inward_sign() * s_.semi_axis_inward * std::sin(theta), 0.0);
  }
  /// Approximate half-perimeter (Ramanujan's formula / 2).
  [[nodiscard]] double half_perimeter() const {
    const double a = s_.semi_axis_along, b = s_.semi_axis_inward;
    return 0.5 * std::numbers::pi * (3 * (a + b) - std::sqrt((3 * a + b) * (a + 3 * b)));
  }
  /// Reference at time t since the start of the search: position and velocity. Back and forth
  /// (theta goes 0 -> pi -> 0 ...) at roughly constant speed.
  void sample(double t, Eigen::Vector3d& p, Eigen::Vector3d& v) const {
    const double period = 2.0 * half_perimeter() / s_.speed;
    double phase = std::fmod(std::max(t, 0.0), period) / period;  // [0, 1)
    double theta, dtheta;
    const double omega = 2.0 * std::numbers::pi / period;        // rad/s of theta (both legs)
    if (phase < 0.5) {
      theta = 2.0 * phase * std::numbers::pi;
      dtheta = omega;
    } else {
      theta = (2.0 - 2.0 * phase) * std::numbers::pi;
      dtheta = -omega;
    }
    p = point(theta);
    v = Eigen::Vector3d(-s_.semi_axis_along * std::sin(theta),
                        inward_sign() * s_.semi_axis_inward * std::cos(theta), 0.0) *
        dtheta;
  }
  /// The camera looks from the pattern towards the arena's centre, pitched up.
  [[nodiscard]] double camera_pitch_up_rad() const {
    return s_.camera_pitch_up_deg * std::numbers::pi / 180.0;
  }
  [[nodiscard]] const SearchSettings& settings() const { return s_; }

 private:
  Arena arena_{};
  SearchSettings s_{};
};

}  // namespace flytrap::mission
