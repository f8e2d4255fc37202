#pragma once
// Disturbance observer for the NMPC: an extended Kalman filter on the NMPC's own prediction model
// (flytrap::nmpc::QuadrotorModel) augmented with the model's disturbance parameters.
//
//   state  x = [p (3), v (3), roll, pitch, yaw, a_ext (3, world, m/s^2), s]       (NS = 13)
//   measurement (odometry) z = [p, v, roll, pitch, yaw]                            (NZ = 9)
//
// Process model over an interval dt with the applied command u = [roll_ref, pitch_ref, T] held
// (zero-order hold) and the commanded yaw rate r:
//   [p, v, roll, pitch, yaw]+ = step(x, u, [a_ext, s], dt) + [0 .. 0, r dt]   (the NMPC's discrete
//                                                                            model, exact attitude, RK4)
//   a_ext+ = a_ext + w_a,   s+ = s + w_s                                       (random walks)
// Its Jacobian is exact: Phi = [[A, P], [0, I]], A = dx+/dx and P = dx+/dw are the sensitivities of
// the same discrete map (QuadrotorModel::step). Process noise Qd = diag(q) dt (q: spectral densities
// in the settings). Irregular dt (odometry at 100 to 400 Hz) is handled by predicting to each stamp
// (long gaps in sub-steps of at most max_predict_step).
//
// Update (standard EKF, innovation against the PREDICTION, unlike the reference observer that
// used the previous posterior):
//   y = z - H x^-   (yaw wrapped),  H = [I_9 0],  S = H P^- H^T + R,  K = P^- H^T S^-1
//   gate: NIS = y^T S^-1 y > gate_threshold (chi-square, 9 dof) -> rejected (counted); after
//         max_consecutive_rejections in a row P is inflated by NIS / threshold and z accepted
//   x^+ = x^- + K y,  P^+ = (I - K H) P^- (I - K H)^T + K R K^T   (Joseph form: stays symmetric
//                                                                  positive definite in round-off)
//   then a_ext is clipped to +-a_ext_max and s to [s_min, s_max] (bounded estimates).
//
// What the NMPC needs is `params()` = [a_ext, s], the model's parameter vector. Since only
// s T z_B + a_ext is seen in steady hover, the two split along an unobservable direction there;
// `equivalent_acceleration(u)` gives the combination that is observable, a_ext + (s - 1) T
// (z_B - R D R^T v): the total unmodelled acceleration relative to the nominal model.
//
// Bad input: NaN odometry -> InvalidInput; stamps not newer than the last one -> Rejected
// (out of order); both counted in `stats()`, nothing changes. `health(now)` reports Stale when
// no odometry was accepted for `stale_timeout`.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "flytrap/control/quadrotor_model.hpp"
#include "flytrap/core/rotation.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::nmpc {

/// One odometry sample: position (m), velocity (m/s), attitude (roll, pitch, yaw; rad), all world
/// ENU, at time t (s). Noise standard deviations <= 0 mean "use the filter's settings".
struct Odometry {
  double t = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();
  double sigma_p = 0.0, sigma_v = 0.0, sigma_att = 0.0;
};

struct DisturbanceEkfSettings {
  QuadrotorParams vehicle{};  ///< the prediction model's constants (the NMPC's)

  // process noise, continuous spectral densities (Qd = q^2 dt per state)
  double q_position = 0.01;      ///< m/sqrt(s): position
  double q_velocity = 0.3;       ///< m/s/sqrt(s): velocity (unmodelled fast forces)
  double q_attitude = 0.02;      ///< rad/sqrt(s): roll, pitch (attitude-loop mismatch)
  double q_yaw = 0.05;           ///< rad/sqrt(s): yaw (the yaw loop is not modelled)
  double q_external = 3.0;       ///< m/s^2/sqrt(s): random walk of a_ext (how fast wind / a mass step change it)
  double q_thrust_scale = 0.03;  ///< 1/sqrt(s): random walk of s (how fast the mass changes)

