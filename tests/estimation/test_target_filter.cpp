#include <gtest/gtest.h>

#include <random>

#include "flytrap/estimation/target_filter.hpp"

using flytrap::Stamp;
using flytrap::Status;
using namespace flytrap::est;

namespace {
Eigen::Matrix3d iso(double s) { return s * s * Eigen::Matrix3d::Identity(); }
}  // namespace

TEST(TargetFilter, ConsistentOnItsOwnModelMonteCarlo) {
  // Truth drawn from the filter's own discrete model (white acceleration), so the normalized
  // estimation error squared must follow chi2(6) on average.
  for (MotionModel model : {MotionModel::ConstantVelocity, MotionModel::ConstantAcceleration}) {
    TargetFilterSettings s;
    s.model = model;
    s.process_noise = model == MotionModel::ConstantVelocity ? 2.0 : 1.0;
    s.gate_probability = 0.999999;  // no gating on consistent data
    const int dof = model == MotionModel::ConstantVelocity ? 6 : 9;
    const int runs = 40, steps = 150;
    const double dt = 0.05, sz = 0.3;
    std::mt19937 rng(7);
    std::normal_distribution<double> N(0, 1);
    double nees_sum = 0;
    long n = 0;
    for (int r = 0; r < runs; ++r) {
      TargetFilter kf(s);
      // Truth starts at a state drawn from the filter's prior around the first measurement.
      Eigen::Matrix<double, 9, 1> x = Eigen::Matrix<double, 9, 1>::Zero();
      x.head<3>() << 10, -5, 8;
      Eigen::Vector3d z0 = x.head<3>();
      for (int i = 0; i < 3; ++i) z0[i] += sz * N(rng);
      // make the truth consistent with the prior: p = z0 - noise, v ~ N(0, sv^2), a ~ N(0, sa^2)
      for (int i = 0; i < 3; ++i) {
        x[3 + i] = s.initial_velocity_sigma * N(rng);
        if (model == MotionModel::ConstantAcceleration) x[6 + i] = s.initial_acceleration_sigma * N(rng);
      }
      ASSERT_TRUE(kf.update(Stamp(0.0), z0, iso(sz)).ok());
      // Discrete process noise: sample by Cholesky of the per-axis Q.
      Eigen::Matrix3d Qa;
      if (model == MotionModel::ConstantVelocity) {
        Qa << dt * dt * dt / 3, dt * dt / 2, 0, dt * dt / 2, dt, 0, 0, 0, 1e-300;
      } else {
        const double d2 = dt * dt, d3 = d2 * dt, d4 = d3 * dt, d5 = d4 * dt;
        Qa << d5 / 20, d4 / 8, d3 / 6, d4 / 8, d3 / 3, d2 / 2, d3 / 6, d2 / 2, dt;
      }
      Qa *= s.process_noise;
      const Eigen::Matrix3d L = Eigen::LLT<Eigen::Matrix3d>(Qa).matrixL();
      for (int k = 1; k <= steps; ++k) {
        for (int i = 0; i < 3; ++i) {
          const double a = model == MotionModel::ConstantAcceleration ? x[6 + i] : 0.0;
          x[i] += dt * x[3 + i] + 0.5 * dt * dt * a;
          x[3 + i] += dt * a;
          const Eigen::Vector3d w = L * Eigen::Vector3d(N(rng), N(rng), N(rng));
          x[i] += w[0];
          x[3 + i] += w[1];
          if (model == MotionModel::ConstantAcceleration) x[6 + i] += w[2];
        }
        Eigen::Vector3d z = x.head<3>();
        for (int i = 0; i < 3; ++i) z[i] += sz * N(rng);
        ASSERT_TRUE(kf.update(Stamp(k * dt), z, iso(sz)).ok()) << k;
        if (k > 20) {
          const Eigen::Matrix<double, 9, 1> e = x - kf.state();
          const Eigen::MatrixXd P = kf.covariance().topLeftCorner(dof, dof);
          nees_sum += e.head(dof).dot(P.ldlt().solve(e.head(dof)));
          ++n;
        }
      }
    }
    const double anees = nees_sum / n;
    EXPECT_GT(anees, 0.85 * dof) << int(model);
    EXPECT_LT(anees, 1.15 * dof) << int(model);
  }
}

TEST(TargetFilter, ConstantAccelerationModelTracksAcceleratingTarget) {
  std::mt19937 rng(3);
  std::normal_distribution<double> N(0, 1);
  TargetFilterSettings cv, ca;
  ca.model = MotionModel::ConstantAcceleration;
  ca.process_noise = 0.05;  // truly constant acceleration: little jerk
  TargetFilter kcv(cv), kca(ca);
  const Eigen::Vector3d a(1.5, -0.5, 0.2), v0(3, 1, 0);
  double err_cv = 0, err_ca = 0;
  for (int k = 0; k <= 200; ++k) {
    const double t = 0.05 * k;
    const Eigen::Vector3d p = v0 * t + 0.5 * a * t * t;
    const Eigen::Vector3d z = p + 0.1 * Eigen::Vector3d(N(rng), N(rng), N(rng));
    kcv.update(Stamp(t), z, iso(0.1));  // the lagging CV model is sometimes (rightly) gated
    ASSERT_TRUE(kca.update(Stamp(t), z, iso(0.1)).ok());
    if (k > 100) {
      // one-second-ahead prediction error
      const Eigen::Vector3d pf = v0 * (t + 1) + 0.5 * a * (t + 1) * (t + 1);
      err_cv += (kcv.predict(Stamp(t + 1)).position - pf).norm() / 100;
      err_ca += (kca.predict(Stamp(t + 1)).position - pf).norm() / 100;
    }
  }
  EXPECT_LT((kca.state().tail<3>() - a).norm(), 0.3);
  EXPECT_LT(err_ca, 0.5 * err_cv);
  EXPECT_LT(err_ca, 0.3);
}

