#pragma once
// The interceptor: a Matrice 210 class quadrotor behind DJI's attitude interface, with more
// fidelity than the NMPC's prediction model.
//
// Input u = (phi_ref, theta_ref, r_ref, T_ref): roll/pitch references [rad], yaw rate [rad/s],
// thrust [N]. State x = (p, v, phi, theta, phi', theta', psi, psi', T) (13).
//   saturation: |phi_ref|, |theta_ref| <= tilt_max, and the combined tilt acos(cos phi cos theta)
//               <= tilt_max (both scaled down together); 0 <= T_ref <= ttw m0 g; |r_ref| <= r_max
//   delay:      phi_ref, theta_ref reach the attitude loop after `attitude_delay` (whole ticks)
//   attitude:   phi'' = wn^2 (phi_ref(t - d) - phi) - 2 zeta wn phi'   (same for theta)
//   yaw:        psi'' = (r_ref - psi') / tau_psi          (psi' is the Euler yaw rate)
//   thrust:     T'   = (T_ref - T) / tau_T
//   motion:     m v' = T R(phi, theta, psi) e3 - m g e3 - (k1 + k2 |v - w|) (v - w)
// m = m0 (+ ball mass once caught). RK4 at the physics rate, inputs held over a tick. Ground:
// z >= 0; while landed the vehicle stays put until the thrust's vertical part exceeds its weight.

#include <algorithm>
#include <array>
#include <cmath>

#include "flytrap/core/rotation.hpp"
#include "flytrap/sim/scenario.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::sim {

class InterceptorModel {
 public:
  static constexpr int kMaxDelayTicks = 255;
  using State = Eigen::Matrix<double, 13, 1>;

  Result setup(const InterceptorConfig& cfg, double gravity, double physics_rate) noexcept {
    cfg_ = cfg;
    g_ = gravity;
    h_ = 1.0 / physics_rate;
    delay_ticks_ = static_cast<int>(std::lround(cfg.attitude_delay * physics_rate));
    if (delay_ticks_ > kMaxDelayTicks)
      return Result::error(Status::InvalidInput, "interceptor.attitude_delay: %g s is more than %d ticks",
                           cfg.attitude_delay, kMaxDelayTicks);
    tilt_max_ = cfg.max_tilt_deg * 3.14159265358979323846 / 180.0;
    thrust_max_ = cfg.thrust_to_weight * cfg.mass * gravity;
    extra_mass_ = 0.0;
    return Result::success();
  }

  /// Landed at `position` (z is forced to >= 0) with heading `yaw`, motors idle.
  void reset(const Vec3& position, double yaw) noexcept {
    x_.setZero();
    x_.segment<3>(0) = position;
    x_(2) = std::max(0.0, x_(2));
    x_(10) = yaw;
    on_ground_ = x_(2) <= 1e-9;
    ground_pos_ = x_.segment<3>(0);
    delay_line_.fill(Vec2::Zero());
    head_ = 0;
    last_touchdown_speed_ = 0.0;
    touched_down_ = false;
    extra_mass_ = 0.0;
    update_state(Vec3::Zero());
  }

  /// Flying at `position` with velocity `velocity`, level, thrust = hover thrust (for tests and
  /// for scenarios that start airborne).
  void reset_flying(const Vec3& position, const Vec3& velocity, double yaw) noexcept {
    const double extra = extra_mass_;  // a caught ball stays caught
    reset(position, yaw);
    extra_mass_ = extra;
    x_.segment<3>(3) = velocity;
    x_(12) = mass() * g_;
    on_ground_ = false;
    update_state(Vec3::Zero());
  }

  void set_extra_mass(double m) noexcept { extra_mass_ = m; }
  [[nodiscard]] double mass() const noexcept { return cfg_.mass + extra_mass_; }
  [[nodiscard]] double thrust_max() const noexcept { return thrust_max_; }
  [[nodiscard]] double tilt_max() const noexcept { return tilt_max_; }

  /// The reference after saturation (what the attitude loop will receive `delay` later).
  [[nodiscard]] AttitudeCommand saturate(const AttitudeCommand& c) const noexcept {
    AttitudeCommand s = c;
    auto fin = [](double v) { return std::isfinite(v) ? v : 0.0; };
    s.roll = std::clamp(fin(c.roll), -tilt_max_, tilt_max_);
    s.pitch = std::clamp(fin(c.pitch), -tilt_max_, tilt_max_);
    const double ct = std::cos(s.roll) * std::cos(s.pitch);
    const double tilt = std::acos(std::clamp(ct, -1.0, 1.0));
    if (tilt > tilt_max_) {
      // scale both angles by k so that cos(k phi) cos(k theta) = cos(tilt_max): a few Newton steps
      double k = tilt_max_ / tilt;
      for (int it = 0; it < 4; ++it) {
        const double f = std::cos(k * s.roll) * std::cos(k * s.pitch) - std::cos(tilt_max_);
        const double df = -s.roll * std::sin(k * s.roll) * std::cos(k * s.pitch) -
                          s.pitch * std::cos(k * s.roll) * std::sin(k * s.pitch);
        if (std::abs(df) < 1e-12) break;
        k -= f / df;
      }
      s.roll *= k;
      s.pitch *= k;
    }
    const double rmax = cfg_.max_yaw_rate_deg * 3.14159265358979323846 / 180.0;
    s.yaw_rate = std::clamp(fin(c.yaw_rate), -rmax, rmax);
    s.thrust = std::clamp(fin(c.thrust), 0.0, thrust_max_);
    return s;
  }

