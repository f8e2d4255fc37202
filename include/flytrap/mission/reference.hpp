#pragma once
// The smooth reference the controller tracks, generated from a guidance `Goal` (a moving point
// g(tau) = p + v tau + a tau^2/2). A critically damped second-order filter with speed and
// acceleration caps pulls the reference state (r, r') onto the goal:
//   r'' = sat_{a_max}( a_g + w^2 (g - r) + 2 w (g' - r') ),   |r'| <= v_max
// so a goal moving at constant velocity is tracked without lag once converged, and a jump in the
// goal (a new state, a new detection) becomes a smooth, bounded manoeuvre. `refresh()` integrates
// the filter over the controller's horizon once per control tick into a table (fixed capacity,
// no allocation); `sample(t)` interpolates it, which makes this a flytrap::nmpc ReferenceTrajectory.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>

#include "flytrap/mission/guidance.hpp"

namespace flytrap::mission {

struct ReferenceSampleM {  // mirrors flytrap::nmpc::ReferenceSample (convertible by field)
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  bool has_yaw = true;
};

class ReferenceGenerator {
 public:
  static constexpr int kMaxPoints = 128;

  /// Restart the filter at the vehicle's state.
  void reset(double t, const Eigen::Vector3d& p, const Eigen::Vector3d& v, double yaw) {
    t0_ = t;
    r_ = p;
    rv_ = v;
    ra_.setZero();
    yaw_ = yaw;
    n_ = 1;
    table_[0] = {p, v, Eigen::Vector3d::Zero(), yaw, true};
    initialised_ = true;
  }
  [[nodiscard]] bool initialised() const { return initialised_; }

  /// Advance the filter by dt towards `goal` (the goal is given at the current time), then
  /// tabulate the horizon [t, t + horizon] at step h.
  void update(double t, double dt, const Goal& goal, double horizon, double h) {
    step(r_, rv_, ra_, goal, -dt, dt);
    yaw_ = goal.yaw;
    t0_ = t;
    h_ = h;
    n_ = std::clamp(static_cast<int>(std::ceil(horizon / h)) + 1, 2, kMaxPoints);
    Eigen::Vector3d p = r_, v = rv_, a = ra_;
    table_[0] = {p, v, a, yaw_, true};
    for (int k = 1; k < n_; ++k) {
      step(p, v, a, goal, (k - 1) * h, h);
      table_[static_cast<std::size_t>(k)] = {p, v, a, yaw_, true};
    }
  }

  /// Interpolated reference at absolute time t (clamped to the table).
  [[nodiscard]] ReferenceSampleM sample(double t) const {
    if (n_ <= 1) return table_[0];
    const double s = std::clamp((t - t0_) / h_, 0.0, static_cast<double>(n_ - 1));
    const int k = std::min(static_cast<int>(s), n_ - 2);
    const double f = s - k;
    const auto& A = table_[static_cast<std::size_t>(k)];
    const auto& B = table_[static_cast<std::size_t>(k + 1)];
    ReferenceSampleM out;
    out.p = (1 - f) * A.p + f * B.p;
    out.v = (1 - f) * A.v + f * B.v;
    out.a = (1 - f) * A.a + f * B.a;
    out.yaw = A.yaw;
    return out;
  }
  [[nodiscard]] const Eigen::Vector3d& position() const { return r_; }
  [[nodiscard]] const Eigen::Vector3d& velocity() const { return rv_; }

 private:
  static void step(Eigen::Vector3d& p, Eigen::Vector3d& v, Eigen::Vector3d& a, const Goal& g,
                   double tau, double dt) {
    Eigen::Vector3d gp = g.position + g.velocity * tau + 0.5 * g.acceleration * tau * tau;
    Eigen::Vector3d gv = g.velocity + g.acceleration * tau;
    Eigen::Vector3d ga = g.acceleration;
    if (g.preview != nullptr && tau > 0.0) g.preview(g.preview_ctx, tau, gp, gv, ga);
    const double w = g.stiffness;
    Eigen::Vector3d acc = ga + w * w * (gp - p) + 2.0 * w * (gv - v);
    const double an = acc.norm();
    if (an > g.max_accel) acc *= g.max_accel / an;
    a = acc;
    const Eigen::Vector3d v0 = v;
    v += acc * dt;
    const double vn = v.norm();
    if (vn > g.max_speed) v *= g.max_speed / vn;
    v.z() = std::clamp(v.z(), -g.max_vertical_speed, g.max_vertical_speed);
    // brake before the box faces: |v towards a face| <= sqrt(2 a_b d)
    const double ab = 0.4 * g.max_accel;
    for (int i = 0; i < 3; ++i) {
      const double dlo = std::max(p[i] - g.box_min[i], 0.0), dhi = std::max(g.box_max[i] - p[i], 0.0);
      v[i] = std::clamp(v[i], -std::sqrt(2 * ab * dlo), std::sqrt(2 * ab * dhi));
    }
    p += 0.5 * (v0 + v) * dt;  // trapezoid: no steady lag behind a constant-velocity goal
    // keep the reference inside the safe box (geofence minus margin, above the floor)
    for (int i = 0; i < 3; ++i) {
      if (p[i] < g.box_min[i]) { p[i] = g.box_min[i]; v[i] = std::max(v[i], 0.0); }
      if (p[i] > g.box_max[i]) { p[i] = g.box_max[i]; v[i] = std::min(v[i], 0.0); }
    }
  }

  std::array<ReferenceSampleM, kMaxPoints> table_{};
  int n_ = 0;
  double t0_ = 0.0, h_ = 0.05;
  Eigen::Vector3d r_ = Eigen::Vector3d::Zero(), rv_ = Eigen::Vector3d::Zero(),
                  ra_ = Eigen::Vector3d::Zero();
  double yaw_ = 0.0;
  bool initialised_ = false;
};

}  // namespace flytrap::mission