TEST(TargetFilter, PredictExtrapolatesWithoutChangingState) {
  TargetFilterSettings s;
  s.model = MotionModel::ConstantAcceleration;
  TargetFilter kf(s);
  ASSERT_TRUE(kf.update(Stamp(1.0), {1, 2, 3}, iso(0.1)).ok());
  const auto before = kf.state();
  const TargetPrediction p = kf.predict(Stamp(1.5));
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(kf.state(), before);
  const Eigen::Matrix<double, 9, 1> x = kf.state();
  const Eigen::Vector3d expect = x.head<3>() + 0.5 * x.segment<3>(3) + 0.125 * x.tail<3>();
  EXPECT_LT((p.position - expect).norm(), 1e-12);
  EXPECT_GT(p.position_covariance.trace(), (kf.covariance().topLeftCorner<3, 3>().trace()));
  EXPECT_EQ(TargetFilter().predict(Stamp(0)).status, Status::NotReady);
  EXPECT_EQ(kf.predict(Stamp(NAN)).status, Status::InvalidInput);
}

TEST(TargetFilter, GatingRejectsOutliersAndRestartsOnPersistentJump) {
  TargetFilter kf;
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(kf.update(Stamp(0.1 * k), {0, 0, 5}, iso(0.1)).ok());
  const flytrap::Result r = kf.update(Stamp(2.0), {20, 0, 5}, iso(0.1));
  EXPECT_EQ(r.status, Status::Rejected);
  EXPECT_LT(kf.state().head<3>().norm(), 5.01);
  for (int k = 1; k < 4; ++k)
    EXPECT_EQ(kf.update(Stamp(2.0 + 0.1 * k), {20, 0, 5}, iso(0.1)).status, Status::Rejected);
  EXPECT_TRUE(kf.update(Stamp(2.5), {20, 0, 5}, iso(0.1)).ok());  // 5th: restart
  EXPECT_EQ(kf.stats().restarts, 1);
  EXPECT_EQ(kf.stats().gated, 5);
  EXPECT_NEAR(kf.state()[0], 20.0, 1e-12);
}

TEST(TargetFilter, TrackLostAfterTimeout) {
  TargetFilterSettings s;
  s.lost_timeout = 1.0;
  TargetFilter kf(s);
  ASSERT_TRUE(kf.update(Stamp(0), {0, 0, 0}, iso(0.1)).ok());
  ASSERT_TRUE(kf.update(Stamp(0.1), {0.1, 0, 0}, iso(0.1)).ok());
  EXPECT_FALSE(kf.lost(Stamp(1.0)));
  EXPECT_TRUE(kf.lost(Stamp(1.2)));
  EXPECT_EQ(kf.predict(Stamp(1.2)).status, Status::Stale);
  ASSERT_TRUE(kf.update(Stamp(1.3), {50, 0, 0}, iso(0.1)).ok());  // restart, not gated
  EXPECT_FALSE(kf.lost(Stamp(1.3)));
  EXPECT_NEAR(kf.state()[0], 50.0, 1e-12);
  EXPECT_EQ(kf.stats().restarts, 1);
}

TEST(TargetFilter, BadInputRejectedAndCounted) {
  TargetFilter kf;
  EXPECT_EQ(kf.update(Stamp(NAN), {0, 0, 0}, iso(0.1)).status, Status::InvalidInput);
  EXPECT_EQ(kf.update(Stamp(0), {0, NAN, 0}, iso(0.1)).status, Status::InvalidInput);
  EXPECT_EQ(kf.update(Stamp(0), {0, 0, 0}, -iso(0.1)).status, Status::InvalidInput);
  Eigen::Matrix3d asym = iso(0.1);
  asym(0, 1) = 0.005;
  EXPECT_EQ(kf.update(Stamp(0), {0, 0, 0}, asym).status, Status::InvalidInput);
  ASSERT_TRUE(kf.update(Stamp(1), {0, 0, 0}, iso(0.1)).ok());
  EXPECT_EQ(kf.update(Stamp(1), {0, 0, 0}, iso(0.1)).status, Status::Rejected);
  EXPECT_EQ(kf.update(Stamp(0.5), {0, 0, 0}, iso(0.1)).status, Status::Rejected);
  EXPECT_EQ(kf.stats().invalid, 4);
  EXPECT_EQ(kf.stats().out_of_order, 2);
  EXPECT_TRUE(kf.state().allFinite());
  TargetFilterSettings bad;
  bad.lost_timeout = 0;
  EXPECT_THROW(TargetFilter{bad}, std::invalid_argument);
}
