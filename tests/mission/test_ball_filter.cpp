// The pendulum ball filter (mission/detail/pendulum_ball_filter.hpp) against the simulator's
// nonlinear damped spherical pendulum with air drag (sim::TetheredBall, an independent model),
// under a carrier flying the Challenge 1 speeds through a straight and a hard turn, measured as
// the mission measures it: box ranging from a follower behind and below (12 % of the range along
// the ray, ~2 cm across), 20 Hz, seeded. Compared with the constant-acceleration point filter the
// mission used before (detail::TrackFilter, jerk density 8) on the same measurements. Then
// what makes a track's sigma honest: the TrackFilter's coasting covariance in a turn, and the
// box ranging's covariance against the simulator's detector.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "support/alloc_guard.hpp"
#include "flytrap/mission/detail/detection_ranging.hpp"
#include "flytrap/mission/detail/pendulum_ball_filter.hpp"
#include "flytrap/mission/detail/track_filter.hpp"
#include "flytrap/sim/ball.hpp"
#include "flytrap/sim/detector.hpp"

using namespace flytrap;
using flytrap::mission::TrackEstimate;
using flytrap::mission::detail::PendulumBallFilter;
using flytrap::mission::detail::TrackFilter;

namespace {

// Carrier: 8 m/s straight along +x for 10 s, then a 15 m radius turn (4.3 m/s^2, the figure
// eight's lobes), then straight again.
sim::TargetState carrier(double t) {
  const double v = 8.0, R = 15.0, t1 = 10.0, tturn = M_PI * R / v;  // half circle
  sim::TargetState s;
  s.t = t;
  if (t < t1) {
    s.position = Eigen::Vector3d(v * t, 0, 10);
    s.velocity = Eigen::Vector3d(v, 0, 0);
  } else if (t < t1 + tturn) {
    const double th = v * (t - t1) / R;  // turning left about (v t1, R)
    s.position = Eigen::Vector3d(v * t1 + R * std::sin(th), R - R * std::cos(th), 10);
    s.velocity = v * Eigen::Vector3d(std::cos(th), std::sin(th), 0);
    s.acceleration = v * v / R * Eigen::Vector3d(-std::sin(th), std::cos(th), 0);
  } else {
    const double dt = t - t1 - tturn;
    s.position = Eigen::Vector3d(v * t1 - v * dt, 2 * R, 10);
    s.velocity = Eigen::Vector3d(-v, 0, 0);
  }
  return s;
}

struct Errors {
  double pos_rms = 0, vel_rms = 0, acc_rms = 0;
  int n = 0;
};

struct RunResult {
  Errors pendulum, point;
  double swing_err_rms = 0, swing_rms = 0;  // filter swing - true swing, and the true swing, in the turn [m]
  int swing_n = 0;
};

RunResult run(unsigned seed, bool with_carrier) {
  sim::BallConfig bc;
  sim::TetheredBall ball;
  ball.setup(bc, 9.81, 1.225);
  mission::detail::PendulumBallFilterSettings ps;
  ps.tether_length = bc.tether_length;
  ps.drag_per_speed = bc.drag_per_mass(1.225);
  PendulumBallFilter pend(ps);
  TrackFilter point({.jerk_density = 8.0});
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01;
  const double h = 0.0025;
  RunResult out;
  // settle the pendulum on the straight first (as the simulator's preroll does)
  for (int k = 0; k < 4000; ++k) ball.step(h, carrier(0), carrier(0), carrier(0), Eigen::Vector3d::Zero());
  double next_frame = 0.0;
  Eigen::Vector3d prev_v = Eigen::Vector3d::Zero();
  for (int k = 0; k * h < 22.0; ++k) {
    const double t = k * h;
    const sim::TargetState s0 = carrier(t), sm = carrier(t + 0.5 * h), s1 = carrier(t + h);
    const sim::BallState b = ball.state(s0);
    if (t >= next_frame) {
      next_frame += 0.05;
      // the follower: 4 m behind the ball along the carrier's motion, 1.5 m below
      const Eigen::Vector3d dir = s0.velocity.normalized();
      const Eigen::Vector3d cam = b.position - 4.0 * dir - Eigen::Vector3d(0, 0, 1.5);
      const Eigen::Vector3d ray = (b.position - cam).normalized();
      const double range = (b.position - cam).norm();
      const double sa = 0.12 * range, sx = 0.02;
      Eigen::Vector3d e1 = ray.cross(Eigen::Vector3d::UnitZ()).normalized(), e2 = ray.cross(e1);
      const Eigen::Vector3d z = b.position + sa * n01(rng) * ray + sx * n01(rng) * e1 + sx * n01(rng) * e2;
      const Eigen::Matrix3d R = mission::detail::ray_covariance(ray, sa, sx);
      pend.predict(t);
      point.predict(t);
      pend.update(t, z, R);
      point.update(t, z, R);
      if (with_carrier) {  // the target's own box: 0.5 m wide, so ~8 cm across and 12 % along
        const Eigen::Vector3d tr = (s0.position - cam).normalized();
        const double rt = (s0.position - cam).norm(), st = 0.12 * rt, sxt = 0.08;
        const Eigen::Vector3d f1 = tr.cross(Eigen::Vector3d::UnitZ()).normalized(), f2 = tr.cross(f1);
        const Eigen::Vector3d zt = s0.position + st * n01(rng) * tr + sxt * n01(rng) * f1 + sxt * n01(rng) * f2;
        const Eigen::Matrix3d Rt = sxt * sxt * Eigen::Matrix3d::Identity() + (st * st - sxt * sxt) * tr * tr.transpose();
        pend.update_carrier(t, zt, Rt);
      }
      const Eigen::Vector3d a_true = (b.velocity - prev_v) / 0.05;
      prev_v = b.velocity;
      if (t > 4.0) {  // after convergence
        auto acc = [&](Errors& e, const TrackEstimate& est) {
          e.pos_rms += (est.position - b.position).squaredNorm();
          e.vel_rms += (est.velocity - b.velocity).squaredNorm();
          e.acc_rms += (est.acceleration - a_true).squaredNorm();
          ++e.n;
        };
        acc(out.pendulum, pend.estimate(t));
        acc(out.point, point.estimate(t));
        if (t > 13.0 && t < 15.5) {  // in the turn: the swing is resolved
          const Eigen::Vector2d sw = (b.position - ball.attach_point(s0)).head<2>();
          out.swing_err_rms += (pend.swing_h() - sw).squaredNorm();
          out.swing_rms += sw.squaredNorm();
          ++out.swing_n;
        }
      }
    }
    ball.step(h, s0, sm, s1, Eigen::Vector3d::Zero());
  }
  out.swing_err_rms = std::sqrt(out.swing_err_rms / out.swing_n);
  out.swing_rms = std::sqrt(out.swing_rms / out.swing_n);
  for (Errors* e : {&out.pendulum, &out.point}) {
    e->pos_rms = std::sqrt(e->pos_rms / e->n);
    e->vel_rms = std::sqrt(e->vel_rms / e->n);
    e->acc_rms = std::sqrt(e->acc_rms / e->n);
  }
  return out;
}

// The carrier's box-ranged detection, as the TrackFilter tests measure it: from a follower 5 m
// behind and 1.5 m below, 12 % of the range along the ray and 8 cm across; z and its covariance.
struct BoxRanged {
  Eigen::Vector3d z;
  Eigen::Matrix3d R;
};
BoxRanged box_ranged(const sim::TargetState& c, std::mt19937& rng, std::normal_distribution<double>& n01) {
  const Eigen::Vector3d cam = c.position - 5.0 * c.velocity.normalized() - Eigen::Vector3d(0, 0, 1.5);
  const Eigen::Vector3d ray = (c.position - cam).normalized();
  const double sa = 0.12 * (c.position - cam).norm(), sx = 0.08;
  const Eigen::Vector3d e1 = ray.cross(Eigen::Vector3d::UnitZ()).normalized(), e2 = ray.cross(e1);
  const Eigen::Vector3d z = c.position + sa * n01(rng) * ray + sx * n01(rng) * e1 + sx * n01(rng) * e2;
  return {z, mission::detail::ray_covariance(ray, sa, sx)};
}

}  // namespace

