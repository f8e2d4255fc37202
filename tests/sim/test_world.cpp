// The assembled world: determinism, no allocation in step, gripper capture / rejection, laser,
// collisions with the target body and the tether, balloons, geofence, bad input.
#include <gtest/gtest.h>

#include <cstring>

#include "flytrap/sim/world.hpp"
#include "support/alloc_guard.hpp"

using namespace flytrap;
using namespace flytrap::sim;

namespace {
// A simple open-loop flight: climb, then lean forward while yawing; gimbal sweeping.
Command scripted(double t) {
  Command c;
  c.attitude.thrust = t < 2.0 ? 4.8 * 9.81 * 1.3 : 4.8 * 9.81 * 1.02;
  c.attitude.pitch = t > 3.0 ? 0.1 : 0.0;
  c.attitude.roll = t > 5.0 ? -0.05 : 0.0;
  c.attitude.yaw_rate = 0.2;
  c.gimbal.elevation = 0.17;
  c.gimbal.yaw = 0.5 * t;
  return c;
}

void expect_bits_equal(const Vec3& a, const Vec3& b) { EXPECT_EQ(std::memcmp(a.data(), b.data(), sizeof(double) * 3), 0); }

Scenario windy(std::uint64_t seed) {
  Scenario sc;
  sc.seed = seed;
  sc.wind.preset = WindPreset::Moderate;
  return sc;
}

// Teleports the interceptor so that its cage centre sits at `p` (level, heading 0).
void put_cage_at(World& w, const Vec3& p, const Vec3& v) {
  const Vec3 com = p - w.scenario().gripper.cage_center_body;
  ASSERT_TRUE(w.set_interceptor_state(com, v, 0.0));
}
Command hover(const World& w) {
  Command c;
  c.attitude.thrust = w.interceptor().mass * 9.81;
  return c;
}
}  // namespace

TEST(SimWorld, SameSeedSameTrajectoryBitForBit) {
  World a, b, c;
  ASSERT_TRUE(a.reset(windy(5)));
  ASSERT_TRUE(b.reset(windy(5)));
  ASSERT_TRUE(c.reset(windy(6)));
  std::size_t n_det = 0;
  for (int i = 0; i < 1500; ++i) {
    const Command cmd = scripted(a.time());
    ASSERT_TRUE(a.step(0.01, cmd));
    ASSERT_TRUE(b.step(0.01, cmd));
    ASSERT_TRUE(c.step(0.01, cmd));
    expect_bits_equal(a.interceptor().position, b.interceptor().position);
    expect_bits_equal(a.ball().position, b.ball().position);
    const StepOutput &oa = a.outputs(), &ob = b.outputs();
    ASSERT_EQ(oa.imu.size(), ob.imu.size());
    for (std::size_t k = 0; k < oa.imu.size(); ++k) expect_bits_equal(oa.imu[k].accel, ob.imu[k].accel);
    ASSERT_EQ(oa.rtk.size(), ob.rtk.size());
    for (std::size_t k = 0; k < oa.rtk.size(); ++k) expect_bits_equal(oa.rtk[k].position, ob.rtk[k].position);
    ASSERT_EQ(oa.frames.size(), ob.frames.size());
    for (std::size_t k = 0; k < oa.frames.size(); ++k) {
      ASSERT_EQ(oa.frames[k].detections.size(), ob.frames[k].detections.size());
      for (std::size_t j = 0; j < oa.frames[k].detections.size(); ++j) {
        EXPECT_EQ(oa.frames[k].detections[j].box, ob.frames[k].detections[j].box);
        ++n_det;
      }
    }
  }
  EXPECT_GT(n_det, 0u);
  EXPECT_GT(a.interceptor().position.z(), 2.0);  // it flew
  EXPECT_NE(a.interceptor().position, c.interceptor().position);  // another seed: other wind
  EXPECT_NE(a.target().position, c.target().position);            // and another layout
  EXPECT_NE(a.balloons()[0].pole_base, c.balloons()[0].pole_base);
}

TEST(SimWorld, StepDoesNotAllocate) {
  World w;
  ASSERT_TRUE(w.reset(windy(9)));
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(w.step(0.01, scripted(w.time())));
  flytrap::test::AllocationGuard guard;
  for (int i = 0; i < 500; ++i) w.step(0.01, scripted(w.time()));
  EXPECT_EQ(guard.allocations(), 0u);
}

