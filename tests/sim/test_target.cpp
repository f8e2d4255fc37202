// Target UAV path geometry, speed schedule, exact derivatives, arena coverage; the ball pendulum.
#include <gtest/gtest.h>

#include <cmath>

#include "flytrap/sim/ball.hpp"
#include "flytrap/sim/target.hpp"
#include "flytrap/sim/world.hpp"

using namespace flytrap;
using namespace flytrap::sim;

namespace {
constexpr double kPi = 3.14159265358979323846;

// Independent length of the lemniscate: fine trapezoid on the closed-form parametrization.
double lemniscate_length_trapezoid(double a, double b, int n) {
  auto pt = [&](double t) {
    const double d = 1.0 + std::sin(t) * std::sin(t);
    return Vec2(a * std::cos(t) / d, std::sqrt(2.0) * b * std::sin(2 * t) / d);
  };
  double L = 0;
  Vec2 prev = pt(0);
  for (int i = 1; i <= n; ++i) {
    const Vec2 p = pt(2 * kPi * i / n);
    L += (p - prev).norm();
    prev = p;
  }
  return L;
}

TargetConfig no_jitter() {
  TargetConfig c;
  c.speed_jitter = 0.0;
  c.path_jitter = 0.0;
  c.coverage_jitter = 0.0;
  c.tilt_max_deg = 0.0;
  c.yaw_max_deg = 0.0;
  c.center_offset_max.setZero();
  c.center_altitude_jitter = 0.0;
  return c;
}

TargetTrajectory make_target(const TargetConfig& cfg, std::uint64_t seed = 1) {
  TargetTrajectory t;
  Rng a(make_stream(seed, Stream::TargetLayout)), b(make_stream(seed, Stream::TargetJitter));
  const Result r = t.setup(cfg, ArenaConfig{}, a, b);
  EXPECT_TRUE(r) << r.message.c_str();
  return t;
}
}  // namespace

TEST(SimTarget, LemniscateLengthTangentAndCurvature) {
  FigureEight f;
  ASSERT_TRUE(f.setup(PathShape::Lemniscate, 40.0, 16.0));
  EXPECT_NEAR(f.length(), lemniscate_length_trapezoid(40.0, 16.0, 400000), 1e-6);
  double umax = 0, wmax = 0;
  const double h = 1e-4;
  for (int i = 0; i < 2000; ++i) {
    const double s = f.length() * i / 2000.0;
    Vec2 p, d1, d2, pp, pm, d1p, d1m, tmp;
    f.evaluate(s, p, d1, d2);
    f.evaluate(s + h, pp, d1p, tmp);
    f.evaluate(s - h, pm, d1m, tmp);
    umax = std::max(umax, std::abs(p.x()));
    wmax = std::max(wmax, std::abs(p.y()));
    EXPECT_NEAR(d1.norm(), 1.0, 1e-12);                           // unit speed in s
    EXPECT_LT(((pp - pm) / (2 * h) - d1).norm(), 1e-6) << s;      // s really is arc length
    EXPECT_LT(((d1p - d1m) / (2 * h) - d2).norm(), 1e-5) << s;    // curvature vector
  }
  EXPECT_NEAR(umax, 40.0, 1e-6);
  EXPECT_NEAR(wmax, 16.0, 1e-3);
  // The crossing point is the centre.
  Vec2 p, d1, d2;
  f.evaluate(f.crossing_arc_length(), p, d1, d2);
  EXPECT_LT(p.norm(), 1e-9);
}

TEST(SimTarget, ArcsAndLinesGeometry) {
  FigureEight f;
  const double a = 40, b = 16, c = a - b, beta = std::asin(b / c);
  ASSERT_TRUE(f.setup(PathShape::ArcsAndLines, a, b));
  EXPECT_NEAR(f.length(), 4 * c * std::cos(beta) + 2 * b * (kPi + 2 * beta), 1e-9);
  Vec2 prev, d1, d2;
  f.evaluate(0.0, prev, d1, d2);
  const int n = 20000;
  double umax = 0, wmax = 0;
  for (int i = 1; i <= n; ++i) {
    Vec2 p;
    f.evaluate(f.length() * i / n, p, d1, d2);
    EXPECT_NEAR((p - prev).norm(), f.length() / n, 1e-6) << i;  // continuous, unit speed
    EXPECT_NEAR(d1.norm(), 1.0, 1e-12);
    const double k = d2.norm();
    EXPECT_TRUE(k < 1e-12 || std::abs(k - 1.0 / b) < 1e-12);   // lines or arcs of radius b
    umax = std::max(umax, std::abs(p.x()));
    wmax = std::max(wmax, std::abs(p.y()));
    prev = p;
  }
  EXPECT_NEAR(umax, a, 1e-3);
  EXPECT_NEAR(wmax, b, 1e-3);
  EXPECT_FALSE(f.setup(PathShape::ArcsAndLines, 40.0, 25.0));  // too wide for tangent lines
}