TEST(PendulumBallFilter, BeatsThePointFilterOnAPendulumInATurn) {
  // averaged over seeds; the velocity is what the chase's guidance needs most (docs/results.md)
  double pv = 0, qv = 0, pp = 0, qp = 0;
  for (unsigned seed : {1u, 2u, 3u, 4u}) {
    const RunResult r = run(seed, true);
    pv += r.pendulum.vel_rms / 4;
    qv += r.point.vel_rms / 4;
    pp += r.pendulum.pos_rms / 4;
    qp += r.point.pos_rms / 4;
    // the swing (drag trailing + the turn's outward swing, ~0.6 m) is resolved to better than half
    EXPECT_LT(r.swing_err_rms, 0.5 * r.swing_rms) << "seed " << seed;
    std::printf("seed %u: swing rms %.2f m, its error rms %.2f m\n", seed, r.swing_rms, r.swing_err_rms);
  }
  RecordProperty("pendulum_vel_rms", std::to_string(pv));
  RecordProperty("point_vel_rms", std::to_string(qv));
  std::printf("velocity rms: pendulum %.3f m/s, point %.3f m/s; position rms: pendulum %.3f m, point %.3f m\n", pv, qv,
              pp, qp);
  EXPECT_LT(pv, 0.7 * qv);
  EXPECT_LT(pp, qp);
}

