// NMPC controller in closed loop with the test plant: offset-free tracking under a constant
// external acceleration and a mass change (with and without the observer), a mass step, weight
// presets, yaw, bad input, and no allocation in the 100 Hz call. Built with EIGEN_RUNTIME_NO_MALLOC
// so that Eigen's own heap use is caught too.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <tuple>

#include "flytrap/control/nmpc_controller.hpp"
#include "flytrap/control/reference.hpp"
#include "flytrap/control/yaw_controller.hpp"
#include "flytrap/trajectory/polynomial.hpp"
#include "plant.hpp"
#include "support/alloc_guard.hpp"
#include "support/finite_diff.hpp"

namespace {

using flytrap::Status;
using flytrap::nmpc::CircleReference;
using flytrap::nmpc::HoverReference;
using flytrap::nmpc::NmpcController;
using flytrap::nmpc::NmpcControllerSettings;
using flytrap::nmpc::WeightPreset;
using flytrap::test::Plant;
using flytrap::test::PlantSettings;

auto no_event = [](double, Plant&) {};

PlantSettings disturbed_plant() {
  PlantSettings ps;
  ps.external = Eigen::Vector3d(1.5, -1.0, 0.0);
  ps.thrust_scale = 1.0 / 1.2;  // 20 % extra mass
  return ps;
}

// The offset-free scenario: a_ext = (1.5, -1, 0) m/s^2 and 20 % extra mass, hover at a
// point. With the observer the final offset is below 1 mm and the estimate equals the equivalent
// disturbance 1.2 a_ext - 0.2 g e3 = (1.8, -1.2, -1.961) to 1 %.
TEST(NmpcController, OffsetFreeWithTheObserver) {
  NmpcController ctrl;
  Plant plant(disturbed_plant(), 1);
  plant.state().head<3>() = Eigen::Vector3d(0, 0, 10);
  const HoverReference ref{Eigen::Vector3d(0, 0, 10), 0.0};
  const auto res = flytrap::test::run_closed_loop(ctrl, plant, ref, 8.0, 6.0, no_event);
  const Eigen::Vector3d expected(1.8, -1.2, -0.2 * 9.8066);
  EXPECT_LT(res.final_error, 1e-3) << "final position " << res.final_position.transpose();
  EXPECT_LT(res.max_error, 2e-3);  // over the last 2 s
  EXPECT_LT((res.final_equivalent - expected).norm(), 0.01 * expected.norm())
      << "estimate " << res.final_equivalent.transpose();
  EXPECT_EQ(res.failures, 0);
  RecordProperty("final_offset_m", std::to_string(res.final_error));
}

TEST(NmpcController, LargeOffsetWithoutTheObserver) {
  NmpcControllerSettings s;
  s.use_observer = false;
  NmpcController ctrl(s);
  Plant plant(disturbed_plant(), 1);
  plant.state().head<3>() = Eigen::Vector3d(0, 0, 10);
  const HoverReference ref{Eigen::Vector3d(0, 0, 10), 0.0};
  const auto res = flytrap::test::run_closed_loop(ctrl, plant, ref, 8.0, 6.0, no_event);
  // the nominal model cannot explain the disturbance: a steady offset of tens of centimetres
  EXPECT_GT(res.final_error, 0.3) << "final position " << res.final_position.transpose();
  EXPECT_EQ(res.failures, 0);
  RecordProperty("final_offset_m", std::to_string(res.final_error));
}

// A 20 % mass step (the ball caught plus the tether's tug) while hovering, noisy odometry: within
// 1 s of the step the observer's equivalent disturbance has absorbed 90 % of the step and from
// then on the position error stays under 2.5 cm (the NMPC's own position loop recovers the rest),
// with no solver failure and no fallback command.
TEST(NmpcController, MassStepAbsorbedWithinOneSecond) {
  NmpcController ctrl;
  PlantSettings ps;
  ps.sigma_p = 0.005;
  ps.sigma_v = 0.01;
  ps.sigma_att = 0.002;
  Plant plant(ps, 3);
  plant.state().head<3>() = Eigen::Vector3d(2, 1, 10);
  const HoverReference ref{Eigen::Vector3d(2, 1, 10), 0.0};
  const double t_step = 2.0;
  const double step_z = -0.2 * 9.8066;  // (s - 1) T = (1/1.2 - 1) 1.2 g
  double worst_after = 0.0, worst_during = 0.0, estimate_at_1s = 0.0;
  auto event = [&](double t, Plant& p) {
    if (t >= t_step) p.settings().thrust_scale = 1.0 / 1.2;
    const double e = (p.state().head<3>() - ref.position).norm();
    if (t >= t_step + 1.0) worst_after = std::max(worst_after, e);
    if (t >= t_step) worst_during = std::max(worst_during, e);
    if (std::abs(t - (t_step + 1.0)) < 0.004) estimate_at_1s = ctrl.output().equivalent_disturbance.z();
  };
  const auto res = flytrap::test::run_closed_loop(ctrl, plant, ref, 5.0, 0.0, event);
  EXPECT_GT(estimate_at_1s / step_z, 0.9) << "estimate " << estimate_at_1s << " of " << step_z;
  EXPECT_LT(worst_after, 0.025) << "peak during the transient " << worst_during;
  EXPECT_GT(worst_during, worst_after);  // the step did disturb the vehicle
  EXPECT_LT(res.final_error, 0.01);
  EXPECT_EQ(res.failures, 0);
  EXPECT_EQ(res.safe_commands, 0);
  EXPECT_NEAR(res.final_equivalent.z(), step_z, 0.15);
  RecordProperty("peak_error_m", std::to_string(worst_during));
}

TEST(NmpcController, TracksTheCircle) {
  // 8 m/s circle of radius 25 m, calm air, from hover on the track: < 1 cm RMS after 8 s, and
  // the observer (which then estimates nothing) costs no accuracy
  const CircleReference ref{Eigen::Vector3d(0, 0, 10), 25.0, 8.0};
  double rms[2];
  for (int obs = 0; obs < 2; ++obs) {
    NmpcControllerSettings s;
    s.use_observer = obs == 1;
    NmpcController ctrl(s);
    Plant plant(PlantSettings{}, 1);
    plant.state().head<3>() = ref.sample(0.0).p;
    plant.state().segment<3>(3) = ref.sample(0.0).v;
    const auto res = flytrap::test::run_closed_loop(ctrl, plant, ref, 11.0, 8.0, no_event);
    EXPECT_EQ(res.failures, 0);
    EXPECT_LE(res.max_tilt_cmd, ctrl.settings().vehicle.tilt_max + 1e-12);
    rms[obs] = res.rms_error;
  }
  EXPECT_LT(rms[1], 0.01);
  EXPECT_LT(rms[1], 1.2 * rms[0] + 1e-3) << "with " << rms[1] << ", without " << rms[0];
}

TEST(NmpcController, GentlePresetCommandsSmallerAccelerations) {
  // a 0.3 m step (no saturation): the gentle weights tilt less and arrive later
  const HoverReference ref{Eigen::Vector3d(0.3, 0, 10), 0.0};
  double tilt[2], err_1s[2];
  for (int i = 0; i < 2; ++i) {
    NmpcControllerSettings s;
    s.initial_preset = i == 0 ? WeightPreset::Aggressive : WeightPreset::Gentle;
    NmpcController ctrl(s);
    Plant plant(PlantSettings{}, 1);
    plant.state().head<3>() = Eigen::Vector3d(0, 0, 10);
    double e1 = 0.0;
    auto event = [&](double t, Plant& p) {
      if (std::abs(t - 1.0) < 0.004) e1 = (p.state().head<3>() - ref.position).norm();
    };
    const auto res = flytrap::test::run_closed_loop(ctrl, plant, ref, 1.5, 0.0, event);
    EXPECT_EQ(res.failures, 0);
    tilt[i] = res.max_tilt_cmd;
    err_1s[i] = e1;
  }
  EXPECT_LT(tilt[1], 0.95 * tilt[0]) << tilt[0] << " vs " << tilt[1];
  EXPECT_GT(err_1s[1], err_1s[0]);
}

// Moderate Dryden turbulence (W20 = 30 kt) on the 8 m/s, 25 m circle, Matrice 210 class vehicle
// (35 degree tilt), wind acting through rotor and bluff-body drag: the observer cuts the RMS
// position error by at least half against the same controller without it, for each of 5 seeds.
TEST(NmpcController, ObserverHalvesTheErrorInModerateTurbulence) {
  const CircleReference ref{Eigen::Vector3d(0, 0, 10), 25.0, 8.0};
  for (std::uint32_t seed = 1; seed <= 5; ++seed) {
    double rms[2];
    for (int obs = 0; obs < 2; ++obs) {
      NmpcControllerSettings s;
      s.vehicle = flytrap::nmpc::QuadrotorParams::matrice210();
      s.use_observer = obs == 1;
      NmpcController ctrl(s);
      PlantSettings ps;
      ps.vehicle = s.vehicle;
      ps.wind_enabled = true;
      ps.wind = flytrap::sim::WindSettings::dryden_moderate();
      ps.sigma_p = 0.01;
      ps.sigma_v = 0.02;
      ps.sigma_att = 0.003;
      Plant plant(ps, seed);
      plant.state().head<3>() = ref.sample(0.0).p;
      plant.state().segment<3>(3) = ref.sample(0.0).v;
      const auto res = flytrap::test::run_closed_loop(ctrl, plant, ref, 6.0, 2.0, no_event);
      EXPECT_EQ(res.failures, 0) << "seed " << seed;
      rms[obs] = res.rms_error;
    }
    EXPECT_LT(rms[1], 0.5 * rms[0]) << "seed " << seed << ": with " << rms[1] << " m, without " << rms[0] << " m";
    RecordProperty("rms_seed_" + std::to_string(seed), std::to_string(rms[1]) + " vs " + std::to_string(rms[0]));
  }
}

TEST(NmpcController, PresetSwitchIsACopyWithoutAllocation) {
  NmpcController ctrl;
  EXPECT_EQ(ctrl.weights(), WeightPreset::Aggressive);
  const auto Pa = ctrl.ocp().terminal_weight;
  {
    flytrap::test::AllocationGuard guard;
    Eigen::internal::set_is_malloc_allowed(false);
    ctrl.set_weights(WeightPreset::Gentle);
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(guard.allocations(), 0u);
  }
  EXPECT_EQ(ctrl.weights(), WeightPreset::Gentle);
  EXPECT_EQ(ctrl.ocp().stage_weight, ctrl.settings().gentle_weights);
  EXPECT_EQ(ctrl.ocp().terminal_weight, ctrl.terminal_weight(WeightPreset::Gentle));
  EXPECT_GT((ctrl.ocp().terminal_weight - Pa).norm(), 1.0);
  // the aggressive terminal weight is the reference's CARE solution
  EXPECT_NEAR(Pa(0, 0), 86.21, 0.01);
  EXPECT_NEAR(Pa(5, 5), 11.04, 0.01);
  flytrap::nmpc::WeightPreset p;
  EXPECT_TRUE(flytrap::nmpc::parse_weight_preset("gentle", p));
  EXPECT_EQ(p, WeightPreset::Gentle);
  EXPECT_FALSE(flytrap::nmpc::parse_weight_preset("brutal", p));
}

TEST(NmpcController, TheHundredHertzCallDoesNotAllocate) {
  NmpcControllerSettings s;
  NmpcController ctrl(s);
  PlantSettings ps = disturbed_plant();
  ps.sigma_p = 0.005;
  Plant plant(ps, 9);
  const CircleReference ref{Eigen::Vector3d(0, 0, 10), 25.0, 8.0};
  plant.state().head<3>() = ref.sample(0).p;
  plant.state().segment<3>(3) = ref.sample(0).v;
  // warm up (the first call initializes the observer and the solver)
  for (int k = 0; k < 20; ++k) {
    ctrl.step(plant.odometry(), ref);
    for (int i = 0; i < 4; ++i) plant.step(ctrl.output().command.u, ctrl.output().command.yaw_rate, 0.0025);
  }
  flytrap::test::AllocationGuard guard;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int k = 0; k < 100; ++k) {
    ctrl.step(plant.odometry(), ref);
    for (int i = 0; i < 4; ++i) {
      plant.step(ctrl.output().command.u, ctrl.output().command.yaw_rate, 0.0025);
      if (i == 1) ctrl.observe(plant.odometry());
    }
    if (k == 50) ctrl.set_weights(WeightPreset::Gentle);
    if (k == 70) {  // the soft path too
      const Eigen::Vector3d lo(-30, -30, -INFINITY), hi(30, 30, 9.9);  // under the circle's 10 m: kinks
      ASSERT_TRUE(ctrl.set_position_bounds(lo, hi, 1000.0).ok());
    }
  }
  auto z = plant.odometry();
  z.p.x() = NAN;
  ctrl.step(z, ref);  // the failure path too
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(guard.allocations(), 0u);
}

