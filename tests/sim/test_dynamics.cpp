// Interceptor model: hover, attitude step response (delay + 2nd order), saturations, drag
// terminal speed, mass change, yaw-rate response, ground contact, wind.
#include <gtest/gtest.h>

#include <cmath>

#include "flytrap/sim/interceptor.hpp"

using namespace flytrap;
using namespace flytrap::sim;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kG = 9.81;
constexpr double kRate = 400.0;

InterceptorModel make(const InterceptorConfig& cfg = {}) {
  InterceptorModel m;
  EXPECT_TRUE(m.setup(cfg, kG, kRate));
  m.reset_flying(Vec3(50, 20, 10), Vec3::Zero(), 0.0);
  return m;
}
}  // namespace

TEST(SimInterceptor, HoversAtWeightThrust) {
  InterceptorModel m = make();
  AttitudeCommand c;
  c.thrust = 4.8 * kG;
  for (int i = 0; i < 4000; ++i) m.tick(c, Vec3::Zero());
  EXPECT_NEAR(m.state().position.z(), 10.0, 1e-9);
  EXPECT_LT(m.state().velocity.norm(), 1e-9);
  EXPECT_NEAR(m.state().acceleration.norm(), 0.0, 1e-9);
}

TEST(SimInterceptor, RollStepHasDelayAndSecondOrderResponse) {
  InterceptorConfig cfg;
  InterceptorModel m = make(cfg);
  AttitudeCommand c;
  c.thrust = 4.8 * kG;
  c.roll = 0.2;
  const int delay = m.delay_ticks();
  EXPECT_EQ(delay, 10);  // 25 ms at 400 Hz
  double peak = 0, t63 = -1;
  for (int i = 1; i <= 800; ++i) {
    m.tick(c, Vec3::Zero());
    const double r = m.state().roll;
    if (i <= delay) {
      EXPECT_NEAR(r, 0.0, 1e-12) << i;  // nothing moves before the delay has passed
    }
    peak = std::max(peak, r);
    if (t63 < 0 && r >= 0.2 * 0.632) t63 = i / kRate;
  }
  EXPECT_NEAR(m.state().roll, 0.2, 1e-6);
  // Overshoot of a 2nd-order system: exp(-pi zeta / sqrt(1 - zeta^2)).
  const double z = cfg.attitude_damping;
  const double overshoot = std::exp(-kPi * z / std::sqrt(1 - z * z));
  EXPECT_NEAR(peak / 0.2 - 1.0, overshoot, 0.003);
  // rise: the delay plus about 1.3 / wn for zeta = 0.75 (a loose check, numerically ~0.1 s)
  EXPECT_GT(t63, cfg.attitude_delay + 0.05);
  EXPECT_LT(t63, cfg.attitude_delay + 0.20);
}

TEST(SimInterceptor, TiltIsSaturatedPerAxisAndCombined) {
  InterceptorModel m = make();
  AttitudeCommand c;
  c.thrust = 4.8 * kG;
  c.roll = 1.2;  // 69 deg
  const double tmax = 35.0 * kPi / 180.0;
  EXPECT_NEAR(m.saturate(c).roll, tmax, 1e-12);
  c.roll = 0.5;
  c.pitch = 0.5;  // each under the limit, combined 40 deg
  const AttitudeCommand s = m.saturate(c);
  EXPECT_NEAR(std::acos(std::cos(s.roll) * std::cos(s.pitch)), tmax, 1e-9);
  EXPECT_NEAR(s.roll, s.pitch, 1e-12);  // scaled together
  for (int i = 0; i < 800; ++i) m.tick(c, Vec3::Zero());
  EXPECT_NEAR(std::acos(std::cos(m.state().roll) * std::cos(m.state().pitch)), tmax, 1e-6);
  c.roll = std::nan("");
  EXPECT_EQ(m.saturate(c).roll, 0.0);
}

TEST(SimInterceptor, ThrustIsSaturatedAtTwiceTheWeight) {
  InterceptorModel m = make();
  AttitudeCommand c;
  c.thrust = 1000.0;
  EXPECT_NEAR(m.saturate(c).thrust, 2.0 * 4.8 * kG, 1e-12);
  c.thrust = -5.0;
  EXPECT_EQ(m.saturate(c).thrust, 0.0);
  c.thrust = 1000.0;
  for (int i = 0; i < 200; ++i) m.tick(c, Vec3::Zero());  // 0.5 s >> 40 ms lag
  EXPECT_NEAR(m.state().thrust, 2.0 * 4.8 * kG, 1e-3);
  const double v = m.state().velocity.z();
  const double drag = (0.25 + 0.045 * v) * v;
  EXPECT_NEAR(m.state().acceleration.z(), m.state().thrust / 4.8 - kG - drag / 4.8, 1e-9);
}

