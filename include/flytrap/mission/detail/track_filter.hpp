#pragma once
// ADAPTER (mission-owned stand-in): a constant-acceleration Kalman filter per axis for the target
// UAV and the ball, used until flytrap::est::TargetFilter is wired in. State per axis
// [p, v, a], white-jerk process noise of spectral density q:
//   F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]],
//   Q = q [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]].
// Measurements: position with a per-axis variance (the diagonal of the world-frame covariance of
// the ranged detection). Gating: a measurement whose normalized innovation squared (summed over
// the axes) exceeds `gate` is rejected (false positives); after `max_rejections` consecutive
// rejections the filter restarts at the next measurement (the object moved on).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "flytrap/mission/guidance.hpp"

namespace flytrap::mission::detail {

struct TrackFilterSettings {
  double jerk_density = 30.0;        ///< q [m^2/s^5]
  double initial_velocity_sigma = 4.0;
  double initial_accel_sigma = 3.0;
  double gate = 25.0;                ///< chi-square, 3 dof (~0.99998)
  int max_rejections = 6;
  double max_age = 1.0;              ///< estimate invalid after this long without an update [s]
  double max_accel = 12.0;           ///< clamp of the acceleration state [m/s^2]
};

class TrackFilter {
 public:
  explicit TrackFilter(const TrackFilterSettings& s = {}) : s_(s) {}

  void reset() { initialised_ = false; rejections_ = 0; }
  [[nodiscard]] bool initialised() const { return initialised_; }

  /// Propagate to time t (no-op before the first measurement or for t <= current time).
  void predict(double t) {
    if (!initialised_ || !(t > t_)) return;
    const double dt = t - t_;
    Eigen::Matrix3d F;
    F << 1, dt, 0.5 * dt * dt, 0, 1, dt, 0, 0, 1;
    const double d2 = dt * dt, d3 = d2 * dt, d4 = d3 * dt, d5 = d4 * dt;
    Eigen::Matrix3d Q;
    Q << d5 / 20, d4 / 8, d3 / 6, d4 / 8, d3 / 3, d2 / 2, d3 / 6, d2 / 2, dt;
    Q *= s_.jerk_density;
    for (int i = 0; i < 3; ++i) {
      x_[i] = F * x_[i];
      P_[i] = F * P_[i] * F.transpose() + Q;
    }
    t_ = t;
  }

  /// Position measurement taken at time t (older than the filter: propagated as if current; the
  /// latency is compensated by predicting the filter forward at query time).
  bool update(double t, const Eigen::Vector3d& z, const Eigen::Vector3d& variance) {
    if (!z.allFinite() || !variance.allFinite() || (variance.array() <= 0).any()) return false;
    if (!initialised_) {
      start(t, z, variance);
      return true;
    }
    if (t > t_) predict(t);
    double nis = 0;
    for (int i = 0; i < 3; ++i) {
      const double S = P_[i](0, 0) + variance[i];
      const double y = z[i] - x_[i][0];
      nis += y * y / S;
    }
    if (nis > s_.gate) {
      if (++rejections_ >= s_.max_rejections) start(t, z, variance);
      return false;
    }
    rejections_ = 0;
    for (int i = 0; i < 3; ++i) {
      const double S = P_[i](0, 0) + variance[i];
      const Eigen::Vector3d K = P_[i].col(0) / S;
      x_[i] += K * (z[i] - x_[i][0]);
      P_[i] -= K * P_[i].row(0);
      x_[i][2] = std::clamp(x_[i][2], -s_.max_accel, s_.max_accel);
    }
    last_update_ = t;
    return true;
  }

  /// Estimate at time t (predicted forward from the filter time, without changing the filter).
  [[nodiscard]] TrackEstimate estimate(double t) const {
    TrackEstimate e;
    if (!initialised_) return e;
    const double tau = std::max(0.0, t - t_);
    double sig = 0;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d& x = x_[i];
      e.position[i] = x[0] + x[1] * tau + 0.5 * x[2] * tau * tau;
      e.velocity[i] = x[1] + x[2] * tau;
      e.acceleration[i] = x[2];
      sig = std::max(sig, P_[i](0, 0) + 2 * tau * P_[i](0, 1) + tau * tau * P_[i](1, 1));
    }
    e.position_sigma = std::sqrt(std::max(sig, 0.0));
    e.age_s = t - last_update_;
    e.valid = e.age_s < s_.max_age;
    return e;
  }
  [[nodiscard]] double last_update() const { return last_update_; }

 private:
  void start(double t, const Eigen::Vector3d& z, const Eigen::Vector3d& var) {
    for (int i = 0; i < 3; ++i) {
      x_[i] = Eigen::Vector3d(z[i], 0, 0);
      P_[i] = Eigen::Vector3d(var[i], s_.initial_velocity_sigma * s_.initial_velocity_sigma,
                              s_.initial_accel_sigma * s_.initial_accel_sigma)
                  .asDiagonal();
    }
    t_ = last_update_ = t;
    initialised_ = true;
    rejections_ = 0;
  }

  TrackFilterSettings s_;
  Eigen::Vector3d x_[3];
  Eigen::Matrix3d P_[3];
  double t_ = 0.0, last_update_ = -1e9;
  bool initialised_ = false;
  int rejections_ = 0;
};

}  // namespace flytrap::mission::detail