TEST(PendulumBallFilter, WorksWithoutTheCarrier) {
  // the target out of view: the carrier is observed through the ball's own low-frequency motion
  const RunResult r = run(7, false);
  std::printf("without carrier: velocity rms pendulum %.3f, point %.3f\n", r.pendulum.vel_rms, r.point.vel_rms);
  EXPECT_LT(r.pendulum.vel_rms, r.point.vel_rms);
  EXPECT_LT(r.pendulum.pos_rms, 1.2 * r.point.pos_rms);
}

TEST(PendulumBallFilter, RejectsBadInputAndStaysFinite) {
  PendulumBallFilter f;
  const Eigen::Matrix3d R = 0.04 * Eigen::Matrix3d::Identity();
  EXPECT_FALSE(f.estimate(0.0).valid);  // no track yet
  EXPECT_FALSE(f.update_carrier(0.0, Eigen::Vector3d(1, 2, 3), R));  // nothing to attach to
  for (int k = 0; k <= 40; ++k) ASSERT_TRUE(f.update(0.05 * k - 1.5, Eigen::Vector3d(0.4 * k - 12, 0, 5), R));
  EXPECT_TRUE(f.estimate(0.5).valid);
  EXPECT_NEAR(f.estimate(0.5).velocity.x(), 8.0, 0.5);  // 2 s of a ball at 8 m/s
  EXPECT_FALSE(f.update(0.5, Eigen::Vector3d(NAN, 0, 5), R));
  EXPECT_FALSE(f.update(0.5, Eigen::Vector3d(4, 0, 5), Eigen::Matrix3d::Constant(INFINITY)));
  EXPECT_FALSE(f.update(0.55, Eigen::Vector3d(4.2, 30, 5), R));  // 30 m off: gated out
  EXPECT_FALSE(f.update_carrier(0.55, Eigen::Vector3d(NAN, 0, 6), R));
  // out of order (older than the filter time): applied at the filter time, no crash
  EXPECT_TRUE(f.update(0.3, Eigen::Vector3d(3.6, 0, 5), R));
  const TrackEstimate e = f.estimate(0.6);
  EXPECT_TRUE(e.position.allFinite() && e.velocity.allFinite() && e.acceleration.allFinite());
  EXPECT_NEAR(e.velocity.x(), 8.0, 2.0);  // one late measurement moves it, within reason
  // stale: invalid after max_age without a ball, then a new track starts at the next measurement
  EXPECT_FALSE(f.estimate(0.5 + 1.5).valid);
  EXPECT_TRUE(f.update(3.0, Eigen::Vector3d(-10, 4, 2), R));
  EXPECT_NEAR(f.estimate(3.0).position.x(), -10, 1e-9);
}