TEST(SimTarget, ConstantSpeedAndScheduleWithoutJitter) {
  const TargetTrajectory t = make_target(no_jitter());
  for (double time : {0.0, 13.7, 100.0, 479.0, 478.2}) EXPECT_NEAR(t.state(time).speed, 8.0, 1e-9) << time;
  for (double time : {485.0, 600.0, 899.0, 1200.0}) EXPECT_NEAR(t.state(time).speed, 5.0, 1e-9) << time;
  EXPECT_NEAR(t.state(482.0).speed, 6.5, 1e-9);  // halfway along the 4 s ramp
  // distance flown = integral of the schedule (trapezoid oracle)
  double s = 0;
  const double dt = 1e-3;
  for (int i = 0; i < 900000; ++i) s += 0.5 * dt * (t.nominal_speed(i * dt) + t.nominal_speed((i + 1) * dt));
  EXPECT_NEAR(t.state(900.0).arc_length, s, 1e-6);
}

TEST(SimTarget, ExactDerivativesWithJitter) {
  for (PathShape shape : {PathShape::Lemniscate, PathShape::ArcsAndLines}) {
    TargetConfig cfg;
    cfg.shape = shape;
    const TargetTrajectory t = make_target(cfg, 3);
    const double h = 1e-4;
    for (int i = 0; i < 400; ++i) {
      const double time = 2.3 * i;
      const TargetState s = t.state(time), sp = t.state(time + h), sm = t.state(time - h);
      EXPECT_LT(((sp.position - sm.position) / (2 * h) - s.velocity).norm(), 1e-5) << time;
      // arcs-and-lines: curvature jumps at the tangent points, skip those samples
      const Vec3 fd_acc = (sp.velocity - sm.velocity) / (2 * h);
      if (shape == PathShape::Lemniscate) {
        EXPECT_LT((fd_acc - s.acceleration).norm(), 1e-4) << time;
      }
      // jitter is small: speed within 3 % + path-jitter rate of the schedule
      EXPECT_NEAR(s.speed, t.nominal_speed(time), 0.03 * 8.0 + 0.25 * 2 * kPi / 4.0 + 1e-9);
    }
  }
}

