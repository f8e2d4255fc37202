#pragma once
// Target filter: the paper's "linear Kalman Filter (KF) ... to filter the raw position estimates"
// of the target UAV, ball or balloon, in the world frame (ENU).
//
// State x = (p, v, a) in R^9 (a stays zero under the constant-velocity model).
//   Constant velocity (CV), white acceleration of spectral density q [m^2/s^3] per axis:
//     F = [I dt I; 0 I],  Q = q [dt^3/3 I, dt^2/2 I; dt^2/2 I, dt I]
//   Constant acceleration (CA), white jerk of density q [m^2/s^5]:
//     F = [I dt I dt^2/2 I; 0 I dt I; 0 0 I],
//     Q = q [dt^5/20, dt^4/8, dt^3/6; dt^4/8, dt^3/3, dt^2/2; dt^3/6, dt^2/2, dt] (x) I
// Measurement: a 3-D position z = p + n, n ~ N(0, R) with R from the perception fusion.
// Gating: d^2 = y^T S^-1 y > chi2_3(gate_probability) rejects the measurement; after
// `max_consecutive_gated` rejections in a row the track restarts at the new measurement (the
// target moved far from the prediction, e.g. after a long occlusion).
// Track loss: no accepted measurement for `lost_timeout` seconds -> lost(); the next measurement
// restarts the track.
//
// Usage:
//   flytrap::est::TargetFilter kf({.model = flytrap::est::MotionModel::ConstantVelocity});
//   flytrap::Result r = kf.update(flytrap::Stamp(t), z_world, R_world);   // per detection
//   flytrap::est::TargetPrediction pr = kf.predict(flytrap::Stamp(t + 0.5)); // plan ahead
//   if (kf.lost(flytrap::Stamp(now))) { /* search again */ }

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/estimation/state_estimator.hpp"  // chi2_quantile

namespace flytrap::est {

enum class MotionModel : std::uint8_t { ConstantVelocity, ConstantAcceleration };

struct TargetFilterSettings {
  MotionModel model = MotionModel::ConstantVelocity;
  /// Process-noise spectral density per axis: m^2/s^3 (CV) or m^2/s^5 (CA). The target UAV of
  /// Challenge 1 flies a figure-eight at 5-8 m/s, so a few m/s^2 of unmodelled acceleration.
  double process_noise = 4.0;
  double initial_velocity_sigma = 5.0;       ///< m/s, velocity unknown at track start
  double initial_acceleration_sigma = 3.0;   ///< m/s^2 (CA only)
  double gate_probability = 0.999;
  int max_consecutive_gated = 5;
  double lost_timeout = 2.0;                 ///< s without an accepted measurement

  [[nodiscard]] Result validate() const noexcept {
    return first_error({check_positive(process_noise, "process_noise"),
                        check_positive(initial_velocity_sigma, "initial_velocity_sigma"),
                        check_positive(initial_acceleration_sigma, "initial_acceleration_sigma"),
                        check_in_range(gate_probability, 0.5, 0.999999, "gate_probability"),
                        check_in_range(max_consecutive_gated, 1, 1e6, "max_consecutive_gated"),
                        check_positive(lost_timeout, "lost_timeout")});
  }
};

struct TargetPrediction {
  Status status = Status::NotReady;  ///< Ok, NotReady (no track), Stale (track lost), InvalidInput
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();
  Eigen::Matrix3d position_covariance = Eigen::Matrix3d::Zero();
  [[nodiscard]] bool ok() const noexcept { return status == Status::Ok; }
};

struct TargetFilterStats {
  long accepted = 0, invalid = 0, out_of_order = 0, gated = 0, restarts = 0;
};

class TargetFilter {
 public:
  using Vec9 = Eigen::Matrix<double, 9, 1>;
  using Mat9 = Eigen::Matrix<double, 9, 9>;

  explicit TargetFilter(const TargetFilterSettings& s = {}) : s_(s) {
    const Result r = s_.validate();
    if (!r) throw std::invalid_argument(r.message.c_str());
    gate_ = chi2_quantile(s_.gate_probability, 3);
  }

  /// Fuse one position measurement (world frame) with covariance R (3 x 3, SPD).
  /// Ok: accepted (or track (re)started); Rejected: gated or old stamp; InvalidInput: NaN / bad R.
  Result update(Stamp t, const Eigen::Vector3d& z, const Eigen::Matrix3d& R) noexcept {
    if (!t.valid() || !z.allFinite() || !R.allFinite()) {
      ++st_.invalid;
      return Result::error(Status::InvalidInput, "target: non-finite stamp, position or covariance");
    }
    const Eigen::LLT<Eigen::Matrix3d> rl(R);
    if (rl.info() != Eigen::Success || (R - R.transpose()).cwiseAbs().maxCoeff() > 1e-9 * R.norm()) {
      ++st_.invalid;
      return Result::error(Status::InvalidInput, "target: covariance is not symmetric positive definite");
    }
    if (active_ && !(t.sec > t_.sec)) {
      ++st_.out_of_order;
      return Result::error(Status::Rejected, "target: stamp %.6f not after %.6f", t.sec, t_.sec);
    }
    if (!active_ || lost(t)) {
      start(t, z, R);
      return Result::success();
    }
    Vec9 x = x_;
    Mat9 P = P_;
    propagate(x, P, t.sec - t_.sec);
    const Eigen::Vector3d y = z - x.head<3>();
    const Eigen::Matrix3d S = P.topLeftCorner<3, 3>() + R;
    const Eigen::LLT<Eigen::Matrix3d> sl(S);
    last_d2_ = y.dot(sl.solve(y));
    if (!(last_d2_ <= gate_)) {
      ++st_.gated;
      if (++consecutive_gated_ >= s_.max_consecutive_gated) {
        start(t, z, R);
        return Result::success();
      }
      return Result::error(Status::Rejected, "target: gated (d^2 %.2f > %.2f)", last_d2_, gate_);
    }
    const Eigen::Matrix<double, 9, 3> K = sl.solve(P.leftCols<3>().transpose()).transpose();
    x.noalias() += K * y;
    // Joseph form: P = (I - K H) P (I - K H)^T + K R K^T, H = [I 0 0].
    Mat9 IKH = Mat9::Identity();
    IKH.leftCols<3>() -= K;
    Mat9 tmp;
    tmp.noalias() = IKH * P;
    P.noalias() = tmp * IKH.transpose();
    P.noalias() += K * R * K.transpose();
    x_ = x;
    P_ = 0.5 * (P + P.transpose());
    t_ = t;
    last_accept_ = t;
    consecutive_gated_ = 0;
    ++st_.accepted;
    return Result::success();
  }

