#pragma once
// flytrap::sim::World - the MBZIRC 2020 Challenge 1 world in one object.
//
//   sim::Scenario sc;                      // documented defaults (scenario.hpp), or load_scenario()
//   sim::World world;
//   if (auto r = world.reset(sc); !r) ...  // draws the layout from sc.seed, lands the interceptor
//   sim::Command cmd;                      // attitude + thrust, gimbal, detector switches
//   while (world.time() < sc.duration) {
//     world.step(0.01, cmd);               // 4 physics ticks at 400 Hz
//     for (const auto& imu : world.outputs().imu) ...;  // sensors that arrived during the step
//     if (world.outputs().events.successful_catch) ...;
//   }
//
// One physics tick (h = 1 / physics_rate) advances, in order: wind, interceptor (RK4), gimbal,
// ball (RK4 against the target's exact motion), contacts (gripper, target body, tether,
// balloons, poles, ground, geofence), sensors, detectors. Time is tick * h (no drift). step()
// allocates nothing; reset() allocates the path table once.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/sim/ball.hpp"
#include "flytrap/sim/camera.hpp"
#include "flytrap/sim/detector.hpp"
#include "flytrap/sim/gripper.hpp"
#include "flytrap/sim/interceptor.hpp"
#include "flytrap/sim/random.hpp"
#include "flytrap/sim/scenario.hpp"
#include "flytrap/sim/sensors.hpp"
#include "flytrap/sim/target.hpp"
#include "flytrap/sim/types.hpp"
#include "flytrap/sim/wind.hpp"

