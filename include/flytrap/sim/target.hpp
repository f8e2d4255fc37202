#pragma once
// The target UAV of MBZIRC 2020 Challenge 1: a figure eight in a tilted plane, flown at constant
// speed along the arc (arc-length parametrization) with a speed schedule and small jitter.
//
// Nominal curve in plane coordinates (u along the long axis, w across), half-length a, half-width b:
//   Lemniscate (Bernoulli, stretched):   u = a cos(tau) / (1 + sin^2 tau),
//                                        w = sqrt(2) b sin(2 tau) / (1 + sin^2 tau)   (|w| <= b)
//   ArcsAndLines: circles of radius r = b centred at (+-c, 0), c = a - b, joined by the two lines
//                 through the origin at angles +-beta, sin(beta) = r / c (tangent to both circles);
//                 length 4 c cos(beta) + 2 r (pi + 2 beta).
// World point: p = center + Rz(yaw) Rx(tilt) [u, w, 0]^T + d(t)   (d: path jitter)
// Arc length: s(t) = s0 + S_nom(t) + v_ref sum_k A_k (cos(phi_k) - cos(w_k t + phi_k)) / w_k,
// S_nom the integral of the schedule (speed_fast until duration_fast, a linear ramp over
// speed_ramp_time, then speed_slow). With c(s) the unit-speed curve:
//   v = s' c'(s) + d',   a = s'' c'(s) + s'^2 c''(s) + d''   (exact, analytic derivatives).

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "flytrap/core/status.hpp"
#include "flytrap/sim/random.hpp"
#include "flytrap/sim/scenario.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::sim {

/// A closed planar figure eight, parametrized by arc length s in [0, length()).
class FigureEight {
 public:
  /// Builds the curve; for the lemniscate this tabulates s(tau) (4096 Simpson intervals).
  Result setup(PathShape shape, double a, double b) {
    if (!(std::isfinite(a) && std::isfinite(b) && a > 0 && b > 0))
      return Result::error(Status::InvalidInput, "figure eight: a = %g and b = %g must be > 0", a, b);
    shape_ = shape;
    a_ = a;
    b_ = b;
    if (shape == PathShape::ArcsAndLines) {
      if (!(b < 0.5 * a))
        return Result::error(Status::InvalidInput,
                             "arcs-and-lines: half-width %g must be < half the half-length %g", b, a);
      c_ = a - b;
      beta_ = std::asin(b / c_);
      ell_ = c_ * std::cos(beta_);
      arc_ = b * (kPi + 2.0 * beta_);
      length_ = 4.0 * ell_ + 2.0 * arc_;
      return Result::success();
    }
    table_s_.assign(kTable + 1, 0.0);
    const double h = 2.0 * kPi / kTable;
    for (int i = 0; i < kTable; ++i) {
      const double t0 = i * h;
      table_s_[i + 1] = table_s_[i] + simpson(t0, t0 + h);
    }
    length_ = table_s_[kTable];
    return Result::success();
  }

  [[nodiscard]] double length() const noexcept { return length_; }
  [[nodiscard]] PathShape shape() const noexcept { return shape_; }
  [[nodiscard]] double half_length() const noexcept { return a_; }
  [[nodiscard]] double half_width() const noexcept { return b_; }
  /// Arc length of the crossing point (the centre of the eight).
  [[nodiscard]] double crossing_arc_length() const noexcept {
    return shape_ == PathShape::Lemniscate ? 0.25 * length_ : 0.0;
  }

  /// Point, unit tangent dp/ds and curvature vector d2p/ds2 at arc length s (any real s).
  void evaluate(double s, Vec2& p, Vec2& dp, Vec2& ddp) const noexcept {
    s = std::fmod(s, length_);
    if (s < 0) s += length_;
    if (shape_ == PathShape::ArcsAndLines) return eval_arcs(s, p, dp, ddp);
    const double tau = tau_of_s(s);
    Vec2 d1, d2;
    derivs(tau, p, d1, d2);
    const double n = d1.norm();
    dp = d1 / n;
    ddp = (d2 - d2.dot(dp) * dp) / (n * n);
  }

 private:
  static constexpr double kPi = 3.14159265358979323846;
  static constexpr int kTable = 4096;