  // measurement noise (standard deviations), used when the odometry carries none
  double r_position = 0.02;  ///< m
  double r_velocity = 0.05;  ///< m/s
  double r_attitude = 0.01;  ///< rad

  // initial uncertainty (standard deviations) of the disturbance states
  double p0_external = 2.0;      ///< m/s^2
  double p0_thrust_scale = 0.1;  ///< -
  Eigen::Vector3d initial_external = Eigen::Vector3d::Zero();
  double initial_thrust_scale = 1.0;
  bool estimate_thrust_scale = true;  ///< false: s held at initial_thrust_scale (zero variance)

  // bounds of the estimates
  double a_ext_max = 15.0;    ///< m/s^2, per component
  double s_min = 0.5, s_max = 2.0;

  // gating, timing
  double gate_threshold = 27.88;          ///< NIS threshold: chi-square 9 dof at 0.999 (<= 0: off)
  int max_consecutive_rejections = 25;    ///< then accept anyway (re-synchronize), counted
  double max_predict_step = 0.01;         ///< s, sub-step of long predictions
  double reinit_gap = 0.5;                ///< s: a longer gap re-initializes p, v, attitude
  double stale_timeout = 0.1;             ///< s without accepted odometry -> health() = Stale

  [[nodiscard]] Result validate() const noexcept {
    if (auto r = vehicle.validate(); !r) return r;
    if (auto r = first_error({check_non_negative(q_position, "q_position"), check_non_negative(q_velocity, "q_velocity"),
                              check_non_negative(q_attitude, "q_attitude"), check_non_negative(q_yaw, "q_yaw"),
                              check_non_negative(q_external, "q_external"),
                              check_non_negative(q_thrust_scale, "q_thrust_scale"),
                              check_positive(r_position, "r_position"), check_positive(r_velocity, "r_velocity"),
                              check_positive(r_attitude, "r_attitude"), check_positive(p0_external, "p0_external"),
                              check_non_negative(p0_thrust_scale, "p0_thrust_scale"),
                              check_finite(initial_external, "initial_external"),
                              check_positive(a_ext_max, "a_ext_max"), check_bounds(s_min, s_max, "s"),
                              check_positive(s_min, "s_min"),
                              check_in_range(initial_thrust_scale, s_min, s_max, "initial_thrust_scale"),
                              check_finite(gate_threshold, "gate_threshold"),
                              check_positive(max_predict_step, "max_predict_step"),
                              check_positive(reinit_gap, "reinit_gap"), check_positive(stale_timeout, "stale_timeout")});
        !r)
      return r;
    if (max_consecutive_rejections < 1)
      return Result::error(Status::InvalidInput, "max_consecutive_rejections = %d must be >= 1",
                           max_consecutive_rejections);
    if ((initial_external.array().abs() > a_ext_max).any())
      return Result::error(Status::InvalidInput, "initial_external outside +-a_ext_max = %g", a_ext_max);
    return Result::success();
  }
};

/// Counters of what the filter did with its input.
struct DisturbanceEkfStats {
  long updates = 0;           ///< odometry samples accepted
  long rejected_invalid = 0;  ///< NaN/Inf odometry
  long rejected_order = 0;    ///< out-of-order or duplicated stamps
  long rejected_gate = 0;     ///< innovation gate
  long forced_updates = 0;    ///< accepted after max_consecutive_rejections
  long reinitializations = 0; ///< gaps longer than reinit_gap
  long invalid_commands = 0;  ///< non-finite commands ignored
};

/// Outcome of one update: status (Ok, Rejected, InvalidInput, NotReady), message, NIS.
struct EkfUpdateResult {
  Status status = Status::Ok;
  Message message;
  double nis = 0.0;  ///< normalized innovation squared (9 dof), before gating
  constexpr explicit operator bool() const noexcept { return succeeded(status); }
};