namespace flytrap::sim {

/// Arena helpers (ENU, origin at the south-west ground corner).
inline bool inside_arena(const ArenaConfig& a, const Vec3& p, double margin = 0.0) noexcept {
  return p.x() >= margin && p.y() >= margin && p.x() <= a.size.x() - margin &&
         p.y() <= a.size.y() - margin && p.z() <= a.size.z() - margin && p.z() >= -1e-9;
}
/// Geofence check: inside the arena shrunk by arena.geofence_margin (the ground is the floor).
inline bool inside_geofence(const ArenaConfig& a, const Vec3& p) noexcept {
  return inside_arena(a, p, a.geofence_margin);
}
inline bool in_delivery_zone(const ArenaConfig& a, const Vec3& p) noexcept {
  const Vec2 d = (p.head<2>() - a.delivery_zone_center).cwiseAbs();
  return d.maxCoeff() <= 0.5 * a.delivery_zone_size;
}
inline bool on_takeoff_pad(const ArenaConfig& a, const Vec3& p) noexcept {
  const Vec2 d = (p.head<2>() - a.takeoff_pad_center).cwiseAbs();
  return d.maxCoeff() <= 0.5 * a.takeoff_pad_size;
}

/// The wind settings (flytrap/sim/wind.hpp) a WindConfig stands for. Presets: Light = Dryden
/// light (W20 = 15 kt) + 3 m/s mean + 1-cosine gusts of 2 m/s; Moderate = Dryden moderate
/// (W20 = 30 kt) + 6 m/s mean + gusts of 4 m/s; Custom: mean_speed, turbulence_sigma (= the
/// vertical sigma_w of the Dryden form) and gust_amplitude as given. Gusts (at most
/// WindSettings::kMaxGusts) start at random times, one per gust_interval on average, along the
/// mean direction (x when calm), each lasting gust_duration.
inline WindSettings wind_settings(const WindConfig& w, double duration, Rng& rng) noexcept {
  const double d = w.direction_deg * 3.14159265358979323846 / 180.0;
  const Vec3 dir(std::cos(d), std::sin(d), 0.0);
  WindSettings s;
  double gust = w.gust_amplitude;
  switch (w.preset) {
    case WindPreset::Calm: return WindSettings::calm();
    case WindPreset::Light: s = WindSettings::dryden_light(3.0 * dir); gust = 2.0; break;
    case WindPreset::Moderate: s = WindSettings::dryden_moderate(6.0 * dir); gust = 4.0; break;
    case WindPreset::Custom:
      s = WindSettings::constant(w.mean_speed * dir);
      if (w.turbulence_sigma > 0.0) {
        s.dryden.enabled = true;
        s.dryden.intensity_scale = w.turbulence_sigma / (0.1 * s.dryden.w20);
      }
      break;
  }
  if (gust > 0.0) {
    double t = rng.uniform(0.0, w.gust_interval);
    while (t < duration && s.gust_count < WindSettings::kMaxGusts) {
      s.add_gust(OneCosineGust{t, w.gust_duration, gust * dir});
      t += w.gust_duration - (w.gust_interval - w.gust_duration) * std::log(std::max(1e-12, rng.uniform()));
    }
  }
  return s;
}

class World {
 public:
  /// Validates the scenario, draws the layout from its seed and puts everything at t = 0:
  /// interceptor landed on the take-off pad, target at its start point, ball settled.
  /// On failure the world is not ready (step() returns NotReady) until a successful reset.
  Result reset(const Scenario& sc) {
    if (Result r = validate(sc); !r) return r;
    ready_ = false;
    sc_ = sc;
    h_ = 1.0 / sc.physics_rate;
    tick_ = 0;
    t_ = 0.0;
    stats_ = WorldStats{};
    out_.clear();
    Rng layout(make_stream(sc.seed, Stream::TargetLayout));
    Rng jitter(make_stream(sc.seed, Stream::TargetJitter));
    if (Result r = target_.setup(sc.target, sc.arena, layout, jitter); !r) return r;
    if (Result r = place_balloons(); !r) return r;
    {
      // The gusts and the turbulence draw from streams of their own: how many gusts a trial's
      // duration holds must not change its turbulence (nor its first gusts).
      Rng gusts(make_stream(sc.seed, Stream::Wind));
      Rng turbulence(make_stream(sc.seed, Stream::Turbulence));
      const WindSettings ws = wind_settings(sc.wind, sc.duration, gusts);
      if (Result r = wind_vehicle_.set_settings(ws); !r) return r;
      if (Result r = wind_ball_.set_settings(ws); !r) return r;
      wind_vehicle_.reset(static_cast<std::uint32_t>(turbulence.engine()()));
      wind_ball_.reset(static_cast<std::uint32_t>(turbulence.engine()()));
    }
    if (Result r = vehicle_.setup(sc.interceptor, sc.gravity, sc.physics_rate); !r) return r;
    constexpr double d2r = 3.14159265358979323846 / 180.0;
    const Vec2 pad = sc.arena.takeoff_pad_center;
    vehicle_.reset(Vec3(pad.x(), pad.y(), 0.0), sc.interceptor.initial_yaw_deg * d2r);
    gimbal_.setup(sc.camera);
    gimbal_.reset(sc.interceptor.initial_yaw_deg * d2r, 0.0);
    intrinsics_ = CameraIntrinsics::from_config(sc.camera);
    sensors_.setup(sc.sensors, sc.physics_rate, sc.gravity, sc.seed);
    if (Result r = short_.setup(sc.short_range, DetectorKind::ShortRange, intrinsics_,
                                Rng(make_stream(sc.seed, Stream::ShortRange)));
        !r)
      return r;
    if (Result r = long_.setup(sc.long_range, DetectorKind::LongRange, intrinsics_,
                               Rng(make_stream(sc.seed, Stream::LongRange)));
        !r)
      return r;
    // ball: settle the pendulum over the pre-roll before t = 0
    ball_model_.setup(sc.ball, sc.gravity, sc.air_density);
    ball_model_.reset_hanging();
    const int pre = static_cast<int>(std::lround(sc.ball.preroll_time * sc.physics_rate));
    TargetState s0 = target_.state(-pre * h_);
    const Vec3 w_mean = wind_ball_.settings().mean;
    for (int k = -pre; k < 0; ++k) {
      const TargetState sm = target_.state((k + 0.5) * h_);
      const TargetState s1 = target_.state((k + 1) * h_);
      ball_model_.step(h_, s0, sm, s1, w_mean);
      s0 = s1;
    }
    target_state_ = target_.state(0.0);
    wind_offset_.setZero();
    wind_offset_rate_.setZero();
    ball_ = ball_model_.state(target_state_);
    capture_time_ = -1.0;
    was_in_cage_ = false;
    was_colliding_ = false;
    was_tether_ = false;
    was_pole_ = false;
    was_outside_ = !inside_geofence(sc_.arena, vehicle_.state().position);
    ready_ = true;
    update_stats();
    return Result::success();
  }

