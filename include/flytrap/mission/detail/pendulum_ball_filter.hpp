#pragma once
// ADAPTER (mission-owned): the ball as a pendulum under its carrier. A Kalman filter whose model
// knows that the ball hangs on a tether of length L under the target UAV: horizontally the ball
// is a lightly damped oscillator (omega^2 = g / L) about the attachment point, which moves
// smoothly (constant acceleration, white jerk); vertically the ball is a constant-acceleration
// point. Small-angle, linear model (the swing stays under ~20 deg at 8 m/s):
//   b_h'' = w^2 (a_h - b_h) - c (b_h' - a_h') - k |b_h'| b_h' + d
//           (tether tension, swing damping, the ball's air drag k = rho C_d A / 2m, and d: the
//           rest of it, wind and model error, a random walk)
//   a_h''' = white jerk (q_carrier),  d' = white (q_drag),  b_h'' also gets white noise (q_swing)
//   b_z''' = white jerk (q_vertical)
// State x (15): b_h (0-1), b_h' (2-3), a_h (4-5), a_h' (6-7), a_h'' (8-9), d (10-11),
// b_z, b_z', b_z'' (12-14). Measurements: the ball's ranged position (3-D, full R, the same
// as the constant-acceleration TrackFilter), and the carrier's ranged position (its horizontal
// part is a_h), when the target is detected in the same frames.
//
// Why: a constant-acceleration point filter needs a large jerk density to follow the swing, so
// its velocity carries the box ranging's noise (12 % of the range per frame); smoothed, it loses
// the swing. With the true ball velocity in place of the filter's (a simulation study, docs/
// results.md) the chase caught in 26 of 40 trials instead of 18; with the target's velocity or a
// smoother point filter, in 9-18. The pendulum model separates the smooth carrier from the swing
// at the known frequency, so it can smooth the first without losing the second.
//
// An extended Kalman filter only through the drag term: the mean is integrated with it, the
// covariance with its Jacobian -k (|v| I + v v^T / |v|). Sub-steps of at most `max_substep`
// (x += h f(x), F = I + h J, Q = Qc h; w h < 0.02). Fixed-size, no allocation.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "flytrap/core/validate.hpp"
#include "flytrap/mission/guidance.hpp"

namespace flytrap::mission::detail {

struct PendulumBallFilterSettings {
  double tether_length = 1.55;       ///< attachment point to ball centre [m] (the runner sets it)
  double gravity = 9.81;
  double swing_damping = 0.25;       ///< c [1/s]
  double drag_per_speed = 0.0;       ///< k = rho C_d A / (2 m) [1/m] (the runner sets it from the ball)
  double q_carrier = 2.0;            ///< carrier jerk density [m^2/s^5]
  double q_swing = 0.05;             ///< unmodelled ball acceleration (wind, tether) [m^2/s^3]
  double q_drag = 0.1;               ///< drag / offset random walk [m^2/s^5]
  double q_vertical = 2.0;           ///< vertical jerk density [m^2/s^5]
  double initial_velocity_sigma = 4.0;
  double initial_swing_sigma = 0.5;  ///< ball minus attachment point, horizontal, at start [m]
  double initial_accel_sigma = 3.0;
  double gate = 16.0;                ///< chi-square (3 dof ~0.999; the 2-dof carrier uses 13.8)
  double max_age = 1.0;              ///< estimate invalid after this long without a ball update [s]
  double max_substep = 0.005;        ///< [s]

  [[nodiscard]] Result validate() const {
    return first_error({check_positive(tether_length, "tether_length"), check_positive(gravity, "gravity"),
                        check_non_negative(swing_damping, "swing_damping"),
                        check_non_negative(drag_per_speed, "drag_per_speed"), check_positive(q_carrier, "q_carrier"),
                        check_positive(q_swing, "q_swing"), check_positive(q_drag, "q_drag"),
                        check_positive(q_vertical, "q_vertical"),
                        check_positive(initial_velocity_sigma, "initial_velocity_sigma"),
                        check_positive(initial_swing_sigma, "initial_swing_sigma"),
                        check_positive(initial_accel_sigma, "initial_accel_sigma"), check_positive(gate, "gate"),
                        check_positive(max_age, "max_age"), check_in_range(max_substep, 1e-4, 0.05, "max_substep")});
  }
};

class PendulumBallFilter {
 public:
  static constexpr int N = 15;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;

  explicit PendulumBallFilter(const PendulumBallFilterSettings& s = {}) : s_(s) {}

  void reset() { initialised_ = false; }
  [[nodiscard]] bool initialised() const { return initialised_; }

