#pragma once
// flytrap::sim::Scenario - every parameter of the Challenge 1 world in one plain aggregate with
// documented defaults (MBZIRC 2020 Challenge 1 rules and the paper's figures), plus validate().
// JSON I/O lives in scenario_json.hpp (the only sim header that needs nlohmann-json).
//
// Angles that users type are in degrees (fields ending in _deg); everything else is SI.

#include <cmath>
#include <cstdint>

#include "flytrap/core/status.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::sim {

/// Arena: the axis-aligned box [0, size.x] x [0, size.y] x [0, size.z] (ENU, origin at a corner).
struct ArenaConfig {
  Vec3 size{100.0, 40.0, 20.0};     ///< MBZIRC 2020: 100 x 40 x 20 m
  double geofence_margin = 0.0;     ///< geofence = arena shrunk by this margin [m]
  Vec2 takeoff_pad_center{6.0, 6.0};  ///< interceptor starts landed here
  double takeoff_pad_size = 3.0;      ///< square side [m]
  Vec2 delivery_zone_center{6.0, 34.0};  ///< where the caught ball is delivered [m]
  double delivery_zone_size = 10.0;   ///< 10 x 10 m
};

enum class PathShape : std::uint8_t {
  Lemniscate,    ///< Bernoulli lemniscate (stretched to the arena's aspect)
  ArcsAndLines,  ///< two circles joined by two crossing tangent lines
};

/// The target UAV's figure eight. The nominal path lies in a plane through `center` that is
/// rolled by `tilt` about the path's long axis, then yawed by `yaw` about z. The half-length a
/// and half-width b of the eight follow from `coverage`: 2a = coverage * arena.x,
/// 2b cos(tilt) = coverage * arena.y, i.e. its bounding box covers `coverage` of the arena.
struct TargetConfig {
  PathShape shape = PathShape::Lemniscate;  ///< "lemniscate" or "arcs_and_lines"
  double coverage = 0.8;               ///< fraction of arena length and width covered
  double coverage_jitter = 0.03;       ///< coverage drawn uniform in +- this
  double center_altitude = 11.0;       ///< [m]
  double center_altitude_jitter = 1.5; ///< uniform +- [m]
  Vec2 center_offset_max{2.0, 1.0};    ///< centre drawn uniform in arena centre +- this [m]
  double tilt_max_deg = 15.0;          ///< plane tilt drawn uniform in [-max, max]
  double yaw_max_deg = 2.0;            ///< plane yaw drawn uniform in [-max, max]
  bool random_start_phase = true;      ///< start at a random point on the path (else the crossing)
  double speed_fast = 8.0;             ///< [m/s], for the first `duration_fast` seconds
  double duration_fast = 480.0;        ///< [s] (8 min)
  double speed_slow = 5.0;             ///< [m/s] afterwards (7 min in the rules)
  double duration_slow = 420.0;        ///< [s]; after both phases the slow speed is kept
  double speed_ramp_time = 4.0;        ///< linear speed change between phases [s]
  double speed_jitter = 0.03;          ///< relative speed jitter amplitude (sum of 3 sines)
  double path_jitter = 0.25;           ///< lateral/vertical path jitter amplitude [m]
  double jitter_period_min = 4.0;      ///< jitter sine periods drawn in [min, max] [s]
  double jitter_period_max = 15.0;     ///< [s]
  double wind_gain = 0.3;              ///< target's drag response to wind departures from the mean [1/s]
  double wind_bandwidth = 1.5;         ///< its position loop (critically damped) natural frequency [rad/s]
  double body_radius = 0.25;           ///< collision cylinder radius (F450 class: 0.45 m + props)
  double body_height = 0.30;           ///< collision cylinder height, centred on the position
};

/// The ball on its tether, a damped spherical pendulum under the target.
struct BallConfig {
  double diameter = 0.11;       ///< [m]
  double mass = 0.06;           ///< [kg]
  double tether_length = 1.45;  ///< attachment point to ball centre [m]
  double attach_offset = 0.10;  ///< attachment point below the target's centre [m]
  double drag_coefficient = 0.47;  ///< sphere C_d
  double damping = 0.25;        ///< linear damping of the swing relative to the attachment [1/s]
  double preroll_time = 20.0;   ///< simulated before t = 0 so the pendulum starts settled [s]
  /// Quadratic drag per unit mass, k = rho C_d (pi d^2 / 4) / (2 m): a_drag = -k |v_rel| v_rel [1/m].
  [[nodiscard]] double drag_per_mass(double air_density) const noexcept {
    const double area = 0.25 * 3.14159265358979323846 * diameter * diameter;
    return 0.5 * air_density * drag_coefficient * area / mass;
  }
};

