#pragma once
// Wind for the simulator and the closed-loop controller tests: a constant (mean) wind, Dryden
// turbulence in the MIL-F-8785C low-altitude form, discretized exactly as filtered white noise
// (seeded, reproducible), and 1-cosine gusts.
//
//   flytrap::sim::WindModel wind(flytrap::sim::WindSettings::dryden_moderate());
//   wind.reset(42);                                  // seed: same seed, same wind
//   for (...) {
//     const Eigen::Vector3d& w = wind.step(dt, p, v); // advance, evaluate at the vehicle
//     const Eigen::Vector3d a = drag.acceleration(w - v);   // what the airframe feels (m/s^2)
//   }
//
// Dryden, MIL-F-8785C, low altitude (h < 1000 ft), h and L in feet, W20 the wind speed 20 ft
// above ground (15 kt light, 30 kt moderate, 45 kt severe):
//   L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
//   sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
// Longitudinal spectrum (one-sided): Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2),
// i.e. H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u/V) s);
// lateral and vertical: H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2.
// V is the airspeed (frozen turbulence, Taylor's hypothesis), floored at `min_airspeed` so a
// hovering vehicle still sees turbulence evolve.
//
// Discretization (exact for a step dt at fixed V and h, in normalized states of unit variance so
// that changing V or h never makes the process jump; h_d = dt V / L):
//   longitudinal: z' = e^{-h_d} z + sqrt(1 - e^{-2 h_d}) n,                 u = sigma_u z
//   lateral/vert: z' = e^{-h_d} [[1 + h_d, h_d], [-h_d, 1 - h_d]] z + n2,   v = sigma_v (z1 + sqrt(3) z2) / 2
//   with n2 ~ N(0, I - Ad Ad^T) (the stationary covariance is I). The second form is the
//   critically damped oscillator x'' + 2a x' + a^2 x = white (a = V/L) scaled by
//   diag(2 a^{3/2}, 2 a^{1/2}); its output autocorrelation is sigma^2 (1 - xi/(2L)) e^{-xi/L},
//   the Dryden lateral correlation.
// Turbulence axes: u along the horizontal mean-wind direction (world x when there is none),
// v horizontal and perpendicular to it, w vertical (world z, ENU).
//
// 1-cosine gust (a discrete gust that rises and falls back): for t0 <= t <= t0 + T,
//   w_g(t) = A (1 - cos(2 pi (t - t0) / T)) / 2, zero otherwise.

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>

#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::sim {

/// One 1-cosine gust: starts at `start_time` (s), lasts `duration` (s), peaks at `amplitude`
/// (m/s, world frame) halfway through.
struct OneCosineGust {
  double start_time = 0.0;
  double duration = 1.0;
  Eigen::Vector3d amplitude = Eigen::Vector3d::Zero();

  /// Gust velocity at time t (m/s, world).
  [[nodiscard]] Eigen::Vector3d velocity(double t) const noexcept {
    const double s = t - start_time;
    if (!(s >= 0.0) || s > duration || !(duration > 0.0)) return Eigen::Vector3d::Zero();
    return amplitude * (0.5 * (1.0 - std::cos(2.0 * M_PI * s / duration)));
  }
};

/// Dryden turbulence parameters (MIL-F-8785C low altitude).
struct DrydenSettings {
  bool enabled = false;
  double w20 = 7.72;              ///< wind speed at 20 ft (m/s): 7.72 light (15 kt), 15.43 moderate (30 kt)
  double min_altitude = 3.048;    ///< altitude floor (m) for the scale lengths (10 ft, the form's lower limit)
  double max_altitude = 304.8;    ///< ceiling of the low-altitude form (1000 ft)
  double min_airspeed = 2.0;      ///< floor of V (m/s) in h_d = dt V / L (a hovering vehicle still sees turbulence)
  double intensity_scale = 1.0;   ///< multiplies all three sigmas (1 = the standard)
};