// The braking climb (docs/results.md): a vehicle 1 m above a reference that also brakes from
// 10 to 3 m/s climbs before it comes down (here from 10.7 m to 11.7 m, under 10.21 m only after
// 4.6 s), because the tracking cost trades height for speed while the tilt is at its limit. A
// soft ceiling 0.2 m over the reference (exact L1, 1000 per metre) brings it under the ceiling
// in 0.7 s and then holds it there to 1 cm (300 per metre is below the bound's
// multiplier here and lets it 0.1 m through), braking as fast.
namespace {
struct BrakingReference {  // from (0, 0, 10) at 3 m/s along x
  flytrap::nmpc::ReferenceSample sample(double t) const {
    flytrap::nmpc::ReferenceSample s;
    s.p = Eigen::Vector3d(3.0 * t, 0, 10);
    s.v = Eigen::Vector3d(3.0, 0, 0);
    return s;
  }
};
}  // namespace

TEST(NmpcController, SoftCeilingHoldsWhileBraking) {
  const double ceiling = 10.2;
  double t_under[2], z_after[2], z_max[2];
  for (int bounded = 0; bounded < 2; ++bounded) {
    NmpcController ctrl;
    if (bounded == 1) {
      const Eigen::Vector3d lo = Eigen::Vector3d::Constant(-INFINITY), hi(INFINITY, INFINITY, ceiling);
      ASSERT_TRUE(ctrl.set_position_bounds(lo, hi, 1000.0).ok());
    }
    Plant plant(PlantSettings{}, 3);
    plant.state().head<3>() = Eigen::Vector3d(0, 0, 11);
    plant.state().segment<3>(3) = Eigen::Vector3d(10, 0, 0);
    t_under[bounded] = INFINITY;
    z_after[bounded] = z_max[bounded] = -INFINITY;
    auto event = [&](double t, Plant& p) {
      const double z = p.state()(2);
      z_max[bounded] = std::max(z_max[bounded], z);
      if (!std::isfinite(t_under[bounded]) && z < ceiling + 0.01) t_under[bounded] = t;
      if (std::isfinite(t_under[bounded])) z_after[bounded] = std::max(z_after[bounded], z);
    };
    const auto res = flytrap::test::run_closed_loop(ctrl, plant, BrakingReference{}, 8.0, 7.0, event);
    EXPECT_EQ(res.failures, 0);
    EXPECT_LT(res.final_error, 0.1) << "bounded " << bounded;  // and it still tracks the reference
  }
  ASSERT_TRUE(std::isfinite(t_under[0]));
  EXPECT_GT(z_max[0], 11.3);  // the climb this is about (from 11 m)
  EXPECT_LT(z_max[1], 11.0 + 1e-9);
  EXPECT_LT(t_under[1], 0.7 * t_under[0]) << "with " << t_under[1] << " s, without " << t_under[0] << " s";
  EXPECT_LT(t_under[1], 1.0);
  EXPECT_LT(z_after[1], ceiling + 0.01);
  RecordProperty("t_under_without_s", std::to_string(t_under[0]));
  RecordProperty("t_under_with_s", std::to_string(t_under[1]));
}