struct BalloonConfig {
  int count_min = 4;               ///< fewest balloons
  int count_max = 6;               ///< count drawn uniform in [min, max] (<= kMaxBalloons)
  double diameter = 0.45;          ///< [m]
  double pole_height_min = 1.5;    ///< [m]
  double pole_height_max = 4.0;    ///< pole height drawn uniform in [min, max] [m]
  double pole_radius = 0.02;       ///< [m]
  double min_separation = 6.0;     ///< between poles [m]
  double keepout_radius = 8.0;     ///< around the take-off pad and delivery zone centres [m]
  double border_margin = 4.0;      ///< from the arena walls [m]
};

/// DJI Matrice 210 class interceptor (heavier-fidelity model than the NMPC's).
struct InterceptorConfig {
  double mass = 4.8;                   ///< [kg] with gripper and protections
  double thrust_to_weight = 2.0;       ///< max thrust = ttw * m0 * g
  double max_tilt_deg = 35.0;          ///< roll/pitch reference limit and combined tilt limit
  double attitude_delay = 0.025;       ///< transport delay of roll/pitch references [s]
  double attitude_natural_freq = 12.0; ///< omega_n of the 2nd-order roll/pitch response [rad/s]
  double attitude_damping = 0.75;      ///< zeta
  double max_yaw_rate_deg = 150.0;     ///< yaw-rate command limit [deg/s]
  double yaw_time_constant = 0.10;     ///< first-order yaw-rate response [s]
  double thrust_time_constant = 0.04;  ///< first-order motor/thrust lag [s]
  double drag_linear = 0.25;           ///< F = -(k1 + k2 |v_rel|) v_rel : k1 [N s/m]
  double drag_quadratic = 0.045;       ///< k2 [N s^2/m^2]
  double hull_radius = 0.60;           ///< collision cylinder (with protections) [m]
  double hull_height = 0.45;           ///< centred on the CoM [m]
  double initial_yaw_deg = 90.0;       ///< heading on the pad (90 = facing +y, the arena)
  double crash_speed = 2.5;            ///< touch-down faster than this is a hard landing [m/s]
};

struct SensorConfig {
  double imu_rate = 400.0;          ///< [Hz]; must divide the physics rate
  double accel_noise = 0.08;        ///< white noise per sample, 1 sigma [m/s^2]
  double gyro_noise = 0.004;        ///< [rad/s]
  double accel_bias_walk = 0.005;   ///< bias random walk [m/s^2 / sqrt(s)]
  double gyro_bias_walk = 0.0003;   ///< [rad/s / sqrt(s)]
  double accel_bias_initial = 0.05; ///< initial bias, 1 sigma per axis
  double gyro_bias_initial = 0.003; ///< [rad/s]
  double rtk_rate = 10.0;           ///< [Hz]
  double rtk_noise = 0.02;          ///< [m] per axis
  double rtk_delay = 0.10;          ///< [s]
  double vio_rate = 50.0;           ///< [Hz]
  double vio_noise = 0.05;          ///< [m/s] per axis
  double vio_delay = 0.03;          ///< [s]
  double sonar_rate = 20.0;         ///< [Hz]
  double sonar_noise = 0.02;        ///< [m]
  double sonar_min_range = 0.15;    ///< [m]; outside [min, max] the sample is invalid
  double sonar_max_range = 6.0;     ///< [m]
  double sonar_delay = 0.01;        ///< [s]
};

/// Zenmuse X4S class camera on a 3-axis gimbal; 84 deg horizontal FOV on the 1280 x 720 frame
/// the detectors process (fx = 640 / tan(42 deg) = 710.8 px, square pixels).
struct CameraConfig {
  int width = 1280;                    ///< processed frame [px]
  int height = 720;                    ///< [px]
  double hfov_deg = 84.0;              ///< horizontal field of view (X4S: 84 deg)
  Vec3 offset_body{0.20, 0.0, -0.12};  ///< camera centre in the body frame [m]
  double gimbal_rate_max_deg = 180.0;  ///< servo slew-rate limit per axis [deg/s]
  double gimbal_time_constant = 0.05;  ///< first-order servo response inside the rate limit [s]
  double elevation_min_deg = -90.0;    ///< gimbal elevation range (down to straight down)
  double elevation_max_deg = 30.0;     ///< (up)
  double roll_max_deg = 30.0;          ///< gimbal roll range +-
};