class DisturbanceEkf {
 public:
  using Model = QuadrotorModel<double>;
  static constexpr int NX = Model::NX, NU = Model::NU, NP = Model::NP;
  static constexpr int NS = NX + NP;  ///< 13
  static constexpr int NZ = 9;
  static constexpr int kAext = NX, kScale = NX + 3;  ///< indices of a_ext and s in the state
  using State = Eigen::Matrix<double, NS, 1>;
  using Covariance = Eigen::Matrix<double, NS, NS>;
  using Meas = Eigen::Matrix<double, NZ, 1>;
  using Input = Model::Input;
  using Param = Model::Param;

  /// Throws std::invalid_argument when the settings are invalid (misuse at setup).
  explicit DisturbanceEkf(const DisturbanceEkfSettings& settings = {}) {
    if (auto r = set_settings(settings); !r) throw std::invalid_argument(r.message.c_str());
  }

  /// New settings: validated, then the filter is reset. InvalidInput keeps the old ones.
  Result set_settings(const DisturbanceEkfSettings& settings) noexcept {
    if (auto r = settings.validate(); !r) return r;
    settings_ = settings;
    model_ = Model(settings.vehicle);
    reset();
    return Result::success();
  }
  [[nodiscard]] const DisturbanceEkfSettings& settings() const noexcept { return settings_; }

  /// Forget everything: the next valid odometry initializes the filter. Counters are cleared.
  void reset() noexcept {
    initialized_ = false;
    x_.setZero();
    P_.setZero();
    u_ = model_.hover_input();
    yaw_rate_ = 0.0;
    time_ = last_update_ = 0.0;
    consecutive_rejections_ = 0;
    last_nis_ = 0.0;
    stats_ = {};
  }

  /// Initialize from one odometry sample (vehicle states from it, disturbances from the settings'
  /// initial values and uncertainty). Done automatically by the first update().
  EkfUpdateResult initialize(const Odometry& z) noexcept {
    EkfUpdateResult res;
    if (!odometry_finite(z)) {
      ++stats_.rejected_invalid;
      res.status = Status::InvalidInput;
      res.message = "odometry is not finite";
      return res;
    }
    x_.setZero();
    x_.segment<3>(Model::kP) = z.p;
    x_.segment<3>(Model::kV) = z.v;
    x_.segment<3>(Model::kRoll) = z.rpy;
    x_(Model::kYaw) = wrap_angle(z.rpy.z());
    x_.segment<3>(kAext) = settings_.initial_external;
    x_(kScale) = settings_.initial_thrust_scale;
    P_.setZero();
    const Meas r = measurement_sigma(z);
    for (int i = 0; i < NZ; ++i) P_(i, i) = r(i) * r(i);
    for (int i = 0; i < 3; ++i) P_(kAext + i, kAext + i) = settings_.p0_external * settings_.p0_external;
    P_(kScale, kScale) = settings_.estimate_thrust_scale ? settings_.p0_thrust_scale * settings_.p0_thrust_scale : 0.0;
    u_ = model_.hover_input(params());
    time_ = last_update_ = z.t;
    initialized_ = true;
    consecutive_rejections_ = 0;
    ++stats_.updates;
    return res;
  }

  /// The command applied from time t on (held until the next call); the filter first predicts to t
  /// with the previous command. A time before the filter's time applies the command from now on.
  /// Non-finite commands are ignored (InvalidInput, counted).
  Result set_command(double t, const Input& u, double yaw_rate = 0.0) noexcept {
    if (!u.allFinite() || !std::isfinite(yaw_rate) || !std::isfinite(t)) {
      ++stats_.invalid_commands;
      return Result::error(Status::InvalidInput, "command or its time is not finite");
    }
    if (initialized_ && t > time_) predict(t);
    u_ = u;
    yaw_rate_ = yaw_rate;
    return Result::success();
  }

