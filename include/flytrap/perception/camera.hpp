#pragma once
// Pinhole camera and gimbal kinematics.
//
// Frames. World: ENU, z up. Vehicle body: FLU. Gimbal frame: FLU-like (x along the optical axis,
// y left, z up), oriented by the gimbal angles (roll, pitch, yaw) with the core's ZYX convention
// R = Rz(yaw) Ry(pitch) Rx(roll): positive pitch turns the optical axis DOWN (so the paper's
// "10 degrees up" is pitch = -10 deg), positive yaw turns it LEFT. Camera optical frame: z forward
// (optical axis), x right, y down; pixels (u, v) grow right and down:
//   u = cx + fx X/Z,  v = cy + fy Y/Z,   R_gimbal_optical = [[0,0,1],[-1,0,0],[0,-1,0]].
// The paper's model (Target Position Estimation): F = FOV/2, R = resolution/2, f = R / tan F; the
// default camera is 84 deg horizontal FOV at 1280 x 720 (square pixels, so f = 640 / tan 42 deg).
//
// Usage:
//   flytrap::perception::Camera cam;                          // 84 deg, 1280 x 720
//   Eigen::Vector2d uv;  bool in_front = cam.project(p_cam, uv);
//   flytrap::perception::Pose T_wc = flytrap::perception::camera_pose(p_wb, q_wb, {0, -0.17, 0});
//   Eigen::Vector3d p_world = T_wc * p_cam;

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "flytrap/core/rotation.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::perception {

inline constexpr double deg2rad(double d) noexcept { return d * std::numbers::pi / 180.0; }

/// A rigid transform local -> world: p_world = R p_local + t.
struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  [[nodiscard]] Eigen::Vector3d operator*(const Eigen::Vector3d& p) const noexcept { return R * p + t; }
  [[nodiscard]] Pose inverse() const noexcept { return {R.transpose(), -(R.transpose() * t)}; }
};

class Camera {
 public:
  /// The paper's camera: 84 deg horizontal FOV, 1280 x 720.
  Camera() noexcept : Camera(from_fov(deg2rad(84.0), 1280, 720)) {}

  /// Square pixels, principal point at the image centre: f = (width/2) / tan(hfov/2).
  static Camera from_fov(double hfov, int width, int height) noexcept {
    Camera c(0, 0, 0, 0, width, height);
    const double f = (width / 2.0) / std::tan(hfov / 2.0);
    c.fx_ = c.fy_ = f;
    c.cx_ = width / 2.0;
    c.cy_ = height / 2.0;
    return c;
  }
  static Camera from_intrinsics(double fx, double fy, double cx, double cy, int width,
                                int height) noexcept {
    return Camera(fx, fy, cx, cy, width, height);
  }

  [[nodiscard]] Result validate() const noexcept {
    return first_error({check_positive(fx_, "fx"), check_positive(fy_, "fy"),
                        check_finite(cx_, "cx"), check_finite(cy_, "cy"),
                        check_in_range(width_, 1, 1e5, "width"),
                        check_in_range(height_, 1, 1e5, "height")});
  }

  [[nodiscard]] double fx() const noexcept { return fx_; }
  [[nodiscard]] double fy() const noexcept { return fy_; }
  [[nodiscard]] double cx() const noexcept { return cx_; }
  [[nodiscard]] double cy() const noexcept { return cy_; }
  [[nodiscard]] int width() const noexcept { return width_; }
  [[nodiscard]] int height() const noexcept { return height_; }
  /// Full horizontal / vertical field of view implied by f and the resolution: 2 atan(R / f).
  [[nodiscard]] double hfov() const noexcept { return 2.0 * std::atan(width_ / 2.0 / fx_); }
  [[nodiscard]] double vfov() const noexcept { return 2.0 * std::atan(height_ / 2.0 / fy_); }

  /// Project a camera-frame point; false when it is not in front of the camera (Z <= 0).
  bool project(const Eigen::Vector3d& p, Eigen::Vector2d& uv) const noexcept {
    if (!(p.z() > 1e-12)) return false;
    uv << cx_ + fx_ * p.x() / p.z(), cy_ + fy_ * p.y() / p.z();
    return true;
  }
  /// Unit ray (camera frame) through a pixel.
  [[nodiscard]] Eigen::Vector3d ray(const Eigen::Vector2d& uv) const noexcept {
    return Eigen::Vector3d((uv.x() - cx_) / fx_, (uv.y() - cy_) / fy_, 1.0).normalized();
  }
  /// Inside the image rectangle [0, width] x [0, height], with a tolerance in pixels.
  [[nodiscard]] bool inside(const Eigen::Vector2d& uv, double tol = 0.0) const noexcept {
    return uv.x() >= -tol && uv.x() <= width_ + tol && uv.y() >= -tol && uv.y() <= height_ + tol;
  }

 private:
  Camera(double fx, double fy, double cx, double cy, int w, int h) noexcept
      : fx_(fx), fy_(fy), cx_(cx), cy_(cy), width_(w), height_(h) {}
  double fx_, fy_, cx_, cy_;
  int width_, height_;
};

/// Gimbal angles (rad), ZYX convention of the gimbal frame (see the header comment).
struct GimbalAngles {
  double roll = 0.0;
  double pitch = 0.0;  ///< > 0 looks down
  double yaw = 0.0;    ///< > 0 looks left
};

/// How the gimbal angles are referenced: to the vehicle body, or (a stabilized gimbal like the
/// paper's) roll and pitch to the horizon and yaw to the vehicle heading.
enum class GimbalReference : std::uint8_t { Body, Horizon };

struct GimbalMount {
  Eigen::Vector3d offset_body = Eigen::Vector3d(0.15, 0.0, -0.10);  ///< camera centre, body, m
  GimbalReference reference = GimbalReference::Horizon;
};

/// Rotation gimbal frame (x forward, y left, z up) -> camera optical frame axes.
inline Eigen::Matrix3d gimbal_to_optical() noexcept {
  Eigen::Matrix3d R;  // columns: optical x, y, z expressed in the gimbal frame
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return R;
}

/// Camera (optical frame) pose in the world from the vehicle pose and the gimbal angles.
inline Pose camera_pose(const Eigen::Vector3d& p_wb, const Eigen::Quaterniond& q_wb,
                        const GimbalAngles& g, const GimbalMount& mount = {}) noexcept {
  const Eigen::Matrix3d R_wb = q_wb.normalized().toRotationMatrix();
  const Eigen::Matrix3d R_g = rotation_from_euler(g.roll, g.pitch, g.yaw);
  Eigen::Matrix3d R_wg;
  if (mount.reference == GimbalReference::Body) {
    R_wg = R_wb * R_g;
  } else {
    const double heading = std::atan2(R_wb(1, 0), R_wb(0, 0));
    R_wg = rotation_from_euler(0.0, 0.0, heading) * R_g;
  }
  return {R_wg * gimbal_to_optical(), p_wb + R_wb * mount.offset_body};
}

}  // namespace flytrap::perception