  // Lemniscate point and derivatives w.r.t. tau (quotient rule, f = N / D).
  void derivs(double t, Vec2& p, Vec2& d1, Vec2& d2) const noexcept {
    const double st = std::sin(t), ct = std::cos(t), s2 = std::sin(2 * t), c2 = std::cos(2 * t);
    const double D = 1.0 + st * st, Dp = s2, Dpp = 2.0 * c2;
    auto q = [&](double N, double Np, double Npp, double& f, double& f1, double& f2) {
      f = N / D;
      f1 = (Np * D - N * Dp) / (D * D);
      f2 = (Npp * D - N * Dpp) / (D * D) - 2.0 * Dp * (Np * D - N * Dp) / (D * D * D);
    };
    const double r2 = std::sqrt(2.0) * b_;
    q(a_ * ct, -a_ * st, -a_ * ct, p.x(), d1.x(), d2.x());
    q(r2 * s2, 2.0 * r2 * c2, -4.0 * r2 * s2, p.y(), d1.y(), d2.y());
  }
  [[nodiscard]] double speed_tau(double t) const noexcept {
    Vec2 p, d1, d2;
    derivs(t, p, d1, d2);
    return d1.norm();
  }
  [[nodiscard]] double simpson(double t0, double t1) const noexcept {
    return (t1 - t0) / 6.0 * (speed_tau(t0) + 4.0 * speed_tau(0.5 * (t0 + t1)) + speed_tau(t1));
  }
  [[nodiscard]] double tau_of_s(double s) const noexcept {
    const auto it = std::upper_bound(table_s_.begin(), table_s_.end(), s);
    int i = static_cast<int>(it - table_s_.begin()) - 1;
    i = std::clamp(i, 0, kTable - 1);
    const double h = 2.0 * kPi / kTable;
    const double t0 = i * h;
    const double ds = table_s_[i + 1] - table_s_[i];
    double t = t0 + h * (s - table_s_[i]) / ds;
    for (int k = 0; k < 2; ++k) {  // Newton on s(t) - s with Simpson on [t0, t]
      const double f = table_s_[i] + simpson(t0, t) - s;
      t -= f / speed_tau(t);
    }
    return t;
  }
  void eval_arcs(double s, Vec2& p, Vec2& dp, Vec2& ddp) const noexcept {
    const double cb = std::cos(beta_), sb = std::sin(beta_), r = b_;
    // 1: origin -> P1 along (cb, sb); 2: right circle clockwise; 3: P2 -> P3 along (-cb, sb);
    // 4: left circle counter-clockwise; 5: back to the origin along (cb, sb).
    if (s < ell_) {
      dp = {cb, sb};
      p = s * dp;
      ddp.setZero();
      return;
    }
    s -= ell_;
    if (s < arc_) {
      const double th = 0.5 * kPi + beta_ - s / r;
      p = {c_ + r * std::cos(th), r * std::sin(th)};
      dp = {std::sin(th), -std::cos(th)};
      ddp = {-std::cos(th) / r, -std::sin(th) / r};
      return;
    }
    s -= arc_;
    if (s < 2.0 * ell_) {
      dp = {-cb, sb};
      p = Vec2(ell_ * cb, -ell_ * sb) + s * dp;
      ddp.setZero();
      return;
    }
    s -= 2.0 * ell_;
    if (s < arc_) {
      const double th = 0.5 * kPi - beta_ + s / r;
      p = {-c_ + r * std::cos(th), r * std::sin(th)};
      dp = {-std::sin(th), std::cos(th)};
      ddp = {-std::cos(th) / r, -std::sin(th) / r};
      return;
    }
    s -= arc_;
    dp = {cb, sb};
    p = Vec2(-ell_ * cb, -ell_ * sb) + s * dp;
    ddp.setZero();
  }

  PathShape shape_ = PathShape::Lemniscate;
  double a_ = 1.0, b_ = 0.5, c_ = 0.5, beta_ = 0.0, ell_ = 0.0, arc_ = 0.0, length_ = 0.0;
  std::vector<double> table_s_;
};

