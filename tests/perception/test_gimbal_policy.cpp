#include <gtest/gtest.h>

#include <vector>

#include "flytrap/perception/detector_policy.hpp"
#include "flytrap/perception/gimbal_controller.hpp"

using namespace flytrap::perception;
using flytrap::Status;

TEST(InterleavedDetectorPolicy, WalksThePaperFlowchartFrameByFrame) {
  InterleavedPolicySettings s;
  s.F_t = 3;
  s.D_min = 2;
  s.M_max = 3;
  InterleavedDetectorPolicy p(s);
  struct Step {
    bool short_found;             // outcome of the short-range detector if it runs
    bool exp_long, exp_short;     // expected plan
    PerceptionMode exp_mode_after;
    int exp_con, exp_missed;
  };
  using M = PerceptionMode;
  const std::vector<Step> walk = {
      {false, true, false, M::LongRange, 0, 0},   // 1
      {false, true, false, M::LongRange, 0, 0},   // 2
      {true, true, true, M::LongRange, 1, 0},     // 3: 3 mod 3 == 0 -> short-range runs, found
      {true, true, false, M::LongRange, 1, 0},    // 4: a "found" here is ignored (did not run)
      {false, true, false, M::LongRange, 1, 0},   // 5
      {false, true, true, M::LongRange, 0, 0},    // 6: runs, misses -> NUM_CON_DET reset
      {false, true, false, M::LongRange, 0, 0},   // 7
      {false, true, false, M::LongRange, 0, 0},   // 8
      {true, true, true, M::LongRange, 1, 0},     // 9
      {false, true, false, M::LongRange, 1, 0},   // 10
      {false, true, false, M::LongRange, 1, 0},   // 11
      {true, true, true, M::ShortRange, 2, 0},    // 12: NUM_CON_DET == D_min -> SHORT_RANGE_MODE
      {false, false, true, M::ShortRange, 2, 1},  // 13: short-range every frame, long-range off
      {true, false, true, M::ShortRange, 2, 0},   // 14: detection resets MISSED_FRAMES
      {false, false, true, M::ShortRange, 2, 1},  // 15
      {false, false, true, M::ShortRange, 2, 2},  // 16
      {false, false, true, M::LongRange, 0, 3},   // 17: MISSED_FRAMES == M_max -> LONG_RANGE_MODE
      {true, true, true, M::LongRange, 1, 3},     // 18: 18 mod 3 == 0
  };
  for (std::size_t i = 0; i < walk.size(); ++i) {
    const Step& w = walk[i];
    const FramePlan plan = p.begin_frame();
    EXPECT_EQ(plan.frame, long(i + 1));
    EXPECT_EQ(plan.run_long_range, w.exp_long) << "frame " << i + 1;
    EXPECT_EQ(plan.run_short_range, w.exp_short) << "frame " << i + 1;
    ASSERT_TRUE(p.end_frame(w.short_found).ok());
    EXPECT_EQ(p.mode(), w.exp_mode_after) << "frame " << i + 1;
    EXPECT_EQ(p.num_con_det(), w.exp_con) << "frame " << i + 1;
    EXPECT_EQ(p.missed_frames(), w.exp_missed) << "frame " << i + 1;
  }
  EXPECT_EQ(p.end_frame(true).status, Status::NotReady);  // no open frame
  EXPECT_THROW(InterleavedDetectorPolicy(InterleavedPolicySettings{0, 2, 3}), std::invalid_argument);
}

TEST(InterleavedDetectorPolicy, DefaultsEnterAndLeaveShortRange) {
  InterleavedDetectorPolicy p;  // F_t 5, D_min 2, M_max 5
  int frames_to_short = 0;
  while (p.mode() == PerceptionMode::LongRange) {
    p.begin_frame();
    p.end_frame(true);
    ++frames_to_short;
  }
  EXPECT_EQ(frames_to_short, 10);  // short-range runs at frames 5 and 10
  for (int i = 0; i < 4; ++i) {
    p.begin_frame();
    p.end_frame(false);
    EXPECT_EQ(p.mode(), PerceptionMode::ShortRange);
  }
  p.begin_frame();
  p.end_frame(false);
  EXPECT_EQ(p.mode(), PerceptionMode::LongRange);
}

namespace {
// Target seen at angles (pitch_t, yaw_t) relative to the gimbal's zero: its pixel for gimbal
// angles g (pure pitch / yaw offsets, small-angle-exact along each axis).
Eigen::Vector2d pixel_of(const Camera& c, double pitch_t, double yaw_t, const GimbalAngles& g) {
  return {c.cx() - c.fx() * std::tan(yaw_t - g.yaw), c.cy() + c.fy() * std::tan(pitch_t - g.pitch)};
}
}  // namespace

