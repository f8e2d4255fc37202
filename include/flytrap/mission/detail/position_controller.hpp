#pragma once
// ADAPTER (mission-owned stand-in): a cascaded position controller to the attitude interface,
// used until the NMPC controller (flytrap::nmpc) is wired in, and kept as a fallback when the
// NMPC reports a failure. Acceleration command
//   a_c = a_ref + Kp (p_ref - p) + Kd (v_ref - v) + Ki int(p_ref - p) + drag(v) / m
// (horizontal part limited by the tilt limit), thrust vector f = m (a_c + g e_z), then roll and
// pitch from f in the yaw frame (R = Rz Ry Rx): pitch = atan2(f'_x, f'_z),
// roll = atan2(-f'_y, |(f'_x, f'_z)|), thrust = |f|; yaw rate = k_yaw wrap(yaw_ref - yaw).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "flytrap/core/rotation.hpp"
#include "flytrap/mission/fsm.hpp"

namespace flytrap::mission::detail {

struct AttitudeSetpoint {
  double roll = 0, pitch = 0, yaw_rate = 0, thrust = 0;
};

struct PositionControllerSettings {
  double mass = 4.8;
  double gravity = 9.81;
  double max_tilt = 35.0 * 3.14159265358979 / 180.0;
  double max_thrust = 2.0 * 4.8 * 9.81;
  double drag_linear = 0.25;     ///< feed-forward drag model [N s/m]
  double drag_quadratic = 0.045; ///< [N s^2/m^2]
  double k_yaw = 2.0;
  double max_yaw_rate = 2.5;
  double ki = 0.4;
  double max_integral = 2.0;     ///< [m s]
};

class PositionController {
 public:
  explicit PositionController(const PositionControllerSettings& s = {}) : s_(s) {}
  void reset() { integral_.setZero(); }
  void set_mass(double m) { s_.mass = m; }

  AttitudeSetpoint update(double dt, const Eigen::Vector3d& p, const Eigen::Vector3d& v, double yaw,
                          const Eigen::Vector3d& p_ref, const Eigen::Vector3d& v_ref,
                          const Eigen::Vector3d& a_ref, double yaw_ref, ControlProfile profile) {
    double kp = 3.0, kd = 3.0;
    if (profile == ControlProfile::Aggressive) { kp = 6.0; kd = 4.5; }
    if (profile == ControlProfile::Smooth) { kp = 2.0; kd = 2.6; }
    const Eigen::Vector3d ep = p_ref - p;
    integral_ += ep * dt;
    for (int i = 0; i < 3; ++i) integral_[i] = std::clamp(integral_[i], -s_.max_integral, s_.max_integral);
    Eigen::Vector3d ac = a_ref + kp * ep + kd * (v_ref - v) + s_.ki * integral_;
    ac += (s_.drag_linear + s_.drag_quadratic * v.norm()) * v / s_.mass;
    // tilt limit: |a_h| <= (a_z + g) tan(max_tilt)
    ac.z() = std::clamp(ac.z(), -0.7 * s_.gravity, 12.0);
    const double ah_max = (ac.z() + s_.gravity) * std::tan(s_.max_tilt * 0.95);
    Eigen::Vector2d ah = ac.head<2>();
    if (ah.norm() > ah_max) ah *= ah_max / ah.norm();
    ac.head<2>() = ah;
    Eigen::Vector3d f = s_.mass * (ac + s_.gravity * Eigen::Vector3d::UnitZ());
    const double c = std::cos(yaw), s = std::sin(yaw);
    const Eigen::Vector3d fy(c * f.x() + s * f.y(), -s * f.x() + c * f.y(), f.z());
    AttitudeSetpoint out;
    out.pitch = std::atan2(fy.x(), fy.z());
    out.roll = std::atan2(-fy.y(), std::hypot(fy.x(), fy.z()));
    out.thrust = std::min(f.norm(), s_.max_thrust);
    out.yaw_rate = std::clamp(s_.k_yaw * wrap_angle(yaw_ref - yaw), -s_.max_yaw_rate, s_.max_yaw_rate);
    return out;
  }

 private:
  PositionControllerSettings s_;
  Eigen::Vector3d integral_ = Eigen::Vector3d::Zero();
};

}  // namespace flytrap::mission::detail
