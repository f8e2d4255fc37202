#pragma once
// The ball on its tether: a damped spherical pendulum hanging from a moving attachment point.
//
// With q = r_ball - r_attach (|q| = L), the constrained particle obeys
//   q'' = f - lambda q,   f = g_vec - a_attach + F_drag / m - c q',
//   lambda = (|q'|^2 + q . f) / L^2          (keeps d2/dt2 |q|^2 = 0: rod tension / m L)
//   F_drag = -1/2 rho C_d (pi d^2 / 4) |v_rel| v_rel,  v_rel = (v_attach + q') - wind.
// RK4 at the physics rate; after each step q is projected back to |q| = L and q' onto the
// tangent plane (drift correction). The tether is treated as a rod (never slack): the tension
// stays positive in every manoeuvre the target flies (its accelerations stay << g upwards).

#include <cmath>

#include "flytrap/sim/scenario.hpp"
#include "flytrap/sim/target.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::sim {

class TetheredBall {
 public:
  void setup(const BallConfig& cfg, double gravity, double air_density) noexcept {
    cfg_ = cfg;
    g_ = Vec3(0, 0, -gravity);
    drag_k_ = cfg.drag_per_mass(air_density);
    q_ = Vec3(0, 0, -cfg.tether_length);
    qd_.setZero();
  }

  /// Hangs the ball straight down, at rest relative to the attachment.
  void reset_hanging() noexcept {
    q_ = Vec3(0, 0, -cfg_.tether_length);
    qd_.setZero();
  }

  /// Attachment point (and its derivatives) for a target state.
  [[nodiscard]] Vec3 attach_point(const TargetState& s) const noexcept {
    return s.position - Vec3(0, 0, cfg_.attach_offset);
  }

  /// One RK4 step of length h from t: target states at t, t + h/2, t + h; wind constant over h.
  void step(double h, const TargetState& s0, const TargetState& sm, const TargetState& s1,
            const Vec3& wind) noexcept {
    Vec3 k1q, k1v, k2q, k2v, k3q, k3v, k4q, k4v;
    deriv(q_, qd_, s0, wind, k1q, k1v);
    deriv(q_ + 0.5 * h * k1q, qd_ + 0.5 * h * k1v, sm, wind, k2q, k2v);
    deriv(q_ + 0.5 * h * k2q, qd_ + 0.5 * h * k2v, sm, wind, k3q, k3v);
    deriv(q_ + h * k3q, qd_ + h * k3v, s1, wind, k4q, k4v);
    q_ += (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
    qd_ += (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    const double L = cfg_.tether_length;
    q_ *= L / q_.norm();
    qd_ -= (q_.dot(qd_) / (L * L)) * q_;
  }

  [[nodiscard]] const Vec3& relative_position() const noexcept { return q_; }
  [[nodiscard]] const Vec3& relative_velocity() const noexcept { return qd_; }
  [[nodiscard]] const BallConfig& config() const noexcept { return cfg_; }

  /// Ball truth for the target state at the current time.
  [[nodiscard]] BallState state(const TargetState& s) const noexcept {
    BallState b;
    b.attach_point = attach_point(s);
    b.position = b.attach_point + q_;
    b.velocity = s.velocity + qd_;
    return b;
  }

 private:
  void deriv(const Vec3& q, const Vec3& qd, const TargetState& s, const Vec3& wind, Vec3& dq,
             Vec3& dqd) const noexcept {
    const Vec3 vrel = s.velocity + qd - wind;
    const Vec3 f = g_ - s.acceleration - drag_k_ * vrel.norm() * vrel - cfg_.damping * qd;
    const double L2 = cfg_.tether_length * cfg_.tether_length;
    const double lambda = (qd.squaredNorm() + q.dot(f)) / L2;
    dq = qd;
    dqd = f - lambda * q;
  }

  BallConfig cfg_;
  Vec3 g_ = Vec3(0, 0, -9.81);
  double drag_k_ = 0.0;
  Vec3 q_ = Vec3(0, 0, -1.45);
  Vec3 qd_ = Vec3::Zero();
};

}  // namespace flytrap::sim
