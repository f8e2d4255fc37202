#pragma once
// Test plant for the controller and observer tests: the attitude-command vehicle (the NMPC's own
// model, QuadrotorModel::step, integrated at the simulation rate) with the TRUE disturbances:
// a constant external acceleration, a thrust scale (mass change), wind through an aerodynamic drag
// model, and optional process noise; odometry with Gaussian noise. Seeded.

#include <Eigen/Core>
#include <random>

#include "flytrap/control/disturbance_ekf.hpp"
#include "flytrap/control/nmpc_controller.hpp"
#include "flytrap/control/quadrotor_model.hpp"
#include "flytrap/sim/wind.hpp"

namespace flytrap::test {

struct PlantSettings {
  nmpc::QuadrotorParams vehicle = nmpc::QuadrotorParams::reference();
  Eigen::Vector3d external = Eigen::Vector3d::Zero();  ///< constant a_ext (m/s^2)
  double thrust_scale = 1.0;                           ///< s = m_nominal / m_actual
  bool wind_enabled = false;
  sim::WindSettings wind{};
  sim::AeroDrag drag{};
  // odometry noise (standard deviations); 0 = exact
  double sigma_p = 0.0, sigma_v = 0.0, sigma_att = 0.0;
};

class Plant {
 public:
  using Model = nmpc::QuadrotorModel<double>;
  Plant(const PlantSettings& s, std::uint32_t seed) : s_(s), model_(s.vehicle), wind_(s.wind, seed), rng_(seed + 1000u) {
    x_.setZero();
  }

  Model::State& state() { return x_; }
  const Model::State& state() const { return x_; }
  double time() const { return t_; }
  PlantSettings& settings() { return s_; }
  const Eigen::Vector3d& wind() const { return wind_.velocity(); }

  /// Total true external acceleration at the current state (constant part plus wind drag).
  Eigen::Vector3d external_acceleration() const {
    Eigen::Vector3d a = s_.external;
    if (s_.wind_enabled) a += s_.drag.acceleration(wind_.velocity() - x_.segment<3>(3));
    return a;
  }

  /// Advance by dt with command u (roll_ref, pitch_ref, T per nominal mass) and yaw rate r.
  void step(const Model::Input& u, double yaw_rate, double dt) {
    if (s_.wind_enabled) wind_.step(dt, x_.head<3>(), x_.segment<3>(3));
    Model::Param w;
    w.head<3>() = external_acceleration();
    w(3) = s_.thrust_scale;
    Model::Input uc = u;
    uc(0) = std::clamp(uc(0), -s_.vehicle.tilt_max, s_.vehicle.tilt_max);
    uc(1) = std::clamp(uc(1), -s_.vehicle.tilt_max, s_.vehicle.tilt_max);
    uc(2) = std::clamp(uc(2), 0.0, s_.vehicle.thrust_max);
    x_ = model_.step(x_, uc, w, dt);
    x_(8) = wrap_angle(x_(8) + yaw_rate * dt);
    t_ += dt;
  }

  /// Noisy odometry of the current state.
  nmpc::Odometry odometry() {
    nmpc::Odometry z;
    z.t = t_;
    for (int i = 0; i < 3; ++i) {
      z.p(i) = x_(i) + s_.sigma_p * n_(rng_);
      z.v(i) = x_(3 + i) + s_.sigma_v * n_(rng_);
      z.rpy(i) = x_(6 + i) + s_.sigma_att * n_(rng_);
    }
    z.rpy.z() = wrap_angle(z.rpy.z());
    return z;
  }

 private:
  PlantSettings s_;
  Model model_;
  sim::WindModel wind_;
  std::mt19937 rng_;
  std::normal_distribution<double> n_{0.0, 1.0};
  Model::State x_;
  double t_ = 0.0;
};


/// Figures of one closed-loop run.
struct LoopResult {
  double rms_error = 0.0;      ///< position error RMS over [settle, end] (m)
  double max_error = 0.0;      ///< its maximum (m)
  double final_error = 0.0;    ///< |p - p_ref| at the end (m)
  long failures = 0;           ///< controller calls with a non-usable status
  long safe_commands = 0;
  double max_tilt_cmd = 0.0;   ///< max |roll_ref|, |pitch_ref| commanded (rad)
  Eigen::Vector3d final_equivalent = Eigen::Vector3d::Zero();  ///< observer's equivalent disturbance
  Eigen::Vector3d final_position = Eigen::Vector3d::Zero();
  double final_thrust = 0.0;   ///< T of the last command (m/s^2)
};

/// Closed loop: plant at `sim_rate` steps per control period, odometry to the observer every
/// `odometry_every` plant steps (1 = the plant rate), controller at 1 / control_period.
/// `event(t, plant)` is called before each control step (to change the plant mid-run).
template <typename Ref, typename Event>
LoopResult run_closed_loop(nmpc::NmpcController& ctrl, Plant& plant, const Ref& ref, double duration,
                           double settle, Event&& event, int substeps = 4, int odometry_every = 2) {
  LoopResult res;
  const double Tc = ctrl.settings().control_period;
  const double dts = Tc / substeps;
  const int steps = static_cast<int>(std::lround(duration / Tc));
  double sq = 0.0;
  long n = 0;
  for (int k = 0; k < steps; ++k) {
    event(plant.time(), plant);
    const nmpc::Odometry z = plant.odometry();
    const auto& out = ctrl.step(z, ref);
    if (!usable(out.status)) ++res.failures;
    if (out.safe_command) ++res.safe_commands;
    res.max_tilt_cmd = std::max({res.max_tilt_cmd, std::abs(out.command.roll), std::abs(out.command.pitch)});
    const Eigen::Vector3d u = out.command.u;
    const double r = out.command.yaw_rate;
    for (int i = 0; i < substeps; ++i) {
      plant.step(u, r, dts);
      if (odometry_every > 0 && (i + 1) % odometry_every == 0 && i + 1 < substeps) ctrl.observe(plant.odometry());
    }
    const double t = plant.time();
    const double e = (plant.state().head<3>() - nmpc::sample_reference(ref, t).p).norm();
    if (t >= settle) {
      sq += e * e;
      ++n;
      res.max_error = std::max(res.max_error, e);
    }
    res.final_error = e;
    res.final_equivalent = out.equivalent_disturbance;
    res.final_thrust = u(2);
  }
  res.rms_error = n > 0 ? std::sqrt(sq / n) : 0.0;
  res.final_position = plant.state().head<3>();
  res.failures = std::max(res.failures, ctrl.failures());
  return res;
}

}  // namespace flytrap::test