  /// Propagate the estimate to time t with the held command (no-op for t <= time()).
  void predict(double t) noexcept {
    if (!initialized_ || !std::isfinite(t) || !(t > time_)) return;
    double remaining = t - time_;
    while (remaining > 0.0) {
      const double dt = std::fmin(remaining, settings_.max_predict_step);
      predict_step(dt);
      remaining -= dt;
    }
    time_ = t;
  }

  /// Predict to z.t, then correct with z (see the header comment). Initializes on first use.
  EkfUpdateResult update(const Odometry& z) noexcept {
    EkfUpdateResult res;
    if (!odometry_finite(z)) {
      ++stats_.rejected_invalid;
      res.status = Status::InvalidInput;
      res.message = "odometry is not finite (NaN/Inf in t, p, v or attitude)";
      return res;
    }
    if (!initialized_) return initialize(z);
    if (!(z.t > last_update_) || z.t < time_) {
      ++stats_.rejected_order;
      res.status = Status::Rejected;
      res.message.assign("odometry out of order: t = %.6f, last = %.6f, filter at %.6f", z.t, last_update_, time_);
      return res;
    }
    if (z.t - last_update_ > settings_.reinit_gap) {
      // too long without data: the vehicle states are re-initialized, the disturbances kept
      predict(z.t);
      const State keep = x_;
      const Covariance Pkeep = P_;
      initialize(z);
      --stats_.updates;
      x_.tail<NP>() = keep.tail<NP>();
      P_.bottomRightCorner<NP, NP>() = Pkeep.bottomRightCorner<NP, NP>();
      ++stats_.reinitializations;
      ++stats_.updates;
      return res;
    }
    predict(z.t);

    // innovation against the prediction
    Meas y;
    y.segment<3>(0) = z.p - x_.segment<3>(Model::kP);
    y.segment<3>(3) = z.v - x_.segment<3>(Model::kV);
    y(6) = z.rpy.x() - x_(Model::kRoll);
    y(7) = z.rpy.y() - x_(Model::kPitch);
    y(8) = wrap_angle(z.rpy.z() - x_(Model::kYaw));
    const Meas sig = measurement_sigma(z);
    const Meas rdiag = sig.cwiseProduct(sig);
    Eigen::Matrix<double, NZ, NZ> S = P_.topLeftCorner<NZ, NZ>();
    S.diagonal() += rdiag;
    Eigen::LLT<Eigen::Matrix<double, NZ, NZ>> llt(S);
    if (llt.info() != Eigen::Success) {
      res.status = Status::NumericalIssue;
      res.message = "innovation covariance not positive definite";
      return res;
    }
    res.nis = last_nis_ = y.dot(llt.solve(y));
    if (settings_.gate_threshold > 0.0 && res.nis > settings_.gate_threshold) {
      if (++consecutive_rejections_ <= settings_.max_consecutive_rejections) {
        ++stats_.rejected_gate;
        res.status = Status::Rejected;
        res.message.assign("innovation gated: NIS %.2f > %.2f", res.nis, settings_.gate_threshold);
        return res;
      }
      // Persistent disagreement: the model (a sudden disturbance), not the sensor, is wrong.
      // Inflate the covariance by NIS / threshold (fading memory) so the update is believed.
      ++stats_.forced_updates;
      P_ *= res.nis / settings_.gate_threshold;
      S = P_.topLeftCorner<NZ, NZ>();
      S.diagonal() += rdiag;
      llt.compute(S);
    }
    consecutive_rejections_ = 0;

    // K = P H^T S^-1 (NS x NZ): solve S K^T = H P
    const Eigen::Matrix<double, NZ, NS> HP = P_.topRows<NZ>();
    const Eigen::Matrix<double, NS, NZ> K = llt.solve(HP).transpose();
    x_.noalias() += K * y;
    // Joseph form: (I - K H) P (I - K H)^T + K R K^T
    Covariance IKH = Covariance::Identity();
    IKH.leftCols<NZ>() -= K;
    Covariance tmp;
    tmp.noalias() = IKH * P_;
    P_.noalias() = tmp * IKH.transpose();
    P_.noalias() += K * rdiag.asDiagonal() * K.transpose();
    P_ = 0.5 * (P_ + P_.transpose()).eval();
    x_(Model::kYaw) = wrap_angle(x_(Model::kYaw));
    clamp_estimates();
    last_update_ = z.t;
    ++stats_.updates;
    return res;
  }