TEST(SimWorld, RejectsBadInput) {
  World w;
  Command c;
  EXPECT_EQ(w.step(0.01, c).status, Status::NotReady);
  ASSERT_TRUE(w.reset(Scenario{}));
  EXPECT_EQ(w.step(0.0031, c).status, Status::InvalidInput);  // not a whole number of ticks
  EXPECT_EQ(w.step(0.5, c).status, Status::InvalidInput);     // more than 40 ticks
  EXPECT_EQ(w.step(-0.01, c).status, Status::InvalidInput);
  c.attitude.thrust = std::nan("");
  const Result r = w.step(0.01, c);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(std::string(r.message.c_str()).find("thrust"), std::string::npos);
  EXPECT_EQ(w.time(), 0.0);  // nothing advanced
  Scenario bad;
  bad.target.speed_fast = -1;
  EXPECT_EQ(w.reset(bad).status, Status::InvalidInput);
  EXPECT_EQ(w.set_interceptor_state(Vec3(1, 1, -1), Vec3::Zero(), 0).status, Status::InvalidInput);
  Scenario crowded;  // valid ranges, but 16 poles 30 m apart do not fit in 100 x 40 m
  crowded.balloons.count_min = crowded.balloons.count_max = 16;
  crowded.balloons.min_separation = 30.0;
  const Result rb = w.reset(crowded);
  EXPECT_EQ(rb.status, Status::InvalidInput);
  EXPECT_NE(std::string(rb.message.c_str()).find("balloons.min_separation"), std::string::npos);
}

TEST(SimWorld, TakesOffFromThePad) {
  World w;
  ASSERT_TRUE(w.reset(Scenario{}));
  EXPECT_TRUE(on_takeoff_pad(w.scenario().arena, w.interceptor().position));
  Command c;
  c.attitude.thrust = 4.8 * 9.81 * 1.2;
  for (int i = 0; i < 200; ++i) ASSERT_TRUE(w.step(0.01, c));
  EXPECT_FALSE(w.interceptor().on_ground);
  EXPECT_GT(w.interceptor().position.z(), 2.0);
  EXPECT_EQ(w.stats().geofence_violations, 0);
}

TEST(SimWorld, SlowEntryIntoTheCageCatchesTheBallAndTheLaserReportsIt) {
  World w;
  ASSERT_TRUE(w.reset(Scenario{}));
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(w.step(0.01, Command{}));
  const BallState b = w.ball();
  ASSERT_TRUE(b.attached);
  // cage centre on the ball, matching its velocity: relative speed ~0
  put_cage_at(w, b.position + b.velocity * w.physics_dt(), b.velocity);
  bool captured = false, laser = false;
  double t_capture = -1, t_laser = -1;
  for (int i = 0; i < 40; ++i) {
    ASSERT_TRUE(w.step(w.physics_dt(), hover(w)));
    const Events& e = w.outputs().events;
    EXPECT_FALSE(e.target_collision);
    EXPECT_FALSE(e.tether_contact);  // the tether runs through the cage's opening
    if (e.ball_captured) { captured = true; t_capture = w.time(); }
    if (e.successful_catch) { laser = true; t_laser = w.time(); }
  }
  ASSERT_TRUE(captured);
  ASSERT_TRUE(laser);
  EXPECT_NEAR(t_laser - t_capture, w.scenario().gripper.laser_delay, 1.5 * w.physics_dt());
  EXPECT_DOUBLE_EQ(w.stats().catch_time, t_laser);
  EXPECT_TRUE(w.ball().captured);
  EXPECT_FALSE(w.ball().attached);
  EXPECT_NEAR(w.interceptor().mass, 4.8 + 0.06, 1e-12);
  // the ball now moves with the interceptor
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(w.step(0.01, hover(w)));
  EXPECT_LT((w.ball().position - w.gripper_center()).norm(), 1e-12);
  std::array<DetectableObject, kMaxObjects> objs;
  const int n = w.detectable_objects(objs);
  for (int i = 0; i < n; ++i) EXPECT_NE(objs[i].object_class, ObjectClass::Ball);
}

TEST(SimWorld, FastEntryBouncesOff) {
  World w;
  ASSERT_TRUE(w.reset(Scenario{}));
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(w.step(0.01, Command{}));
  const BallState b = w.ball();
  const Vec3 v = b.velocity + Vec3(0, 0, 6.0);  // 6 m/s upwards relative: too fast
  put_cage_at(w, b.position + b.velocity * w.physics_dt(), v);
  ASSERT_TRUE(w.step(w.physics_dt(), hover(w)));
  EXPECT_TRUE(w.outputs().events.capture_rejected);
  EXPECT_FALSE(w.ball().captured);
  EXPECT_TRUE(w.ball().attached);
  EXPECT_EQ(w.stats().capture_rejections, 1);
  EXPECT_LT(w.stats().catch_time, 0.0);
}