TEST(PendulumBallFilter, AllocatesNothing) {
  PendulumBallFilter f;
  const Eigen::Matrix3d R = 0.04 * Eigen::Matrix3d::Identity();
  f.update(0.0, Eigen::Vector3d(0, 0, 5), R);
  TrackEstimate e;
  FLYTRAP_EXPECT_NO_ALLOCATION({
    for (int k = 1; k < 50; ++k) {
      f.predict(0.05 * k);
      f.update(0.05 * k, Eigen::Vector3d(0.4 * k, 0, 5), R);
      f.update_carrier(0.05 * k, Eigen::Vector3d(0.4 * k, 0, 6.5), R);
      e = f.estimate(0.05 * k + 0.02);
    }
  });
  EXPECT_TRUE(e.valid);
}

// The point filter's coasting rule: after the last update the acceleration is extrapolated for
// `accel_horizon`, then the velocity is held. The mission propagates its filters at every frame
// (for association), with or without a detection; that propagation must not change the
// estimate, or a track that loses its detections extrapolates a stale acceleration for up to
// max_age (it did: 0.5 a t^2 = 2.7 m in 1 s at the lobes' 5.5 m/s^2, and it lifted the follower
// into the target after missed catches).
TEST(TrackFilter, PropagatingWithoutMeasurementsKeepsTheCoastingRule) {
  const mission::detail::TrackFilterSettings s{.jerk_density = 8.0, .accel_horizon = 0.3};
  TrackFilter propagated(s), untouched(s);
  const Eigen::Vector3d p0(5, -3, 10), v0(6, 2, 0.5), a(2.0, -4.0, 1.0);
  const Eigen::Matrix3d R = 1e-4 * Eigen::Matrix3d::Identity();
  auto truth = [&](double t) { return Eigen::Vector3d(p0 + v0 * t + 0.5 * a * t * t); };
  const double dt = 0.05, t_last = 2.0;
  for (int k = 0; k * dt <= t_last + 1e-9; ++k) {
    ASSERT_TRUE(propagated.update(k * dt, truth(k * dt), R));
    ASSERT_TRUE(untouched.update(k * dt, truth(k * dt), R));
  }
  const Eigen::Vector3d v_last = v0 + a * t_last;
  ASSERT_NEAR((untouched.estimate(t_last).velocity - v_last).norm(), 0.0, 0.05);  // converged
  for (int k = 1; k <= 18; ++k) {  // 0.9 s without a detection, propagated at every frame
    const double t = t_last + k * dt;
    propagated.predict(t);
    const TrackEstimate ep = propagated.estimate(t + 0.02), eu = untouched.estimate(t + 0.02);
    ASSERT_TRUE(ep.valid && eu.valid);
    EXPECT_NEAR((ep.position - eu.position).norm(), 0.0, 1e-9) << "t = " << t;
    EXPECT_NEAR((ep.velocity - eu.velocity).norm(), 0.0, 1e-9) << "t = " << t;
  }
  // the rule itself: acceleration for 0.3 s, then constant velocity
  const Eigen::Vector3d v_coast = v_last + a * 0.3;
  EXPECT_NEAR((propagated.estimate(t_last + 0.5).velocity - v_coast).norm(), 0.0, 0.05);
  EXPECT_NEAR((propagated.estimate(t_last + 0.9).velocity - v_coast).norm(), 0.0, 0.05);
  const Eigen::Vector3d p_coast = truth(t_last) + v_last * 0.9 + a * 0.3 * (0.9 - 0.15);
  EXPECT_NEAR((propagated.estimate(t_last + 0.9).position - p_coast).norm(), 0.0, 0.05);
  // the next measurement is applied from the propagated state as usual
  EXPECT_TRUE(propagated.update(t_last + 0.95, p_coast + v_coast * 0.05, R));
}