  /// Advances the world by dt (a whole number of physics ticks, at most kMaxTicksPerStep) with
  /// the command held. outputs() then holds what the sensors delivered during this step.
  Result step(double dt, const Command& cmd) noexcept {
    if (!ready_) return Result::error(Status::NotReady, "sim::World::step before a successful reset");
    const double n_real = dt / h_;
    const long n = std::lround(n_real);
    if (!std::isfinite(dt) || n < 1 || n > static_cast<long>(kMaxTicksPerStep) || std::abs(n_real - n) > 1e-6)
      return Result::error(Status::InvalidInput,
                           "dt: %g s must be a whole number (1..%d) of physics ticks of %g s", dt,
                           static_cast<int>(kMaxTicksPerStep), h_);
    const AttitudeCommand& a = cmd.attitude;
    if (!(std::isfinite(a.roll) && std::isfinite(a.pitch) && std::isfinite(a.yaw_rate) && std::isfinite(a.thrust)))
      return Result::error(Status::InvalidInput, "command.attitude: non-finite roll/pitch/yaw_rate/thrust");
    if (!(std::isfinite(cmd.gimbal.roll) && std::isfinite(cmd.gimbal.elevation) && std::isfinite(cmd.gimbal.yaw)))
      return Result::error(Status::InvalidInput, "command.gimbal: non-finite angle");
    out_.clear();
    out_.t_begin = t_;
    for (long k = 0; k < n; ++k) tick(cmd);
    out_.t_end = t_;
    return Result::success();
  }

  /// Puts the interceptor in the air at `position` with `velocity` and heading `yaw`, level,
  /// at hover thrust (for scenarios that start airborne and for tests). Contacts are evaluated
  /// at the next tick.
  Result set_interceptor_state(const Vec3& position, const Vec3& velocity, double yaw) noexcept {
    if (!ready_) return Result::error(Status::NotReady, "sim::World::set_interceptor_state before reset");
    if (!position.allFinite() || !velocity.allFinite() || !std::isfinite(yaw))
      return Result::error(Status::InvalidInput, "set_interceptor_state: non-finite position/velocity/yaw");
    if (position.z() < 0.0) return Result::error(Status::InvalidInput, "set_interceptor_state: z = %g < 0", position.z());
    vehicle_.reset_flying(position, velocity, yaw);
    return Result::success();
  }