TEST(NmpcController, BadPositionBoundsAreRejectedAndChangeNothing) {
  NmpcController ctrl;
  const Eigen::Vector3d lo(0, 0, 1), hi(100, 40, 12);
  ASSERT_TRUE(ctrl.set_position_bounds(lo, hi, 50.0).ok());
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  using Bounds = std::tuple<Eigen::Vector3d, Eigen::Vector3d, double>;
  for (const auto& [l, h, rho] : {Bounds{Eigen::Vector3d(0, nan, 1), hi, 50.0},
                                  Bounds{lo, Eigen::Vector3d(100, 40, nan), 50.0},
                                  Bounds{Eigen::Vector3d(0, 0, 13), hi, 50.0},  // lo > hi in z
                                  Bounds{lo, hi, -1.0}, Bounds{lo, hi, inf}, Bounds{lo, hi, nan}}) {
    const flytrap::Result r = ctrl.set_position_bounds(l, h, rho);
    EXPECT_EQ(r.status, Status::InvalidInput) << l.transpose() << " / " << h.transpose() << " / " << rho;
    EXPECT_NE(r.message.view().find("position bounds"), std::string_view::npos);
  }
  EXPECT_EQ(ctrl.ocp().soft_lower.head<3>(), lo);
  EXPECT_EQ(ctrl.ocp().soft_upper.head<3>(), hi);
  EXPECT_EQ(ctrl.ocp().soft_weight.head<3>(), Eigen::Vector3d::Constant(50.0));
  // an axis without a finite bound gets no weight (the OCP rejects a weight without a bound)
  ASSERT_TRUE(ctrl.set_position_bounds(Eigen::Vector3d(-inf, 0, -inf), Eigen::Vector3d(inf, inf, 12), 50.0).ok());
  EXPECT_EQ(ctrl.ocp().soft_weight.head<3>(), Eigen::Vector3d(0, 50, 50));
  EXPECT_TRUE(ctrl.ocp().validate().ok());
  ASSERT_TRUE(ctrl.set_position_bounds(lo, hi, 0.0).ok());  // off
  EXPECT_FALSE(ctrl.ocp().has_soft_bounds());
}