TEST(SimWorld, DetectsCollisionsWithTheTargetBodyAndTheTether) {
  World w;
  ASSERT_TRUE(w.reset(Scenario{}));
  ASSERT_TRUE(w.step(0.01, Command{}));
  EXPECT_GT(w.stats().min_target_clearance, 1.0);
  // into the target's body
  const TargetState t = w.target_at(w.time() + w.physics_dt());
  ASSERT_TRUE(w.set_interceptor_state(t.position + Vec3(0.5, 0, 0), t.velocity, 0.0));
  ASSERT_TRUE(w.step(w.physics_dt(), hover(w)));
  EXPECT_TRUE(w.outputs().events.target_collision);
  EXPECT_EQ(w.stats().target_collisions, 1);
  EXPECT_LT(w.stats().min_target_clearance, 0.0);
  ASSERT_TRUE(w.step(w.physics_dt(), hover(w)));  // still inside: counted once
  EXPECT_EQ(w.stats().target_collisions, 1);
  // beside the tether, 0.4 m from it (inside the 0.6 m hull, outside the 0.17 m cage)
  const BallState b = w.ball();
  const Vec3 mid = 0.5 * (b.position + b.attach_point);
  const Vec3 side = b.velocity.cross(Vec3::UnitZ()).normalized();
  ASSERT_TRUE(w.set_interceptor_state(mid + 0.4 * side + b.velocity * w.physics_dt(), b.velocity, 0.0));
  ASSERT_TRUE(w.step(w.physics_dt(), hover(w)));
  EXPECT_TRUE(w.outputs().events.tether_contact);
  EXPECT_FALSE(w.outputs().events.target_collision);
  EXPECT_EQ(w.stats().tether_contacts, 1);
}

TEST(SimWorld, NeedlePlatesPopBalloons) {
  World w;
  ASSERT_TRUE(w.reset(Scenario{}));
  ASSERT_GE(w.balloons().size(), 4u);
  const Balloon b0 = w.balloons()[0];
  // the front plate (0.62 m ahead of the CoM) touching the balloon from the -x side
  ASSERT_TRUE(w.set_interceptor_state(b0.center - Vec3(0.62 + 0.04 + b0.radius - 0.05, 0, 0), Vec3::Zero(), 0.0));
  ASSERT_TRUE(w.step(w.physics_dt(), hover(w)));
  ASSERT_EQ(w.outputs().events.balloons_popped.size(), 1u);
  EXPECT_EQ(w.outputs().events.balloons_popped[0], 0);
  EXPECT_TRUE(w.balloons()[0].popped);
  EXPECT_EQ(w.stats().balloons_popped, 1);
  EXPECT_FALSE(w.outputs().events.pole_collision);  // the hull is above the pole's top
  // low over a pole: the hull hits the pole
  const Balloon b1 = w.balloons()[1];
  ASSERT_TRUE(w.set_interceptor_state(b1.pole_base + Vec3(0.3, 0, 0.5 * b1.pole_height), Vec3::Zero(), 0.0));
  ASSERT_TRUE(w.step(w.physics_dt(), hover(w)));
  EXPECT_TRUE(w.outputs().events.pole_collision);
  EXPECT_EQ(w.stats().pole_collisions, 1);
}

TEST(SimWorld, CountsGeofenceViolationsOnExit) {
  World w;
  ASSERT_TRUE(w.reset(Scenario{}));
  ASSERT_TRUE(w.set_interceptor_state(Vec3(-1.0, 10, 5), Vec3::Zero(), 0.0));
  ASSERT_TRUE(w.step(0.01, hover(w)));
  EXPECT_TRUE(w.outputs().events.geofence_violation);
  EXPECT_TRUE(w.outputs().events.geofence_entry);
  ASSERT_TRUE(w.step(0.01, hover(w)));
  EXPECT_FALSE(w.outputs().events.geofence_entry);
  EXPECT_EQ(w.stats().geofence_violations, 1);
  ASSERT_TRUE(w.set_interceptor_state(Vec3(10, 10, 5), Vec3::Zero(), 0.0));
  ASSERT_TRUE(w.step(0.01, hover(w)));
  ASSERT_TRUE(w.set_interceptor_state(Vec3(10, 10, 20.5), Vec3::Zero(), 0.0));  // above the ceiling
  ASSERT_TRUE(w.step(0.01, hover(w)));
  EXPECT_EQ(w.stats().geofence_violations, 2);
  EXPECT_NEAR(w.stats().time_outside_geofence, 0.03, 1e-9);
  EXPECT_TRUE(in_delivery_zone(w.scenario().arena, Vec3(6, 34, 0)));
  EXPECT_FALSE(in_delivery_zone(w.scenario().arena, Vec3(12, 34, 0)));
}