  // ---- truth and configuration -----------------------------------------------------------
  [[nodiscard]] double time() const noexcept { return t_; }
  [[nodiscard]] std::int64_t ticks() const noexcept { return tick_; }
  [[nodiscard]] double physics_dt() const noexcept { return h_; }
  [[nodiscard]] const Scenario& scenario() const noexcept { return sc_; }
  [[nodiscard]] const InterceptorState& interceptor() const noexcept { return vehicle_.state(); }
  [[nodiscard]] const InterceptorModel& interceptor_model() const noexcept { return vehicle_; }
  /// The target's actual state now (planned motion + wind offset).
  [[nodiscard]] const TargetState& target() const noexcept { return target_state_; }
  /// The target's exact PLANNED state at any time (past or future). In calm air (and with
  /// target.wind_gain = 0) this is also its actual state; in wind target() adds the offset
  /// target_wind_offset() of its position loop.
  [[nodiscard]] TargetState target_at(double t) const noexcept { return target_.state(t); }
  /// Actual minus planned target position (wind response) [m].
  [[nodiscard]] const Vec3& target_wind_offset() const noexcept { return wind_offset_; }
  [[nodiscard]] const TargetTrajectory& target_trajectory() const noexcept { return target_; }
  [[nodiscard]] const BallState& ball() const noexcept { return ball_; }
  [[nodiscard]] const StaticVector<Balloon, kMaxBalloons>& balloons() const noexcept { return balloons_; }
  [[nodiscard]] const StepOutput& outputs() const noexcept { return out_; }
  [[nodiscard]] const WorldStats& stats() const noexcept { return stats_; }
  /// Wind at the interceptor and at the ball/target at the last tick (truth).
  [[nodiscard]] const Vec3& wind_at_interceptor() const noexcept { return wind_vehicle_.velocity(); }
  [[nodiscard]] const Vec3& wind_at_ball() const noexcept { return wind_ball_.velocity(); }
  /// The trial's wind field (mean, turbulence, gusts), the same at the interceptor and the ball.
  [[nodiscard]] const WindSettings& wind_field() const noexcept { return wind_vehicle_.settings(); }
  [[nodiscard]] Vec3 gripper_center() const noexcept { return cage_center_world(vehicle_.state(), sc_.gripper); }
  [[nodiscard]] const Gimbal& gimbal() const noexcept { return gimbal_; }
  [[nodiscard]] const CameraIntrinsics& camera() const noexcept { return intrinsics_; }
  [[nodiscard]] Vec3 camera_position() const noexcept {
    const InterceptorState& x = vehicle_.state();
    return x.position + x.rotation * sc_.camera.offset_body;
  }
  [[nodiscard]] const DetectorModel& short_range_detector() const noexcept { return short_; }
  [[nodiscard]] const DetectorModel& long_range_detector() const noexcept { return long_; }
  [[nodiscard]] const SensorSuite& sensors() const noexcept { return sensors_; }
  [[nodiscard]] bool ball_caught() const noexcept { return ball_.captured; }
  /// True when the ball is caught and the interceptor is in the delivery zone.
  [[nodiscard]] bool ball_in_delivery_zone() const noexcept {
    return ball_.captured && in_delivery_zone(sc_.arena, vehicle_.state().position);
  }
  /// The objects the camera could see now (target, ball unless caught, balloons not popped).
  int detectable_objects(std::array<DetectableObject, kMaxObjects>& objs) const noexcept {
    int n = 0;
    objs[n++] = DetectableObject{0, ObjectClass::Uav, target_state_.position, sc_.target.body_radius,
                                 0.5 * sc_.target.body_height};
    if (!ball_.captured) {
      const double r = 0.5 * sc_.ball.diameter;
      objs[n++] = DetectableObject{1, ObjectClass::Ball, ball_.position, r, r};
    }
    for (std::size_t i = 0; i < balloons_.size(); ++i) {
      if (balloons_[i].popped) continue;
      objs[n++] = DetectableObject{2 + static_cast<int>(i), ObjectClass::Balloon, balloons_[i].center,
                                   balloons_[i].radius, balloons_[i].radius};
    }
    return n;
  }

 private:
  Result place_balloons() {
    balloons_.clear();
    const BalloonConfig& c = sc_.balloons;
    Rng rng(make_stream(sc_.seed, Stream::Balloons));
    const int count = c.count_min + static_cast<int>(std::floor(rng.uniform() * (c.count_max - c.count_min + 1)));
    const ArenaConfig& A = sc_.arena;
    int tries = 0;
    while (static_cast<int>(balloons_.size()) < std::min(count, c.count_max) && tries < 20000) {
      ++tries;
      const Vec3 base(rng.uniform(c.border_margin, A.size.x() - c.border_margin),
                      rng.uniform(c.border_margin, A.size.y() - c.border_margin), 0.0);
      if ((base.head<2>() - A.takeoff_pad_center).norm() < c.keepout_radius) continue;
      if ((base.head<2>() - A.delivery_zone_center).norm() < c.keepout_radius) continue;
      bool ok = true;
      for (const Balloon& b : balloons_) ok = ok && (b.pole_base - base).norm() >= c.min_separation;
      if (!ok) continue;
      Balloon b;
      b.pole_base = base;
      b.pole_height = rng.uniform(c.pole_height_min, c.pole_height_max);
      b.radius = 0.5 * c.diameter;
      b.center = base + Vec3(0, 0, b.pole_height + b.radius);
      balloons_.push_back(b);
    }
    if (static_cast<int>(balloons_.size()) < count)
      return Result::error(Status::InvalidInput,
                           "balloons.min_separation: could only place %d of %d balloons (lower the "
                           "separation, keep-out or count)", static_cast<int>(balloons_.size()), count);
    return Result::success();
  }

