// StateEstimator against a synthetic 60 s flight (tests/estimation/flight_sim.hpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <memory>
#include <vector>

#include "flight_sim.hpp"
#include "flytrap/estimation/state_estimator.hpp"

using flytrap::Stamp;
using flytrap::Status;
using namespace flytrap::est;
using flytrap::test::FlightSim;
using flytrap::test::flight_truth;

namespace {

struct RunConfig {
  unsigned seed = 1;
  double duration = 60.0;
  int rtk_delay_steps = 0;        // true delay, in IMU steps (2.5 ms)
  double rtk_delay_assumed = 0.0; // filter setting
  bool rtk_gating = true;
  double dropout_start = -1, dropout_end = -1;
  VelocityFrame vio_frame = VelocityFrame::Body;
  bool sonar = true;
};

struct Sample {
  double t;
  double nees9;
  double nees15;
  double pos_err;
  double pos_trace;
};

struct RunResult {
  std::vector<Sample> samples;
  double rmse = 0;  // position RMSE over t >= 5 s
  EstimatorStats stats;
};

constexpr double kDt = 0.0025;

RunResult run_flight(const RunConfig& cfg) {
  StateEstimatorSettings s;
  s.rtk.delay = cfg.rtk_delay_assumed;
  s.rtk.gating = cfg.rtk_gating;
  s.vio.frame = cfg.vio_frame;
  auto ekf = std::make_unique<StateEstimator>(s);
  FlightSim sim(cfg.seed);
  std::mt19937 rng(cfg.seed + 1000);
  std::normal_distribution<double> N(0, 1);
  const InitialUncertainty u;
  const auto t0 = flight_truth(0.0);
  const Eigen::Vector3d p0 = t0.p + u.position * Eigen::Vector3d(N(rng), N(rng), N(rng));
  const Eigen::Vector3d v0 = t0.v + u.velocity * Eigen::Vector3d(N(rng), N(rng), N(rng));
  const Eigen::Vector3d dth(u.attitude * N(rng), u.attitude * N(rng), u.yaw * N(rng));
  const Eigen::Quaterniond q0 = t0.q * flytrap::quaternion_exp(dth);
  EXPECT_TRUE(ekf->initialize(Stamp(0.0), p0, v0, q0, u).ok());

  struct Pending {
    int arrival_step;
    Eigen::Vector3d z;
  };
  std::deque<Pending> rtk_q;
  RunResult out;
  double se = 0;
  long ne = 0;
  const int steps = static_cast<int>(std::lround(cfg.duration / kDt));
  for (int k = 1; k <= steps; ++k) {
    const double t = k * kDt;
    EXPECT_TRUE(ekf->predict(sim.imu(t, kDt)).ok());
    if (k % 40 == 0) {  // RTK fix valid at t, 10 Hz
      const bool dropped = t >= cfg.dropout_start && t < cfg.dropout_end;
      const Eigen::Vector3d z = sim.rtk(t);
      if (!dropped) rtk_q.push_back({k + cfg.rtk_delay_steps, z});
    }
    while (!rtk_q.empty() && rtk_q.front().arrival_step <= k) {
      ekf->update_rtk({Stamp(rtk_q.front().arrival_step * kDt), rtk_q.front().z});
      rtk_q.pop_front();
    }
    if (k % 8 == 0) {  // VIO 50 Hz
      const Eigen::Vector3d z =
          cfg.vio_frame == VelocityFrame::Body ? sim.vio_body(t) : sim.vio_world(t);
      ekf->update_vio({Stamp(t), z});
    }
    if (cfg.sonar && k % 20 == 0) ekf->update_sonar({Stamp(t), sim.sonar(t)});

    if (k % 40 == 20) {
      const auto tr = flight_truth(t);
      const NavState& x = ekf->state();
      const Mat15& P = ekf->covariance();
      Eigen::Matrix<double, 15, 1> e;
      e.segment<3>(0) = tr.p - x.p;
      e.segment<3>(3) = tr.v - x.v;
      const Eigen::AngleAxisd aa((x.q.conjugate() * tr.q).normalized());
      e.segment<3>(6) = aa.axis() * aa.angle();
      e.segment<3>(9) = sim.accel_bias() - x.ba;
      e.segment<3>(12) = sim.gyro_bias() - x.bg;
      Sample smp;
      smp.t = t;
      smp.nees9 = e.head<9>().dot(P.topLeftCorner<9, 9>().ldlt().solve(e.head<9>()));
      smp.nees15 = e.dot(P.ldlt().solve(e));
      smp.pos_err = e.head<3>().norm();
      smp.pos_trace = P.topLeftCorner<3, 3>().trace();
      out.samples.push_back(smp);
      if (t >= 5.0) {
        se += e.head<3>().squaredNorm();
        ++ne;
      }
    }
  }
  out.rmse = std::sqrt(se / std::max<long>(ne, 1));
  out.stats = ekf->stats();
  return out;
}

}  // namespace