TEST(SimTarget, StaysInArenaAndCoversAboutEightyPercent) {
  const Scenario sc;
  for (PathShape shape : {PathShape::Lemniscate, PathShape::ArcsAndLines}) {
    for (std::uint64_t seed = 1; seed <= 40; ++seed) {
      TargetConfig cfg = sc.target;
      cfg.shape = shape;
      const TargetTrajectory t = make_target(cfg, seed);
      Vec3 lo = Vec3::Constant(1e9), hi = Vec3::Constant(-1e9);
      for (int i = 0; i < 3000; ++i) {
        const Vec3 p = t.state(0.3 * i).position;  // 900 s: both speed phases, with jitter
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
      EXPECT_GE(lo.x(), 0.5);
      EXPECT_GE(lo.y(), 0.5);
      EXPECT_LE(hi.x(), 99.5);
      EXPECT_LE(hi.y(), 39.5);
      EXPECT_LE(hi.z() + 0.5 * cfg.body_height, 20.0);
      EXPECT_GE(lo.z() - sc.ball.attach_offset - sc.ball.tether_length - 0.5 * sc.ball.diameter, 1.0);
      const double cov_x = (hi.x() - lo.x()) / 100.0, cov_y = (hi.y() - lo.y()) / 40.0;
      EXPECT_NEAR(cov_x, 0.8, 0.05) << seed;
      EXPECT_NEAR(cov_y, 0.8, 0.05) << seed;
    }
  }
}

TEST(SimTarget, LayoutIsRandomizedBySeed) {
  const Scenario sc;
  const TargetTrajectory a = make_target(sc.target, 1), b = make_target(sc.target, 2);
  EXPECT_NE(a.layout().tilt, b.layout().tilt);
  EXPECT_NE(a.layout().center.z(), b.layout().center.z());
  EXPECT_NE(a.layout().start_arc_length, b.layout().start_arc_length);
  const TargetTrajectory a2 = make_target(sc.target, 1);
  EXPECT_EQ(a.state(123.4).position, a2.state(123.4).position);
}

// ---- the ball ---------------------------------------------------------------------------------

TEST(SimBall, SmallOscillationPeriodAndConstraint) {
  BallConfig bc;
  bc.damping = 0.0;
  bc.drag_coefficient = 0.0;
  TetheredBall ball;
  ball.setup(bc, 9.81, 1.225);
  ball.reset_hanging();
  TargetState fixed;  // attachment at rest at the origin
  fixed.position = Vec3(0, 0, 10);
  // displace by 3 degrees: reset_hanging then kick to small amplitude via one impulsive step
  // with a horizontal attachment acceleration pulse
  TargetState pulse = fixed;
  pulse.acceleration = Vec3(-2.0, 0, 0);
  const double h = 1.0 / 400;
  for (int i = 0; i < 20; ++i) ball.step(h, pulse, pulse, pulse, Vec3::Zero());
  double last_cross = -1, first_cross = -1;
  int crossings = 0;
  double prev_x = ball.relative_position().x();
  for (int i = 0; i < 400 * 30; ++i) {
    ball.step(h, fixed, fixed, fixed, Vec3::Zero());
    const double x = ball.relative_position().x();
    EXPECT_NEAR(ball.relative_position().norm(), bc.tether_length, 1e-12);
    if (prev_x < 0 && x >= 0) {
      const double tc = (i + (-prev_x) / (x - prev_x)) * h;
      if (first_cross < 0) first_cross = tc;
      last_cross = tc;
      ++crossings;
    }
    prev_x = x;
  }
  ASSERT_GE(crossings, 10);
  const double period = (last_cross - first_cross) / (crossings - 1);
  EXPECT_NEAR(period, 2 * kPi * std::sqrt(bc.tether_length / 9.81), 2e-3 * period);
}

TEST(SimBall, SwingsOutAboutHalfAMetreInTheTurnsAtEightMetresPerSecond) {
  Scenario sc;
  sc.target = no_jitter();
  sc.wind.preset = WindPreset::Calm;
  World w;
  ASSERT_TRUE(w.reset(sc));
  const TargetTrajectory& t = w.target_trajectory();
  // one lap at 8 m/s after the settled pre-roll
  const double lap = t.path().length() / 8.0;
  double max_lateral = 0, max_trail = 0;
  Command idle;
  for (double time = 0; time < lap; time += 0.01) {
    ASSERT_TRUE(w.step(0.01, idle));
    const TargetState s = w.target();
    const Vec3 q = w.ball().position - w.ball().attach_point;
    const Vec3 along = s.velocity.normalized();
    const Vec3 lateral = q - q.dot(along) * along - q.dot(Vec3::UnitZ()) * Vec3::UnitZ();
    max_lateral = std::max(max_lateral, lateral.norm());
    max_trail = std::max(max_trail, -q.dot(along));
  }
  // quasi-static estimate at the tightest turn (the lobe tips, radius of curvature ~ a/3 stretched)
  double kmax = 0;
  for (int i = 0; i < 4000; ++i) {
    Vec2 p, d1, d2;
    t.path().evaluate(t.path().length() * i / 4000.0, p, d1, d2);
    kmax = std::max(kmax, d2.norm());
  }
  const double quasi_static = sc.ball.tether_length * std::sin(std::atan(64.0 * kmax / 9.81));
  EXPECT_GT(max_lateral, 0.35);
  EXPECT_LT(max_lateral, 0.8);
  EXPECT_NEAR(max_lateral, quasi_static, 0.3 * quasi_static);
  EXPECT_GT(max_trail, 0.1);  // drag at 8 m/s trails the ball behind the target
  RecordProperty("max_lateral_swing_m", std::to_string(max_lateral));
}