  void tick(const Command& cmd) noexcept {
    const double t0 = t_;
    const Vec3 w_vehicle = wind_vehicle_.step(h_, vehicle_.state().position, vehicle_.state().velocity);
    vehicle_.tick(cmd.attitude, w_vehicle);
    gimbal_.tick(h_, cmd.gimbal);
    const TargetState s0 = target_state_;
    ++tick_;
    t_ = static_cast<double>(tick_) * h_;
    // Target: planned (exact) motion plus its position loop's response to the wind's departure
    // from the mean (the loop's integrator cancels the mean):
    //   d'' = k (w - w_mean) - 2 wn d' - wn^2 d   (semi-implicit Euler per tick)
    const Vec3 w_target = wind_ball_.step(h_, ball_.captured ? s0.position : ball_.position, s0.velocity);
    const double wn = sc_.target.wind_bandwidth;
    const Vec3 off0 = wind_offset_, off_rate0 = wind_offset_rate_;
    const Vec3 dd0 = sc_.target.wind_gain * (w_target - wind_ball_.settings().mean) - 2.0 * wn * wind_offset_rate_ -
                     wn * wn * wind_offset_;
    wind_offset_rate_ += h_ * dd0;
    wind_offset_ += h_ * wind_offset_rate_;
    TargetState s1 = target_.state(t_);
    s1.position += wind_offset_;
    s1.velocity += wind_offset_rate_;
    s1.acceleration += dd0;
    s1.speed = s1.velocity.norm();
    const InterceptorState& x = vehicle_.state();
    if (!ball_.captured) {
      TargetState sm = target_.state(t0 + 0.5 * h_);
      sm.position += 0.5 * (off0 + wind_offset_);
      sm.velocity += 0.5 * (off_rate0 + wind_offset_rate_);
      sm.acceleration += dd0;
      ball_model_.step(h_, s0, sm, s1, w_target);
      ball_ = ball_model_.state(s1);
    }
    target_state_ = s1;
    Events& ev = out_.events;

    // gripper
    if (!ball_.captured) {
      const bool in_cage = ball_in_cage(ball_.position, x, sc_.gripper);
      if (in_cage && !was_in_cage_) {
        const double vrel = (ball_.velocity - x.velocity).norm();
        if (vrel <= sc_.gripper.max_capture_speed) {
          ball_.captured = true;
          ball_.attached = false;
          capture_time_ = t_;
          stats_.capture_relative_speed = vrel;
          vehicle_.set_extra_mass(sc_.ball.mass);
          ev.ball_captured = true;
        } else {
          ev.capture_rejected = true;
          ++stats_.capture_rejections;
        }
      }
      was_in_cage_ = in_cage;
      const double d = (ball_.position - cage_center_world(x, sc_.gripper)).norm();
      stats_.min_ball_distance = std::min(stats_.min_ball_distance, d);
    }
    if (ball_.captured) {
      ball_.position = cage_center_world(x, sc_.gripper);
      ball_.velocity = x.velocity;
      ball_.attach_point = target_state_.position - Vec3(0, 0, sc_.ball.attach_offset);
      if (stats_.catch_time < 0.0 && t_ + 1e-12 >= capture_time_ + sc_.gripper.laser_delay) {
        stats_.catch_time = t_;
        ev.successful_catch = true;
      }
    }

    // target body and tether
    const InterceptorConfig& ic = sc_.interceptor;
    const double clearance = cylinder_clearance(x.position, ic.hull_radius, ic.hull_height, target_state_.position,
                                                sc_.target.body_radius, sc_.target.body_height);
    stats_.min_target_clearance = std::min(stats_.min_target_clearance, clearance);
    const bool colliding = clearance < 0.0;
    if (colliding) ev.target_collision = true;
    if (colliding && !was_colliding_) ++stats_.target_collisions;
    was_colliding_ = colliding;
    bool tether = false;
    if (!ball_.captured &&
        (x.position - ball_.attach_point).norm() < sc_.ball.tether_length + ic.hull_radius + ic.hull_height)
      tether = tether_hits_hull(ball_.attach_point, ball_.position, x, ic, sc_.gripper);
    if (tether) ev.tether_contact = true;
    if (tether && !was_tether_) ++stats_.tether_contacts;
    was_tether_ = tether;

    // balloons and poles
    bool pole = false;
    for (std::size_t i = 0; i < balloons_.size(); ++i) {
      Balloon& b = balloons_[i];
      if (!b.popped && needles_pop(b, x, ic, sc_.gripper)) {
        b.popped = true;
        b.popped_time = t_;
        ev.balloons_popped.push_back(static_cast<int>(i));
        ++stats_.balloons_popped;
      }
      pole = pole || hull_hits_pole(b, sc_.balloons.pole_radius, x, ic);
    }
    if (pole) ev.pole_collision = true;
    if (pole && !was_pole_) ++stats_.pole_collisions;
    was_pole_ = pole;

    // ground and geofence
    if (vehicle_.touched_down()) {
      ev.ground_contact = true;
      if (vehicle_.touchdown_speed() > ic.crash_speed) {
        ev.hard_landing = true;
        ++stats_.hard_landings;
      }
    }
    const bool outside = !inside_geofence(sc_.arena, x.position);
    if (outside) {
      ev.geofence_violation = true;
      stats_.time_outside_geofence += h_;
      if (!was_outside_) {
        ev.geofence_entry = true;
        ++stats_.geofence_violations;
      }
    }
    was_outside_ = outside;
    update_stats();

    // sensors and camera
    sensors_.sample(tick_, t_, x, out_);
    const bool want_short = short_.due(t_, h_) && cmd.short_range_detector;
    const bool want_long = long_.due(t_, h_) && cmd.long_range_detector;
    if (want_short || want_long) {
      std::array<DetectableObject, kMaxObjects> objs;
      const int n = detectable_objects(objs);
      const Vec3 cam = camera_position();
      if (want_short) short_.capture(t_, gimbal_.rotation(), cam, objs.data(), n);
      if (want_long) long_.capture(t_, gimbal_.rotation(), cam, objs.data(), n);
    }
    short_.deliver(t_, 0.25 * h_, out_.frames);
    long_.deliver(t_, 0.25 * h_, out_.frames);
  }

  void update_stats() noexcept {
    stats_.peak_speed = std::max(stats_.peak_speed, vehicle_.state().velocity.norm());
  }

  Scenario sc_;
  double h_ = 1.0 / 400.0;
  std::int64_t tick_ = 0;
  double t_ = 0.0;
  bool ready_ = false;
  TargetTrajectory target_;
  TargetState target_state_;
  TetheredBall ball_model_;
  BallState ball_;
  StaticVector<Balloon, kMaxBalloons> balloons_;
  WindModel wind_vehicle_, wind_ball_;  ///< one turbulence realization each (same mean, gusts)
  InterceptorModel vehicle_;
  Gimbal gimbal_;
  CameraIntrinsics intrinsics_;
  SensorSuite sensors_;
  DetectorModel short_, long_;
  StepOutput out_;
  WorldStats stats_;
  Vec3 wind_offset_ = Vec3::Zero(), wind_offset_rate_ = Vec3::Zero();
  double capture_time_ = -1.0;
  bool was_in_cage_ = false, was_colliding_ = false, was_tether_ = false, was_pole_ = false, was_outside_ = false;
};

}  // namespace flytrap::sim