TEST(ChiSquare, QuantilesMatchTables) {
  EXPECT_NEAR(normal_quantile(0.975), 1.959964, 1e-6);
  EXPECT_NEAR(normal_quantile(0.01), -2.326348, 1e-6);
  // Exact values: chi2(0.95, 3) = 7.8147, chi2(0.999, 3) = 16.266, chi2(0.975, 54) = 76.192,
  // chi2(0.025, 54) = 35.586, chi2(0.99, 1) = 6.635.
  EXPECT_NEAR(chi2_quantile(0.95, 3), 7.8147, 0.03 * 7.8147);
  EXPECT_NEAR(chi2_quantile(0.999, 3), 16.266, 0.03 * 16.266);
  EXPECT_NEAR(chi2_quantile(0.975, 54), 76.192, 0.005 * 76.192);
  EXPECT_NEAR(chi2_quantile(0.025, 54), 35.586, 0.005 * 35.586);
  EXPECT_NEAR(chi2_quantile(0.99, 1), 6.635, 0.02 * 6.635);
}

TEST(StateEstimator, RejectsInvalidSettings) {
  StateEstimatorSettings s;
  s.rtk.sigma.x() = -1;
  EXPECT_FALSE(s.validate().ok());
  EXPECT_THROW(StateEstimator{s}, std::invalid_argument);
  s = {};
  s.sonar.min_range = 6;
  EXPECT_FALSE(s.validate().ok());
  EXPECT_TRUE(StateEstimatorSettings{}.validate().ok());
}

TEST(StateEstimator, StaticImuKeepsStateAndGrowsCovariance) {
  auto ekf = std::make_unique<StateEstimator>();
  ASSERT_TRUE(ekf->initialize(Stamp(0), {1, 2, 3}, Eigen::Vector3d::Zero(),
                              Eigen::Quaterniond::Identity())
                  .ok());
  const double tr0 = ekf->covariance().topLeftCorner<3, 3>().trace();
  for (int k = 1; k <= 400; ++k)
    ASSERT_TRUE(ekf->predict({Stamp(k * kDt), {0, 0, 9.81}, {0, 0, 0}}).ok());
  EXPECT_NEAR((ekf->state().p - Eigen::Vector3d(1, 2, 3)).norm(), 0.0, 1e-9);
  EXPECT_NEAR(ekf->state().v.norm(), 0.0, 1e-9);
  EXPECT_GT((ekf->covariance().topLeftCorner<3, 3>().trace()), tr0);
  const Odometry o = ekf->odometry();
  EXPECT_NEAR(o.stamp.sec, 1.0, 1e-12);
  EXPECT_NEAR(o.acceleration.norm(), 0.0, 1e-9);
}

