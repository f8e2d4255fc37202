#pragma once
// ADAPTER (mission-owned stand-in): a constant-acceleration Kalman filter for the target UAV and
// the ball, used until flytrap::est::TargetFilter is wired in. State x = [p; v; a] (9), white-jerk
// process noise of spectral density q_x = q_y = q (horizontal) and q_z (vertical) per axis:
//   F = [[I, dt I, dt^2/2 I], [0, I, dt I], [0, 0, I]],
//   Q = [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]] (x) diag(q, q, q_z).
// A separate q_z encodes what is known of the target: its figure eight lies in a plane tilted by at
// most 15 degrees (the scenario's target.tilt_max_deg), so its vertical acceleration is at most
// sin 15 = 0.26 of its horizontal one, and a q_z of (0.26)^2 q would be its white-jerk equivalent.
// Under the target the camera looks up, and the box ranging's along-ray error (16 % of the range)
// is height error: a small q_z averages it over more frames.
// Measurement: position z = H x + n, n ~ N(0, R) with a full 3x3 R (a ranged detection is
// precise across the ray and poor along it). Gating: NIS = y^T S^-1 y > gate rejects (false
// positives, which never restart a live track); a track not updated for `max_age` restarts at
// the next measurement, from the lost track's velocity when it had one (restart_velocity_sigma).
// estimate() moves the mean and the covariance to the asked time by the same propagation as
// predict(), white-jerk noise included, so its sigma at a coasting time is the filter's own.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "flytrap/core/validate.hpp"
#include "flytrap/mission/guidance.hpp"

namespace flytrap::mission::detail {

struct TrackFilterSettings {
  double jerk_density = 30.0;  ///< q [m^2/s^5], horizontal axes (and vertical when the next is <= 0)
  double vertical_jerk_density = 0.0;  ///< q_z [m^2/s^5]; <= 0: the same as jerk_density
  double initial_velocity_sigma = 4.0;
  double initial_accel_sigma = 3.0;
  double gate = 16.0;          ///< chi-square, 3 dof (~0.999)
  double max_age = 1.0;        ///< estimate invalid after this long without an update [s]
  double max_accel = 12.0;     ///< clamp of the acceleration state [m/s^2]
  double accel_horizon = 0.3;  ///< coasting: constant acceleration this long, then constant velocity [s]
  /// A restarted track takes the lost one's velocity (coasted to the restart) as its prior, with
  /// this much added per axis to its variance (the target turns meanwhile); <= 0: from rest, with
  /// initial_velocity_sigma. From rest, a restarted track was valid (3 updates, ~0.1 s) with a
  /// velocity metres per second off at 8 m/s [m/s].
  double restart_velocity_sigma = 2.5;

  [[nodiscard]] Result validate() const {
    return first_error({check_positive(jerk_density, "jerk_density"),
                        check_finite(vertical_jerk_density, "vertical_jerk_density"),
                        check_positive(initial_velocity_sigma, "initial_velocity_sigma"),
                        check_positive(initial_accel_sigma, "initial_accel_sigma"), check_positive(gate, "gate"),
                        check_positive(max_age, "max_age"), check_positive(max_accel, "max_accel"),
                        check_non_negative(accel_horizon, "accel_horizon"),
                        check_positive(restart_velocity_sigma, "restart_velocity_sigma")});
  }
};

class TrackFilter {
 public:
  using Vec9 = Eigen::Matrix<double, 9, 1>;
  using Mat9 = Eigen::Matrix<double, 9, 9>;

  explicit TrackFilter(const TrackFilterSettings& s = {}) : s_(s) {}

  void reset() {
    initialised_ = false;
    rejections_ = 0;
  }
  [[nodiscard]] bool initialised() const { return initialised_; }

  /// Propagate to time t (no-op before the first measurement or for t <= filter time). The
  /// acceleration is integrated only up to `accel_horizon` after the last update, the coasting
  /// rule of estimate(): propagating between measurements (the mission does it every frame, for
  /// association) must not extrapolate a stale acceleration, and predict(t1) then estimate(t2)
  /// gives the same mean as estimate(t2) alone.
  void predict(double t) {
    if (!initialised_ || !(t > t_)) return;
    propagate(t - t_, x_, P_);
    t_ = t;
  }

