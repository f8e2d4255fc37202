#pragma once
// Yaw runs outside the NMPC horizon (the paper: "for simplicity, a proportional control scheme for
// the yaw-axis has been used"). The law:
//
//   r_cmd = sat_{r_max}( k_yaw * wrap(yaw_ref - yaw) + feed_forward * r_ref )
//
// with the error wrapped to (-pi, pi] (so a reference across +-pi turns the short way), r_max the
// yaw-rate limit and an optional rate feed-forward. Gain 1.8 1/s and limit 1.0 rad/s (about 57
// deg/s, inside a Matrice 210's 150 deg/s) are our choice: no figure is given in the paper.

#include <cmath>

#include "flytrap/core/rotation.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::nmpc {

struct YawControllerSettings {
  double gain = 1.8;           ///< k_yaw, 1/s
  double rate_limit = 1.0;     ///< r_max, rad/s
  double feed_forward = 0.0;   ///< weight of the reference yaw rate (0 = pure P law)

  [[nodiscard]] Result validate() const noexcept {
    return first_error({check_non_negative(gain, "yaw.gain"), check_positive(rate_limit, "yaw.rate_limit"),
                        check_in_range(feed_forward, 0.0, 1.0, "yaw.feed_forward")});
  }
};

/// The yaw P law. Stateless apart from its settings.
class YawController {
 public:
  YawController() = default;
  explicit YawController(const YawControllerSettings& s) noexcept : settings_(s) {}

  Result set_settings(const YawControllerSettings& s) noexcept {
    if (auto r = s.validate(); !r) return r;
    settings_ = s;
    return Result::success();
  }
  [[nodiscard]] const YawControllerSettings& settings() const noexcept { return settings_; }

  /// Yaw-rate command (rad/s). Non-finite input gives 0 (a finite, safe command).
  [[nodiscard]] double command(double yaw, double yaw_ref, double yaw_rate_ref = 0.0) const noexcept {
    if (!std::isfinite(yaw) || !std::isfinite(yaw_ref)) return 0.0;
    const double ff = std::isfinite(yaw_rate_ref) ? settings_.feed_forward * yaw_rate_ref : 0.0;
    const double r = settings_.gain * wrap_angle(yaw_ref - yaw) + ff;
    return std::fmax(-settings_.rate_limit, std::fmin(settings_.rate_limit, r));
  }

 private:
  YawControllerSettings settings_{};
};

}  // namespace flytrap::nmpc