TEST(StateEstimator, CovariancePropagationIsPhiPPhiTransposePlusQ) {
  // The prediction's covariance (computed by Phi's 3 x 3 blocks) against a dense Phi built from
  // the header's formulas, on a correlated P: after 2 s of a flight with RTK, VIO and sonar.
  StateEstimatorSettings s;
  auto ekf = std::make_unique<StateEstimator>(s);
  FlightSim sim(3);
  const auto t0 = flight_truth(0.0);
  ASSERT_TRUE(ekf->initialize(Stamp(0.0), t0.p, t0.v, t0.q).ok());
  int k = 1;
  for (; k <= 800; ++k) {
    const double t = k * kDt;
    ASSERT_TRUE(ekf->predict(sim.imu(t, kDt)).ok());
    if (k % 40 == 0) ekf->update_rtk({Stamp(t), sim.rtk(t)});
    if (k % 8 == 0) ekf->update_vio({Stamp(t), sim.vio_body(t)});
    if (k % 20 == 0) ekf->update_sonar({Stamp(t), sim.sonar(t)});
  }
  const NavState x = ekf->state();
  const Mat15 P = ekf->covariance();
  ASSERT_GT((P.block<3, 3>(0, 6).norm()), 1e-6 * (P.block<3, 3>(0, 0).norm()));  // correlated
  const ImuSample imu = sim.imu(k * kDt, kDt);
  ASSERT_TRUE(ekf->predict(imu).ok());

  const Vec3 w = imu.gyro - x.bg, f = imu.accel - x.ba;
  const Mat3 R = (x.q * flytrap::quaternion_exp(Vec3(0.5 * kDt * w))).toRotationMatrix();
  Mat3 Sf;
  Sf << 0, -f.z(), f.y(), f.z(), 0, -f.x(), -f.y(), f.x(), 0;
  Mat15 Phi = Mat15::Identity();
  Phi.block<3, 3>(0, 3) = kDt * Mat3::Identity();
  Phi.block<3, 3>(0, 6) = -0.5 * kDt * kDt * R * Sf;
  Phi.block<3, 3>(0, 9) = -0.5 * kDt * kDt * R;
  Phi.block<3, 3>(3, 6) = -kDt * R * Sf;
  Phi.block<3, 3>(3, 9) = -kDt * R;
  Phi.block<3, 3>(6, 6) = flytrap::quaternion_exp(Vec3(kDt * w)).toRotationMatrix().transpose();
  Phi.block<3, 3>(6, 12) = -kDt * Mat3::Identity();
  Mat15 expected = Phi * P * Phi.transpose();
  const double qa = s.imu.accel_noise_density * s.imu.accel_noise_density;
  const double qg = s.imu.gyro_noise_density * s.imu.gyro_noise_density;
  for (int i = 0; i < 3; ++i) {
    expected(i, i) += qa * kDt * kDt * kDt / 3.0;
    expected(i, 3 + i) += qa * kDt * kDt / 2.0;
    expected(3 + i, i) += qa * kDt * kDt / 2.0;
    expected(3 + i, 3 + i) += qa * kDt;
    expected(6 + i, 6 + i) += qg * kDt;
    expected(9 + i, 9 + i) += s.imu.accel_bias_walk * s.imu.accel_bias_walk * kDt;
    expected(12 + i, 12 + i) += s.imu.gyro_bias_walk * s.imu.gyro_bias_walk * kDt;
  }
  // entry by entry, relative to the entry's scale (sqrt(P_ii P_jj)); round-off is ~1e-16
  const Mat15& got = ekf->covariance();
  double worst = 0;
  for (int i = 0; i < 15; ++i)
    for (int j = 0; j < 15; ++j)
      worst = std::max(worst, std::abs(got(i, j) - expected(i, j)) / std::sqrt(expected(i, i) * expected(j, j)));
  EXPECT_LT(worst, 1e-12);
}

TEST(StateEstimator, PositionRmseUnder5cmWithRtk) {
  RunConfig c;
  c.seed = 11;
  const RunResult r = run_flight(c);
  std::printf("RTK on time: position RMSE %.2f cm, rtk accepted %ld gated %ld, vio gated %ld\n", 100 * r.rmse,
              r.stats.rtk.accepted, r.stats.rtk.gated, r.stats.vio.gated);
  EXPECT_LT(r.rmse, 0.05);
  EXPECT_GT(r.stats.rtk.accepted, 590);
  EXPECT_EQ(r.stats.imu.accepted, 24000);
}

TEST(StateEstimator, WorldFrameVioAlsoWorks) {
  RunConfig c;
  c.seed = 12;
  c.vio_frame = VelocityFrame::World;
  c.duration = 30;
  const RunResult r = run_flight(c);
  EXPECT_LT(r.rmse, 0.05);
  EXPECT_GT(r.stats.vio.accepted, 0.99 * 30 * 50);
}