// estimate(t) moves the covariance by the filter's own propagation (velocity, acceleration and
// white-jerk noise), so reading ahead equals propagating then reading: moving 0.25 s then 0.25 s
// gives the same sigma as 0.5 s at once (exact while the acceleration is integrated, here a 1 s
// horizon). It also grows faster than the position-velocity blocks alone would give (the older
// estimate(), which dropped the acceleration's and the jerk's share, gave 0.22 m against 0.37 m
// here, and 0.33 m when read in two steps).
TEST(TrackFilter, EstimateCarriesTheFullCovariance) {
  const mission::detail::TrackFilterSettings s{.jerk_density = 4.0, .accel_horizon = 1.0};
  TrackFilter f(s);
  const Eigen::Matrix3d R = 0.01 * Eigen::Matrix3d::Identity();
  for (int k = 0; k < 40; ++k)
    ASSERT_TRUE(f.update(0.05 * k, Eigen::Vector3d(8.0 * 0.05 * k, 0, 10), R));
  const double t_last = f.last_update();
  const TrackEstimate at_once = f.estimate(t_last + 0.5);
  TrackFilter stepped = f;
  stepped.predict(t_last + 0.25);
  const TrackEstimate in_steps = stepped.estimate(t_last + 0.5);
  ASSERT_TRUE(at_once.valid && in_steps.valid);
  EXPECT_NEAR(at_once.position_sigma, in_steps.position_sigma, 1e-9 * at_once.position_sigma);
  EXPECT_NEAR((at_once.position - in_steps.position).norm(), 0.0, 1e-9);
  // the white-jerk share alone over 0.5 s: q tau^5 / 20 = 4 * 0.03125 / 20, so at least that much
  // variance is added to the position's at the last update
  const double s0 = f.estimate(t_last).position_sigma;
  EXPECT_GT(at_once.position_sigma * at_once.position_sigma, s0 * s0 + 4.0 * 0.03125 / 20.0);
}

// The height's own sigma: measurements ten times worse in z than across give a vertical_sigma
// that is the largest axis (so position_sigma) and well above the horizontal ones; with the
// noise in x instead the height stays the best-known axis.
TEST(TrackFilter, VerticalSigmaIsTheHeightsAlone) {
  auto track = [](const Eigen::Vector3d& sigma) {
    TrackFilter f(mission::detail::TrackFilterSettings{.jerk_density = 4.0});
    const Eigen::Matrix3d R = sigma.cwiseAbs2().asDiagonal();
    for (int k = 0; k < 40; ++k) EXPECT_TRUE(f.update(0.05 * k, Eigen::Vector3d(8.0 * 0.05 * k, 0, 10), R));
    return f.estimate(f.last_update() + 0.1);
  };
  const TrackEstimate up = track({0.05, 0.05, 0.5});
  ASSERT_TRUE(up.valid);
  EXPECT_DOUBLE_EQ(up.vertical_sigma, up.position_sigma);
  EXPECT_GT(up.vertical_sigma, 0.1);
  const TrackEstimate along = track({0.5, 0.05, 0.05});
  EXPECT_LT(along.vertical_sigma, 0.5 * along.position_sigma);
  EXPECT_NEAR(along.vertical_sigma, track({0.05, 0.05, 0.05}).vertical_sigma, 1e-9);  // axes decoupled
}

// `started` tells a coasted track (its position still the filter's estimate) from one never
// seen (the fields are defaults): the follow pose's sink stops under a lost target's coasted
// height, and goes down to the floor only when there was never a target.
TEST(TrackFilter, EstimateSaysWhetherTheTrackEverStarted) {
  TrackFilter f({.jerk_density = 4.0});
  EXPECT_FALSE(f.estimate(1.0).started);
  EXPECT_FALSE(f.estimate(1.0).valid);
  ASSERT_TRUE(f.update(1.0, Eigen::Vector3d(3, 4, 12), 0.01 * Eigen::Matrix3d::Identity()));
  const TrackEstimate once = f.estimate(1.05);
  EXPECT_TRUE(once.started);
  EXPECT_FALSE(once.valid);  // 3 updates make it valid
  const TrackEstimate long_lost = f.estimate(1.0 + 1e7);
  EXPECT_TRUE(long_lost.started);
  EXPECT_FALSE(long_lost.valid);
}

