#pragma once
// Own-state estimation: an error-state extended Kalman filter (the paper's MSF block, "State
// Estimation System") fusing IMU (~400 Hz, prediction), RTK position (~10 Hz), VIO velocity
// (~50 Hz, body or world frame) and sonar altitude, with delayed-measurement compensation.
//
// Nominal state x = (p, v, q, b_a, b_g): position and velocity in world ENU, q the body(FLU)->world
// Hamilton quaternion, accelerometer and gyro biases. Error state (15): dx = (dp, dv, dtheta, dba,
// dbg) with the attitude error local (body frame): q_true = q * Exp(dtheta).
//
// IMU model: a_m = R^T (a - g) + b_a + n_a,  w_m = w + b_g + n_g,  g = (0, 0, -9.81),
//            b_a' = n_ba, b_g' = n_bg (random walks); noise given as densities (per sqrt(Hz)).
// Prediction over dt with sample (a_m, w_m) (the sample stamped t_k drives [t_{k-1}, t_k]):
//   w = w_m - b_g, a = R(q Exp(w dt/2)) (a_m - b_a) + g      (mid-interval attitude)
//   p += v dt + a dt^2/2,  v += a dt,  q = q Exp(w dt)
//   Phi = I + F dt with F_pv = I, F_v.theta = -R [a_m - b_a]x, F_v.ba = -R, F_theta.theta =
//   -[w]x (used exactly: Exp(-w dt)), F_theta.bg = -I;  P = Phi P Phi^T + Qd.
// Updates (z = h(x) + n, n ~ N(0, diag(sigma^2))):
//   RTK    h = p + R l           H = [I, 0, -R [l]x, 0, 0]                (l: antenna lever arm)
//   VIO    world: h = v          H = [0, I, 0, 0, 0]
//          body:  h = R^T v      H = [0, R^T, [R^T v]x, 0, 0]
//   sonar  h = p_z               H = [e_z^T, 0, 0, 0, 0]  (accepted only inside [min, max] range)
// Each update is chi-square gated: NIS = y^T S^-1 y > chi2_quantile(gate_probability, dim) is
// rejected. Joseph-form covariance update, error injection with the attitude reset Jacobian.
//
// Delays: a measurement stamped with its ARRIVAL time t_a is valid at t_m = t_a - delay (per-sensor
// setting). When t_m lies before the newest IMU sample, the filter restores the buffered state at
// the last IMU stamp <= t_m, re-propagates with the buffered IMU samples, re-applies every buffered
// (already accepted) measurement in time order, applies the new one at t_m, and re-propagates to
// now. The buffers are fixed-capacity rings (kHistoryCapacity IMU steps, 0.64 s at 400 Hz): no heap.
//
// Usage (the object is about 0.5 MB: keep it on the heap or as a member, not on a small stack):
//   flytrap::est::StateEstimatorSettings s;           // paper rates, MEMS-grade noise defaults
//   s.rtk.delay = 0.1;                                // RTK fixes arrive 100 ms late
//   auto ekf = std::make_unique<flytrap::est::StateEstimator>(s);
//   ekf->initialize(flytrap::Stamp(0.0), p0, v0, q0);
//   ekf->predict({flytrap::Stamp(0.0025), accel, gyro});     // every IMU sample (400 Hz)
//   flytrap::Result r = ekf->update_rtk({flytrap::Stamp(0.1), p_rtk});   // when a fix arrives
//   if (!r) log(r.message.c_str());                  // InvalidInput / Rejected / Stale / NotReady
//   flytrap::est::Odometry odom = ekf->odometry();   // at IMU rate

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>

#include "flytrap/core/ring_buffer.hpp"
#include "flytrap/core/rotation.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::est {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Mat15 = Eigen::Matrix<double, 15, 15>;
using Vec15 = Eigen::Matrix<double, 15, 1>;