  /// Propagate to time t (no-op before the first ball measurement or for t <= filter time).
  void predict(double t) {
    if (!initialised_ || !(t > t_)) return;
    const int n = std::max(1, static_cast<int>(std::ceil((t - t_) / s_.max_substep)));
    const double h = (t - t_) / n;
    const MatN Q = h * Qc();
    for (int k = 0; k < n; ++k) {
      const MatN F = MatN::Identity() + h * jacobian(x_);
      x_ += h * rate(x_);
      P_ = F * P_ * F.transpose() + Q;
    }
    P_ = 0.5 * (P_ + P_.transpose());
    t_ = t;
  }

  /// Ball position measured at time t (covariance R). A measurement older than the filter's time
  /// is applied at the filter's time. Returns false when rejected (NaN, gated out).
  bool update(double t, const Eigen::Vector3d& z, const Eigen::Matrix3d& R) {
    if (!z.allFinite() || !R.allFinite()) return false;
    if (!initialised_ || t - last_update_ > s_.max_age) {
      start(t, z, R);
      return true;
    }
    if (t > t_) predict(t);
    Eigen::Matrix<double, 3, N> H = Eigen::Matrix<double, 3, N>::Zero();
    H(0, 0) = H(1, 1) = H(2, 12) = 1.0;
    if (!correct<3>(H, z, R, s_.gate)) return false;
    last_update_ = t;
    ++updates_;
    return true;
  }

  /// The carrier's (target's) ranged position at time t: its horizontal part is the attachment
  /// point. Used only while the ball track is alive.
  bool update_carrier(double t, const Eigen::Vector3d& z, const Eigen::Matrix3d& R) {
    if (!initialised_ || !z.allFinite() || !R.allFinite()) return false;
    if (t > t_) predict(t);
    Eigen::Matrix<double, 2, N> H = Eigen::Matrix<double, 2, N>::Zero();
    H(0, 4) = H(1, 5) = 1.0;
    return correct<2>(H, z.head<2>(), R.topLeftCorner<2, 2>(), 13.8);
  }

  /// Ball estimate at time t (predicted forward from the filter time; the filter is unchanged).
  [[nodiscard]] TrackEstimate estimate(double t) const {
    TrackEstimate e;
    if (!initialised_) return e;
    VecN x = x_;
    MatN P = P_;
    const double tau = std::max(0.0, t - t_);
    if (tau > 0) {
      const int n = std::max(1, static_cast<int>(std::ceil(tau / s_.max_substep)));
      const double h = tau / n;
      for (int k = 0; k < n; ++k) x += h * rate(x);
      // position uncertainty grown as for a constant-velocity extrapolation (cheap, conservative)
      P.block<2, 2>(0, 0) += tau * tau * P.block<2, 2>(2, 2);
      P(12, 12) += tau * tau * P(13, 13);
    }
    e.position = Eigen::Vector3d(x[0], x[1], x[12]);
    e.velocity = Eigen::Vector3d(x[2], x[3], x[13]);
    const Eigen::Vector2d ah = ball_accel_h(x);
    e.acceleration = Eigen::Vector3d(ah.x(), ah.y(), x[14]);
    e.position_sigma = std::sqrt(std::max({P(0, 0), P(1, 1), P(12, 12), 0.0}));
    e.vertical_sigma = std::sqrt(std::max(P(12, 12), 0.0));
    e.age_s = t - last_update_;
    e.valid = e.age_s < s_.max_age && updates_ >= 3;
    e.started = true;
    return e;
  }
  /// The attachment point's horizontal position and the swing (ball minus it), for logs.
  [[nodiscard]] Eigen::Vector2d carrier_h() const { return x_.segment<2>(4); }
  [[nodiscard]] Eigen::Vector2d swing_h() const { return x_.segment<2>(0) - x_.segment<2>(4); }
  [[nodiscard]] double last_update() const { return last_update_; }
  [[nodiscard]] long updates() const { return updates_; }