TEST(GimbalController, LongRangeHoldsTenDegreesUp) {
  GimbalController gc;
  GimbalAngles g{0, deg2rad(20), deg2rad(-30)};
  const double dt = 1.0 / 30;
  for (int k = 0; k < 90; ++k) {
    const GimbalCommand c = gc.step(dt, g, PerceptionMode::LongRange);
    ASSERT_EQ(c.status, Status::Ok);
    EXPECT_LE(std::fabs(c.pitch_rate), gc.settings().max_rate + 1e-12);
    EXPECT_LE(std::fabs(c.yaw_rate), gc.settings().max_rate + 1e-12);
    g.pitch += c.pitch_rate * dt;
    g.yaw += c.yaw_rate * dt;
  }
  EXPECT_NEAR(g.pitch, deg2rad(-10), 1e-3);
  EXPECT_NEAR(g.yaw, 0.0, 1e-3);
}

TEST(GimbalController, ShortRangeCentresTheTarget) {
  const Camera cam;
  GimbalController gc(cam);
  GimbalAngles g{0, deg2rad(-10), 0};
  const double pt = deg2rad(12), yt = deg2rad(-25), dt = 1.0 / 30;
  for (int k = 0; k < 120; ++k) {
    const Eigen::Vector2d px = pixel_of(cam, pt, yt, g);
    const GimbalCommand c = gc.step(dt, g, PerceptionMode::ShortRange, &px);
    ASSERT_EQ(c.status, Status::Ok);
    // Sign check: the rate reduces the image error.
    if (k == 0) {
      EXPECT_GT(c.pitch_rate, 0);  // target below -> look down
      EXPECT_LT(c.yaw_rate, 0);    // target right -> turn right
    }
    g.pitch += c.pitch_rate * dt;
    g.yaw += c.yaw_rate * dt;
  }
  const Eigen::Vector2d px = pixel_of(cam, pt, yt, g);
  EXPECT_LT((px - Eigen::Vector2d(cam.cx(), cam.cy())).norm(), 1.0);
  // No detection: hold.
  const GimbalCommand hold = gc.step(dt, g, PerceptionMode::ShortRange, nullptr);
  EXPECT_EQ(hold.pitch_rate, 0.0);
  EXPECT_EQ(hold.yaw_rate, 0.0);
}

TEST(GimbalController, RateAndAngleLimits) {
  GimbalControllerSettings s;
  s.max_rate = deg2rad(30);
  s.pitch_max = deg2rad(20);
  const Camera cam;
  GimbalController gc(cam, s);
  GimbalAngles g{0, 0, 0};
  const double dt = 0.02;
  bool saw_sat = false;
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector2d px = pixel_of(cam, deg2rad(40), 0.0, g);  // target beyond the pitch limit
    const GimbalCommand c = gc.step(dt, g, PerceptionMode::ShortRange, &px);
    EXPECT_LE(std::fabs(c.pitch_rate), s.max_rate + 1e-12);
    saw_sat |= c.saturated;
    g.pitch += c.pitch_rate * dt;
    EXPECT_LE(g.pitch, s.pitch_max + 1e-12);
  }
  EXPECT_TRUE(saw_sat);
  EXPECT_NEAR(g.pitch, s.pitch_max, 1e-9);
}

TEST(GimbalController, BadInputGivesZeroRates) {
  GimbalController gc;
  const Eigen::Vector2d nanpx(NAN, 3);
  EXPECT_EQ(gc.step(0.0, {}, PerceptionMode::LongRange).status, Status::InvalidInput);
  EXPECT_EQ(gc.step(NAN, {}, PerceptionMode::LongRange).status, Status::InvalidInput);
  EXPECT_EQ(gc.step(0.1, {0, NAN, 0}, PerceptionMode::LongRange).status, Status::InvalidInput);
  const GimbalCommand c = gc.step(0.1, {}, PerceptionMode::ShortRange, &nanpx);
  EXPECT_EQ(c.status, Status::InvalidInput);
  EXPECT_EQ(c.pitch_rate, 0.0);
  EXPECT_EQ(gc.invalid_inputs(), 4);
  GimbalControllerSettings bad;
  bad.long_range_pitch = deg2rad(-60);  // outside the pitch limits
  EXPECT_THROW(GimbalController(Camera(), bad), std::invalid_argument);
}