TEST(StateEstimator, NeesInside95PercentBoundsMonteCarlo) {
  constexpr int M = 6;
  std::vector<RunResult> runs;
  for (int m = 0; m < M; ++m) {
    RunConfig c;
    c.seed = 100 + m;
    c.rtk_delay_steps = 40;
    c.rtk_delay_assumed = 0.1;
    runs.push_back(run_flight(c));
  }
  const double lo = flytrap::est::chi2_quantile(0.025, 9 * M) / M;
  const double hi = flytrap::est::chi2_quantile(0.975, 9 * M) / M;
  int inside = 0, count = 0;
  double mean9 = 0, mean15 = 0;
  for (std::size_t i = 0; i < runs[0].samples.size(); ++i) {
    if (runs[0].samples[i].t < 5.0) continue;
    double a9 = 0, a15 = 0;
    for (const auto& r : runs) {
      a9 += r.samples[i].nees9 / M;
      a15 += r.samples[i].nees15 / M;
    }
    inside += (a9 >= lo && a9 <= hi);
    ++count;
    mean9 += a9;
    mean15 += a15;
  }
  mean9 /= count;
  mean15 /= count;
  const double frac = double(inside) / count;
  std::printf("NEES (p,v,theta; %d runs): mean %.2f (dof 9), %.1f %% of %d epochs inside the 95 %% "
              "band [%.2f, %.2f]; 15-state mean %.2f\n",
              M, mean9, 100 * frac, count, lo, hi, mean15);
  EXPECT_GE(frac, 0.85);
  EXPECT_GT(mean9, 0.75 * 9);
  EXPECT_LT(mean9, 1.25 * 9);
  EXPECT_GT(mean15, 0.7 * 15);
  EXPECT_LT(mean15, 1.3 * 15);
  for (const auto& r : runs) EXPECT_LT(r.rmse, 0.05);
}

TEST(StateEstimator, DelayedRtkCompensationGain) {
  RunConfig c;
  c.seed = 21;
  c.rtk_delay_steps = 40;  // 100 ms
  c.rtk_delay_assumed = 0.1;
  const RunResult comp = run_flight(c);
  c.rtk_delay_assumed = 0.0;
  c.rtk_gating = false;  // let the stale fixes in, to show the bias they cause
  const RunResult naive = run_flight(c);
  c.rtk_gating = true;
  const RunResult naive_gated = run_flight(c);
  std::printf("RTK delayed 100 ms: compensated RMSE %.2f cm (%ld replays, %ld steps); "
              "uncompensated %.2f cm (no gate), %.2f cm with gate (%ld of %ld fixes gated)\n",
              100 * comp.rmse, comp.stats.repropagations, comp.stats.repropagated_steps,
              100 * naive.rmse, 100 * naive_gated.rmse, naive_gated.stats.rtk.gated,
              naive_gated.stats.rtk.gated + naive_gated.stats.rtk.accepted);
  EXPECT_LT(comp.rmse, 0.05);
  EXPECT_GT(naive.rmse, 3.0 * comp.rmse);
  EXPECT_GT(naive_gated.rmse, 2.0 * comp.rmse);
  EXPECT_EQ(comp.stats.rtk.gated, 0);
  EXPECT_GE(comp.stats.repropagations, 590);
}

TEST(StateEstimator, RtkDropoutCovarianceGrowsAndRecovers) {
  RunConfig c;
  c.seed = 31;
  c.rtk_delay_steps = 40;
  c.rtk_delay_assumed = 0.1;
  c.dropout_start = 20.0;
  c.dropout_end = 30.0;
  const RunResult r = run_flight(c);
  auto at = [&](double t) {
    for (const auto& s : r.samples)
      if (s.t >= t) return s;
    return r.samples.back();
  };
  const Sample before = at(19.9), end = at(30.0), after = at(33.0);
  std::printf("dropout: pos cov trace %.2e m^2 at 19.9 s, %.2e at 30 s, %.2e at 33 s; error %.1f, "
              "%.1f, %.1f cm\n",
              before.pos_trace, end.pos_trace, after.pos_trace, 100 * before.pos_err,
              100 * end.pos_err, 100 * after.pos_err);
  EXPECT_GT(end.pos_trace, 4.0 * before.pos_trace);
  // Grows (almost) monotonically through the dropout (sampled every 0.1 s).
  double prev = before.pos_trace;
  int drops = 0;
  for (const auto& s : r.samples)
    if (s.t > 20.2 && s.t < 30.0) {
      drops += s.pos_trace < 0.99 * prev;
      prev = s.pos_trace;
    }
  EXPECT_EQ(drops, 0);
  EXPECT_LT(end.pos_err, 3.0 * std::sqrt(end.pos_trace) + 0.01);
  EXPECT_LT(after.pos_trace, 2.0 * before.pos_trace);
  EXPECT_LT(after.pos_err, 0.05);
  EXPECT_EQ(r.stats.rtk.gated, 0);
}

