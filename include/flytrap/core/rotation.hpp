#pragma once
// Small rotation helpers. Conventions (docs/conventions.md): world ENU, body FLU, Euler ZYX
// (yaw-pitch-roll, intrinsic), R = Rz(yaw) Ry(pitch) Rx(roll) maps body to world; quaternions are
// Hamilton, stored by Eigen as (x, y, z, w) but constructed (w, x, y, z); angles in radians.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

namespace flytrap {

/// Wrap an angle to (-pi, pi].
template <typename Scalar>
Scalar wrap_angle(Scalar a) noexcept {
  using std::floor;
  constexpr Scalar two_pi = Scalar(2) * std::numbers::pi_v<Scalar>;
  constexpr Scalar pi = std::numbers::pi_v<Scalar>;
  Scalar w = a - two_pi * floor((a + pi) / two_pi);  // in [-pi, pi)
  if (w <= -pi) w += two_pi;
  return w;
}

/// Smallest signed difference a - b, in (-pi, pi].
template <typename Scalar>
Scalar angle_difference(Scalar a, Scalar b) noexcept {
  return wrap_angle(a - b);
}

/// Euler angles (ZYX order) packed as (roll, pitch, yaw).
template <typename Scalar>
using EulerZYX = Eigen::Matrix<Scalar, 3, 1>;

/// R = Rz(yaw) * Ry(pitch) * Rx(roll).
template <typename Scalar>
Eigen::Matrix<Scalar, 3, 3> rotation_from_euler(Scalar roll, Scalar pitch, Scalar yaw) noexcept {
  using std::cos;
  using std::sin;
  const Scalar cr = cos(roll), sr = sin(roll), cp = cos(pitch), sp = sin(pitch), cy = cos(yaw),
               sy = sin(yaw);
  Eigen::Matrix<Scalar, 3, 3> R;
  R << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,  //
      sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,   //
      -sp, cp * sr, cp * cr;
  return R;
}

template <typename Scalar>
Eigen::Matrix<Scalar, 3, 3> rotation_from_euler(const EulerZYX<Scalar>& rpy) noexcept {
  return rotation_from_euler(rpy.x(), rpy.y(), rpy.z());
}

/// Inverse of rotation_from_euler. Pitch is returned in [-pi/2, pi/2]; at gimbal lock
/// (|pitch| = pi/2) roll is set to zero and yaw absorbs the remaining rotation.
template <typename Derived>
EulerZYX<typename Derived::Scalar> euler_from_rotation(const Eigen::MatrixBase<Derived>& R) noexcept {
  using Scalar = typename Derived::Scalar;
  using std::atan2;
  using std::sqrt;
  const Scalar s = sqrt(R(0, 0) * R(0, 0) + R(1, 0) * R(1, 0));  // |cos(pitch)|
  const Scalar pitch = atan2(-R(2, 0), s);
  // Near gimbal lock roll is ill-conditioned; recovering yaw from the residual rotation
  // Rz(yaw) = R Rx(roll)^T Ry(pitch)^T keeps the reconstructed rotation exact anyway.
  constexpr Scalar eps = Scalar(64) * Eigen::NumTraits<Scalar>::epsilon();
  const Scalar roll = (s > eps) ? atan2(R(2, 1), R(2, 2)) : Scalar(0);
  const Eigen::Matrix<Scalar, 3, 3> M = R.derived() *
      (Eigen::AngleAxis<Scalar>(pitch, Eigen::Matrix<Scalar, 3, 1>::UnitY()) *
       Eigen::AngleAxis<Scalar>(roll, Eigen::Matrix<Scalar, 3, 1>::UnitX()))
          .toRotationMatrix()
          .transpose();
  const Scalar yaw = atan2(M(1, 0), M(0, 0));
  return {roll, pitch, yaw};
}

/// Quaternion of the same rotation as rotation_from_euler (Hamilton, normalized).
template <typename Scalar>
Eigen::Quaternion<Scalar> quaternion_from_euler(Scalar roll, Scalar pitch, Scalar yaw) noexcept {
  using AA = Eigen::AngleAxis<Scalar>;
  using V = Eigen::Matrix<Scalar, 3, 1>;
  return Eigen::Quaternion<Scalar>(AA(yaw, V::UnitZ()) * AA(pitch, V::UnitY()) *
                                   AA(roll, V::UnitX()));
}

template <typename Scalar>
EulerZYX<Scalar> euler_from_quaternion(const Eigen::Quaternion<Scalar>& q) noexcept {
  return euler_from_rotation(q.normalized().toRotationMatrix());
}

/// Skew-symmetric matrix: skew(a) * b = a x b.
template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 3> skew(const Eigen::MatrixBase<Derived>& a) noexcept {
  Eigen::Matrix<typename Derived::Scalar, 3, 3> S;
  S << 0, -a(2), a(1), a(2), 0, -a(0), -a(1), a(0), 0;
  return S;
}

/// Exponential map so(3) -> unit quaternion, exact and smooth near zero.
template <typename Derived>
Eigen::Quaternion<typename Derived::Scalar> quaternion_exp(const Eigen::MatrixBase<Derived>& w) noexcept {
  using Scalar = typename Derived::Scalar;
  using std::cos;
  using std::sin;
  using std::sqrt;
  const Scalar theta2 = w.squaredNorm();
  const Scalar theta = sqrt(theta2);
  Scalar c, s;  // q = (cos(theta/2), sin(theta/2)/theta * w)
  if (theta < Scalar(1e-4)) {
    c = Scalar(1) - theta2 / Scalar(8);
    s = Scalar(0.5) - theta2 / Scalar(48);
  } else {
    c = cos(theta / 2);
    s = sin(theta / 2) / theta;
  }
  return Eigen::Quaternion<Scalar>(c, s * w(0), s * w(1), s * w(2));
}

}  // namespace flytrap
