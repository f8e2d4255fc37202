#pragma once
// The camera on its 3-axis gimbal. Pinhole model, camera frame FLU (x = optical axis, y left,
// z up); pixels u right, v down, origin at the image's top-left corner:
//   p_c = R_wc^T (p - c),   u = cx - fx p_c.y / p_c.x,   v = cy - fy p_c.z / p_c.x,
//   fx = fy = (W / 2) / tan(hfov / 2),  cx = W / 2, cy = H / 2.
// Gimbal: world-stabilized; per axis a first-order servo towards the (clamped) reference whose
// rate is limited:  a' = clamp((a_ref - a) / tau, -rate_max, rate_max) (exact step per tick).
// R_wc = Rz(yaw) Ry(-elevation) Rx(roll).

#include <algorithm>
#include <cmath>

#include "flytrap/core/rotation.hpp"
#include "flytrap/sim/scenario.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::sim {

struct CameraIntrinsics {
  int width = 1280;
  int height = 720;
  double fx = 710.8, fy = 710.8, cx = 640.0, cy = 360.0;

  static CameraIntrinsics from_config(const CameraConfig& c) noexcept {
    CameraIntrinsics k;
    k.width = c.width;
    k.height = c.height;
    k.fx = k.fy = 0.5 * c.width / std::tan(0.5 * c.hfov_deg * 3.14159265358979323846 / 180.0);
    k.cx = 0.5 * c.width;
    k.cy = 0.5 * c.height;
    return k;
  }
  /// Projects a camera-frame point; returns false behind the camera (depth < 0.05 m).
  bool project(const Vec3& pc, Vec2& uv) const noexcept {
    if (pc.x() < 0.05) return false;
    uv = Vec2(cx - fx * pc.y() / pc.x(), cy - fy * pc.z() / pc.x());
    return true;
  }
  [[nodiscard]] bool inside(const Vec2& uv) const noexcept {
    return uv.x() >= 0.0 && uv.y() >= 0.0 && uv.x() < width && uv.y() < height;
  }
};

class Gimbal {
 public:
  void setup(const CameraConfig& cfg) noexcept {
    cfg_ = cfg;
    constexpr double d2r = 3.14159265358979323846 / 180.0;
    rate_max_ = cfg.gimbal_rate_max_deg * d2r;
    el_min_ = cfg.elevation_min_deg * d2r;
    el_max_ = cfg.elevation_max_deg * d2r;
    roll_max_ = cfg.roll_max_deg * d2r;
  }
  void reset(double yaw, double elevation = 0.0) noexcept {
    roll_ = 0.0;
    yaw_ = yaw;
    elevation_ = std::clamp(elevation, el_min_, el_max_);
    update();
  }
  void tick(double h, const GimbalCommand& c) noexcept {
    auto fin = [](double v, double fallback) { return std::isfinite(v) ? v : fallback; };
    const double r_ref = std::clamp(fin(c.roll, roll_), -roll_max_, roll_max_);
    const double e_ref = std::clamp(fin(c.elevation, elevation_), el_min_, el_max_);
    const double y_err = angle_difference(fin(c.yaw, yaw_), yaw_);
    roll_ += move(h, r_ref - roll_);
    elevation_ += move(h, e_ref - elevation_);
    yaw_ = wrap_angle(yaw_ + move(h, y_err));
    update();
  }
  [[nodiscard]] double roll() const noexcept { return roll_; }
  [[nodiscard]] double elevation() const noexcept { return elevation_; }
  [[nodiscard]] double yaw() const noexcept { return yaw_; }
  /// camera FLU -> world
  [[nodiscard]] const Mat3& rotation() const noexcept { return R_; }

 private:
  // exact first-order step (stable for any h / tau), then the slew-rate limit
  [[nodiscard]] double move(double h, double err) const noexcept {
    const double tau = cfg_.gimbal_time_constant;
    const double frac = tau > 0.0 ? 1.0 - std::exp(-h / tau) : 1.0;
    return std::clamp(err * frac, -rate_max_ * h, rate_max_ * h);
  }
  void update() noexcept { R_ = rotation_from_euler(roll_, -elevation_, yaw_); }
  CameraConfig cfg_;
  double rate_max_ = 3.14, el_min_ = -1.57, el_max_ = 0.52, roll_max_ = 0.52;
  double roll_ = 0.0, elevation_ = 0.0, yaw_ = 0.0;
  Mat3 R_ = Mat3::Identity();
};

}  // namespace flytrap::sim