TEST(StateEstimator, DelayedReplayEqualsOnTimeDelivery) {
  // The same measurements delivered on time (delay 0) and 100 ms late (delay setting 0.1) must
  // give the same estimate once everything has arrived.
  StateEstimatorSettings s0, s1;
  s1.rtk.delay = 0.1;
  for (auto* s : {&s0, &s1}) s->rtk.gating = s->vio.gating = false;  // identical decisions
  auto a = std::make_unique<StateEstimator>(s0);
  auto b = std::make_unique<StateEstimator>(s1);
  const auto tr = flight_truth(0.0);
  a->initialize(Stamp(0), tr.p, tr.v, tr.q);
  b->initialize(Stamp(0), tr.p, tr.v, tr.q);
  FlightSim sim(5);
  std::deque<std::pair<int, Eigen::Vector3d>> late;
  for (int k = 1; k <= 2000; ++k) {
    const double t = k * kDt;
    const auto imu = sim.imu(t, kDt);
    a->predict(imu);
    b->predict(imu);
    if (k % 40 == 0) {
      const Eigen::Vector3d z = sim.rtk(t);
      ASSERT_TRUE(a->update_rtk({Stamp(t), z}).ok());
      late.push_back({k + 40, z});
    }
    while (!late.empty() && late.front().first <= k) {
      ASSERT_TRUE(b->update_rtk({Stamp(late.front().first * kDt), late.front().second}).ok());
      late.pop_front();
    }
    if (k % 8 == 0) {
      const Eigen::Vector3d z = sim.vio_body(t);
      ASSERT_TRUE(a->update_vio({Stamp(t), z}).ok());
      ASSERT_TRUE(b->update_vio({Stamp(t), z}).ok());
    }
    if (k % 40 == 39 && late.empty()) {
      EXPECT_LT((a->state().p - b->state().p).norm(), 1e-8) << "t=" << t;
      EXPECT_LT((a->state().v - b->state().v).norm(), 1e-8);
      EXPECT_LT((a->covariance() - b->covariance()).norm(), 1e-10);
    }
  }
  EXPECT_GT(b->stats().repropagations, 40);
}

TEST(StateEstimator, MeasurementBetweenImuStampsIsInterpolated) {
  // Constant velocity 1 m/s along x, perfect IMU. A perfect fix valid half-way between two IMU
  // stamps has zero innovation only if the replay splits the IMU step at the validity time.
  StateEstimatorSettings s;
  s.rtk.delay = 0.05;
  auto ekf = std::make_unique<StateEstimator>(s);
  ekf->initialize(Stamp(0), Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 0, 0),
                  Eigen::Quaterniond::Identity());
  for (int k = 1; k <= 100; ++k) ekf->predict({Stamp(k * kDt), {0, 0, 9.81}, {0, 0, 0}});
  const double tv = 0.20125;  // between IMU stamps 0.2000 and 0.2025
  ASSERT_TRUE(ekf->update_rtk({Stamp(tv + 0.05), Eigen::Vector3d(tv, 0, 0)}).ok());
  EXPECT_NEAR(ekf->state().p.x(), 0.25, 1e-12);
  EXPECT_NEAR(ekf->state().v.x(), 1.0, 1e-12);
  // A fix with a 1 cm error moves the estimate (the update is really applied).
  ASSERT_TRUE(ekf->update_rtk({Stamp(tv + 0.06), Eigen::Vector3d(tv + 0.01 + 0.01, 0, 0)}).ok());
  EXPECT_GT(ekf->state().p.x(), 0.25 + 1e-4);
  EXPECT_EQ(ekf->stats().repropagations, 2);
}

