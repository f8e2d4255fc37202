#pragma once
// A light synthetic flight for the estimator tests: analytic position and attitude (sums of
// sinusoids, speeds up to about 6 m/s), IMU sampled at the mid-point of each interval (so the
// filter's discrete integration is second-order accurate against the continuous truth), MEMS
// noise and bias random walks, RTK / VIO / sonar with Gaussian noise and arrival delays.

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "flytrap/core/rotation.hpp"
#include "flytrap/estimation/state_estimator.hpp"

namespace flytrap::test {

struct TruthSample {
  Eigen::Vector3d p, v, a;
  Eigen::Quaterniond q;
};

/// Truth at time t.
inline TruthSample flight_truth(double t) {
  TruthSample s;
  const double A = 18, w1 = 0.33, B = 12, w2 = 0.41, C = 0.8, w3 = 0.5;
  s.p = {A * std::sin(w1 * t), B * std::sin(w2 * t + 0.4), 3.0 + C * std::sin(w3 * t)};
  s.v = {A * w1 * std::cos(w1 * t), B * w2 * std::cos(w2 * t + 0.4), C * w3 * std::cos(w3 * t)};
  s.a = {-A * w1 * w1 * std::sin(w1 * t), -B * w2 * w2 * std::sin(w2 * t + 0.4),
         -C * w3 * w3 * std::sin(w3 * t)};
  const double roll = 0.15 * std::sin(0.7 * t), pitch = 0.12 * std::sin(0.9 * t + 1.0),
               yaw = 0.8 * std::sin(0.2 * t) + 0.05 * t;
  s.q = quaternion_from_euler(roll, pitch, yaw);
  return s;
}

/// Body angular rate at t (central difference of the analytic attitude, h = 1e-5: O(h^2) error).
inline Eigen::Vector3d flight_rate(double t) {
  const double h = 1e-5;
  const Eigen::Quaterniond dq = flight_truth(t - h).q.conjugate() * flight_truth(t + h).q;
  const Eigen::AngleAxisd aa(dq.normalized());
  return aa.axis() * aa.angle() / (2 * h);
}

struct FlightNoise {
  est::ImuNoise imu;  // same densities the filter assumes
  Eigen::Vector3d rtk_sigma{0.02, 0.02, 0.03};
  double vio_sigma = 0.05;
  double sonar_sigma = 0.02;
};

/// Simulated sensors for one run (seeded).
class FlightSim {
 public:
  explicit FlightSim(unsigned seed, FlightNoise n = {}) : rng_(seed), n_(n) {
    std::normal_distribution<double> N(0, 1);
    for (int i = 0; i < 3; ++i) {
      ba_[i] = 0.1 * N(rng_);
      bg_[i] = 0.005 * N(rng_);
    }
  }
  const Eigen::Vector3d& accel_bias() const { return ba_; }
  const Eigen::Vector3d& gyro_bias() const { return bg_; }

  /// IMU sample for the interval (t - dt, t].
  est::ImuSample imu(double t, double dt) {
    const double tm = t - 0.5 * dt;
    const TruthSample s = flight_truth(tm);
    const Eigen::Vector3d f = s.q.conjugate() * (s.a - Eigen::Vector3d(0, 0, -9.81));
    const Eigen::Vector3d w = flight_rate(tm);
    est::ImuSample m;
    m.stamp = Stamp(t);
    const double sa = n_.imu.accel_noise_density / std::sqrt(dt);
    const double sg = n_.imu.gyro_noise_density / std::sqrt(dt);
    for (int i = 0; i < 3; ++i) {
      m.accel[i] = f[i] + ba_[i] + sa * N_(rng_);
      m.gyro[i] = w[i] + bg_[i] + sg * N_(rng_);
      ba_[i] += n_.imu.accel_bias_walk * std::sqrt(dt) * N_(rng_);
      bg_[i] += n_.imu.gyro_bias_walk * std::sqrt(dt) * N_(rng_);
    }
    return m;
  }
  Eigen::Vector3d rtk(double t) {
    Eigen::Vector3d p = flight_truth(t).p;
    for (int i = 0; i < 3; ++i) p[i] += n_.rtk_sigma[i] * N_(rng_);
    return p;
  }
  Eigen::Vector3d vio_body(double t) {
    const TruthSample s = flight_truth(t);
    Eigen::Vector3d v = s.q.conjugate() * s.v;
    for (int i = 0; i < 3; ++i) v[i] += n_.vio_sigma * N_(rng_);
    return v;
  }
  Eigen::Vector3d vio_world(double t) {
    Eigen::Vector3d v = flight_truth(t).v;
    for (int i = 0; i < 3; ++i) v[i] += n_.vio_sigma * N_(rng_);
    return v;
  }
  double sonar(double t) { return flight_truth(t).p.z() + n_.sonar_sigma * N_(rng_); }
  double normal() { return N_(rng_); }

 private:
  std::mt19937 rng_;
  std::normal_distribution<double> N_{0, 1};
  FlightNoise n_;
  Eigen::Vector3d ba_, bg_;
};

}  // namespace flytrap::test