  /// Position measurement taken at time t with covariance R. Returns false when rejected.
  bool update(double t, const Eigen::Vector3d& z, const Eigen::Matrix3d& R) {
    if (!z.allFinite() || !R.allFinite()) return false;
    if (!initialised_ || t - last_update_ > s_.max_age) {  // no track (or lost): start one
      const bool prior = initialised_ && updates_ >= 3 && s_.restart_velocity_sigma > 0.0;
      Vec9 x = x_;
      Mat9 P = P_;
      if (prior) propagate(t - t_, x, P);
      start(t, z, R);
      if (prior) {
        x_.segment<3>(3) = x.segment<3>(3);
        const double s2 = s_.restart_velocity_sigma * s_.restart_velocity_sigma;
        P_.block<3, 3>(3, 3) = P.block<3, 3>(3, 3) + s2 * Eigen::Matrix3d::Identity();
      }
      return true;
    }
    if (t > t_) predict(t);
    const Eigen::Vector3d y = z - x_.head<3>();
    const Eigen::Matrix3d S = P_.topLeftCorner<3, 3>() + R;
    const Eigen::LLT<Eigen::Matrix3d> llt(S);
    if (llt.info() != Eigen::Success) return false;
    const double nis = y.dot(llt.solve(y));
    if (nis > s_.gate) {  // outlier (false positive, other object): the track keeps coasting
      ++rejections_;
      return false;
    }
    rejections_ = 0;
    const Eigen::Matrix<double, 9, 3> PHt = P_.leftCols<3>();
    const Eigen::Matrix<double, 9, 3> K = llt.solve(PHt.transpose()).transpose();
    x_ += K * y;
    P_ -= K * PHt.transpose();
    P_ = 0.5 * (P_ + P_.transpose());
    for (int i = 6; i < 9; ++i) x_[i] = std::clamp(x_[i], -s_.max_accel, s_.max_accel);
    last_update_ = t;
    ++updates_;
    return true;
  }

  /// Estimate at time t (predicted forward from the filter time; the filter is unchanged).
  [[nodiscard]] TrackEstimate estimate(double t) const {
    TrackEstimate e;
    if (!initialised_) return e;
    const double tau = std::max(0.0, t - t_);
    Vec9 x = x_;
    Mat9 P = P_;
    propagate(tau, x, P);
    e.position = x.segment<3>(0);
    e.velocity = x.segment<3>(3);
    e.acceleration = x.segment<3>(6);
    e.position_sigma = std::sqrt(std::max(P.diagonal().head<3>().maxCoeff(), 0.0));
    e.vertical_sigma = std::sqrt(std::max(P(2, 2), 0.0));
    e.age_s = t - last_update_;
    e.valid = e.age_s < s_.max_age && updates_ >= 3;
    e.started = true;
    return e;
  }
  [[nodiscard]] double last_update() const { return last_update_; }
  [[nodiscard]] long updates() const { return updates_; }

 private:
  /// Of the next tau seconds from the filter time, how long the acceleration is still integrated.
  [[nodiscard]] double accel_time(double tau) const {
    return std::clamp(last_update_ + s_.accel_horizon - t_, 0.0, tau);
  }
  /// (x, P) at the filter time moved tau seconds on: the acceleration integrated for accel_time,
  /// white-jerk noise over all of tau.
  void propagate(double tau, Vec9& x, Mat9& P) const {
    if (!(tau > 0.0)) return;
    const double ta = accel_time(tau);
    Mat9 F = Mat9::Identity();
    const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
    F.block<3, 3>(0, 3) = tau * I;
    F.block<3, 3>(0, 6) = ta * (tau - 0.5 * ta) * I;
    F.block<3, 3>(3, 6) = ta * I;
    const double d2 = tau * tau, d3 = d2 * tau, d4 = d3 * tau, d5 = d4 * tau;
    Eigen::Matrix3d q;
    q << d5 / 20, d4 / 8, d3 / 6, d4 / 8, d3 / 3, d2 / 2, d3 / 6, d2 / 2, tau;
    const double qz = s_.vertical_jerk_density > 0.0 ? s_.vertical_jerk_density : s_.jerk_density;
    const Eigen::Vector3d density(s_.jerk_density, s_.jerk_density, qz);
    Mat9 Q;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) Q.block<3, 3>(3 * i, 3 * j) = (q(i, j) * density).asDiagonal();
    x = F * x;
    P = F * P * F.transpose() + Q;
  }
  void start(double t, const Eigen::Vector3d& z, const Eigen::Matrix3d& R) {
    x_.setZero();
    x_.head<3>() = z;
    P_.setZero();
    P_.topLeftCorner<3, 3>() = R;
    P_.block<3, 3>(3, 3) = Eigen::Matrix3d::Identity() * s_.initial_velocity_sigma * s_.initial_velocity_sigma;
    P_.block<3, 3>(6, 6) = Eigen::Matrix3d::Identity() * s_.initial_accel_sigma * s_.initial_accel_sigma;
    t_ = last_update_ = t;
    initialised_ = true;
    rejections_ = 0;
    updates_ = 1;
  }

  TrackFilterSettings s_;
  Vec9 x_ = Vec9::Zero();
  Mat9 P_ = Mat9::Identity();
  double t_ = 0.0, last_update_ = -1e9;
  bool initialised_ = false;
  int rejections_ = 0;
  long updates_ = 0;
};

}  // namespace flytrap::mission::detail