TEST(NmpcController, BadOdometryGivesAFiniteCommandAndAStatus) {
  NmpcController ctrl;
  Plant plant(PlantSettings{}, 2);
  plant.state().head<3>() = Eigen::Vector3d(0, 0, 5);
  const HoverReference ref{Eigen::Vector3d(0, 0, 5), 0.0};
  for (int k = 0; k < 10; ++k) {
    ctrl.step(plant.odometry(), ref);
    for (int i = 0; i < 4; ++i) plant.step(ctrl.output().command.u, 0.0, 0.0025);
  }
  const auto good = ctrl.output().command;
  auto z = plant.odometry();
  z.v.y() = NAN;
  const auto& out = ctrl.step(z, ref);
  EXPECT_EQ(out.status, Status::InvalidInput);
  EXPECT_EQ(out.observer_status, Status::InvalidInput);
  EXPECT_TRUE(out.safe_command);
  EXPECT_TRUE(out.command.u.allFinite());
  EXPECT_EQ(out.command.u, good.u);  // the last good command
  EXPECT_EQ(ctrl.observer().stats().rejected_invalid, 1);
  // out of order: an old stamp
  auto old = plant.odometry();
  old.t -= 0.5;
  const auto& o2 = ctrl.step(old, ref, plant.time());
  EXPECT_EQ(o2.observer_status, Status::Stale);  // 0.5 s old, and the observer rejected it
  EXPECT_EQ(ctrl.observer().stats().rejected_order, 1);
  EXPECT_TRUE(o2.command.u.allFinite());
  // stale: no fresh odometry for longer than the timeout
  const auto fresh = plant.odometry();
  ctrl.step(fresh, ref);
  const auto& o3 = ctrl.step(fresh, ref, fresh.t + 0.3);
  EXPECT_EQ(o3.observer_status, Status::Stale);
  EXPECT_TRUE(o3.command.u.allFinite());
  // a NaN reference
  struct NanRef {
    flytrap::nmpc::ReferenceSample sample(double) const {
      flytrap::nmpc::ReferenceSample s;
      s.p.x() = NAN;
      return s;
    }
  };
  auto z4 = plant.odometry();
  z4.t += 0.01;
  const auto& o4 = ctrl.step(z4, NanRef{});
  EXPECT_EQ(o4.status, Status::InvalidInput);
  EXPECT_TRUE(o4.command.u.allFinite());
  EXPECT_GE(ctrl.failures(), 2);
}

