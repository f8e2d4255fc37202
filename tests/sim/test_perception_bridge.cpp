// The sim's camera model and perception's agree: same pixel for the same world point.
#include <gtest/gtest.h>

#include "flytrap/sim/perception_bridge.hpp"
#include "flytrap/sim/world.hpp"

using namespace flytrap;
using namespace flytrap::sim;

TEST(SimPerceptionBridge, ProjectionsAgree) {
  Scenario sc;
  World w;
  ASSERT_TRUE(w.reset(sc));
  const CameraIntrinsics k = w.camera();
  const perception::Camera cam = to_perception(k);
  Rng rng(make_stream(4, Stream::Calibration));
  int checked = 0;
  for (int i = 0; i < 200; ++i) {
    DetectionFrame f;
    f.camera_rotation = rotation_from_euler(rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 0.5), rng.uniform(-3.0, 3.0));
    f.camera_position = Vec3(rng.uniform(0, 100), rng.uniform(0, 40), rng.uniform(0, 20));
    const Vec3 p = f.camera_position + f.camera_rotation * Vec3(rng.uniform(1, 30), rng.uniform(-10, 10), rng.uniform(-6, 6));
    Vec2 uv_sim, uv_per;
    ASSERT_TRUE(k.project(f.camera_rotation.transpose() * (p - f.camera_position), uv_sim));
    const perception::Pose T = optical_pose(f);
    ASSERT_TRUE(cam.project(T.inverse() * p, uv_per));
    EXPECT_LT((uv_sim - uv_per).norm(), 1e-9);
    ++checked;
  }
  EXPECT_EQ(checked, 200);
  Detection d;
  d.object_class = ObjectClass::Ball;
  d.box = Vec4(10, 20, 30, 50);
  d.confidence = 0.7;
  const perception::Detection pd = to_perception_box(d, 3.5);
  EXPECT_EQ(pd.cls, perception::ObjectClass::Ball);
  EXPECT_EQ(pd.box.width(), 20.0);
  EXPECT_EQ(pd.stamp.sec, 3.5);
  EXPECT_EQ(pd.box.center(), Vec2(20, 35));
}