  /// NotReady before initialization, Stale when no odometry was accepted for stale_timeout before
  /// `now`, Ok otherwise.
  [[nodiscard]] Status health(double now) const noexcept {
    if (!initialized_) return Status::NotReady;
    if (!(now - last_update_ <= settings_.stale_timeout)) return Status::Stale;
    return Status::Ok;
  }

  // ---- estimates ------------------------------------------------------------------------------
  [[nodiscard]] bool initialized() const noexcept { return initialized_; }
  [[nodiscard]] const State& state() const noexcept { return x_; }
  [[nodiscard]] const Covariance& covariance() const noexcept { return P_; }
  [[nodiscard]] Model::State vehicle_state() const noexcept { return x_.head<NX>(); }
  [[nodiscard]] Eigen::Vector3d external_acceleration() const noexcept { return x_.segment<3>(kAext); }
  [[nodiscard]] double thrust_scale() const noexcept { return x_(kScale); }
  /// The model's parameter vector [a_ext, s] for the NMPC (nominal before initialization).
  [[nodiscard]] Param params() const noexcept {
    if (!initialized_) {
      Param w = Model::nominal_params();
      w.head<3>() = settings_.initial_external;
      w(3) = settings_.initial_thrust_scale;
      return w;
    }
    return x_.tail<NP>();
  }
  /// a_ext + (s - 1) T (z_B - R D R^T v) at the filter's attitude and velocity: the unmodelled
  /// acceleration relative to the nominal model (s = 1, a_ext = 0) under thrust command T.
  [[nodiscard]] Eigen::Vector3d equivalent_acceleration(double thrust) const noexcept {
    const Eigen::Matrix3d R = rotation_from_euler(x_(Model::kRoll), x_(Model::kPitch), x_(Model::kYaw));
    const Eigen::Vector3d vb = R.transpose() * x_.segment<3>(Model::kV);
    const Eigen::Vector3d dir = R.col(2) - R * settings_.vehicle.drag.cwiseProduct(vb);
    return x_.segment<3>(kAext) + (x_(kScale) - 1.0) * thrust * dir;
  }
  /// Normalized estimation error squared of a_ext against a known truth (3 dof).
  [[nodiscard]] double nees_external(const Eigen::Vector3d& a_true) const noexcept {
    const Eigen::Vector3d e = x_.segment<3>(kAext) - a_true;
    return e.dot(P_.block<3, 3>(kAext, kAext).ldlt().solve(e));
  }
  /// The same for [a_ext, s] (4 dof; needs estimate_thrust_scale).
  [[nodiscard]] double nees_disturbance(const Eigen::Vector3d& a_true, double s_true) const noexcept {
    Eigen::Vector4d e;
    e << x_.segment<3>(kAext) - a_true, x_(kScale) - s_true;
    return e.dot(P_.bottomRightCorner<4, 4>().ldlt().solve(e));
  }
  [[nodiscard]] double time() const noexcept { return time_; }
  [[nodiscard]] double last_update_time() const noexcept { return last_update_; }
  [[nodiscard]] double last_nis() const noexcept { return last_nis_; }
  [[nodiscard]] const Input& command() const noexcept { return u_; }
  [[nodiscard]] const DisturbanceEkfStats& stats() const noexcept { return stats_; }
  [[nodiscard]] const Model& model() const noexcept { return model_; }