TEST(NmpcController, YawFollowsTheReferenceAtTheRateLimit) {
  NmpcController ctrl;
  Plant plant(PlantSettings{}, 4);
  plant.state().head<3>() = Eigen::Vector3d(0, 0, 5);
  plant.state()(8) = 3.0;
  const HoverReference ref{Eigen::Vector3d(0, 0, 5), -3.0};  // 0.28 rad away across +-pi
  double max_rate = 0.0;
  for (int k = 0; k < 300; ++k) {
    const auto& out = ctrl.step(plant.odometry(), ref);
    if (k == 0) {
      EXPECT_GT(out.command.yaw_rate, 0.0);  // the short way: through +pi
    }
    max_rate = std::max(max_rate, std::abs(out.command.yaw_rate));
    for (int i = 0; i < 4; ++i) plant.step(out.command.u, out.command.yaw_rate, 0.0025);
  }
  EXPECT_LE(max_rate, ctrl.settings().yaw.rate_limit + 1e-12);
  EXPECT_NEAR(flytrap::wrap_angle(plant.state()(8) + 3.0), 0.0, 2e-3);  // e^{-1.8 t}
  EXPECT_LT((plant.state().head<3>() - ref.position).norm(), 0.05);  // yawing does not upset the position
}

TEST(YawController, PLawWrapsAndSaturates) {
  flytrap::nmpc::YawController y({2.0, 0.5, 0.0});
  EXPECT_NEAR(y.command(0.0, 0.1), 0.2, 1e-15);
  EXPECT_NEAR(y.command(0.0, 1.0), 0.5, 1e-15);    // limited
  EXPECT_NEAR(y.command(0.0, -1.0), -0.5, 1e-15);
  EXPECT_NEAR(y.command(3.1, -3.1), 2.0 * (2 * M_PI - 6.2), 1e-12);  // across +-pi, the short way
  EXPECT_EQ(y.command(NAN, 0.0), 0.0);
  flytrap::nmpc::YawController ff({1.0, 1.0, 1.0});
  EXPECT_NEAR(ff.command(0.0, 0.0, 0.3), 0.3, 1e-15);
  EXPECT_EQ(y.set_settings({1.0, -1.0, 0.0}).status, Status::InvalidInput);
}

