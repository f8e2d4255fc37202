#pragma once
// Camera gimbal controller (the paper's "Camera Gimbal Controller"): an image-based PD controller
// on the pitch and yaw angular rates.
//   SHORT_RANGE_MODE: the image error of the tracked object is turned into angle errors in the
//     camera frame by the pinhole geometry,
//       e_yaw = -atan((u - cx) / fx)   (object right of centre -> turn right = negative yaw)
//       e_pitch = atan((v - cy) / fy)  (object below centre -> look down = positive pitch)
//     and rate = kp e + kd de/dt; the yaw rate is divided by cos(pitch) (a horizon-referenced yaw
//     axis moves the optical axis by cos(pitch) per radian). No target: the gimbal holds (zero rate).
//   LONG_RANGE_MODE: hold a fixed 10 deg upward pitch (pitch = -10 deg in the FLU convention of
//     camera.hpp) and the forward yaw: e = reference - angle, same PD.
// Limits: |rate| <= max_rate; angles kept inside [min, max] by clipping the rate so that
// angle + rate dt stays inside (a rate that pushes further out of a limit becomes zero).
//
// Usage (every frame, or at any fixed rate):
//   flytrap::perception::GimbalController gc(camera);
//   auto cmd = gc.step(dt, angles, mode, has_box ? &box_centre : nullptr);
//   angles.pitch += cmd.pitch_rate * dt;  angles.yaw += cmd.yaw_rate * dt;  // (the gimbal)

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "flytrap/core/rotation.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/perception/camera.hpp"
#include "flytrap/perception/mode.hpp"

namespace flytrap::perception {

struct GimbalControllerSettings {
  double kp = 4.0;                        ///< 1/s
  double kd = 0.15;                       ///< s * (1/s)
  double max_rate = deg2rad(180.0);       ///< rad/s, per axis
  double pitch_min = deg2rad(-30.0);      ///< 30 deg up
  double pitch_max = deg2rad(90.0);       ///< straight down
  double yaw_min = deg2rad(-170.0);
  double yaw_max = deg2rad(170.0);
  double long_range_pitch = deg2rad(-10.0);  ///< the paper's 10 deg up
  double long_range_yaw = 0.0;

  [[nodiscard]] Result validate() const noexcept {
    return first_error({check_non_negative(kp, "kp"), check_non_negative(kd, "kd"),
                        check_positive(max_rate, "max_rate"),
                        check_bounds(pitch_min, pitch_max, "pitch limits"),
                        check_bounds(yaw_min, yaw_max, "yaw limits"),
                        check_in_range(long_range_pitch, pitch_min, pitch_max, "long_range_pitch"),
                        check_in_range(long_range_yaw, yaw_min, yaw_max, "long_range_yaw")});
  }
};

struct GimbalCommand {
  Status status = Status::Ok;
  double pitch_rate = 0.0;  ///< rad/s
  double yaw_rate = 0.0;    ///< rad/s
  double pitch_error = 0.0; ///< rad, the error the PD acted on
  double yaw_error = 0.0;
  bool saturated = false;   ///< a rate or angle limit clipped the command
};

class GimbalController {
 public:
  explicit GimbalController(const Camera& cam = {}, const GimbalControllerSettings& s = {})
      : cam_(cam), s_(s) {
    if (Result r = s_.validate(); !r) throw std::invalid_argument(r.message.c_str());
    if (Result r = cam_.validate(); !r) throw std::invalid_argument(r.message.c_str());
  }

  /// One control step. `target_pixel` (image coordinates of the tracked object) is used in
  /// SHORT_RANGE_MODE; nullptr means no detection this frame. Bad input -> zero rates, InvalidInput.
  GimbalCommand step(double dt, const GimbalAngles& current, PerceptionMode mode,
                     const Eigen::Vector2d* target_pixel = nullptr) noexcept {
    GimbalCommand c;
    if (!(std::isfinite(dt) && dt > 0) || !std::isfinite(current.pitch) ||
        !std::isfinite(current.yaw) || (target_pixel && !target_pixel->allFinite())) {
      ++invalid_;
      c.status = Status::InvalidInput;
      have_prev_ = false;
      return c;
    }
    bool have_error = true;
    if (mode == PerceptionMode::LongRange) {
      c.pitch_error = s_.long_range_pitch - current.pitch;
      c.yaw_error = wrap_angle(s_.long_range_yaw - current.yaw);
    } else if (target_pixel) {
      c.yaw_error = -std::atan((target_pixel->x() - cam_.cx()) / cam_.fx());
      c.pitch_error = std::atan((target_pixel->y() - cam_.cy()) / cam_.fy());
    } else {
      have_error = false;  // hold
    }
    if (mode != prev_mode_) have_prev_ = false;
    prev_mode_ = mode;
    if (!have_error) {
      have_prev_ = false;
      return c;
    }
    double dp = 0, dy = 0;
    if (have_prev_) {
      dp = (c.pitch_error - prev_pitch_err_) / dt;
      dy = (c.yaw_error - prev_yaw_err_) / dt;
    }
    prev_pitch_err_ = c.pitch_error;
    prev_yaw_err_ = c.yaw_error;
    have_prev_ = true;
    double pr = s_.kp * c.pitch_error + s_.kd * dp;
    double yr = s_.kp * c.yaw_error + s_.kd * dy;
    if (mode == PerceptionMode::ShortRange) yr /= std::max(std::cos(current.pitch), 0.2);
    c.pitch_rate = limit(pr, current.pitch, s_.pitch_min, s_.pitch_max, dt, c.saturated);
    c.yaw_rate = limit(yr, current.yaw, s_.yaw_min, s_.yaw_max, dt, c.saturated);
    return c;
  }

  void reset() noexcept { have_prev_ = false; }
  [[nodiscard]] long invalid_inputs() const noexcept { return invalid_; }
  [[nodiscard]] const GimbalControllerSettings& settings() const noexcept { return s_; }

 private:
  double limit(double rate, double angle, double lo, double hi, double dt, bool& sat) const noexcept {
    double r = std::clamp(rate, -s_.max_rate, s_.max_rate);
    const double rmax = std::max((hi - angle) / dt, 0.0), rmin = std::min((lo - angle) / dt, 0.0);
    r = std::clamp(r, rmin, rmax);
    if (r != rate) sat = true;
    return r;
  }
  Camera cam_;
  GimbalControllerSettings s_;
  bool have_prev_ = false;
  PerceptionMode prev_mode_ = PerceptionMode::LongRange;
  double prev_pitch_err_ = 0, prev_yaw_err_ = 0;
  long invalid_ = 0;
};

}  // namespace flytrap::perception