TEST(SimWorld, CameraSeesTheTargetWhenPointedAtIt) {
  World w;
  ASSERT_TRUE(w.reset(Scenario{}));
  int tp = 0, frames = 0;
  for (int i = 0; i < 1000; ++i) {
    // hold the interceptor 10 m behind the target's current position, camera aimed at it
    const TargetState t = w.target_at(w.time() + w.physics_dt());
    const Vec3 p = t.position - 10.0 * t.velocity.normalized();
    ASSERT_TRUE(w.set_interceptor_state(p, t.velocity, 0.0));
    const Vec3 d = t.position - (p + w.scenario().camera.offset_body);
    Command c = hover(w);
    c.gimbal.yaw = std::atan2(d.y(), d.x());
    c.gimbal.elevation = std::atan2(d.z(), d.head<2>().norm());
    ASSERT_TRUE(w.step(w.physics_dt(), c));
    for (const auto& f : w.outputs().frames) {
      if (f.kind != DetectorKind::ShortRange || f.stamp < 0.5) continue;  // gimbal settled
      ++frames;
      for (const auto& det : f.detections) tp += det.truth_id == 0;
    }
  }
  ASSERT_GT(frames, 40);
  EXPECT_GT(double(tp) / frames, 0.6);
}

TEST(SimWorld, WindPushesTheTargetOffItsPlanBoundedly) {
  World calm, windy_w;
  ASSERT_TRUE(calm.reset(Scenario{}));
  ASSERT_TRUE(windy_w.reset(windy(3)));
  double max_off = 0, max_vel_err = 0;
  Vec3 prev = windy_w.target().position;
  for (int i = 0; i < 3000; ++i) {  // 30 s
    ASSERT_TRUE(calm.step(0.01, Command{}));
    ASSERT_TRUE(windy_w.step(0.01, Command{}));
    const TargetState planned = calm.target_at(calm.time());
    EXPECT_EQ(calm.target().position, planned.position);  // calm air: actual = plan, exactly
    max_off = std::max(max_off, windy_w.target_wind_offset().norm());
    const Vec3 p = windy_w.target().position;
    max_vel_err = std::max(max_vel_err, ((p - prev) / 0.01 - windy_w.target().velocity).norm());
    prev = p;
    EXPECT_LT((p - windy_w.target_at(windy_w.time()).position - windy_w.target_wind_offset()).norm(), 1e-12);
  }
  EXPECT_GT(max_off, 0.02);   // moderate turbulence and gusts move it
  EXPECT_LT(max_off, 1.5);    // but its position loop holds it near the plan
  EXPECT_LT(max_vel_err, 0.5);  // velocity consistent with the motion (backward difference)
}

// A trial's wind must not depend on how long it is set to run: the gusts a longer duration
// holds are drawn from their own stream, after the same first ones, and the turbulence has a
// stream of its own (it was seeded from the gusts' stream after them, so 150 s and 900 s trials
// of one seed had different turbulence from t = 0).
TEST(SimWorld, WindDoesNotDependOnTheTrialDuration) {
  Scenario short_sc, long_sc;
  short_sc.seed = long_sc.seed = 11;
  short_sc.wind.preset = long_sc.wind.preset = WindPreset::Light;
  short_sc.duration = 150.0;
  long_sc.duration = 900.0;
  World a, b;
  ASSERT_TRUE(a.reset(short_sc));
  ASSERT_TRUE(b.reset(long_sc));
  const WindSettings &ga = a.wind_field(), &gb = b.wind_field();
  ASSERT_GT(ga.gust_count, 0);
  ASSERT_GT(gb.gust_count, ga.gust_count);
  for (int i = 0; i < ga.gust_count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    EXPECT_EQ(ga.gusts[k].start_time, gb.gusts[k].start_time) << "gust " << i;
    EXPECT_EQ(ga.gusts[k].amplitude, gb.gusts[k].amplitude) << "gust " << i;
  }
  // gusts keep coming through a long trial (they stopped after the 8th, at about 160 s)
  EXPECT_GT(gb.gusts[static_cast<std::size_t>(gb.gust_count - 1)].start_time, 600.0);
  for (int i = 0; i < 1000; ++i) {
    const Command cmd = scripted(a.time());
    ASSERT_TRUE(a.step(0.01, cmd));
    ASSERT_TRUE(b.step(0.01, cmd));
    expect_bits_equal(a.wind_at_interceptor(), b.wind_at_interceptor());
    expect_bits_equal(a.wind_at_ball(), b.wind_at_ball());
  }
  expect_bits_equal(a.interceptor().position, b.interceptor().position);
}