TEST(Reference, BuiltInsAreConsistentDerivatives) {
  const CircleReference c{Eigen::Vector3d(1, 2, 3), 10.0, 5.0, 0.3, 0.0, true};
  const flytrap::nmpc::LemniscateReference l{Eigen::Vector3d(0, 0, 4), 20.0, 15.0, 0.5};
  auto check = [](const auto& r, const char* name) {
    for (double t : {0.0, 0.7, 3.1, 9.4}) {
      const double h = 1e-5;
      const auto s = r.sample(t), sp = r.sample(t + h), sm = r.sample(t - h);
      EXPECT_LT((s.v - (sp.p - sm.p) / (2 * h)).norm(), 1e-6) << name << " t " << t;
      EXPECT_LT((s.a - (sp.v - sm.v) / (2 * h)).norm(), 1e-6) << name << " t " << t;
    }
  };
  check(c, "circle");
  check(l, "lemniscate");
  EXPECT_NEAR(c.sample(1.0).v.norm(), 5.0, 1e-12);
  EXPECT_NEAR(c.sample(1.0).a.norm(), 2.5, 1e-12);  // v^2 / R
  const auto s = c.sample(0.0);
  EXPECT_NEAR(s.yaw, std::atan2(s.v.y(), s.v.x()), 1e-12);
}

TEST(Reference, PolynomialTrajectoryAdapter) {
  flytrap::traj::PiecewiseTrajectory<3> traj;
  traj.resize(1);
  // p(t) = (t^2, 2 t, 1) on [0, 2]
  flytrap::traj::PolynomialSegment<3> seg;
  seg.num_coefficients = 3;
  seg.duration = 2.0;
  seg.coefficients.col(0) = Eigen::Vector3d(0, 0, 1);
  seg.coefficients.col(1) = Eigen::Vector3d(0, 2, 0);
  seg.coefficients.col(2) = Eigen::Vector3d(1, 0, 0);
  traj.segment(0) = seg;
  traj.finalize();
  static_assert(flytrap::nmpc::ReferenceTrajectory<flytrap::traj::PiecewiseTrajectory<3>>);
  const flytrap::nmpc::TrajectoryReference<flytrap::traj::PiecewiseTrajectory<3>> ref{&traj, 10.0};
  static_assert(flytrap::nmpc::ReferenceTrajectory<decltype(ref)>);
  const auto s = flytrap::nmpc::sample_reference(ref, 11.0);  // local time 1
  EXPECT_LT((s.p - Eigen::Vector3d(1, 2, 1)).norm(), 1e-12);
  EXPECT_LT((s.v - Eigen::Vector3d(2, 2, 0)).norm(), 1e-12);
  EXPECT_LT((s.a - Eigen::Vector3d(2, 0, 0)).norm(), 1e-12);
  EXPECT_FALSE(s.has_yaw);
  const auto e = ref.sample(20.0);  // past the end: holds the end state
  EXPECT_LT((e.p - Eigen::Vector3d(4, 4, 1)).norm(), 1e-12);
}

TEST(NmpcController, InvalidSettingsThrow) {
  NmpcControllerSettings s;
  s.horizon = 0;
  EXPECT_THROW(NmpcController c(s), std::invalid_argument);
  s = {};
  s.control_period = 0.5;
  EXPECT_EQ(s.validate().status, Status::InvalidInput);
  s = {};
  s.gentle_weights(9) = 0.0;
  EXPECT_EQ(s.validate().status, Status::InvalidInput);
}

}  // namespace