/// A detector model calibrated to a precision / recall / IOU table. Misses are bursty: a
/// two-state Markov chain per object (good: detected with p_detect_good, bad: never) whose
/// stationary share gives the configured recall; false positives are Poisson per frame with the
/// rate that yields the configured precision given the expected true detections of that frame
/// (background_fp_rate when nothing is in view).
struct DetectorConfig {
  double rate = 22.5;           ///< processed frames per second [Hz]
  double latency = 0.045;       ///< capture to output [s]
  double precision = 0.90;      ///< TP / (TP + FP)
  double recall = 0.81;         ///< TP / objects in view and in range
  double mean_iou = 0.573;      ///< short-range only: mean IOU of true boxes with the truth
  double pixel_noise = 4.0;     ///< long-range only: point noise, 1 sigma [px]
  double min_range = 0.5;       ///< [m]
  double max_range = 18.0;      ///< [m]
  double p_detect_good = 0.92;  ///< detection probability in the chain's good state
  double burst_length = 3.0;    ///< mean length of a miss burst (bad state) [frames]
  double background_fp_rate = 0.05;  ///< false positives per frame with nothing in view
  bool detect_ball = true;      ///< short-range classes (the long-range one sees the UAV only)
  bool detect_balloons = true;  ///< short-range: report balloons
};

inline DetectorConfig default_short_range_detector() { return DetectorConfig{}; }
inline DetectorConfig default_long_range_detector() {
  DetectorConfig d;
  d.rate = 15.2;
  d.latency = 0.066;
  d.precision = 0.477;
  d.recall = 0.497;
  d.mean_iou = 0.0;  // unused: points only
  d.pixel_noise = 4.0;
  d.min_range = 8.0;
  d.max_range = 90.0;
  d.p_detect_good = 0.85;
  d.burst_length = 4.0;
  d.background_fp_rate = 0.15;
  d.detect_ball = false;
  d.detect_balloons = false;
  return d;
}

/// The paper's cage above the centre of mass (geometry not given in the paper: sized from the
/// photos, see docs/simulator.md) and the needle plates of the balloon configuration.
struct GripperConfig {
  Vec3 cage_center_body{0.0, 0.0, 0.30};  ///< cage volume centre, body frame [m]
  double cage_radius = 0.17;              ///< cylinder radius of the catch volume [m]
  double cage_height = 0.24;              ///< along body z [m]
  double max_capture_speed = 4.0;         ///< relative ball speed limit for a catch [m/s]
  double laser_delay = 0.02;              ///< laser report after capture [s]
  Vec3 needle_plate_center_body{0.62, 0.0, 0.0};  ///< the wide front plate [m]
  Vec3 needle_plate_half_size{0.04, 0.35, 0.12};  ///< body-frame box half extents [m]
  bool needles_on_hull = true;            ///< needles "along all the protections": hull pops too
};

enum class WindPreset : std::uint8_t { Calm, Light, Moderate, Custom };

/// Wind. Presets set the mean speed (direction `direction_deg`, ENU heading the wind blows TO),
/// turbulence and gusts; Custom uses the fields as given. Until the wind model header
/// (flytrap/sim/wind.hpp) is wired in, the world applies the mean plus 1-cosine gusts.
struct WindConfig {
  WindPreset preset = WindPreset::Calm;  ///< "calm" | "light" | "moderate" | "custom"
  double mean_speed = 0.0;        ///< [m/s] (Custom)
  double direction_deg = 0.0;     ///< ENU heading the wind blows towards
  double turbulence_sigma = 0.0;  ///< Dryden sigma (Custom) [m/s]
  double gust_amplitude = 0.0;    ///< 1-cosine gust peak (Custom) [m/s]
  double gust_duration = 3.0;     ///< [s]
  double gust_interval = 20.0;    ///< mean time between gusts [s]
};