/// Standard normal quantile (Acklam's rational approximation, relative error < 1.2e-9).
inline double normal_quantile(double p) noexcept {
  if (!(p > 0.0 && p < 1.0)) return std::nan("");
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                                 -2.759285104469687e+02, 1.383577518672690e+02,
                                 -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                                 -1.556989798598866e+02, 6.680131188771972e+01,
                                 -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                                 -2.400758277161838e+00, -2.549732539343734e+00,
                                 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                                 2.445134137142996e+00, 3.754408661907416e+00};
  const double plow = 0.02425;
  if (p < plow) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - plow) {
    const double q = std::sqrt(-2 * std::log(1 - p));
    return -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

/// Chi-square quantile for `dof` degrees of freedom (Wilson-Hilferty cube approximation:
/// k (1 - 2/(9k) + z sqrt(2/(9k)))^3; within 1.5 % of the exact value for k >= 1, p in
/// [0.025, 0.999]). Used for gating and for the NEES bounds in the tests.
inline double chi2_quantile(double p, int dof) noexcept {
  const double k = dof, z = normal_quantile(p);
  const double h = 2.0 / (9.0 * k);
  const double c = 1.0 - h + z * std::sqrt(h);
  return k * c * c * c;
}

struct ImuSample {
  Stamp stamp;
  Vec3 accel = Vec3::Zero();  ///< specific force, body FLU, m/s^2 (about +9.81 z at rest)
  Vec3 gyro = Vec3::Zero();   ///< angular rate, body FLU, rad/s
};
/// Stamps of all measurements are ARRIVAL times; the per-sensor `delay` setting maps them back.
struct RtkMeasurement {
  Stamp stamp;
  Vec3 position = Vec3::Zero();  ///< antenna position, world ENU, m
};
struct VioMeasurement {
  Stamp stamp;
  Vec3 velocity = Vec3::Zero();  ///< world or body frame per VioSettings::frame, m/s
};
struct SonarMeasurement {
  Stamp stamp;
  double altitude = 0.0;  ///< height above the (flat, z = 0) ground, m
};

enum class VelocityFrame : std::uint8_t { World, Body };

/// IMU noise as continuous densities (MEMS grade defaults).
struct ImuNoise {
  double accel_noise_density = 0.03;  ///< m/s^2/sqrt(Hz)
  double gyro_noise_density = 1e-3;   ///< rad/s/sqrt(Hz)
  double accel_bias_walk = 3e-3;      ///< m/s^3/sqrt(Hz)
  double gyro_bias_walk = 3e-5;       ///< rad/s^2/sqrt(Hz)
};

struct RtkSettings {
  Vec3 sigma{0.02, 0.02, 0.03};  ///< m, per axis
  double delay = 0.0;            ///< s, arrival minus validity time
  Vec3 lever_arm = Vec3::Zero(); ///< antenna position in body frame, m
  bool gating = true;
  double gate_probability = 0.9995;
};
struct VioSettings {
  Vec3 sigma{0.05, 0.05, 0.05};  ///< m/s
  double delay = 0.0;
  VelocityFrame frame = VelocityFrame::Body;
  bool gating = true;
  double gate_probability = 0.9995;
};
struct SonarSettings {
  double sigma = 0.02;  ///< m
  double delay = 0.0;
  double min_range = 0.2;  ///< readings outside [min_range, max_range] are rejected
  double max_range = 5.0;
  bool gating = true;
  double gate_probability = 0.9995;
};

struct StateEstimatorSettings {
  ImuNoise imu;
  RtkSettings rtk;
  VioSettings vio;
  SonarSettings sonar;
  double gravity = 9.81;
  double max_imu_dt = 0.05;         ///< larger IMU gaps are propagated but counted as gaps
  double future_tolerance = 0.003;  ///< measurements up to this far ahead of the IMU apply "now"

  [[nodiscard]] Result validate() const noexcept {
    auto vpos = [](const Vec3& v, const char* n) {
      for (int i = 0; i < 3; ++i)
        if (!(std::isfinite(v[i]) && v[i] > 0))
          return Result::error(Status::InvalidInput, "%s[%d] must be finite and > 0", n, i);
      return Result::success();
    };
    auto prob = [](double p, const char* n) { return check_in_range(p, 0.5, 0.999999, n); };
    return first_error({check_positive(imu.accel_noise_density, "imu.accel_noise_density"),
                        check_positive(imu.gyro_noise_density, "imu.gyro_noise_density"),
                        check_non_negative(imu.accel_bias_walk, "imu.accel_bias_walk"),
                        check_non_negative(imu.gyro_bias_walk, "imu.gyro_bias_walk"),
                        vpos(rtk.sigma, "rtk.sigma"), vpos(vio.sigma, "vio.sigma"),
                        check_positive(sonar.sigma, "sonar.sigma"),
                        check_non_negative(rtk.delay, "rtk.delay"),
                        check_non_negative(vio.delay, "vio.delay"),
                        check_non_negative(sonar.delay, "sonar.delay"),
                        check_finite(rtk.lever_arm, "rtk.lever_arm"),
                        check_bounds(sonar.min_range, sonar.max_range, "sonar range"),
                        prob(rtk.gate_probability, "rtk.gate_probability"),
                        prob(vio.gate_probability, "vio.gate_probability"),
                        prob(sonar.gate_probability, "sonar.gate_probability"),
                        check_positive(gravity, "gravity"), check_positive(max_imu_dt, "max_imu_dt"),
                        check_non_negative(future_tolerance, "future_tolerance")});
  }
};

/// Initial standard deviations (diagonal P0).
struct InitialUncertainty {
  double position = 0.05;     ///< m
  double velocity = 0.1;      ///< m/s
  double attitude = 0.02;     ///< rad (roll, pitch)
  double yaw = 0.05;          ///< rad
  double accel_bias = 0.1;    ///< m/s^2
  double gyro_bias = 0.005;   ///< rad/s
};

struct NavState {
  Vec3 p = Vec3::Zero();
  Vec3 v = Vec3::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Vec3 ba = Vec3::Zero();
  Vec3 bg = Vec3::Zero();
};

/// The estimator's output at the IMU rate.
struct Odometry {
  Stamp stamp;
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< body -> world
  Vec3 angular_velocity = Vec3::Zero();  ///< body, bias corrected
  Vec3 acceleration = Vec3::Zero();      ///< world, bias corrected, gravity removed
  Vec3 accel_bias = Vec3::Zero();
  Vec3 gyro_bias = Vec3::Zero();
  Mat3 position_covariance = Mat3::Zero();
  Mat3 velocity_covariance = Mat3::Zero();
  Mat3 attitude_covariance = Mat3::Zero();
};

/// Per-sensor counters: every call lands in exactly one of them.
struct SensorStats {
  long accepted = 0;
  long invalid = 0;       ///< NaN / Inf values or stamps (Status::InvalidInput)
  long out_of_order = 0;  ///< duplicated or older arrival stamp (Status::Rejected)
  long gated = 0;         ///< chi-square gate (Status::Rejected)
  long out_of_range = 0;  ///< sonar outside its valid range / future stamp (Status::Rejected)
  long stale = 0;         ///< older than the buffered history (Status::Stale)
  long not_ready = 0;     ///< before initialize() (Status::NotReady)
  [[nodiscard]] long rejected() const noexcept {
    return invalid + out_of_order + gated + out_of_range + stale + not_ready;
  }
};
struct EstimatorStats {
  SensorStats imu, rtk, vio, sonar;
  long imu_gaps = 0;            ///< IMU steps longer than max_imu_dt
  long repropagations = 0;      ///< delayed measurements that triggered a replay
  long repropagated_steps = 0;  ///< IMU steps replayed in total
};

class StateEstimator {
 public:
  static constexpr std::size_t kHistoryCapacity = 256;      ///< IMU steps kept (0.64 s @ 400 Hz)
  static constexpr std::size_t kMeasurementCapacity = 128;  ///< accepted measurements kept

  /// Throws std::invalid_argument when the settings do not validate (setup misuse).
  explicit StateEstimator(const StateEstimatorSettings& settings = {}) : s_(settings) {
    const Result r = s_.validate();
    if (!r) throw std::invalid_argument(r.message.c_str());
    gate_rtk_ = chi2_quantile(s_.rtk.gate_probability, 3);
    gate_vio_ = chi2_quantile(s_.vio.gate_probability, 3);
    gate_sonar_ = chi2_quantile(s_.sonar.gate_probability, 1);
  }

  /// Start (or restart) the filter at time t with the given state and diagonal uncertainty.
  Result initialize(Stamp t, const Vec3& p, const Vec3& v, const Eigen::Quaterniond& q,
                    const InitialUncertainty& sigma = {}, const Vec3& accel_bias = Vec3::Zero(),
                    const Vec3& gyro_bias = Vec3::Zero()) noexcept {
    if (auto r = first_error({check_finite(t.sec, "stamp"), check_finite(p, "position"),
                              check_finite(v, "velocity"), check_finite(q.coeffs(), "orientation"),
                              check_finite(accel_bias, "accel_bias"),
                              check_finite(gyro_bias, "gyro_bias"),
                              check_positive(sigma.position, "sigma.position"),
                              check_positive(sigma.velocity, "sigma.velocity"),
                              check_positive(sigma.attitude, "sigma.attitude"),
                              check_positive(sigma.yaw, "sigma.yaw"),
                              check_positive(sigma.accel_bias, "sigma.accel_bias"),
                              check_positive(sigma.gyro_bias, "sigma.gyro_bias")});
        !r)
      return r;
    if (q.norm() < 1e-6) return Result::error(Status::InvalidInput, "orientation has zero norm");
    Entry e;
    e.t = t.sec;
    e.x.p = p;
    e.x.v = v;
    e.x.q = q.normalized();
    e.x.ba = accel_bias;
    e.x.bg = gyro_bias;
    Vec15 d;
    const double sp = sigma.position, sv = sigma.velocity, sa = sigma.attitude;
    d << sp, sp, sp, sv, sv, sv, sa, sa, sigma.yaw, sigma.accel_bias, sigma.accel_bias,
        sigma.accel_bias, sigma.gyro_bias, sigma.gyro_bias, sigma.gyro_bias;
    // The yaw sigma is given in the world frame; the local error's z axis is close enough to it
    // for a prior (tilts are small at start).
    e.P = d.cwiseAbs2().asDiagonal();
    hist_.clear();
    meas_.clear();
    hist_.push_back(e);
    initialized_ = true;
    has_rtk_ = has_vio_ = has_sonar_ = false;
    return Result::success();
  }

  [[nodiscard]] bool initialized() const noexcept { return initialized_; }

  /// IMU prediction: one sample, stamped at the END of the interval it drives.
  Result predict(const ImuSample& imu) noexcept {
    if (!initialized_) {
      ++st_.imu.not_ready;
      return Result::error(Status::NotReady, "imu: estimator not initialized");
    }
    if (!imu.stamp.valid() || !imu.accel.allFinite() || !imu.gyro.allFinite()) {
      ++st_.imu.invalid;
      return Result::error(Status::InvalidInput, "imu: non-finite stamp or sample (t=%g)",
                           imu.stamp.sec);
    }
    Entry& last = hist_.back();
    const double dt = imu.stamp.sec - last.t;
    if (!(dt > 0)) {
      ++st_.imu.out_of_order;
      return Result::error(Status::Rejected, "imu: stamp %.6f not after %.6f", imu.stamp.sec,
                           last.t);
    }
    if (dt > s_.max_imu_dt) ++st_.imu_gaps;
    Entry e;
    e.t = imu.stamp.sec;
    e.imu = imu;
    e.x = last.x;
    e.P = last.P;
    propagate(e.x, e.P, imu, dt);
    push_history(e);
    ++st_.imu.accepted;
    return Result::success();
  }

  Result update_rtk(const RtkMeasurement& m) noexcept {
    if (!m.position.allFinite())
      return reject_invalid(st_.rtk, "rtk: position is not finite");
    return handle(Kind::Rtk, m.stamp, m.position, s_.rtk.delay, gate_rtk_, has_rtk_, last_rtk_,
                  st_.rtk);
  }
  Result update_vio(const VioMeasurement& m) noexcept {
    if (!m.velocity.allFinite()) return reject_invalid(st_.vio, "vio: velocity is not finite");
    return handle(Kind::Vio, m.stamp, m.velocity, s_.vio.delay, gate_vio_, has_vio_, last_vio_,
                  st_.vio);
  }
  Result update_sonar(const SonarMeasurement& m) noexcept {
    if (!std::isfinite(m.altitude)) return reject_invalid(st_.sonar, "sonar: altitude not finite");
    if (m.altitude < s_.sonar.min_range || m.altitude > s_.sonar.max_range) {
      if (m.stamp.valid() && (!has_sonar_ || m.stamp.sec > last_sonar_)) {
        ++st_.sonar.out_of_range;
        return Result::error(Status::Rejected, "sonar: %.3f m outside valid range [%g, %g]",
                             m.altitude, s_.sonar.min_range, s_.sonar.max_range);
      }
    }
    return handle(Kind::Sonar, m.stamp, Vec3(m.altitude, 0, 0), s_.sonar.delay, gate_sonar_,
                  has_sonar_, last_sonar_, st_.sonar);
  }

  /// Current estimate (after the newest IMU sample and every accepted measurement).
  [[nodiscard]] const NavState& state() const noexcept { return hist_.back().x; }
  /// Error-state covariance, order (dp, dv, dtheta, dba, dbg). 15 x 15.
  [[nodiscard]] const Mat15& covariance() const noexcept { return hist_.back().P; }
  [[nodiscard]] Stamp stamp() const noexcept { return Stamp(hist_.empty() ? 0.0 : hist_.back().t); }

  [[nodiscard]] Odometry odometry() const noexcept {
    Odometry o;
    if (hist_.empty()) return o;
    const Entry& e = hist_.back();
    o.stamp = Stamp(e.t);
    o.position = e.x.p;
    o.velocity = e.x.v;
    o.orientation = e.x.q;
    o.accel_bias = e.x.ba;
    o.gyro_bias = e.x.bg;
    o.angular_velocity = e.imu.gyro - e.x.bg;
    o.acceleration = e.x.q * (e.imu.accel - e.x.ba) + Vec3(0, 0, -s_.gravity);
    if (hist_.size() == 1) o.acceleration.setZero();  // no sample yet
    o.position_covariance = e.P.block<3, 3>(0, 0);
    o.velocity_covariance = e.P.block<3, 3>(3, 3);
    o.attitude_covariance = e.P.block<3, 3>(6, 6);
    return o;
  }

  [[nodiscard]] const EstimatorStats& stats() const noexcept { return st_; }
  /// Normalized innovation squared of the last gated measurement (accepted or not).
  [[nodiscard]] double last_nis() const noexcept { return last_nis_; }
  [[nodiscard]] const StateEstimatorSettings& settings() const noexcept { return s_; }
  [[nodiscard]] double gate_threshold_rtk() const noexcept { return gate_rtk_; }

 private:
  enum class Kind : std::uint8_t { Rtk, Vio, Sonar };
  struct Entry {
    double t = 0.0;
    ImuSample imu;  ///< the sample that drove (t_prev, t]
    NavState x;
    Mat15 P = Mat15::Identity();
  };
  struct Meas {
    double t = 0.0;  ///< validity time
    Kind kind = Kind::Rtk;
    Vec3 z = Vec3::Zero();
  };

  Result reject_invalid(SensorStats& ss, const char* what) noexcept {
    ++ss.invalid;
    return Result::error(Status::InvalidInput, "%s", what);
  }

  void push_history(const Entry& e) noexcept {
    hist_.push_back(e);
    // Measurements older than the oldest state can never be replayed again.
    while (!meas_.empty() && meas_.front().t < hist_.front().t) meas_.pop_front();
  }

  // The error-state transition's non-identity blocks (see propagate).
  struct TransitionBlocks {
    Mat3 A, B, C, D, E;  // p.theta, p.ba, v.theta, v.ba, theta.theta
    double dt;           // p.v = dt I, theta.bg = -dt I
  };
  // out = Phi X, by blocks of rows (out must not alias X).
  template <typename Derived>
  static void apply_transition(const TransitionBlocks& phi, const Eigen::MatrixBase<Derived>& X, Mat15& out) noexcept {
    const auto rows = [&X](int i) { return X.template middleRows<3>(3 * i); };
    out.middleRows<3>(0).noalias() = rows(0) + phi.dt * rows(1);
    out.middleRows<3>(0).noalias() += phi.A.lazyProduct(rows(2));
    out.middleRows<3>(0).noalias() += phi.B.lazyProduct(rows(3));
    out.middleRows<3>(3).noalias() = rows(1);
    out.middleRows<3>(3).noalias() += phi.C.lazyProduct(rows(2));
    out.middleRows<3>(3).noalias() += phi.D.lazyProduct(rows(3));
    out.middleRows<3>(6).noalias() = phi.E.lazyProduct(rows(2));
    out.middleRows<3>(6).noalias() -= phi.dt * rows(4);
    out.middleRows<6>(9) = X.template bottomRows<6>();
  }

  void propagate(NavState& x, Mat15& P, const ImuSample& imu, double dt) const noexcept {
    const Vec3 w = imu.gyro - x.bg;
    const Vec3 f = imu.accel - x.ba;
    const Eigen::Quaterniond dq = quaternion_exp(w * dt);
    const Mat3 Rmid = (x.q * quaternion_exp(w * (0.5 * dt))).toRotationMatrix();
    const Vec3 a = Rmid * f + Vec3(0, 0, -s_.gravity);
    x.p += x.v * dt + 0.5 * dt * dt * a;
    x.v += a * dt;
    x.q = (x.q * dq).normalized();

    // P = Phi P Phi^T = Phi (Phi P)^T (P symmetric), each product by Phi's 3 x 3 blocks: rows
    // (p, v, theta, b_a, b_g) = (I, dt I, A, B, 0; 0, I, C, D, 0; 0, 0, E, 0, -dt I; b_a; b_g).
    // (A dense 15 x 15 product went through Eigen's blocked GEMM: a fifth of a mission's run time.)
    const Mat3 RSf = Rmid * skew(f);
    const TransitionBlocks phi{-0.5 * dt * dt * RSf, -0.5 * dt * dt * Rmid, -dt * RSf, -dt * Rmid,
                               dq.toRotationMatrix().transpose(), dt};
    Mat15 tmp;
    apply_transition(phi, P, tmp);
    apply_transition(phi, tmp.transpose(), P);
    const double qa = s_.imu.accel_noise_density * s_.imu.accel_noise_density;
    const double qg = s_.imu.gyro_noise_density * s_.imu.gyro_noise_density;
    const double qba = s_.imu.accel_bias_walk * s_.imu.accel_bias_walk;
    const double qbg = s_.imu.gyro_bias_walk * s_.imu.gyro_bias_walk;
    for (int i = 0; i < 3; ++i) {
      P(i, i) += qa * dt * dt * dt / 3.0;
      P(i, 3 + i) += qa * dt * dt / 2.0;
      P(3 + i, i) += qa * dt * dt / 2.0;
      P(3 + i, 3 + i) += qa * dt;
      P(6 + i, 6 + i) += qg * dt;
      P(9 + i, 9 + i) += qba * dt;
      P(12 + i, 12 + i) += qbg * dt;
    }
  }

  template <int M>
  bool kalman_update(NavState& x, Mat15& P, const Eigen::Matrix<double, M, 1>& y,
                     const Eigen::Matrix<double, M, 15>& H,
                     const Eigen::Matrix<double, M, 1>& sigma, bool gate, double threshold,
                     double* nis_out) const noexcept {
    using MatM = Eigen::Matrix<double, M, M>;
    const Eigen::Matrix<double, 15, M> PHt = P * H.transpose();
    MatM S = H * PHt;
    for (int i = 0; i < M; ++i) S(i, i) += sigma[i] * sigma[i];
    const Eigen::LLT<MatM> llt(S);
    if (llt.info() != Eigen::Success) return false;
    const double nis = y.dot(llt.solve(y));
    if (nis_out) *nis_out = nis;
    if (gate && !(nis <= threshold)) return false;
    const Eigen::Matrix<double, 15, M> K = llt.solve(PHt.transpose()).transpose();
    const Vec15 dx = K * y;
    Mat15 IKH = Mat15::Identity();
    IKH.noalias() -= K * H;
    Mat15 tmp;
    tmp.noalias() = IKH * P;
    P.noalias() = tmp * IKH.transpose();
    for (int i = 0; i < M; ++i) P.noalias() += (sigma[i] * sigma[i]) * K.col(i) * K.col(i).transpose();
    // Inject and reset.
    x.p += dx.segment<3>(0);
    x.v += dx.segment<3>(3);
    const Vec3 dth = dx.segment<3>(6);
    x.q = (x.q * quaternion_exp(dth)).normalized();
    x.ba += dx.segment<3>(9);
    x.bg += dx.segment<3>(12);
    Mat15 G = Mat15::Identity();
    G.block<3, 3>(6, 6) -= 0.5 * skew(dth);
    tmp.noalias() = G * P;
    P.noalias() = tmp * G.transpose();
    P = 0.5 * (P + P.transpose()).eval();
    return true;
  }

  /// Apply one measurement to (x, P); returns false when gated (or S not positive definite).
  bool apply(NavState& x, Mat15& P, const Meas& m, bool gate, double* nis) const noexcept {
    switch (m.kind) {
      case Kind::Rtk: {
        const Mat3 R = x.q.toRotationMatrix();
        Eigen::Matrix<double, 3, 15> H = Eigen::Matrix<double, 3, 15>::Zero();
        H.block<3, 3>(0, 0).setIdentity();
        H.block<3, 3>(0, 6) = -R * skew(s_.rtk.lever_arm);
        const Vec3 y = m.z - (x.p + R * s_.rtk.lever_arm);
        return kalman_update<3>(x, P, y, H, s_.rtk.sigma, gate && s_.rtk.gating, gate_rtk_, nis);
      }
      case Kind::Vio: {
        Eigen::Matrix<double, 3, 15> H = Eigen::Matrix<double, 3, 15>::Zero();
        Vec3 h;
        if (s_.vio.frame == VelocityFrame::World) {
          H.block<3, 3>(0, 3).setIdentity();
          h = x.v;
        } else {
          const Mat3 Rt = x.q.toRotationMatrix().transpose();
          h = Rt * x.v;
          H.block<3, 3>(0, 3) = Rt;
          H.block<3, 3>(0, 6) = skew(h);
        }
        const Vec3 y = m.z - h;
        return kalman_update<3>(x, P, y, H, s_.vio.sigma, gate && s_.vio.gating, gate_vio_, nis);
      }
      case Kind::Sonar: {
        Eigen::Matrix<double, 1, 15> H = Eigen::Matrix<double, 1, 15>::Zero();
        H(0, 2) = 1.0;
        const Eigen::Matrix<double, 1, 1> y(m.z[0] - x.p.z());
        const Eigen::Matrix<double, 1, 1> sg(s_.sonar.sigma);
        return kalman_update<1>(x, P, y, H, sg, gate && s_.sonar.gating, gate_sonar_, nis);
      }
    }
    return false;
  }

  void insert_measurement(const Meas& m) noexcept {
    if (meas_.full()) meas_.pop_front();
    meas_.push_back(m);
    // Keep sorted by validity time (insertion step; the new one is usually the newest).
    for (std::size_t i = meas_.size() - 1; i > 0 && meas_[i - 1].t > meas_[i].t; --i) {
      const Meas tmp = meas_[i - 1];
      meas_[i - 1] = meas_[i];
      meas_[i] = tmp;
    }
  }

  Result handle(Kind kind, Stamp arrival, const Vec3& z, double delay, double threshold,
                bool& has_last, double& last, SensorStats& ss) noexcept {
    (void)threshold;
    const char* name = kind == Kind::Rtk ? "rtk" : (kind == Kind::Vio ? "vio" : "sonar");
    if (!arrival.valid()) {
      ++ss.invalid;
      return Result::error(Status::InvalidInput, "%s: stamp is not finite", name);
    }
    if (!initialized_) {
      ++ss.not_ready;
      return Result::error(Status::NotReady, "%s: estimator not initialized", name);
    }
    if (has_last && !(arrival.sec > last)) {
      ++ss.out_of_order;
      return Result::error(Status::Rejected, "%s: stamp %.6f not after last %.6f", name,
                           arrival.sec, last);
    }
    double tm = arrival.sec - delay;
    const double tnow = hist_.back().t;
    if (tm > tnow + s_.future_tolerance) {
      ++ss.out_of_range;
      return Result::error(Status::Rejected, "%s: validity time %.6f ahead of IMU time %.6f",
                           name, tm, tnow);
    }
    if (tm < hist_.front().t) {
      ++ss.stale;
      return Result::error(Status::Stale, "%s: validity time %.6f older than history (%.6f)",
                           name, tm, hist_.front().t);
    }
    has_last = true;
    last = arrival.sec;
    if (tm > tnow) tm = tnow;
    Meas m{tm, kind, z};
    double nis = 0.0;
    if (tm >= tnow) {  // current time: plain update of the newest entry
      Entry& e = hist_.back();
      NavState x = e.x;
      Mat15 P = e.P;
      const bool ok = apply(x, P, m, true, &nis);
      last_nis_ = nis;
      if (!ok) {
        ++ss.gated;
        return Result::error(Status::Rejected, "%s: gated (NIS %.2f)", name, nis);
      }
      e.x = x;
      e.P = P;
      insert_measurement(m);
      ++ss.accepted;
      return Result::success();
    }
    // Delayed: replay from the last history entry at or before tm.
    std::size_t k = hist_.size() - 1;
    while (k > 0 && hist_[k].t > tm) --k;
    NavState x = hist_[k].x;
    Mat15 P = hist_[k].P;
    double t = hist_[k].t;
    std::size_t mi = 0;  // first buffered measurement strictly after t
    while (mi < meas_.size() && meas_[mi].t <= t) ++mi;
    // Phase 1: up to tm (no history writes), then gate the new measurement.
    std::size_t i = k + 1;
    auto advance_to = [&](double target, std::size_t idx) {
      // propagate within IMU step idx from t to target (t < target <= hist_[idx].t)
      if (target > t) propagate(x, P, hist_[idx].imu, target - t);
      t = target;
    };
    for (; i < hist_.size(); ++i) {
      // buffered measurements inside (t, hist_[i].t] that precede (or tie with) tm
      while (mi < meas_.size() && meas_[mi].t <= hist_[i].t && meas_[mi].t <= tm) {
        advance_to(meas_[mi].t, i);
        apply(x, P, meas_[mi], false, nullptr);
        ++mi;
      }
      if (tm <= hist_[i].t) break;
      advance_to(hist_[i].t, i);
    }
    // now hist_[i-1].t <= t <= tm <= hist_[i].t
    advance_to(tm, i);
    const bool ok = apply(x, P, m, true, &nis);
    last_nis_ = nis;
    if (!ok) {
      ++ss.gated;
      return Result::error(Status::Rejected, "%s: gated (NIS %.2f, delayed %.3f s)", name, nis,
                           tnow - tm);
    }
    ++st_.repropagations;
    if (t == hist_[i - 1].t) {  // applied exactly at a stored stamp: that entry must include it
      hist_[i - 1].x = x;
      hist_[i - 1].P = P;
    }
    // Phase 2: continue to now, rewriting history entries.
    for (; i < hist_.size(); ++i) {
      while (mi < meas_.size() && meas_[mi].t <= hist_[i].t) {
        advance_to(meas_[mi].t, i);
        apply(x, P, meas_[mi], false, nullptr);
        ++mi;
      }
      advance_to(hist_[i].t, i);
      hist_[i].x = x;
      hist_[i].P = P;
      ++st_.repropagated_steps;
    }
    insert_measurement(m);
    ++ss.accepted;
    return Result::success();
  }

  StateEstimatorSettings s_;
  double gate_rtk_ = 0, gate_vio_ = 0, gate_sonar_ = 0;
  RingBuffer<Entry, kHistoryCapacity> hist_;
  RingBuffer<Meas, kMeasurementCapacity> meas_;
  bool initialized_ = false;
  bool has_rtk_ = false, has_vio_ = false, has_sonar_ = false;
  double last_rtk_ = 0, last_vio_ = 0, last_sonar_ = 0;
  double last_nis_ = 0.0;
  EstimatorStats st_;
};

}  // namespace flytrap::est
