// Wind model: Dryden statistics against the MIL-F-8785C formulas, exact discretization,
// reproducibility, gust shape, bad input, no allocation in step().
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "flytrap/sim/wind.hpp"
#include "support/alloc_guard.hpp"

namespace {

using flytrap::sim::DrydenSettings;
using flytrap::sim::WindModel;
using flytrap::sim::WindSettings;

TEST(Wind, CalmIsZeroAndConstantIsConstant) {
  WindModel calm(WindSettings::calm(), 1);
  for (int i = 0; i < 100; ++i) calm.step(0.01, Eigen::Vector3d(0, 0, 10));
  EXPECT_EQ(calm.velocity(), Eigen::Vector3d::Zero());
  WindModel c(WindSettings::constant(Eigen::Vector3d(3, -2, 0.5)), 1);
  for (int i = 0; i < 100; ++i) c.step(0.01, Eigen::Vector3d(0, 0, 10));
  EXPECT_EQ(c.velocity(), Eigen::Vector3d(3, -2, 0.5));
}

TEST(Wind, DrydenScalesMatchTheLowAltitudeForm) {
  DrydenSettings d;
  d.enabled = true;
  d.w20 = 30.0 * 0.514444;  // moderate
  // h = 100 ft = 30.48 m: L_w = 100 ft; L_u = 100 / (0.177 + 0.0823)^1.2 ft; sigma ratios ^0.4
  const auto s = flytrap::sim::dryden_scales(d, 30.48);
  const double q = 0.177 + 0.000823 * 100.0;
  EXPECT_NEAR(s.length_w, 30.48, 1e-9);
  EXPECT_NEAR(s.length_u, 100.0 / std::pow(q, 1.2) * 0.3048, 1e-9);
  EXPECT_NEAR(s.length_u, 154.0, 0.2);  // 505.2 ft, hand-computed
  EXPECT_NEAR(s.sigma_w, 1.543, 1e-3);
  EXPECT_NEAR(s.sigma_u, 1.543 / std::pow(q, 0.4), 1e-3);
  EXPECT_NEAR(s.sigma_u / s.sigma_w, 1.715, 2e-3);
  // altitude is clamped to the form's [10 ft, 1000 ft]
  const auto lo = flytrap::sim::dryden_scales(d, -5.0);
  EXPECT_NEAR(lo.length_w, d.min_altitude, 1e-12);
}

// Sample statistics over a long run at fixed altitude and airspeed: variance and the
// autocorrelation at a lag of one scale length against the Dryden correlation functions
// R_u = sigma^2 e^{-xi/L},  R_v = R_w = sigma^2 (1 - xi/(2L)) e^{-xi/L}.
TEST(Wind, DrydenVarianceAndCorrelationMatchTheSpectrum) {
  WindSettings ws = WindSettings::dryden_moderate(Eigen::Vector3d(10, 0, 0));
  const Eigen::Vector3d pos(0, 0, 30.48);
  const auto sc = flytrap::sim::dryden_scales(ws.dryden, pos.z());
  const double V = 10.0;  // vehicle at rest in a 10 m/s mean wind
  // lag of one L_w (vertical, shortest scale) in steps: dt chosen so that L_w / V = 40 dt
  const double dt = sc.length_w / V / 40.0;
  const int lag_w = 40;
  const int lag_u = static_cast<int>(std::lround(sc.length_u / V / dt));
  const int n = 400000;
  WindModel wind(ws, 7);
  std::vector<Eigen::Vector3d> w(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) w[static_cast<std::size_t>(k)] = wind.step(dt, pos) - ws.mean;
  auto stats = [&](int axis, int lag, double& var, double& corr) {
    double s2 = 0, sl = 0;
    for (int k = 0; k + lag < n; ++k) {
      s2 += w[k][axis] * w[k][axis];
      sl += w[k][axis] * w[k + lag][axis];
    }
    var = s2 / (n - lag);
    corr = sl / s2;
  };
  double var, corr;
  // n dt / (L/V) ~ 1e4 correlation times for w, ~2000 for u: a few % sampling error
  stats(2, lag_w, var, corr);
  EXPECT_NEAR(std::sqrt(var), sc.sigma_w, 0.04 * sc.sigma_w);
  EXPECT_NEAR(corr, 0.5 * std::exp(-1.0), 0.03);
  stats(1, static_cast<int>(std::lround(sc.length_v / V / dt)), var, corr);
  EXPECT_NEAR(std::sqrt(var), sc.sigma_v, 0.08 * sc.sigma_v);
  EXPECT_NEAR(corr, 0.5 * std::exp(-1.0), 0.06);
  stats(0, lag_u, var, corr);
  EXPECT_NEAR(std::sqrt(var), sc.sigma_u, 0.08 * sc.sigma_u);
  EXPECT_NEAR(corr, std::exp(-1.0), 0.06);
}

TEST(Wind, SameSeedSameWindOtherSeedOtherWind) {
  const WindSettings ws = WindSettings::dryden_light();
  WindModel a(ws, 3), b(ws, 3), c(ws, 4);
  for (int k = 0; k < 500; ++k) {
    const Eigen::Vector3d p(0.1 * k, 0, 10);
    a.step(0.01, p, Eigen::Vector3d(8, 0, 0));
    b.step(0.01, p, Eigen::Vector3d(8, 0, 0));
    c.step(0.01, p, Eigen::Vector3d(8, 0, 0));
  }
  EXPECT_EQ(a.velocity(), b.velocity());
  EXPECT_GT((a.velocity() - c.velocity()).norm(), 1e-3);
  a.reset(3);
  b.reset(3);
  EXPECT_EQ(a.velocity(), b.velocity());
  EXPECT_EQ(a.time(), 0.0);
}

TEST(Wind, OneCosineGustShape) {
  WindSettings ws;
  ASSERT_TRUE(ws.add_gust({1.0, 2.0, Eigen::Vector3d(4, 0, -2)}));
  WindModel wind(ws, 0);
  double peak = 0;
  for (int k = 0; k < 400; ++k) {
    wind.step(0.01, Eigen::Vector3d(0, 0, 10));
    const double t = wind.time();
    const double expect = (t >= 1.0 && t <= 3.0) ? 2.0 * (1.0 - std::cos(M_PI * (t - 1.0))) : 0.0;
    EXPECT_NEAR(wind.velocity().x(), expect, 1e-9) << "t = " << t;
    EXPECT_NEAR(wind.velocity().z(), -0.5 * expect, 1e-9);
    peak = std::max(peak, wind.velocity().x());
  }
  EXPECT_NEAR(peak, 4.0, 1e-6);
  for (int i = 1; i < WindSettings::kMaxGusts; ++i) EXPECT_TRUE(ws.add_gust({0, 1, Eigen::Vector3d::Zero()}));
  EXPECT_FALSE(ws.add_gust({0, 1, Eigen::Vector3d::Zero()}));
}

TEST(Wind, BadSettingsAreRejectedWithAMessage) {
  WindSettings ws = WindSettings::dryden_light();
  ws.dryden.min_airspeed = 0.0;
  auto r = ws.validate();
  EXPECT_EQ(r.status, flytrap::Status::InvalidInput);
  EXPECT_NE(r.message.view().find("min_airspeed"), std::string_view::npos);
  WindSettings g;
  g.add_gust({0.0, -1.0, Eigen::Vector3d::Ones()});
  EXPECT_EQ(g.validate().status, flytrap::Status::InvalidInput);
  WindSettings m = WindSettings::constant(Eigen::Vector3d(NAN, 0, 0));
  WindModel model;
  EXPECT_EQ(model.set_settings(m).status, flytrap::Status::InvalidInput);
  EXPECT_THROW(WindModel bad(m), std::invalid_argument);
  // NaN position / dt: the wind stays finite
  WindModel w(WindSettings::dryden_moderate(), 1);
  w.step(NAN, Eigen::Vector3d(0, 0, 10));
  w.step(0.01, Eigen::Vector3d(NAN, 0, 10));
  w.step(0.01, Eigen::Vector3d(0, 0, 10), Eigen::Vector3d(NAN, 0, 0));
  EXPECT_TRUE(w.velocity().allFinite());
}

TEST(Wind, StepDoesNotAllocate) {
  WindSettings ws = WindSettings::dryden_moderate(Eigen::Vector3d(3, 1, 0));
  ws.add_gust({0.5, 1.0, Eigen::Vector3d(2, 0, 0)});
  WindModel wind(ws, 11);
  flytrap::test::AllocationGuard guard;
  for (int k = 0; k < 1000; ++k) wind.step(0.0025, Eigen::Vector3d(0, 0, 5), Eigen::Vector3d(8, 0, 0));
  wind.reset(12);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_TRUE(wind.velocity().allFinite());
}

}  // namespace