  /// The filter's discrete transition x+ = F(x) over dt with command u and yaw rate r, and its
  /// Jacobian Phi = dF/dx (exposed for tests and for users who want to run it themselves).
  State transition(const State& x, const Input& u, double yaw_rate, double dt, Covariance* Phi) const noexcept {
    Model::MatXX A;
    Model::MatXP Pw;
    const Model::State xv = x.head<NX>();
    const Param w = x.tail<NP>();
    State xn;
    xn.head<NX>() = Phi ? model_.step(xv, u, w, dt, &A, nullptr, &Pw) : model_.step(xv, u, w, dt);
    xn(Model::kYaw) += yaw_rate * dt;
    xn.tail<NP>() = w;
    if (Phi) {
      Phi->setIdentity();
      Phi->topLeftCorner<NX, NX>() = A;
      Phi->topRightCorner<NX, NP>() = Pw;
    }
    return xn;
  }

  /// Discrete process-noise covariance diagonal over dt (Qd = q^2 dt).
  [[nodiscard]] State process_noise_diagonal(double dt) const noexcept {
    State q;
    const auto& s = settings_;
    q.segment<3>(Model::kP).setConstant(s.q_position * s.q_position);
    q.segment<3>(Model::kV).setConstant(s.q_velocity * s.q_velocity);
    q(Model::kRoll) = q(Model::kPitch) = s.q_attitude * s.q_attitude;
    q(Model::kYaw) = s.q_yaw * s.q_yaw;
    q.segment<3>(kAext).setConstant(s.q_external * s.q_external);
    q(kScale) = s.estimate_thrust_scale ? s.q_thrust_scale * s.q_thrust_scale : 0.0;
    return q * dt;
  }

 private:
  static bool odometry_finite(const Odometry& z) noexcept {
    return std::isfinite(z.t) && z.p.allFinite() && z.v.allFinite() && z.rpy.allFinite() &&
           std::isfinite(z.sigma_p) && std::isfinite(z.sigma_v) && std::isfinite(z.sigma_att);
  }
  [[nodiscard]] Meas measurement_sigma(const Odometry& z) const noexcept {
    Meas r;
    r.segment<3>(0).setConstant(z.sigma_p > 0 ? z.sigma_p : settings_.r_position);
    r.segment<3>(3).setConstant(z.sigma_v > 0 ? z.sigma_v : settings_.r_velocity);
    r.segment<3>(6).setConstant(z.sigma_att > 0 ? z.sigma_att : settings_.r_attitude);
    return r;
  }
  void predict_step(double dt) noexcept {
    Covariance Phi;
    x_ = transition(x_, u_, yaw_rate_, dt, &Phi);
    x_(Model::kYaw) = wrap_angle(x_(Model::kYaw));
    Covariance tmp;
    tmp.noalias() = Phi * P_;
    P_.noalias() = tmp * Phi.transpose();
    P_.diagonal() += process_noise_diagonal(dt);
    clamp_estimates();
  }
  void clamp_estimates() noexcept {
    const double amax = settings_.a_ext_max;
    x_.segment<3>(kAext) = x_.segment<3>(kAext).cwiseMax(-amax).cwiseMin(amax);
    x_(kScale) = std::fmin(std::fmax(x_(kScale), settings_.s_min), settings_.s_max);
    if (!settings_.estimate_thrust_scale) {
      x_(kScale) = settings_.initial_thrust_scale;
      P_.row(kScale).setZero();
      P_.col(kScale).setZero();
    }
  }

  DisturbanceEkfSettings settings_{};
  Model model_{};
  bool initialized_ = false;
  State x_ = State::Zero();
  Covariance P_ = Covariance::Zero();
  Input u_ = Input::Zero();
  double yaw_rate_ = 0.0;
  double time_ = 0.0;
  double last_update_ = 0.0;
  int consecutive_rejections_ = 0;
  double last_nis_ = 0.0;
  DisturbanceEkfStats stats_{};
};

}  // namespace flytrap::nmpc
