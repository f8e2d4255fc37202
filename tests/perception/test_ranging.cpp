#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <random>
#include <vector>

#include "flytrap/perception/box_ranging.hpp"

using namespace flytrap::perception;
using flytrap::Stamp;
using flytrap::Status;

namespace {

BoundingBox true_box(const Camera& cam, const Eigen::Vector3d& c, const Eigen::Vector2d& size) {
  Eigen::Vector2d a = Eigen::Vector2d::Zero(), b = Eigen::Vector2d::Zero();
  cam.project(c + Eigen::Vector3d(-size.x() / 2, -size.y() / 2, 0), a);
  cam.project(c + Eigen::Vector3d(size.x() / 2, size.y() / 2, 0), b);
  return {a.x(), a.y(), b.x(), b.y()};
}

BoundingBox noisy(const BoundingBox& b, double k, std::mt19937& rng) {
  std::normal_distribution<double> N(0, 1);
  const double s = k * std::sqrt(b.area());
  BoundingBox o{b.x_min + s * N(rng), b.y_min + s * N(rng), b.x_max + s * N(rng), b.y_max + s * N(rng)};
  if (o.x_max <= o.x_min + 1) o.x_max = o.x_min + 1;
  if (o.y_max <= o.y_min + 1) o.y_max = o.y_min + 1;
  return o;
}

/// Scale fraction k giving mean IOU `target` (the paper's short-range detector: 0.573).
double calibrate_noise(double target) {
  const BoundingBox b{600, 300, 700, 350};
  double lo = 0.0, hi = 1.0;
  for (int it = 0; it < 30; ++it) {
    const double k = 0.5 * (lo + hi);
    std::mt19937 rng(1234);
    double m = 0;
    const int n = 4000;
    for (int i = 0; i < n; ++i) m += iou(b, noisy(b, k, rng)) / n;
    (m > target ? lo : hi) = k;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

TEST(Camera, PaperIntrinsicsAndProjection) {
  const Camera cam;
  EXPECT_EQ(cam.width(), 1280);
  EXPECT_EQ(cam.height(), 720);
  EXPECT_NEAR(cam.fx(), 640.0 / std::tan(deg2rad(42.0)), 1e-9);  // f = R / tan F
  EXPECT_NEAR(cam.hfov(), deg2rad(84.0), 1e-12);
  Eigen::Vector2d uv;
  ASSERT_TRUE(cam.project({1, -0.5, 4}, uv));
  EXPECT_LT((cam.ray(uv) - Eigen::Vector3d(1, -0.5, 4).normalized()).norm(), 1e-12);
  EXPECT_FALSE(cam.project({0, 0, -1}, uv));
  const Camera k = Camera::from_intrinsics(700, 710, 630, 350, 1280, 720);
  EXPECT_TRUE(k.validate().ok());
  EXPECT_FALSE(Camera::from_intrinsics(-1, 710, 630, 350, 1280, 720).validate().ok());
}

TEST(Camera, GimbalKinematicsFrames) {
  const Eigen::Quaterniond I = Eigen::Quaterniond::Identity();
  GimbalMount mount;
  mount.offset_body.setZero();
  // Level vehicle, zero gimbal: optical z = world x (forward), x = -world y (right), y = -world z.
  Pose T = camera_pose(Eigen::Vector3d(1, 2, 3), I, {}, mount);
  EXPECT_LT((T.R.col(2) - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  EXPECT_LT((T.R.col(0) + Eigen::Vector3d::UnitY()).norm(), 1e-12);
  EXPECT_LT((T.R.col(1) + Eigen::Vector3d::UnitZ()).norm(), 1e-12);
  EXPECT_LT((T.t - Eigen::Vector3d(1, 2, 3)).norm(), 1e-12);
  // 10 deg up (pitch = -10 deg): the optical axis rises.
  T = camera_pose(Eigen::Vector3d::Zero(), I, {0, deg2rad(-10), 0}, mount);
  EXPECT_NEAR(T.R.col(2).z(), std::sin(deg2rad(10)), 1e-12);
  // Positive gimbal yaw looks left (+y world for a level vehicle facing +x).
  T = camera_pose(Eigen::Vector3d::Zero(), I, {0, 0, deg2rad(30)}, mount);
  EXPECT_GT(T.R.col(2).y(), 0.49);
  // Horizon-stabilized: vehicle roll and pitch do not move the camera; yaw does.
  const Eigen::Quaterniond q = flytrap::quaternion_from_euler(0.3, -0.2, 0.5);
  const Pose A = camera_pose(Eigen::Vector3d::Zero(), q, {0, 0.1, 0}, mount);
  const Pose B = camera_pose(Eigen::Vector3d::Zero(), flytrap::quaternion_from_euler(0.0, 0.0, 0.5), {0, 0.1, 0}, mount);
  EXPECT_LT((A.R - B.R).norm(), 1e-12);
  mount.reference = GimbalReference::Body;
  const Pose C = camera_pose(Eigen::Vector3d::Zero(), q, {0, 0, 0}, mount);
  EXPECT_LT((C.R.col(2) - q.toRotationMatrix().col(0)).norm(), 1e-12);
  // Round trip: world point -> camera -> pixel -> ray -> world direction.
  const Pose Tw = camera_pose(Eigen::Vector3d(0, 0, 2), q, {0.05, -0.1, 0.2});
  const Eigen::Vector3d pw(8, 3, 4);
  const Eigen::Vector3d pc = Tw.inverse() * pw;
  Eigen::Vector2d uv;
  ASSERT_TRUE(Camera().project(pc, uv));
  EXPECT_LT((Tw.R * Camera().ray(uv) - (pw - Tw.t).normalized()).norm(), 1e-12);
}

TEST(Ranging, PaperEquationsExactOnAxis) {
  const Camera cam;
  // gamma = atan(x tan F / R) equals atan(x / f).
  const TrigRange r0 = trig_range(cam, {cam.cx() - 100, cam.cy() - 50, cam.cx() + 100, cam.cy() + 50}, {1, 0.5});
  EXPECT_NEAR(r0.beta_x / 2, std::atan(100 / cam.fx()), 1e-14);
  for (double Z : {2.0, 5.0, 10.0, 20.0}) {
    const Eigen::Vector2d size(0.65, 0.3);
    const TrigRange r = trig_range(cam, true_box(cam, {0, 0, Z}, size), size);
    EXPECT_NEAR(r.d_width, Z, 1e-9);
    EXPECT_NEAR(r.d_height, Z, 1e-9);
    EXPECT_LT((r.position - Eigen::Vector3d(0, 0, Z)).norm(), 1e-9);
  }
  // Off axis the paper's per-axis angles are an approximation: a few percent at the image edge.
  const Eigen::Vector2d size(0.65, 0.3);
  const Eigen::Vector3d c(6, 2.5, 10);
  const TrigRange r = trig_range(cam, true_box(cam, c, size), size);
  EXPECT_LT((r.position - c).norm() / c.norm(), 0.05);
}

TEST(Ranging, ErrorStatisticsVersusDistanceWithPaperDetectorNoise) {
  const double k = calibrate_noise(0.573);
  std::printf("edge noise scale fraction for mean IOU 0.573: k = %.4f\n", k);
  EXPECT_GT(k, 0.02);
  EXPECT_LT(k, 0.4);
  const Camera cam;
  LocalizerSettings s;
  s.noise.sigma_px = 0.0;
  s.noise.scale_fraction = k;
  const TargetLocalizer loc(cam, s);
  std::printf("  class   dist | trig: bias   std   (pred med) | epnp std | fused: bias  std | IOU\n");
  for (ObjectClass cls : {ObjectClass::Uav, ObjectClass::Ball}) {
    const Eigen::Vector2d size = s.sizes.of(cls);
    for (double d : {3.0, 6.0, 10.0, 15.0, 20.0}) {
      const Eigen::Vector3d c(0.1 * d, -0.05 * d, d);
      const BoundingBox tb = true_box(cam, c, size);
      std::mt19937 rng(99 + int(d));
      const int n = 1500;
      // Heavy tails (a box edge noise of ~17 % of the object scale makes thin boxes collapse), so
      // the statistics are robust: median error (bias) and 1.4826 * MAD (sigma).
      std::vector<double> et, ee, ef;
      std::vector<double> preds;
      double miou = 0;
      for (int i = 0; i < n; ++i) {
        const BoundingBox b = noisy(tb, k, rng);
        miou += iou(tb, b) / n;
        const PositionEstimate t = loc.trigonometry(b, size), e = loc.epnp(b, size), f = loc.fused(b, size);
        ASSERT_TRUE(t && e && f);
        et.push_back(t.position.norm() - c.norm());
        ee.push_back(e.position.norm() - c.norm());
        ef.push_back(f.position.norm() - c.norm());
        const Eigen::Vector3d u = t.position.normalized();
        preds.push_back(std::sqrt(u.dot(t.covariance * u)));
      }
      auto median = [](std::vector<double> v) {
        std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
        return v[v.size() / 2];
      };
      auto robust_sigma = [&](const std::vector<double>& v) {
        const double m = median(v);
        std::vector<double> d;
        for (double x : v) d.push_back(std::fabs(x - m));
        return 1.4826 * median(d);
      };
      const double pred = median(preds);  // typical predicted sigma
      const double bt = median(et), st = robust_sigma(et), se = robust_sigma(ee), bf = median(ef),
                   sf = robust_sigma(ef);
      std::printf("  %-7s %4.0f | %6.2f %6.2f (%6.2f) | %6.2f   | %6.2f %6.2f | %.3f\n",
                  std::string(to_string(cls)).c_str(), d, bt, st, pred, se, bf, sf, miou);
      EXPECT_NEAR(miou, 0.573, 0.035);
      // Range error grows about linearly with distance (relative sigma roughly constant).
      EXPECT_LT(st / d, 0.6);
      EXPECT_GT(st / d, 0.05);
      // The first-order covariance predicts the (robust) spread within a factor of 2.
      EXPECT_LT(pred / st, 2.0);
      EXPECT_GT(pred / st, 0.5);
      if (cls == ObjectClass::Uav) {
        EXPECT_LT(sf, 0.9 * st) << "fusion must reduce the spread for the elongated UAV";
      } else {
        EXPECT_LT(sf, 1.05 * st);  // a round object: both methods see the same information
      }
    }
  }
}

TEST(Ranging, LocalizerWorldFrameAndLongRange) {
  const Camera cam;
  TargetLocalizer loc(cam);
  const Eigen::Quaterniond q = flytrap::quaternion_from_euler(0.05, -0.1, 0.7);
  const Pose T = camera_pose(Eigen::Vector3d(10, 5, 3), q, {0, deg2rad(-10), 0});
  const Eigen::Vector3d pc(0.5, -0.3, 8);
  const Eigen::Vector2d size = loc.settings().sizes.of(ObjectClass::Ball);
  Detection d{Stamp(1.0), ObjectClass::Ball, 0.9, true_box(cam, pc, size)};
  TargetMeasurement m;
  ASSERT_TRUE(loc.localize(d, T, m));
  EXPECT_LT((m.position - T * pc).norm(), 0.02 * pc.norm());
  EXPECT_EQ(m.method, RangingMethod::Fused);
  EXPECT_TRUE(Eigen::LLT<Eigen::Matrix3d>(m.covariance).info() == Eigen::Success);
  // Long range: bearing at the assumed distance.
  Eigen::Vector2d uv;
  cam.project(pc, uv);
  PointDetection p{Stamp(1.1), ObjectClass::Uav, 0.7, uv};
  ASSERT_TRUE(loc.localize(p, T, m));
  EXPECT_NEAR(m.range, loc.settings().long_range_distance, 1e-9);
  EXPECT_LT(((m.position - T.t).normalized() - T.R * pc.normalized()).norm(), 1e-12);
  EXPECT_EQ(m.method, RangingMethod::LongRangeBearing);
  EXPECT_EQ(loc.stats().accepted, 2);
}

TEST(Ranging, BadDetectionsRejectedAndCounted) {
  const Camera cam;
  TargetLocalizer loc(cam);
  const Pose T;
  TargetMeasurement m;
  m.position.setConstant(7);
  auto st = [&](Detection d) { return loc.localize(d, T, m).status; };
  EXPECT_EQ(st({Stamp(NAN), ObjectClass::Ball, 0.5, {10, 10, 20, 20}}), Status::InvalidInput);
  EXPECT_EQ(st({Stamp(1), ObjectClass::Ball, 0.5, {10, 10, 10, 20}}), Status::InvalidInput);    // zero width
  EXPECT_EQ(st({Stamp(1), ObjectClass::Ball, 0.5, {30, 10, 20, 20}}), Status::InvalidInput);    // negative
  EXPECT_EQ(st({Stamp(1), ObjectClass::Ball, 0.5, {1270, 10, 1300, 20}}), Status::InvalidInput); // outside
  EXPECT_EQ(st({Stamp(1), ObjectClass::Ball, 0.5, {-50, -40, -20, -10}}), Status::InvalidInput);
  EXPECT_EQ(st({Stamp(1), ObjectClass::Ball, 0.5, {NAN, 10, 20, 20}}), Status::InvalidInput);
  EXPECT_EQ(st({Stamp(1), static_cast<ObjectClass>(7), 0.5, {10, 10, 20, 20}}), Status::InvalidInput);
  EXPECT_EQ(st({Stamp(1), ObjectClass::Ball, 1.5, {10, 10, 20, 20}}), Status::InvalidInput);
  PointDetection p{Stamp(1), ObjectClass::Uav, 0.5, {2000, 10}};
  EXPECT_EQ(loc.localize(p, T, m).status, Status::InvalidInput);
  Pose bad;
  bad.t.x() = NAN;
  EXPECT_EQ(loc.localize(Detection{Stamp(1), ObjectClass::Ball, 0.5, {10, 10, 20, 20}}, bad, m).status,
            Status::InvalidInput);
  EXPECT_EQ(loc.stats().invalid, 10);
  EXPECT_EQ(loc.stats().accepted, 0);
  EXPECT_EQ(m.position, Eigen::Vector3d::Constant(7));  // untouched
  ObjectClass c;
  EXPECT_TRUE(parse_object_class(" Balloon", c).ok());
  EXPECT_EQ(c, ObjectClass::Balloon);
  EXPECT_TRUE(parse_object_class("drone", c).ok());
  EXPECT_EQ(c, ObjectClass::Uav);
  EXPECT_TRUE(parse_object_class("1", c).ok());
  EXPECT_EQ(c, ObjectClass::Ball);
  EXPECT_EQ(parse_object_class("person", c).status, Status::InvalidInput);
  EXPECT_EQ(parse_object_class("3", c).status, Status::InvalidInput);
  LocalizerSettings s;
  s.min_confidence = 0.6;
  TargetLocalizer l2(cam, s);
  EXPECT_EQ(l2.localize(Detection{Stamp(1), ObjectClass::Ball, 0.5, {600, 300, 640, 340}}, T, m).status,
            Status::Rejected);
  EXPECT_EQ(l2.stats().low_confidence, 1);
}