 private:
  [[nodiscard]] double w2() const { return s_.gravity / s_.tether_length; }
  [[nodiscard]] Eigen::Vector2d ball_accel_h(const VecN& x) const {
    const Eigen::Vector2d vb = x.segment<2>(2);
    return w2() * (x.segment<2>(4) - x.segment<2>(0)) - s_.swing_damping * (vb - x.segment<2>(6)) -
           s_.drag_per_speed * vb.norm() * vb + x.segment<2>(10);
  }
  /// x' = f(x).
  [[nodiscard]] VecN rate(const VecN& x) const {
    VecN r = VecN::Zero();
    r.segment<2>(0) = x.segment<2>(2);
    r.segment<2>(2) = ball_accel_h(x);
    r.segment<2>(4) = x.segment<2>(6);
    r.segment<2>(6) = x.segment<2>(8);
    r[12] = x[13];
    r[13] = x[14];
    return r;
  }
  /// df/dx at x: linear but for the drag.
  [[nodiscard]] MatN jacobian(const VecN& x) const {
    MatN a = MatN::Zero();
    const double w = w2(), c = s_.swing_damping;
    const Eigen::Vector2d vb = x.segment<2>(2);
    const double sp = vb.norm();
    if (sp > 1e-6) a.block<2, 2>(2, 2) = -s_.drag_per_speed * (sp * Eigen::Matrix2d::Identity() + vb * vb.transpose() / sp);
    for (int i = 0; i < 2; ++i) {
      a(0 + i, 2 + i) = 1.0;                               // b' = v_b
      a(2 + i, 0 + i) = -w;                                // v_b' = w^2 (a - b)
      a(2 + i, 4 + i) = w;
      a(2 + i, 2 + i) -= c;                                //        - c (v_b - v_a)
      a(2 + i, 6 + i) = c;
      a(2 + i, 10 + i) = 1.0;                              //        + d
      a(4 + i, 6 + i) = 1.0;                               // a' = v_a
      a(6 + i, 8 + i) = 1.0;                               // v_a' = acc_a
    }
    a(12, 13) = 1.0;
    a(13, 14) = 1.0;
    return a;
  }
  /// Continuous-time process noise density.
  [[nodiscard]] MatN Qc() const {
    MatN q = MatN::Zero();
    for (int i = 0; i < 2; ++i) {
      q(2 + i, 2 + i) = s_.q_swing;
      q(8 + i, 8 + i) = s_.q_carrier;
      q(10 + i, 10 + i) = s_.q_drag;
    }
    q(14, 14) = s_.q_vertical;
    return q;
  }

  template <int M>
  bool correct(const Eigen::Matrix<double, M, N>& H, const Eigen::Matrix<double, M, 1>& z,
               const Eigen::Matrix<double, M, M>& R, double gate) {
    const Eigen::Matrix<double, M, 1> y = z - H * x_;
    const Eigen::Matrix<double, N, M> PHt = P_ * H.transpose();
    const Eigen::Matrix<double, M, M> S = H * PHt + R;
    const Eigen::LLT<Eigen::Matrix<double, M, M>> llt(S);
    if (llt.info() != Eigen::Success) return false;
    if (y.dot(llt.solve(y)) > gate) return false;  // outlier: keep coasting
    const Eigen::Matrix<double, N, M> K = llt.solve(PHt.transpose()).transpose();
    x_ += K * y;
    // Joseph form: stays symmetric positive semi-definite with the sub-stepped model
    const MatN IKH = MatN::Identity() - K * H;
    P_ = IKH * P_ * IKH.transpose() + K * R * K.transpose();
    return true;
  }

  void start(double t, const Eigen::Vector3d& z, const Eigen::Matrix3d& R) {
    x_.setZero();
    x_.segment<2>(0) = z.head<2>();
    x_.segment<2>(4) = z.head<2>();
    x_[12] = z.z();
    P_.setZero();
    const double sv = s_.initial_velocity_sigma * s_.initial_velocity_sigma;
    const double sa = s_.initial_accel_sigma * s_.initial_accel_sigma;
    const double ss = s_.initial_swing_sigma * s_.initial_swing_sigma;
    P_.block<2, 2>(0, 0) = R.topLeftCorner<2, 2>();
    P_.block<2, 2>(4, 4) = R.topLeftCorner<2, 2>() + ss * Eigen::Matrix2d::Identity();
    P_.block<2, 2>(0, 4) = P_.block<2, 2>(4, 0) = R.topLeftCorner<2, 2>();
    P_.block<2, 2>(2, 2) = P_.block<2, 2>(6, 6) = sv * Eigen::Matrix2d::Identity();
    P_.block<2, 2>(2, 6) = P_.block<2, 2>(6, 2) = 0.9 * sv * Eigen::Matrix2d::Identity();  // ball moves with its carrier
    P_.block<2, 2>(8, 8) = sa * Eigen::Matrix2d::Identity();
    P_.block<2, 2>(10, 10) = sa * Eigen::Matrix2d::Identity();
    P_(12, 12) = R(2, 2);
    P_(13, 13) = sv;
    P_(14, 14) = sa;
    t_ = last_update_ = t;
    initialised_ = true;
    updates_ = 1;
  }

  PendulumBallFilterSettings s_;
  VecN x_ = VecN::Zero();
  MatN P_ = MatN::Identity();
  double t_ = 0.0, last_update_ = -1e9;
  bool initialised_ = false;
  long updates_ = 0;
};

}  // namespace flytrap::mission::detail