/// Scale lengths (m) and intensities (m/s) of the Dryden form at one altitude.
struct DrydenScales {
  double length_u = 0, length_v = 0, length_w = 0;
  double sigma_u = 0, sigma_v = 0, sigma_w = 0;
};

/// Low-altitude MIL-F-8785C scales at `altitude_m` (clamped to [min_altitude, max_altitude]).
inline DrydenScales dryden_scales(const DrydenSettings& s, double altitude_m) noexcept {
  constexpr double kFt = 0.3048;
  double h = std::isfinite(altitude_m) ? altitude_m : s.min_altitude;
  h = std::fmin(std::fmax(h, s.min_altitude), s.max_altitude) / kFt;  // feet
  const double q = 0.177 + 0.000823 * h;
  DrydenScales d;
  d.length_w = h * kFt;
  d.length_u = d.length_v = h / std::pow(q, 1.2) * kFt;
  d.sigma_w = 0.1 * s.w20 * s.intensity_scale;
  d.sigma_u = d.sigma_v = d.sigma_w / std::pow(q, 0.4);
  return d;
}

/// Everything that defines a wind field. A plain aggregate; presets below.
struct WindSettings {
  static constexpr int kMaxGusts = 64;  ///< a 900 s trial draws 45 on average (one per 20 s)

  Eigen::Vector3d mean = Eigen::Vector3d::Zero();  ///< constant wind (m/s, world ENU)
  DrydenSettings dryden;
  std::array<OneCosineGust, kMaxGusts> gusts{};
  int gust_count = 0;

  /// Calm air: no wind at all.
  static WindSettings calm() noexcept { return {}; }
  /// A constant wind (m/s, world).
  static WindSettings constant(const Eigen::Vector3d& v) noexcept {
    WindSettings s;
    s.mean = v;
    return s;
  }
  /// Light Dryden turbulence (W20 = 15 kt), no mean wind unless `mean` is given.
  static WindSettings dryden_light(const Eigen::Vector3d& mean = Eigen::Vector3d::Zero()) noexcept {
    WindSettings s;
    s.mean = mean;
    s.dryden.enabled = true;
    s.dryden.w20 = 15.0 * 0.514444;
    return s;
  }
  /// Moderate Dryden turbulence (W20 = 30 kt), no mean wind unless `mean` is given.
  static WindSettings dryden_moderate(const Eigen::Vector3d& mean = Eigen::Vector3d::Zero()) noexcept {
    WindSettings s = dryden_light(mean);
    s.dryden.w20 = 30.0 * 0.514444;
    return s;
  }
  /// Append a gust; false (and nothing added) when kMaxGusts are already set.
  bool add_gust(const OneCosineGust& g) noexcept {
    if (gust_count >= kMaxGusts) return false;
    gusts[static_cast<std::size_t>(gust_count++)] = g;
    return true;
  }

  [[nodiscard]] Result validate() const noexcept {
    if (auto r = check_finite(mean, "wind.mean"); !r) return r;
    if (gust_count < 0 || gust_count > kMaxGusts)
      return Result::error(Status::InvalidInput, "wind.gust_count = %d outside [0, %d]", gust_count, kMaxGusts);
    for (int i = 0; i < gust_count; ++i) {
      const auto& g = gusts[static_cast<std::size_t>(i)];
      if (!std::isfinite(g.start_time) || !g.amplitude.allFinite())
        return Result::error(Status::InvalidInput, "wind.gusts[%d] is not finite", i);
      if (!(g.duration > 0.0) || !std::isfinite(g.duration))
        return Result::error(Status::InvalidInput, "wind.gusts[%d].duration = %g must be positive", i, g.duration);
    }
    if (dryden.enabled) {
      if (auto r = first_error({check_non_negative(dryden.w20, "wind.dryden.w20"),
                                check_positive(dryden.min_altitude, "wind.dryden.min_altitude"),
                                check_positive(dryden.min_airspeed, "wind.dryden.min_airspeed"),
                                check_non_negative(dryden.intensity_scale, "wind.dryden.intensity_scale")});
          !r)
        return r;
      if (!(dryden.max_altitude >= dryden.min_altitude) || !std::isfinite(dryden.max_altitude))
        return Result::error(Status::InvalidInput, "wind.dryden.max_altitude = %g below min_altitude = %g",
                             dryden.max_altitude, dryden.min_altitude);
    }
    return Result::success();
  }
};