struct Scenario {
  std::uint64_t seed = 1;       ///< the one seed: every random component has its sub-stream
  double duration = 900.0;      ///< trial length [s] (15 min)
  double physics_rate = 400.0;  ///< integration rate [Hz] (RK4)
  double gravity = 9.81;        ///< [m/s^2]
  double air_density = 1.225;   ///< [kg/m^3] (ball drag)
  ArenaConfig arena;
  TargetConfig target;
  BallConfig ball;
  BalloonConfig balloons;
  InterceptorConfig interceptor;
  SensorConfig sensors;
  CameraConfig camera;
  DetectorConfig short_range = default_short_range_detector();
  DetectorConfig long_range = default_long_range_detector();
  GripperConfig gripper;
  WindConfig wind;
};

namespace detail {
inline bool finite3(const Vec3& v) { return v.allFinite(); }
inline constexpr double kDeg = 3.14159265358979323846 / 180.0;
}  // namespace detail

/// Checks ranges and consistency; the message names the offending key in JSON dotted form.
inline Result validate(const Scenario& s) noexcept {
  using detail::kDeg;
#define FLYTRAP_SIM_CHECK(cond, key, ...)                                                  \
  do {                                                                                     \
    if (!(cond)) return Result::error(Status::InvalidInput, key ": " __VA_ARGS__);          \
  } while (0)
#define FLYTRAP_SIM_RANGE(val, lo, hi, key)                                                 \
  FLYTRAP_SIM_CHECK(std::isfinite(val) && (val) >= (lo) && (val) <= (hi), key,              \
                    "%g is outside [%g, %g]", static_cast<double>(val), static_cast<double>(lo), \
                    static_cast<double>(hi))
  FLYTRAP_SIM_RANGE(s.duration, 0.0, 1e5, "duration");
  FLYTRAP_SIM_RANGE(s.physics_rate, 50.0, 5000.0, "physics_rate");
  FLYTRAP_SIM_RANGE(s.gravity, 1.0, 30.0, "gravity");
  FLYTRAP_SIM_RANGE(s.air_density, 0.0, 5.0, "air_density");
  const auto& A = s.arena;
  FLYTRAP_SIM_CHECK(detail::finite3(A.size) && A.size.minCoeff() >= 5.0 && A.size.maxCoeff() <= 1000.0,
                    "arena.size", "each side must be in [5, 1000] m");
  FLYTRAP_SIM_RANGE(A.geofence_margin, 0.0, 0.25 * A.size.head<2>().minCoeff(), "arena.geofence_margin");
  FLYTRAP_SIM_RANGE(A.takeoff_pad_size, 0.5, 20.0, "arena.takeoff_pad_size");
  FLYTRAP_SIM_RANGE(A.delivery_zone_size, 1.0, 50.0, "arena.delivery_zone_size");
  auto inside2 = [&](const Vec2& c, double half) {
    return c.allFinite() && c.x() - half >= 0 && c.y() - half >= 0 && c.x() + half <= A.size.x() &&
           c.y() + half <= A.size.y();
  };
  FLYTRAP_SIM_CHECK(inside2(A.takeoff_pad_center, 0.5 * A.takeoff_pad_size), "arena.takeoff_pad_center",
                    "the pad must lie inside the arena");
  FLYTRAP_SIM_CHECK(inside2(A.delivery_zone_center, 0.5 * A.delivery_zone_size),
                    "arena.delivery_zone_center", "the zone must lie inside the arena");

  const auto& T = s.target;
  FLYTRAP_SIM_RANGE(T.coverage, 0.2, 0.95, "target.coverage");
  FLYTRAP_SIM_RANGE(T.coverage_jitter, 0.0, 0.1, "target.coverage_jitter");
  FLYTRAP_SIM_CHECK(T.coverage + T.coverage_jitter <= 0.97, "target.coverage_jitter",
                    "coverage + jitter must stay <= 0.97 of the arena");
  FLYTRAP_SIM_RANGE(T.center_altitude, 1.0, A.size.z(), "target.center_altitude");
  FLYTRAP_SIM_RANGE(T.center_altitude_jitter, 0.0, 5.0, "target.center_altitude_jitter");
  FLYTRAP_SIM_CHECK(T.center_offset_max.allFinite() && T.center_offset_max.minCoeff() >= 0.0,
                    "target.center_offset_max", "must be finite and >= 0");
  FLYTRAP_SIM_RANGE(T.tilt_max_deg, 0.0, 45.0, "target.tilt_max_deg");
  FLYTRAP_SIM_RANGE(T.yaw_max_deg, 0.0, 10.0, "target.yaw_max_deg");
  FLYTRAP_SIM_RANGE(T.speed_fast, 0.0, 20.0, "target.speed_fast");
  FLYTRAP_SIM_RANGE(T.speed_slow, 0.0, 20.0, "target.speed_slow");
  FLYTRAP_SIM_RANGE(T.duration_fast, 0.0, 1e5, "target.duration_fast");
  FLYTRAP_SIM_RANGE(T.duration_slow, 0.0, 1e5, "target.duration_slow");
  FLYTRAP_SIM_RANGE(T.speed_ramp_time, 0.1, 60.0, "target.speed_ramp_time");
  FLYTRAP_SIM_RANGE(T.speed_jitter, 0.0, 0.2, "target.speed_jitter");
  FLYTRAP_SIM_RANGE(T.path_jitter, 0.0, 2.0, "target.path_jitter");
  FLYTRAP_SIM_RANGE(T.jitter_period_min, 0.5, 1000.0, "target.jitter_period_min");
  FLYTRAP_SIM_RANGE(T.jitter_period_max, T.jitter_period_min, 1000.0, "target.jitter_period_max");
  FLYTRAP_SIM_RANGE(T.wind_gain, 0.0, 5.0, "target.wind_gain");
  FLYTRAP_SIM_RANGE(T.wind_bandwidth, 0.1, 20.0, "target.wind_bandwidth");
  FLYTRAP_SIM_RANGE(T.body_radius, 0.05, 2.0, "target.body_radius");
  FLYTRAP_SIM_RANGE(T.body_height, 0.02, 2.0, "target.body_height");
  // Consistency: the eight (with jitter and the hanging ball) must fit in the arena.
  {
    const double cov = T.coverage + T.coverage_jitter;
    const double b = 0.5 * cov * A.size.y() / std::cos(T.tilt_max_deg * kDeg);
    const double dz = b * std::sin(T.tilt_max_deg * kDeg) + T.path_jitter;
    const double ztop = T.center_altitude + T.center_altitude_jitter + dz + 0.5 * T.body_height;
    const double zlow = T.center_altitude - T.center_altitude_jitter - dz - s.ball.attach_offset -
                        s.ball.tether_length - 0.5 * s.ball.diameter;
    FLYTRAP_SIM_CHECK(ztop <= A.size.z(), "target.center_altitude",
                      "the tilted path reaches %.2f m, above the %.1f m ceiling (lower the altitude "
                      "or target.tilt_max_deg)", ztop, A.size.z());
    FLYTRAP_SIM_CHECK(zlow >= 1.0, "target.center_altitude",
                      "the ball would hang down to %.2f m (< 1 m above ground): raise the altitude "
                      "or lower target.tilt_max_deg", zlow);
    const double half_x = 0.5 * cov * A.size.x();
    FLYTRAP_SIM_CHECK(half_x + T.center_offset_max.x() + b * std::sin(T.yaw_max_deg * kDeg) +
                              T.path_jitter < 0.5 * A.size.x(),
                      "target.center_offset_max", "the path would leave the arena along x");
    FLYTRAP_SIM_CHECK(0.5 * cov * A.size.y() + T.center_offset_max.y() + half_x * std::sin(T.yaw_max_deg * kDeg) +
                              T.path_jitter < 0.5 * A.size.y(),
                      "target.center_offset_max", "the path would leave the arena along y");
  }

  const auto& B = s.ball;
  FLYTRAP_SIM_RANGE(B.diameter, 0.02, 0.5, "ball.diameter");
  FLYTRAP_SIM_RANGE(B.mass, 0.005, 1.0, "ball.mass");
  FLYTRAP_SIM_RANGE(B.tether_length, 0.2, 5.0, "ball.tether_length");
  FLYTRAP_SIM_RANGE(B.attach_offset, 0.0, 1.0, "ball.attach_offset");
  FLYTRAP_SIM_RANGE(B.drag_coefficient, 0.0, 3.0, "ball.drag_coefficient");
  FLYTRAP_SIM_RANGE(B.damping, 0.0, 20.0, "ball.damping");
  FLYTRAP_SIM_RANGE(B.preroll_time, 0.0, 120.0, "ball.preroll_time");

  const auto& L = s.balloons;
  FLYTRAP_SIM_RANGE(L.count_min, 0, static_cast<int>(kMaxBalloons), "balloons.count_min");
  FLYTRAP_SIM_RANGE(L.count_max, L.count_min, static_cast<int>(kMaxBalloons), "balloons.count_max");
  FLYTRAP_SIM_RANGE(L.diameter, 0.05, 2.0, "balloons.diameter");
  FLYTRAP_SIM_RANGE(L.pole_height_min, 0.1, A.size.z() - L.diameter, "balloons.pole_height_min");
  FLYTRAP_SIM_RANGE(L.pole_height_max, L.pole_height_min, A.size.z() - L.diameter, "balloons.pole_height_max");
  FLYTRAP_SIM_RANGE(L.pole_radius, 0.001, 0.5, "balloons.pole_radius");
  FLYTRAP_SIM_RANGE(L.min_separation, 0.0, 50.0, "balloons.min_separation");
  FLYTRAP_SIM_RANGE(L.keepout_radius, 0.0, 50.0, "balloons.keepout_radius");
  FLYTRAP_SIM_RANGE(L.border_margin, 0.0, 0.45 * A.size.head<2>().minCoeff(), "balloons.border_margin");

  const auto& I = s.interceptor;
  FLYTRAP_SIM_RANGE(I.mass, 0.1, 100.0, "interceptor.mass");
  FLYTRAP_SIM_RANGE(I.thrust_to_weight, 1.05, 10.0, "interceptor.thrust_to_weight");
  FLYTRAP_SIM_RANGE(I.max_tilt_deg, 1.0, 80.0, "interceptor.max_tilt_deg");
  FLYTRAP_SIM_RANGE(I.attitude_delay, 0.0, 0.2, "interceptor.attitude_delay");
  FLYTRAP_SIM_RANGE(I.attitude_natural_freq, 0.5, 0.45 * 2.0 * 3.14159 * s.physics_rate / 8.0,
                    "interceptor.attitude_natural_freq");
  FLYTRAP_SIM_RANGE(I.attitude_damping, 0.05, 5.0, "interceptor.attitude_damping");
  FLYTRAP_SIM_RANGE(I.max_yaw_rate_deg, 1.0, 1000.0, "interceptor.max_yaw_rate_deg");
  FLYTRAP_SIM_RANGE(I.yaw_time_constant, 2.0 / s.physics_rate, 5.0, "interceptor.yaw_time_constant");
  FLYTRAP_SIM_RANGE(I.thrust_time_constant, 2.0 / s.physics_rate, 5.0, "interceptor.thrust_time_constant");
  FLYTRAP_SIM_RANGE(I.drag_linear, 0.0, 20.0, "interceptor.drag_linear");
  FLYTRAP_SIM_RANGE(I.drag_quadratic, 0.0, 5.0, "interceptor.drag_quadratic");
  FLYTRAP_SIM_RANGE(I.hull_radius, 0.05, 3.0, "interceptor.hull_radius");
  FLYTRAP_SIM_RANGE(I.hull_height, 0.02, 3.0, "interceptor.hull_height");
  FLYTRAP_SIM_RANGE(I.initial_yaw_deg, -360.0, 360.0, "interceptor.initial_yaw_deg");
  FLYTRAP_SIM_RANGE(I.crash_speed, 0.1, 50.0, "interceptor.crash_speed");

  const auto& S = s.sensors;
  auto divides = [&](double rate) {
    const double k = s.physics_rate / rate;
    return std::abs(k - std::round(k)) < 1e-9 && std::round(k) >= 1.0;
  };
  FLYTRAP_SIM_RANGE(S.imu_rate, 1.0, s.physics_rate, "sensors.imu_rate");
  FLYTRAP_SIM_CHECK(divides(S.imu_rate), "sensors.imu_rate", "must divide physics_rate (%g Hz)", s.physics_rate);
  FLYTRAP_SIM_RANGE(S.rtk_rate, 0.1, s.physics_rate, "sensors.rtk_rate");
  FLYTRAP_SIM_CHECK(divides(S.rtk_rate), "sensors.rtk_rate", "must divide physics_rate (%g Hz)", s.physics_rate);
  FLYTRAP_SIM_RANGE(S.vio_rate, 0.1, s.physics_rate, "sensors.vio_rate");
  FLYTRAP_SIM_CHECK(divides(S.vio_rate), "sensors.vio_rate", "must divide physics_rate (%g Hz)", s.physics_rate);
  FLYTRAP_SIM_RANGE(S.sonar_rate, 0.1, s.physics_rate, "sensors.sonar_rate");
  FLYTRAP_SIM_CHECK(divides(S.sonar_rate), "sensors.sonar_rate", "must divide physics_rate (%g Hz)", s.physics_rate);
  FLYTRAP_SIM_RANGE(S.accel_noise, 0.0, 10.0, "sensors.accel_noise");
  FLYTRAP_SIM_RANGE(S.gyro_noise, 0.0, 1.0, "sensors.gyro_noise");
  FLYTRAP_SIM_RANGE(S.accel_bias_walk, 0.0, 1.0, "sensors.accel_bias_walk");
  FLYTRAP_SIM_RANGE(S.gyro_bias_walk, 0.0, 0.1, "sensors.gyro_bias_walk");
  FLYTRAP_SIM_RANGE(S.accel_bias_initial, 0.0, 2.0, "sensors.accel_bias_initial");
  FLYTRAP_SIM_RANGE(S.gyro_bias_initial, 0.0, 0.5, "sensors.gyro_bias_initial");
  FLYTRAP_SIM_RANGE(S.rtk_noise, 0.0, 10.0, "sensors.rtk_noise");
  FLYTRAP_SIM_RANGE(S.rtk_delay, 0.0, 1.0, "sensors.rtk_delay");
  FLYTRAP_SIM_RANGE(S.vio_noise, 0.0, 10.0, "sensors.vio_noise");
  FLYTRAP_SIM_RANGE(S.vio_delay, 0.0, 1.0, "sensors.vio_delay");
  FLYTRAP_SIM_RANGE(S.sonar_noise, 0.0, 1.0, "sensors.sonar_noise");
  FLYTRAP_SIM_RANGE(S.sonar_min_range, 0.0, 50.0, "sensors.sonar_min_range");
  FLYTRAP_SIM_RANGE(S.sonar_max_range, S.sonar_min_range, 50.0, "sensors.sonar_max_range");
  FLYTRAP_SIM_RANGE(S.sonar_delay, 0.0, 1.0, "sensors.sonar_delay");
  // in-flight samples must fit the fixed delay queues (64 RTK, 256 VIO, 256 sonar)
  FLYTRAP_SIM_CHECK(S.rtk_rate * S.rtk_delay < 60.0, "sensors.rtk_delay", "rate x delay must stay < 60 samples in flight");
  FLYTRAP_SIM_CHECK(S.vio_rate * S.vio_delay < 250.0, "sensors.vio_delay", "rate x delay must stay < 250 samples in flight");
  FLYTRAP_SIM_CHECK(S.sonar_rate * S.sonar_delay < 250.0, "sensors.sonar_delay", "rate x delay must stay < 250 samples in flight");

  const auto& C = s.camera;
  FLYTRAP_SIM_RANGE(C.width, 16, 10000, "camera.width");
  FLYTRAP_SIM_RANGE(C.height, 16, 10000, "camera.height");
  FLYTRAP_SIM_RANGE(C.hfov_deg, 10.0, 170.0, "camera.hfov_deg");
  FLYTRAP_SIM_CHECK(detail::finite3(C.offset_body) && C.offset_body.norm() < 2.0, "camera.offset_body",
                    "must be finite and within 2 m of the CoM");
  FLYTRAP_SIM_RANGE(C.gimbal_rate_max_deg, 1.0, 2000.0, "camera.gimbal_rate_max_deg");
  FLYTRAP_SIM_RANGE(C.gimbal_time_constant, 0.0, 5.0, "camera.gimbal_time_constant");
  FLYTRAP_SIM_RANGE(C.elevation_min_deg, -90.0, 90.0, "camera.elevation_min_deg");
  FLYTRAP_SIM_RANGE(C.elevation_max_deg, C.elevation_min_deg, 90.0, "camera.elevation_max_deg");
  FLYTRAP_SIM_RANGE(C.roll_max_deg, 0.0, 90.0, "camera.roll_max_deg");

  for (int k = 0; k < 2; ++k) {
    const DetectorConfig& D = k == 0 ? s.short_range : s.long_range;
#define FLYTRAP_SIM_DRANGE(field, lo, hi)                                                      \
  if (!(std::isfinite(static_cast<double>(D.field)) && D.field >= (lo) && D.field <= (hi)))   \
    return Result::error(Status::InvalidInput, "%s." #field ": %g is outside [%g, %g]",         \
                         k == 0 ? "short_range" : "long_range", static_cast<double>(D.field),  \
                         static_cast<double>(lo), static_cast<double>(hi));
    FLYTRAP_SIM_DRANGE(rate, 0.1, s.physics_rate)
    FLYTRAP_SIM_DRANGE(latency, 0.0, 2.0)
    FLYTRAP_SIM_DRANGE(precision, 0.05, 1.0)
    FLYTRAP_SIM_DRANGE(recall, 0.0, 1.0)
    FLYTRAP_SIM_DRANGE(p_detect_good, D.recall, 1.0)
    FLYTRAP_SIM_DRANGE(burst_length, 1.0, 1000.0)
    FLYTRAP_SIM_DRANGE(pixel_noise, 0.0, 200.0)
    FLYTRAP_SIM_DRANGE(min_range, 0.0, 1000.0)
    FLYTRAP_SIM_DRANGE(max_range, D.min_range, 1000.0)
    FLYTRAP_SIM_DRANGE(background_fp_rate, 0.0, 5.0)
    if (k == 0) {
      FLYTRAP_SIM_DRANGE(mean_iou, 0.2, 0.95)
    }
    if (!(D.rate * D.latency < 7.0))
      return Result::error(Status::InvalidInput, "%s.latency: rate x latency must stay < 7 frames in flight",
                           k == 0 ? "short_range" : "long_range");
#undef FLYTRAP_SIM_DRANGE
  }
  // A good-state share pi_g = recall / p_good must leave the bad state reachable: the chain's
  // good->bad probability q pi_b / pi_g must be <= 1.
  for (int k = 0; k < 2; ++k) {
    const DetectorConfig& D = k == 0 ? s.short_range : s.long_range;
    const double pg = D.recall / D.p_detect_good;
    const double leave = (1.0 / D.burst_length) * (1.0 - pg) / std::max(pg, 1e-12);
    FLYTRAP_SIM_CHECK(leave <= 1.0, k == 0 ? "short_range.burst_length" : "long_range.burst_length",
                      "too short for recall %g with p_detect_good %g", D.recall, D.p_detect_good);
  }

  const auto& G = s.gripper;
  FLYTRAP_SIM_CHECK(detail::finite3(G.cage_center_body) && G.cage_center_body.norm() < 2.0,
                    "gripper.cage_center_body", "must be finite and within 2 m of the CoM");
  FLYTRAP_SIM_RANGE(G.cage_radius, 0.5 * s.ball.diameter, 2.0, "gripper.cage_radius");
  FLYTRAP_SIM_RANGE(G.cage_height, 0.01, 2.0, "gripper.cage_height");
  FLYTRAP_SIM_RANGE(G.max_capture_speed, 0.0, 50.0, "gripper.max_capture_speed");
  FLYTRAP_SIM_RANGE(G.laser_delay, 0.0, 1.0, "gripper.laser_delay");
  FLYTRAP_SIM_CHECK(detail::finite3(G.needle_plate_center_body), "gripper.needle_plate_center_body", "must be finite");
  FLYTRAP_SIM_CHECK(detail::finite3(G.needle_plate_half_size) && G.needle_plate_half_size.minCoeff() >= 0.0,
                    "gripper.needle_plate_half_size", "must be finite and >= 0");

  const auto& W = s.wind;
  FLYTRAP_SIM_RANGE(W.mean_speed, 0.0, 30.0, "wind.mean_speed");
  FLYTRAP_SIM_RANGE(W.direction_deg, -360.0, 360.0, "wind.direction_deg");
  FLYTRAP_SIM_RANGE(W.turbulence_sigma, 0.0, 10.0, "wind.turbulence_sigma");
  FLYTRAP_SIM_RANGE(W.gust_amplitude, 0.0, 30.0, "wind.gust_amplitude");
  FLYTRAP_SIM_RANGE(W.gust_duration, 0.1, 60.0, "wind.gust_duration");
  FLYTRAP_SIM_RANGE(W.gust_interval, W.gust_duration, 3600.0, "wind.gust_interval");
#undef FLYTRAP_SIM_RANGE
#undef FLYTRAP_SIM_CHECK
  return Result::success();
}

}  // namespace flytrap::sim