  /// Advances one physics tick (h = 1 / physics_rate) with the command held and wind `wind`.
  void tick(const AttitudeCommand& cmd, const Vec3& wind) noexcept {
    const AttitudeCommand s = saturate(cmd);
    // delay line: write the new reference, read the one from delay_ticks ago
    delay_line_[head_] = Vec2(s.roll, s.pitch);
    const int read = (head_ - delay_ticks_ + kLine) % kLine;
    const Vec2 att_ref = delay_line_[read];
    head_ = (head_ + 1) % kLine;
    u_ = Eigen::Vector4d(att_ref.x(), att_ref.y(), s.yaw_rate, s.thrust);
    wind_ = wind;

    const double h = h_;
    const State k1 = f(x_);
    const State k2 = f(x_ + 0.5 * h * k1);
    const State k3 = f(x_ + 0.5 * h * k2);
    const State k4 = f(x_ + h * k3);
    x_ += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);

    touched_down_ = false;
    if (on_ground_) {
      const double lift = x_(12) * std::cos(x_(6)) * std::cos(x_(7));
      if (lift > mass() * g_ * 1.0001) {
        on_ground_ = false;
      } else {
        x_.segment<3>(0) = ground_pos_;
        x_.segment<3>(3).setZero();
      }
    }
    if (!on_ground_ && x_(2) < 0.0) {
      last_touchdown_speed_ = x_.segment<3>(3).norm();
      touched_down_ = true;
      x_(2) = 0.0;
      x_.segment<3>(3).setZero();
      on_ground_ = true;
    }
    if (on_ground_) ground_pos_ = x_.segment<3>(0);
    update_state(wind);
  }

  [[nodiscard]] const InterceptorState& state() const noexcept { return state_; }
  [[nodiscard]] const State& raw_state() const noexcept { return x_; }
  /// True when this tick ended with a touch-down; its speed then is touchdown_speed().
  [[nodiscard]] bool touched_down() const noexcept { return touched_down_; }
  [[nodiscard]] double touchdown_speed() const noexcept { return last_touchdown_speed_; }
  [[nodiscard]] const InterceptorConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] int delay_ticks() const noexcept { return delay_ticks_; }

 private:
  static constexpr int kLine = kMaxDelayTicks + 1;

  [[nodiscard]] State f(const State& x) const noexcept {
    State d;
    const double m = mass();
    const double phi = x(6), th = x(7), psi = x(10), T = x(12);
    const double cph = std::cos(phi), sph = std::sin(phi), cth = std::cos(th), sth = std::sin(th);
    const double cps = std::cos(psi), sps = std::sin(psi);
    // R e3 for R = Rz Ry Rx
    const Vec3 z_b(cps * sth * cph + sps * sph, sps * sth * cph - cps * sph, cth * cph);
    const Vec3 vrel = x.segment<3>(3) - wind_;
    const Vec3 drag = -(cfg_.drag_linear + cfg_.drag_quadratic * vrel.norm()) * vrel;
    d.segment<3>(0) = x.segment<3>(3);
    d.segment<3>(3) = (T / m) * z_b + Vec3(0, 0, -g_) + drag / m;
    const double wn = cfg_.attitude_natural_freq, z = cfg_.attitude_damping;
    d(6) = x(8);
    d(7) = x(9);
    d(8) = wn * wn * (u_(0) - phi) - 2.0 * z * wn * x(8);
    d(9) = wn * wn * (u_(1) - th) - 2.0 * z * wn * x(9);
    d(10) = x(11);
    d(11) = (u_(2) - x(11)) / cfg_.yaw_time_constant;
    d(12) = (u_(3) - T) / cfg_.thrust_time_constant;
    return d;
  }

  void update_state(const Vec3& wind) noexcept {
    wind_ = wind;
    InterceptorState& s = state_;
    s.position = x_.segment<3>(0);
    s.velocity = x_.segment<3>(3);
    s.roll = x_(6);
    s.pitch = x_(7);
    s.yaw = x_(10);
    s.roll_rate = x_(8);
    s.pitch_rate = x_(9);
    s.yaw_rate = x_(11);
    s.thrust = x_(12);
    s.mass = mass();
    s.on_ground = on_ground_;
    s.rotation = rotation_from_euler(s.roll, s.pitch, s.yaw);
    // ZYX Euler-rate -> body-rate map
    const double sph = std::sin(s.roll), cph = std::cos(s.roll), sth = std::sin(s.pitch), cth = std::cos(s.pitch);
    s.body_rates = Vec3(s.roll_rate - s.yaw_rate * sth, s.pitch_rate * cph + s.yaw_rate * sph * cth,
                        -s.pitch_rate * sph + s.yaw_rate * cph * cth);
    if (on_ground_) {
      s.acceleration.setZero();
    } else {
      s.acceleration = f(x_).segment<3>(3);
    }
  }

  InterceptorConfig cfg_;
  double g_ = 9.81, h_ = 1.0 / 400.0, tilt_max_ = 0.61, thrust_max_ = 94.0, extra_mass_ = 0.0;
  int delay_ticks_ = 10;
  State x_ = State::Zero();
  Eigen::Vector4d u_ = Eigen::Vector4d::Zero();
  Vec3 wind_ = Vec3::Zero();
  Vec3 ground_pos_ = Vec3::Zero();
  std::array<Vec2, kLine> delay_line_{};
  int head_ = 0;
  bool on_ground_ = true;
  bool touched_down_ = false;
  double last_touchdown_speed_ = 0.0;
  InterceptorState state_;
};

}  // namespace flytrap::sim