/// Aerodynamic drag of the airframe, as an acceleration (m/s^2) from the air-relative velocity
/// v_air = wind - v_vehicle (world): a = linear .* v_air + quadratic |v_air| v_air.
/// Defaults for a Matrice-210-class vehicle: rotor drag about 0.1 1/s horizontally, and the
/// quadratic term that makes the drag at its top speed (23 m/s) equal the horizontal thrust at
/// its 35 degree tilt limit, g tan(35 deg) = 6.9 m/s^2: 0.1 * 23 + c * 23^2 = 6.9 -> c ~ 0.009.
struct AeroDrag {
  Eigen::Vector3d linear = Eigen::Vector3d(0.1, 0.1, 0.05);  ///< 1/s (rotor drag, per axis)
  double quadratic = 0.009;                                 ///< 1/m (bluff-body drag / mass)

  [[nodiscard]] Eigen::Vector3d acceleration(const Eigen::Vector3d& v_air) const noexcept {
    return linear.cwiseProduct(v_air) + quadratic * v_air.norm() * v_air;
  }
};

/// The wind field seen by one vehicle. Owns its random generator; `step` never allocates.
class WindModel {
 public:
  WindModel() { reset(0); }
  /// Throws std::invalid_argument on invalid settings (misuse at setup).
  explicit WindModel(const WindSettings& settings, std::uint32_t seed = 0) {
    if (auto r = set_settings(settings); !r) throw std::invalid_argument(r.message.c_str());
    reset(seed);
  }

  /// Replace the settings (keeps time and the turbulence state). InvalidInput leaves them as they were.
  Result set_settings(const WindSettings& settings) noexcept {
    if (auto r = settings.validate(); !r) return r;
    settings_ = settings;
    update_axes();
    return Result::success();
  }
  [[nodiscard]] const WindSettings& settings() const noexcept { return settings_; }

  /// Restart: time 0, turbulence drawn from its stationary distribution with this seed.
  void reset(std::uint32_t seed) noexcept {
    rng_.seed(seed);
    normal_.reset();
    time_ = 0.0;
    zu_ = normal_(rng_);
    zv_ = Eigen::Vector2d(normal_(rng_), normal_(rng_));
    zw_ = Eigen::Vector2d(normal_(rng_), normal_(rng_));
    update_axes();
    evaluate(Eigen::Vector3d(0, 0, settings_.dryden.min_altitude));
  }

  /// Advance by dt (s) and evaluate the wind at `position` (m, world; its z is the altitude)
  /// for a vehicle moving at `vehicle_velocity` (m/s, world; sets the airspeed V of the
  /// frozen-turbulence time scale). Returns the wind velocity (m/s, world). dt <= 0 or
  /// non-finite input only re-evaluates.
  const Eigen::Vector3d& step(double dt, const Eigen::Vector3d& position,
                              const Eigen::Vector3d& vehicle_velocity = Eigen::Vector3d::Zero()) noexcept {
    if (dt > 0.0 && std::isfinite(dt) && position.allFinite()) {
      if (settings_.dryden.enabled) {
        const DrydenScales sc = dryden_scales(settings_.dryden, position.z());
        Eigen::Vector3d v_rel = settings_.mean - vehicle_velocity;
        double airspeed = vehicle_velocity.allFinite() ? v_rel.norm() : 0.0;
        airspeed = std::fmax(airspeed, settings_.dryden.min_airspeed);
        advance_first_order(zu_, dt * airspeed / sc.length_u);
        advance_second_order(zv_, dt * airspeed / sc.length_v);
        advance_second_order(zw_, dt * airspeed / sc.length_w);
      }
      time_ += dt;
    }
    evaluate(position);
    return velocity_;
  }

