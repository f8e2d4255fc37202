#pragma once
// Synthetic target tracks on a lemniscate in a tilted plane, for the path-learning and
// interception tests: the target flies at constant (optionally jittered) speed along the arc,
// integrated independently of the learner (RK2 on dt/dtau = v / |dP/dt|), sampled at `rate`
// with Gaussian noise and a fraction of gross outliers.
#include <Eigen/Core>
#include <numbers>
#include <random>
#include <vector>

#include "flytrap/core/rotation.hpp"
#include "flytrap/estimation/path_learning.hpp"

namespace flytrap::test {

inline est::Lemniscate tilted_lemniscate(double tilt_deg, double yaw_deg, double a, double b,
                                         const Eigen::Vector3d& center = Eigen::Vector3d(50, 20, 12)) {
  est::Lemniscate c;
  const Eigen::Matrix3d R = rotation_from_euler(tilt_deg * std::numbers::pi / 180, 0.0, yaw_deg * std::numbers::pi / 180);
  c.center = center;
  c.e1 = R.col(0);
  c.e2 = R.col(1);
  c.a = a;
  c.b = b;
  return c;
}

struct Track {
  std::vector<double> tau;
  std::vector<Eigen::Vector3d> truth, measured, truth_velocity, truth_acceleration;
};

inline Track simulate_track(const est::Lemniscate& c, double speed, double duration, double rate, double noise,
                            double outlier_fraction, unsigned seed, double t0 = 0.3, double jitter = 0.0) {
  Track tr;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  double t = t0;
  const double dtau = 1.0 / rate;
  const int sub = 10;
  for (double tau = 0.0; tau < duration; tau += dtau) {
    Eigen::Vector3d dP, ddP;
    const Eigen::Vector3d p = c.point(t, &dP, &ddP);
    const double v = speed * (1.0 + jitter * std::sin(0.7 * tau));
    const double n2 = dP.squaredNorm();
    tr.tau.push_back(tau);
    tr.truth.push_back(p);
    tr.truth_velocity.push_back(v * dP / std::sqrt(n2));
    tr.truth_acceleration.push_back(v * v * (ddP - (dP.dot(ddP) / n2) * dP) / n2);  // jitter's dv/dt ignored
    Eigen::Vector3d m = p + noise * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    if (u01(rng) < outlier_fraction) m += 3.0 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    tr.measured.push_back(m);
    for (int k = 0; k < sub; ++k) {
      Eigen::Vector3d d1, d2;
      (void)c.point(t, &d1);
      const double k1 = v / d1.norm();
      (void)c.point(t + 0.5 * k1 * dtau / sub, &d2);
      t += v / d2.norm() * dtau / sub;
    }
  }
  return tr;
}

}  // namespace flytrap::test