TEST(StateEstimator, BadInputRejectedAndCounted) {
  auto ekf = std::make_unique<StateEstimator>();
  EXPECT_EQ(ekf->predict({Stamp(0.1), {0, 0, 9.81}, {0, 0, 0}}).status, Status::NotReady);
  EXPECT_EQ(ekf->update_rtk({Stamp(0.1), {0, 0, 0}}).status, Status::NotReady);
  EXPECT_EQ(ekf->initialize(Stamp(0), {NAN, 0, 0}, {0, 0, 0}, Eigen::Quaterniond::Identity())
                .status,
            Status::InvalidInput);
  ASSERT_TRUE(
      ekf->initialize(Stamp(0), {0, 0, 2}, {0, 0, 0}, Eigen::Quaterniond::Identity()).ok());
  for (int k = 1; k <= 40; ++k) ASSERT_TRUE(ekf->predict({Stamp(k * kDt), {0, 0, 9.81}, {}}).ok());
  const NavState before = ekf->state();
  EXPECT_EQ(ekf->predict({Stamp(NAN), {0, 0, 9.81}, {}}).status, Status::InvalidInput);
  EXPECT_EQ(ekf->predict({Stamp(0.2), {0, NAN, 9.81}, {}}).status, Status::InvalidInput);
  EXPECT_EQ(ekf->predict({Stamp(40 * kDt), {0, 0, 9.81}, {}}).status, Status::Rejected);  // dup
  EXPECT_EQ(ekf->predict({Stamp(0.05), {0, 0, 9.81}, {}}).status, Status::Rejected);  // old
  EXPECT_EQ(ekf->stats().imu.invalid, 2);
  EXPECT_EQ(ekf->stats().imu.out_of_order, 2);
  EXPECT_EQ(ekf->stats().imu.not_ready, 1);

  EXPECT_TRUE(ekf->update_rtk({Stamp(0.1), {0, 0, 2}}).ok());
  EXPECT_EQ(ekf->update_rtk({Stamp(0.1), {0, 0, 2}}).status, Status::Rejected);   // duplicate
  EXPECT_EQ(ekf->update_rtk({Stamp(0.09), {0, 0, 2}}).status, Status::Rejected);  // out of order
  EXPECT_EQ(ekf->update_rtk({Stamp(0.11), {NAN, 0, 2}}).status, Status::InvalidInput);
  EXPECT_EQ(ekf->update_rtk({Stamp(INFINITY), {0, 0, 2}}).status, Status::InvalidInput);
  EXPECT_EQ(ekf->update_rtk({Stamp(0.2), {0, 0, 2}}).status, Status::Rejected);   // future
  EXPECT_EQ(ekf->update_rtk({Stamp(0.1005), {50, 0, 2}}).status, Status::Rejected);  // gate
  EXPECT_EQ(ekf->update_vio({Stamp(0.1), {NAN, 0, 0}}).status, Status::InvalidInput);
  EXPECT_EQ(ekf->update_sonar({Stamp(0.1), 7.5}).status, Status::Rejected);  // out of range
  EXPECT_EQ(ekf->update_sonar({Stamp(0.1), 0.1}).status, Status::Rejected);
  EXPECT_TRUE(ekf->update_sonar({Stamp(0.1), 2.0}).ok());
  const SensorStats& r = ekf->stats().rtk;
  EXPECT_EQ(r.accepted, 1);
  EXPECT_EQ(r.out_of_order, 2);
  EXPECT_EQ(r.invalid, 2);
  EXPECT_EQ(r.out_of_range, 1);
  EXPECT_EQ(r.gated, 1);
  EXPECT_EQ(ekf->stats().sonar.out_of_range, 2);
  EXPECT_EQ(ekf->stats().vio.invalid, 1);
  EXPECT_TRUE(ekf->state().p.allFinite());
  EXPECT_LT((ekf->state().p - before.p).norm(), 0.01);
  EXPECT_TRUE(ekf->covariance().allFinite());

  // Stale: validity time older than the buffered history (0.64 s).
  for (int k = 41; k <= 400; ++k) ekf->predict({Stamp(k * kDt), {0, 0, 9.81}, {}});
  StateEstimatorSettings s;
  s.vio.delay = 0.9;
  auto e2 = std::make_unique<StateEstimator>(s);
  e2->initialize(Stamp(0), {0, 0, 2}, {0, 0, 0}, Eigen::Quaterniond::Identity());
  for (int k = 1; k <= 400; ++k) e2->predict({Stamp(k * kDt), {0, 0, 9.81}, {}});
  EXPECT_EQ(e2->update_vio({Stamp(1.0), {0, 0, 0}}).status, Status::Stale);
  EXPECT_EQ(e2->stats().vio.stale, 1);
}