  /// Wind velocity (m/s, world) at the last step.
  [[nodiscard]] const Eigen::Vector3d& velocity() const noexcept { return velocity_; }
  /// Its turbulent part alone (m/s, world).
  [[nodiscard]] const Eigen::Vector3d& turbulence() const noexcept { return turbulence_; }
  /// Its gust part alone (m/s, world).
  [[nodiscard]] const Eigen::Vector3d& gust() const noexcept { return gust_; }
  /// Time since reset (s).
  [[nodiscard]] double time() const noexcept { return time_; }

 private:
  void advance_first_order(double& z, double hd) noexcept {
    const double e = std::exp(-hd);
    z = e * z + std::sqrt(std::fmax(0.0, 1.0 - e * e)) * normal_(rng_);
  }
  void advance_second_order(Eigen::Vector2d& z, double hd) noexcept {
    const double e = std::exp(-hd);
    Eigen::Matrix2d A;
    A << e * (1.0 + hd), e * hd, -e * hd, e * (1.0 - hd);
    const Eigen::Matrix2d Q = Eigen::Matrix2d::Identity() - A * A.transpose();
    // 2x2 Cholesky of Q (positive semidefinite; guard round-off at tiny hd)
    const double l11 = std::sqrt(std::fmax(Q(0, 0), 0.0));
    const double l21 = l11 > 1e-300 ? Q(1, 0) / l11 : 0.0;
    const double l22 = std::sqrt(std::fmax(Q(1, 1) - l21 * l21, 0.0));
    const double n1 = normal_(rng_), n2 = normal_(rng_);
    z = A * z + Eigen::Vector2d(l11 * n1, l21 * n1 + l22 * n2);
  }
  void update_axes() noexcept {
    const Eigen::Vector2d m = settings_.mean.head<2>();
    if (m.norm() > 1e-9) {
      ax_u_ = Eigen::Vector3d(m.x(), m.y(), 0).normalized();
    } else {
      ax_u_ = Eigen::Vector3d::UnitX();
    }
    ax_v_ = Eigen::Vector3d(-ax_u_.y(), ax_u_.x(), 0);
  }
  void evaluate(const Eigen::Vector3d& position) noexcept {
    turbulence_.setZero();
    if (settings_.dryden.enabled) {
      const DrydenScales sc = dryden_scales(settings_.dryden, position.z());
      const double u = sc.sigma_u * zu_;
      const double v = sc.sigma_v * 0.5 * (zv_(0) + std::sqrt(3.0) * zv_(1));
      const double w = sc.sigma_w * 0.5 * (zw_(0) + std::sqrt(3.0) * zw_(1));
      turbulence_ = u * ax_u_ + v * ax_v_ + w * Eigen::Vector3d::UnitZ();
    }
    gust_.setZero();
    for (int i = 0; i < settings_.gust_count; ++i) gust_ += settings_.gusts[static_cast<std::size_t>(i)].velocity(time_);
    velocity_ = settings_.mean + turbulence_ + gust_;
  }

  WindSettings settings_{};
  std::mt19937 rng_{0u};
  std::normal_distribution<double> normal_{0.0, 1.0};
  double time_ = 0.0;
  double zu_ = 0.0;
  Eigen::Vector2d zv_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d zw_ = Eigen::Vector2d::Zero();
  Eigen::Vector3d ax_u_ = Eigen::Vector3d::UnitX();
  Eigen::Vector3d ax_v_ = Eigen::Vector3d::UnitY();
  Eigen::Vector3d turbulence_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d gust_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_ = Eigen::Vector3d::Zero();
};

}  // namespace flytrap::sim
