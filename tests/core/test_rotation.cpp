#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include "flytrap/core/rotation.hpp"
#include "support/eigen_matchers.hpp"

using namespace flytrap;
using flytrap::test::EigenNear;
constexpr double kPi = std::numbers::pi;

TEST(Rotation, WrapAngle) {
  EXPECT_DOUBLE_EQ(wrap_angle(kPi), kPi);
  EXPECT_DOUBLE_EQ(wrap_angle(-kPi), kPi);
  EXPECT_NEAR(wrap_angle(3 * kPi), kPi, 1e-12);
  EXPECT_NEAR(wrap_angle(2 * kPi + 0.1), 0.1, 1e-12);
  EXPECT_NEAR(wrap_angle(-2 * kPi - 0.1), -0.1, 1e-12);
  EXPECT_NEAR(angle_difference(kPi - 0.1, -kPi + 0.1), -0.2, 1e-12);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1e3, 1e3);
  for (int i = 0; i < 1000; ++i) {
    const double a = u(rng), w = wrap_angle(a);
    EXPECT_GT(w, -kPi);
    EXPECT_LE(w, kPi);
    EXPECT_NEAR(std::remainder(a - w, 2 * kPi), 0.0, 1e-9);
  }
}

TEST(Rotation, EulerMatchesElementaryRotations) {
  const double r = 0.3, p = -0.2, y = 1.1;
  const Eigen::Matrix3d expected = (Eigen::AngleAxisd(y, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(p, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(r, Eigen::Vector3d::UnitX())).toRotationMatrix();
  EXPECT_THAT(rotation_from_euler(r, p, y), EigenNear(expected, 1e-15));
  EXPECT_THAT(quaternion_from_euler(r, p, y).toRotationMatrix(), EigenNear(expected, 1e-15));
}

TEST(Rotation, RoundTripRandomAndNearSingular) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> ang(-kPi, kPi), pit(-kPi / 2, kPi / 2);
  for (int i = 0; i < 2000; ++i) {
    double pitch = pit(rng);
    if (i % 4 == 0) pitch = std::copysign(kPi / 2 - std::pow(10.0, -1 - (i % 13)), pitch);  // near lock
    const double roll = ang(rng), yaw = ang(rng);
    const Eigen::Matrix3d R = rotation_from_euler(roll, pitch, yaw);
    // R is a proper rotation
    EXPECT_THAT(R.transpose() * R, EigenNear(Eigen::Matrix3d::Identity(), 1e-14));
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    // angles may differ at gimbal lock, the rotation may not
    const Eigen::Vector3d e = euler_from_rotation(R);
    EXPECT_THAT(rotation_from_euler(e), EigenNear(R, 1e-7));
    if (std::abs(pitch) < 1.5) {
      EXPECT_NEAR(angle_difference(e.x(), roll), 0.0, 1e-12);
      EXPECT_NEAR(e.y(), pitch, 1e-12);
      EXPECT_NEAR(angle_difference(e.z(), yaw), 0.0, 1e-12);
    }
    const Eigen::Quaterniond q = quaternion_from_euler(roll, pitch, yaw);
    EXPECT_NEAR(q.norm(), 1.0, 1e-14);
    EXPECT_THAT(rotation_from_euler(euler_from_quaternion(q)), EigenNear(R, 1e-7));
  }
}

TEST(Rotation, ExactGimbalLock) {
  for (double sign : {1.0, -1.0}) {
    const Eigen::Matrix3d R = rotation_from_euler(0.4, sign * kPi / 2, -0.7);
    const Eigen::Vector3d e = euler_from_rotation(R);
    EXPECT_TRUE(e.allFinite());
    EXPECT_NEAR(e.y(), sign * kPi / 2, 1e-7);
    EXPECT_THAT(rotation_from_euler(e), EigenNear(R, 1e-12));
  }
}

TEST(Rotation, SkewAndExp) {
  const Eigen::Vector3d a(0.1, -2, 3), b(4, 5, -6);
  EXPECT_THAT(skew(a) * b, EigenNear(a.cross(b), 1e-14));
  for (double s : {0.0, 1e-9, 1e-5, 1e-3, 0.5, 3.0}) {
    const Eigen::Vector3d w = s * Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
    const Eigen::Quaterniond q = quaternion_exp(w);
    const Eigen::Quaterniond ref(Eigen::AngleAxisd(w.norm(), w.norm() > 0 ? w.normalized() : Eigen::Vector3d::UnitX()));
    EXPECT_NEAR(q.angularDistance(ref), 0.0, 1e-12) << s;
    EXPECT_NEAR(q.norm(), 1.0, 1e-15);
  }
}