// A vertical jerk density of its own (TrackFilterSettings::vertical_jerk_density) for a target
// whose path is nearly level: the carrier's run tilted by 15 degrees about its straight (the
// scenario's largest tilt: the turn's 4.3 m/s^2 gives it 1.1 m/s^2 vertically), measured from
// 4 m straight below, the box ranging's worst case (16 % of the range along the ray, vertical:
// 0.64 m; 0.1 m across). The height error's RMS over four seeded runs (measured: 0.283 m
// isotropic, 0.237 m with q_z = 0.3) falls by more than a tenth, the horizontal one does not
// change (the axes are decoupled), and the vertical sigma stays honest: the height error
// exceeds 3 vertical sigma in at most 1 % of the samples (Gaussian: 0.27 %; measured: 0.2 %).
TEST(TrackFilter, VerticalJerkDensityAveragesTheHeightUnderTheTarget) {
  const double tilt = 15.0 * M_PI / 180.0;
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Vector3d centre(0, 0, 10);
  auto truth = [&](double t) { return Eigen::Vector3d(centre + Rx * (carrier(t).position - centre)); };
  struct Run {
    double z_rms = 0, xy_rms = 0, beyond = 0;
    int gated = 0;  // of 1760 updates, by the chi-square gate of 16 (0.1 % if the filter is consistent)
  };
  auto run = [&](double qz) {  // 4 seeded runs of 22 s at 20 Hz, errors from 2 s on
    double z2 = 0, xy2 = 0;
    int n = 0, beyond = 0, gated = 0;
    for (unsigned seed = 11; seed < 15; ++seed) {
      std::mt19937 rng(seed);
      std::normal_distribution<double> n01;
      TrackFilter f({.jerk_density = 4.0, .vertical_jerk_density = qz});
      const double sa = 0.16 * 4.0, sx = 0.1;  // from 4 m straight below: the ray is vertical
      const Eigen::Matrix3d R = mission::detail::ray_covariance(Eigen::Vector3d::UnitZ(), sa, sx);
      for (double t = 0.0; t < 22.0; t += 0.05) {
        const Eigen::Vector3d p = truth(t);
        f.predict(t);
        if (!f.update(t, p + Eigen::Vector3d(sx * n01(rng), sx * n01(rng), sa * n01(rng)), R)) ++gated;
        if (t < 2.0) continue;
        const TrackEstimate e = f.estimate(t);
        const Eigen::Vector3d err = e.position - p;
        z2 += err.z() * err.z();
        xy2 += err.head<2>().squaredNorm();
        if (std::abs(err.z()) > 3.0 * e.vertical_sigma) ++beyond;
        ++n;
      }
    }
    return Run{std::sqrt(z2 / n), std::sqrt(xy2 / n), static_cast<double>(beyond) / n, gated};
  };
  const Run iso = run(0.0), low = run(0.3);
  std::printf("height error rms: isotropic %.3f m, q_z = 0.3: %.3f m (beyond 3 sigma %.1f %%, %d gated); "
              "horizontal %.3f / %.3f m\n", iso.z_rms, low.z_rms, 100.0 * low.beyond, low.gated, iso.xy_rms, low.xy_rms);
  EXPECT_LT(low.z_rms, 0.9 * iso.z_rms);
  EXPECT_NEAR(low.xy_rms, iso.xy_rms, 1e-9);
  EXPECT_LE(low.beyond, 0.01);
  EXPECT_LE(iso.beyond, 0.01);
  EXPECT_LE(low.gated, 9);  // 0.5 %; measured 2 (noise outliers the isotropic filter gates too)
  // <= 0 means the same density as the horizontal axes
  EXPECT_NEAR(run(4.0).z_rms, iso.z_rms, 1e-12);
}