  /// State extrapolated to t (t may be before the last update only up to 0: then the last state
  /// is returned). Does not modify the filter.
  [[nodiscard]] TargetPrediction predict(Stamp t) const noexcept {
    TargetPrediction out;
    if (!t.valid()) {
      out.status = Status::InvalidInput;
      return out;
    }
    if (!active_) return out;
    Vec9 x = x_;
    Mat9 P = P_;
    const double dt = t.sec - t_.sec;
    if (dt > 0) propagate(x, P, dt);
    out.status = lost(t) ? Status::Stale : Status::Ok;
    out.position = x.head<3>();
    out.velocity = x.segment<3>(3);
    out.acceleration = x.tail<3>();
    out.position_covariance = P.topLeftCorner<3, 3>();
    return out;
  }

  /// True when a track exists and no measurement was accepted during the last lost_timeout s.
  [[nodiscard]] bool lost(Stamp now) const noexcept {
    return active_ && (now.sec - last_accept_.sec) > s_.lost_timeout;
  }
  [[nodiscard]] bool has_track() const noexcept { return active_; }
  void reset() noexcept { active_ = false; consecutive_gated_ = 0; }
  [[nodiscard]] const Vec9& state() const noexcept { return x_; }
  [[nodiscard]] const Mat9& covariance() const noexcept { return P_; }
  [[nodiscard]] Stamp stamp() const noexcept { return t_; }
  [[nodiscard]] double last_mahalanobis2() const noexcept { return last_d2_; }
  [[nodiscard]] const TargetFilterStats& stats() const noexcept { return st_; }
  [[nodiscard]] const TargetFilterSettings& settings() const noexcept { return s_; }

 private:
  void start(Stamp t, const Eigen::Vector3d& z, const Eigen::Matrix3d& R) noexcept {
    if (active_) ++st_.restarts;
    x_.setZero();
    x_.head<3>() = z;
    P_.setZero();
    P_.topLeftCorner<3, 3>() = R;
    const double sv = s_.initial_velocity_sigma, sa = s_.initial_acceleration_sigma;
    P_.block<3, 3>(3, 3) = sv * sv * Eigen::Matrix3d::Identity();
    if (s_.model == MotionModel::ConstantAcceleration)
      P_.block<3, 3>(6, 6) = sa * sa * Eigen::Matrix3d::Identity();
    t_ = last_accept_ = t;
    active_ = true;
    consecutive_gated_ = 0;
    ++st_.accepted;
  }

  void propagate(Vec9& x, Mat9& P, double dt) const noexcept {
    Mat9 F = Mat9::Identity();
    Mat9 Q = Mat9::Zero();
    const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
    const double q = s_.process_noise, dt2 = dt * dt, dt3 = dt2 * dt;
    F.block<3, 3>(0, 3) = dt * I;
    if (s_.model == MotionModel::ConstantVelocity) {
      Q.block<3, 3>(0, 0) = q * dt3 / 3 * I;
      Q.block<3, 3>(0, 3) = Q.block<3, 3>(3, 0) = q * dt2 / 2 * I;
      Q.block<3, 3>(3, 3) = q * dt * I;
    } else {
      const double dt4 = dt3 * dt, dt5 = dt4 * dt;
      F.block<3, 3>(0, 6) = 0.5 * dt2 * I;
      F.block<3, 3>(3, 6) = dt * I;
      Q.block<3, 3>(0, 0) = q * dt5 / 20 * I;
      Q.block<3, 3>(0, 3) = Q.block<3, 3>(3, 0) = q * dt4 / 8 * I;
      Q.block<3, 3>(0, 6) = Q.block<3, 3>(6, 0) = q * dt3 / 6 * I;
      Q.block<3, 3>(3, 3) = q * dt3 / 3 * I;
      Q.block<3, 3>(3, 6) = Q.block<3, 3>(6, 3) = q * dt2 / 2 * I;
      Q.block<3, 3>(6, 6) = q * dt * I;
    }
    x = F * x;
    Mat9 tmp;
    tmp.noalias() = F * P;
    P.noalias() = tmp * F.transpose();
    P += Q;
  }

  TargetFilterSettings s_;
  double gate_ = 0;
  Vec9 x_ = Vec9::Zero();
  Mat9 P_ = Mat9::Identity();
  Stamp t_{}, last_accept_{};
  bool active_ = false;
  int consecutive_gated_ = 0;
  double last_d2_ = 0;
  TargetFilterStats st_;
};

}  // namespace flytrap::est