/// The realized (drawn) layout of the target's path.
struct TargetLayout {
  PathShape shape = PathShape::Lemniscate;
  double coverage = 0.8;
  double half_length = 40.0;  ///< a [m]
  double half_width = 16.0;   ///< b, in the tilted plane [m]
  double tilt = 0.0;          ///< [rad], roll of the plane about its long axis
  double yaw = 0.0;           ///< [rad]
  Vec3 center = Vec3(50.0, 20.0, 11.0);
  double start_arc_length = 0.0;  ///< s0 [m]
  // Jitter: speed sum_k A_k sin(w_k t + phi_k) (times v_ref), path per axis sum_j B sin(...).
  std::array<double, 3> speed_amp{}, speed_omega{}, speed_phase{};
  std::array<Vec3, 2> path_amp{Vec3::Zero(), Vec3::Zero()};
  std::array<Vec3, 2> path_omega{Vec3::Ones(), Vec3::Ones()};
  std::array<Vec3, 2> path_phase{Vec3::Zero(), Vec3::Zero()};
};

/// The target UAV's trajectory: exact state at any time.
class TargetTrajectory {
 public:
  /// Draws a layout from `rng_layout` (coverage, tilt, yaw, centre, start phase) and the jitter
  /// from `rng_jitter`, then builds the path.
  Result setup(const TargetConfig& cfg, const ArenaConfig& arena, Rng& rng_layout, Rng& rng_jitter) {
    constexpr double d2r = 3.14159265358979323846 / 180.0;
    TargetLayout L;
    L.shape = cfg.shape;
    L.coverage = cfg.coverage + rng_layout.uniform(-cfg.coverage_jitter, cfg.coverage_jitter);
    L.tilt = rng_layout.uniform(-cfg.tilt_max_deg, cfg.tilt_max_deg) * d2r;
    L.yaw = rng_layout.uniform(-cfg.yaw_max_deg, cfg.yaw_max_deg) * d2r;
    L.half_length = 0.5 * L.coverage * arena.size.x();
    L.half_width = 0.5 * L.coverage * arena.size.y() / std::cos(L.tilt);
    L.center = Vec3(0.5 * arena.size.x() + rng_layout.uniform(-cfg.center_offset_max.x(), cfg.center_offset_max.x()),
                    0.5 * arena.size.y() + rng_layout.uniform(-cfg.center_offset_max.y(), cfg.center_offset_max.y()),
                    cfg.center_altitude + rng_layout.uniform(-cfg.center_altitude_jitter, cfg.center_altitude_jitter));
    const double u_phase = rng_layout.uniform();
    const double two_pi = 6.283185307179586;
    for (int k = 0; k < 3; ++k) {
      L.speed_amp[k] = cfg.speed_jitter / 3.0;
      L.speed_omega[k] = two_pi / rng_jitter.uniform(cfg.jitter_period_min, cfg.jitter_period_max);
      L.speed_phase[k] = rng_jitter.uniform(0.0, two_pi);
    }
    for (int j = 0; j < 2; ++j)
      for (int ax = 0; ax < 3; ++ax) {
        L.path_amp[j][ax] = 0.5 * cfg.path_jitter;
        L.path_omega[j][ax] = two_pi / rng_jitter.uniform(cfg.jitter_period_min, cfg.jitter_period_max);
        L.path_phase[j][ax] = rng_jitter.uniform(0.0, two_pi);
      }
    // Yaw mixes the eight's length into the arena's width: rescale a and b (fixed point, a few
    // iterations) until the world-frame bounding box covers exactly `coverage` of each side.
    Result r;
    for (int it = 0; it < 5; ++it) {
      r = setup(cfg, L);
      if (!r) return r;
      Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
      for (int i = 0; i < 2000; ++i) {
        const Vec3 p = nominal_point(path_.length() * i / 2000.0);
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
      L.half_length *= L.coverage * arena.size.x() / (hi.x() - lo.x());
      L.half_width *= L.coverage * arena.size.y() / (hi.y() - lo.y());
    }
    r = setup(cfg, L);
    if (!r) return r;
    layout_.start_arc_length = cfg.random_start_phase ? u_phase * path_.length() : path_.crossing_arc_length();
    return Result::success();
  }

  /// Uses a given layout (the schedule comes from cfg).
  Result setup(const TargetConfig& cfg, const TargetLayout& layout) {
    cfg_ = cfg;
    layout_ = layout;
    Result r = path_.setup(layout.shape, layout.half_length, layout.half_width);
    if (!r) return r;
    const double ct = std::cos(layout.tilt), st = std::sin(layout.tilt);
    const double cy = std::cos(layout.yaw), sy = std::sin(layout.yaw);
    // Columns: world directions of the plane's u and w axes (Rz(yaw) Rx(tilt)).
    axes_.col(0) = Vec3(cy, sy, 0.0);
    axes_.col(1) = Vec3(-sy * ct, cy * ct, st);
    v_ref_ = std::max(cfg.speed_fast, cfg.speed_slow);
    return Result::success();
  }

  [[nodiscard]] const TargetLayout& layout() const noexcept { return layout_; }
  [[nodiscard]] const FigureEight& path() const noexcept { return path_; }
  [[nodiscard]] const TargetConfig& config() const noexcept { return cfg_; }

  /// Nominal (jitter-free) speed schedule v_nom(t) and its integral S_nom(t).
  [[nodiscard]] double nominal_speed(double t) const noexcept {
    const double v1 = cfg_.speed_fast, v2 = cfg_.speed_slow, T1 = cfg_.duration_fast, Tr = cfg_.speed_ramp_time;
    if (t <= T1) return v1;
    if (t <= T1 + Tr) return v1 + (v2 - v1) * (t - T1) / Tr;
    return v2;
  }
  [[nodiscard]] double nominal_distance(double t) const noexcept {
    const double v1 = cfg_.speed_fast, v2 = cfg_.speed_slow, T1 = cfg_.duration_fast, Tr = cfg_.speed_ramp_time;
    if (t <= T1) return v1 * t;
    if (t <= T1 + Tr) {
      const double x = t - T1;
      return v1 * T1 + v1 * x + 0.5 * (v2 - v1) * x * x / Tr;
    }
    return v1 * T1 + 0.5 * (v1 + v2) * Tr + v2 * (t - T1 - Tr);
  }

  /// A point of the nominal path (no jitter) at arc length s: for plots and coverage checks.
  [[nodiscard]] Vec3 nominal_point(double s) const noexcept {
    Vec2 p, d1, d2;
    path_.evaluate(s, p, d1, d2);
    return layout_.center + axes_ * p;
  }

  /// Exact state at time t (any t, also negative: the schedule's first speed extends back).
  [[nodiscard]] TargetState state(double t) const noexcept {
    const TargetLayout& L = layout_;
    double s = L.start_arc_length + nominal_distance(t);
    double sd = nominal_speed(t);
    double sdd = 0.0;
    if (t > cfg_.duration_fast && t < cfg_.duration_fast + cfg_.speed_ramp_time)
      sdd = (cfg_.speed_slow - cfg_.speed_fast) / cfg_.speed_ramp_time;
    for (int k = 0; k < 3; ++k) {
      const double w = L.speed_omega[k], ph = L.speed_phase[k], A = L.speed_amp[k] * v_ref_;
      s += A * (std::cos(ph) - std::cos(w * t + ph)) / w;
      sd += A * std::sin(w * t + ph);
      sdd += A * w * std::cos(w * t + ph);
    }
    sd = std::max(sd, 0.0);
    Vec2 p, d1, d2;
    path_.evaluate(s, p, d1, d2);
    TargetState out;
    out.t = t;
    out.arc_length = s - L.start_arc_length;
    out.position = L.center + axes_ * p;
    out.velocity = axes_ * (sd * d1);
    out.acceleration = axes_ * (sdd * d1 + sd * sd * d2);
    for (int j = 0; j < 2; ++j)
      for (int ax = 0; ax < 3; ++ax) {
        const double B = L.path_amp[j][ax], w = L.path_omega[j][ax], arg = w * t + L.path_phase[j][ax];
        out.position[ax] += B * std::sin(arg);
        out.velocity[ax] += B * w * std::cos(arg);
        out.acceleration[ax] -= B * w * w * std::sin(arg);
      }
    out.speed = out.velocity.norm();
    return out;
  }

 private:
  TargetConfig cfg_;
  TargetLayout layout_;
  FigureEight path_;
  Eigen::Matrix<double, 3, 2> axes_ = Eigen::Matrix<double, 3, 2>::Zero();
  double v_ref_ = 8.0;
};

}  // namespace flytrap::sim