// The coasting covariance is honest when the measurements' is: the target filter as the mission
// sets it up (white jerk q = 4) tracks the carrier through the straight and the 15 m turn
// (4.3 m/s^2) from box-ranged detections at 20 Hz whose covariance is their true one, then loses
// them for 0.9 s, starting every 0.25 s along the run. Over the coast (the acceleration held
// 0.3 s, then the velocity) the error norm exceeds 3 sigma (sigma = the largest axis) in at
// most 2 % of the samples (a 3-D Gaussian with every axis at sigma: 2.9 %; measured 0.2 %), and
// the median error is more than a fifth of sigma (measured 0.87): not uselessly pessimistic.
// The mission's tracks ran metres off at sigma < 1 m because their measurement covariance was
// too small (DetectionRanging below), not because of the coasting rule.
TEST(TrackFilter, CoastingSigmaCoversTheErrorInATurn) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n01;
  std::vector<double> ratio;
  int outside = 0;
  for (double t_loss = 6.0; t_loss < 19.0; t_loss += 0.25) {
    TrackFilter f({.jerk_density = 4.0});
    for (double t = 0.0; t < t_loss; t += 0.05) {
      const BoxRanged m = box_ranged(carrier(t), rng, n01);
      f.predict(t);
      f.update(t, m.z, m.R);
    }
    const double t_last = f.last_update();
    for (double c = 0.05; c < 0.9; c += 0.05) {
      const double t = t_last + c;
      f.predict(t);  // the mission propagates at every frame, and reads between frames
      const TrackEstimate e = f.estimate(t + 0.025);
      ASSERT_TRUE(e.valid) << "t = " << t;
      const double r = (e.position - carrier(t + 0.025).position).norm() / e.position_sigma;
      ratio.push_back(r);
      if (r > 3.0) ++outside;
    }
  }
  const double frac = static_cast<double>(outside) / static_cast<double>(ratio.size());
  std::nth_element(ratio.begin(), ratio.begin() + static_cast<long>(ratio.size() / 2), ratio.end());
  const double median = ratio[ratio.size() / 2];
  EXPECT_LE(frac, 0.02) << outside << " of " << ratio.size() << " coast samples beyond 3 sigma";
  EXPECT_GT(median, 0.2) << "sigma is uselessly pessimistic";
  std::printf("coast: %d of %zu samples beyond 3 sigma (%.1f %%), median error / sigma %.2f\n", outside,
              ratio.size(), 100.0 * frac, median);
}

// A track lost for longer than max_age restarts at the next detection. From rest (the old rule,
// restart_velocity_sigma = 0) it is valid after 3 updates (0.1 s at 20 Hz) with most of the
// target's 8 m/s still missing from its velocity; from the lost track's coasted velocity it
// starts near the truth, also after 1.2 s in the 15 m turn (the velocity turned 37 degrees).
// Losses started every 0.5 s along the straight and the turn, box-ranged measurements; the
// median velocity error at the first valid estimate after the restart (measured: from rest
// 6.4 m/s, from the lost track 1.8) and 0.5 s later (0.86 and 0.63).
TEST(TrackFilter, RestartedTrackStartsFromTheLostTracksVelocity) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n01;
  auto errors = [&](double restart_sigma, std::vector<double>& at_valid,
                    std::vector<double>& later) {
    for (double t_loss = 4.0; t_loss < 17.0; t_loss += 0.5) {
      TrackFilter f({.jerk_density = 4.0, .restart_velocity_sigma = restart_sigma});
      auto feed = [&](double t) {  // box-ranged, as in the coast test
        const BoxRanged m = box_ranged(carrier(t), rng, n01);
        f.predict(t);
        f.update(t, m.z, m.R);
      };
      for (double t = 0.0; t < t_loss; t += 0.05) feed(t);
      const double t_back = t_loss + 1.2, t_valid = t_back + 0.1;  // 3rd update after the restart
      for (double t = t_back; t < t_valid + 0.5 + 1e-9; t += 0.05) {
        feed(t);
        const TrackEstimate e = f.estimate(t);
        if (std::abs(t - t_valid) < 1e-6) {
          ASSERT_TRUE(e.valid);
          at_valid.push_back((e.velocity - carrier(t).velocity).norm());
        }
        if (std::abs(t - t_valid - 0.5) < 1e-6)
          later.push_back((e.velocity - carrier(t).velocity).norm());
      }
    }
  };
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  std::vector<double> rest_valid, rest_later, prior_valid, prior_later;
  errors(0.0, rest_valid, rest_later);
  errors(2.5, prior_valid, prior_later);
  ASSERT_EQ(prior_valid.size(), rest_valid.size());
  ASSERT_EQ(prior_later.size(), prior_valid.size());
  ASSERT_EQ(rest_later.size(), rest_valid.size());
  std::printf(
      "restart, velocity error median [m/s]: from rest %.2f (0.5 s later %.2f), from the lost "
      "track %.2f (%.2f)\n",
      median(rest_valid), median(rest_later), median(prior_valid), median(prior_later));
  EXPECT_LT(median(prior_valid), 0.5 * median(rest_valid));
  EXPECT_LT(median(prior_later), median(rest_later));
  EXPECT_LT(median(prior_later), 1.0);
}