TEST(SimInterceptor, TerminalSpeedMatchesTheDragLaw) {
  InterceptorConfig cfg;
  InterceptorModel m = make(cfg);
  const double pitch = 20.0 * kPi / 180.0;
  AttitudeCommand c;
  c.pitch = pitch;  // nose down: accelerates along +x (heading 0)
  c.thrust = 4.8 * kG / std::cos(pitch);
  for (int i = 0; i < 400 * 60; ++i) m.tick(c, Vec3::Zero());
  // T sin(theta) = k1 v + k2 v^2  ->  v = (-k1 + sqrt(k1^2 + 4 k2 F)) / (2 k2)
  const double F = 4.8 * kG * std::tan(pitch);
  const double v = (-cfg.drag_linear + std::sqrt(cfg.drag_linear * cfg.drag_linear + 4 * cfg.drag_quadratic * F)) /
                   (2 * cfg.drag_quadratic);
  EXPECT_NEAR(m.state().velocity.x(), v, 1e-3);
  EXPECT_NEAR(m.state().velocity.z(), 0.0, 1e-6);
  EXPECT_NEAR(m.state().velocity.y(), 0.0, 1e-9);
}

TEST(SimInterceptor, WindCarriesAHoveringVehicle) {
  InterceptorModel m = make();
  AttitudeCommand c;
  c.thrust = 4.8 * kG;
  const Vec3 wind(4.0, -2.0, 0.0);
  for (int i = 0; i < 400 * 300; ++i) m.tick(c, wind);  // 300 s >> m / k1 = 19 s
  EXPECT_LT((m.state().velocity - wind).norm(), 1e-3);  // zero airspeed at steady state
}

TEST(SimInterceptor, CaughtBallMassMakesItSink) {
  InterceptorModel m = make();
  AttitudeCommand c;
  c.thrust = 4.8 * kG;
  m.set_extra_mass(0.06);
  m.tick(c, Vec3::Zero());
  EXPECT_NEAR(m.state().mass, 4.86, 1e-12);
  const double v = m.state().velocity.z();  // one tick of sinking: tiny drag
  EXPECT_LT(v, 0.0);
  EXPECT_NEAR(m.state().acceleration.z(), 4.8 * kG / 4.86 - kG - (0.25 - 0.045 * v) * v / 4.86, 1e-9);
}

TEST(SimInterceptor, YawRateFollowsFirstOrderAndIsLimited) {
  InterceptorConfig cfg;
  InterceptorModel m = make(cfg);
  AttitudeCommand c;
  c.thrust = 4.8 * kG;
  c.yaw_rate = 1.0;
  const int n = static_cast<int>(cfg.yaw_time_constant * kRate);
  for (int i = 0; i < n; ++i) m.tick(c, Vec3::Zero());
  EXPECT_NEAR(m.state().yaw_rate, 1.0 - std::exp(-1.0), 1e-6);
  c.yaw_rate = 100.0;
  for (int i = 0; i < 800; ++i) m.tick(c, Vec3::Zero());
  EXPECT_NEAR(m.state().yaw_rate, cfg.max_yaw_rate_deg * kPi / 180.0, 1e-6);
}

TEST(SimInterceptor, GroundHoldsUntilLiftExceedsWeightAndReportsTouchDown) {
  InterceptorConfig cfg;
  InterceptorModel m;
  ASSERT_TRUE(m.setup(cfg, kG, kRate));
  m.reset(Vec3(6, 6, 0), 0.0);
  AttitudeCommand c;
  c.thrust = 0.9 * 4.8 * kG;
  for (int i = 0; i < 400; ++i) m.tick(c, Vec3(3, 0, 0));
  EXPECT_TRUE(m.state().on_ground);
  EXPECT_EQ(m.state().position, Vec3(6, 6, 0));  // wind does not slide a landed vehicle
  c.thrust = 1.3 * 4.8 * kG;
  for (int i = 0; i < 400; ++i) m.tick(c, Vec3::Zero());
  EXPECT_FALSE(m.state().on_ground);
  EXPECT_GT(m.state().position.z(), 0.5);
  c.thrust = 0.0;
  bool touched = false;
  double speed = 0;
  for (int i = 0; i < 4000 && !touched; ++i) {
    m.tick(c, Vec3::Zero());
    if (m.touched_down()) {
      touched = true;
      speed = m.touchdown_speed();
    }
  }
  EXPECT_TRUE(touched);
  EXPECT_GT(speed, cfg.crash_speed);  // a free fall from > 1 m is a hard landing
  EXPECT_TRUE(m.state().on_ground);
  EXPECT_EQ(m.state().position.z(), 0.0);
}

TEST(SimInterceptor, SpecificForceBodyRatesConsistent) {
  InterceptorModel m = make();
  AttitudeCommand c;
  c.thrust = 4.8 * kG;
  c.yaw_rate = 0.5;
  c.roll = 0.1;
  for (int i = 0; i < 400; ++i) m.tick(c, Vec3::Zero());
  const InterceptorState& s = m.state();
  // Body rates from R: skew(w) = R^T dR/dt, by a finite difference over one tick.
  const Mat3 R0 = s.rotation;
  const Vec3 w0 = s.body_rates;
  m.tick(c, Vec3::Zero());
  const Mat3 R1 = m.state().rotation;
  const Mat3 W = R0.transpose() * (R1 - R0) * kRate;
  const Vec3 w_fd(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1)));
  EXPECT_LT((w_fd - 0.5 * (w0 + m.state().body_rates)).norm(), 2e-3);
}