// What the filters are fed: a box detection of the target, ranged by its size, and the
// covariance the ranging gives it, against the simulator's short-range detector (its box model
// calibrated to mean IOU 0.573; no misses, no false positives here). The normalised error
// y^T R^-1 y of a consistent 3-D measurement has mean 3 and exceeds 11.34 in 1 % of frames.
// With the across-ray sigma from the pixel noise alone (4 px) the target's box was 3x too
// precise across the ray at 4 m (mean 34 at 3 m, 12 at 5 m); the centre's jitter, a fraction of
// the box, is now in it. Conservative along the ray (16 % of the range for the detector's 12 %),
// so the mean lies between 1 and 3.5 at every range.
TEST(DetectionRanging, BoxCovarianceMatchesTheDetectorsErrors) {
  sim::DetectorConfig cfg = sim::default_short_range_detector();
  cfg.precision = 1.0;
  cfg.recall = cfg.p_detect_good = 1.0;
  const sim::CameraIntrinsics K;
  sim::DetectorModel det;
  ASSERT_TRUE(det.setup(cfg, sim::DetectorKind::ShortRange, K, sim::Rng(std::mt19937(3))).ok());
  const double r_w = 0.25, r_h = 0.15;  // the target's body: 0.5 m wide, 0.3 m high
  const mission::detail::RangingSettings rs;
  // the camera looks along +x, turned 20 deg about z and tilted 10 deg up (a gimbal's view)
  const Eigen::Matrix3d R_wc = (Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitZ()) *
                                Eigen::AngleAxisd(-0.17, Eigen::Vector3d::UnitY())).toRotationMatrix();
  const Eigen::Vector3d cam(1, 2, 3);
  double t = 0.0;
  for (const double range : {3.0, 5.0, 8.0, 12.0}) {
    double sum = 0.0;
    int n = 0, beyond = 0;
    for (int k = 0; k < 2000; ++k, t += 0.05) {
      const Eigen::Vector3d off(range, 0.1 * range * std::sin(0.7 * k), 0.05 * range * std::cos(0.3 * k));
      const sim::DetectableObject obj{0, sim::ObjectClass::Uav, cam + R_wc * off, r_w, r_h};
      det.capture(t, R_wc, cam, &obj, 1);
      std::vector<sim::DetectionFrame> frames;
      det.deliver(t + 1.0, 1e-9, frames);
      for (const auto& f : frames)
        for (const auto& d : f.detections) {
          mission::detail::RangedDetection r;
          if (!mission::detail::range_box(d, R_wc, cam, K, r_w, r_h, rs, r)) continue;
          const Eigen::Vector3d y = r.position - obj.center;
          const double nees = y.dot(r.covariance.ldlt().solve(y));
          sum += nees;
          ++n;
          if (nees > 11.34) ++beyond;
        }
    }
    ASSERT_GT(n, 1900) << "range " << range;
    const double mean = sum / n;
    EXPECT_GT(mean, 1.0) << "range " << range << ": the covariance is uselessly pessimistic";
    EXPECT_LT(mean, 3.5) << "range " << range << ": the covariance is too optimistic";
    EXPECT_LT(static_cast<double>(beyond) / n, 0.02) << "range " << range;
    std::printf("range %4.1f m: mean NEES %.2f, %.1f %% beyond the 99 %% bound\n", range, mean, 100.0 * beyond / n);
  }
}
