// Disturbance EKF: exact Jacobian of the transition (finite differences), the update against a
// dense textbook oracle, consistency (NEES / NIS with known noise, Monte Carlo), convergence to the
// equivalent disturbance, bad input (NaN, out of order, gating, stale), bounded estimates.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "flytrap/control/disturbance_ekf.hpp"
#include "support/finite_diff.hpp"

namespace {

using flytrap::Status;
using flytrap::nmpc::DisturbanceEkf;
using flytrap::nmpc::DisturbanceEkfSettings;
using flytrap::nmpc::Odometry;
using Model = DisturbanceEkf::Model;

/// Wilson-Hilferty approximation of the chi-square quantile with k dof at normal quantile z.
double chi2_quantile(double k, double z) {
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3.0);
}

/// A PD law on the nominal model (for exciting the filter with closed-loop-like commands).
Model::Input pd_command(const flytrap::nmpc::QuadrotorParams& q, const Eigen::Vector3d& p,
                        const Eigen::Vector3d& v, const Eigen::Vector3d& p_ref) {
  Eigen::Vector3d t = 3.0 * (p_ref - p) - 3.0 * v;
  t.z() += q.gravity;
  const double pitch = std::atan2(t.x(), t.z());
  const double roll = std::atan2(-t.y(), std::hypot(t.x(), t.z()));
  return Model::Input(std::clamp(roll / q.k_roll, -0.4, 0.4), std::clamp(pitch / q.k_pitch, -0.4, 0.4),
                      std::clamp(t.norm(), 5.0, 20.0));
}

Eigen::Vector3d excitation(double t) {
  return Eigen::Vector3d(2.0 * std::sin(1.3 * t), 1.5 * std::cos(0.9 * t), 0.5 * std::sin(2.0 * t));
}

TEST(DisturbanceEkf, TransitionJacobianMatchesFiniteDifferences) {
  DisturbanceEkf ekf;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 6; ++trial) {
    DisturbanceEkf::State x;
    for (int i = 0; i < 13; ++i) x(i) = U(rng);
    x.segment<3>(3) *= 8.0;                   // velocities up to 8 m/s (drag terms matter)
    x.segment<2>(6) *= 0.4;                   // roll, pitch
    x(8) *= 3.0;                              // yaw
    x.segment<3>(9) *= 3.0;                   // a_ext
    x(12) = 1.0 + 0.3 * U(rng);               // thrust scale
    const Model::Input u(0.3 * U(rng), 0.3 * U(rng), 9.8 + 4.0 * U(rng));
    const double r = 0.5 * U(rng);
    for (double dt : {0.0025, 0.01, 0.1}) {
      DisturbanceEkf::Covariance Phi;
      ekf.transition(x, u, r, dt, &Phi);
      auto f = [&](const Eigen::VectorXd& xx) -> Eigen::VectorXd {
        const DisturbanceEkf::State s = xx;
        return ekf.transition(s, u, r, dt, nullptr);
      };
      const Eigen::MatrixXd Jfd = flytrap::test::jacobian_fd(f, Eigen::VectorXd(x));
      EXPECT_LT(flytrap::test::relative_error(Phi, Jfd), 1e-7) << "trial " << trial << " dt " << dt;
    }
  }
}

TEST(DisturbanceEkf, UpdateMatchesTheDenseTextbookFormulas) {
  DisturbanceEkf ekf;
  Odometry z0;
  z0.t = 0.0;
  z0.p = Eigen::Vector3d(1, 2, 3);
  ASSERT_TRUE(ekf.update(z0));
  ekf.set_command(0.0, Model::Input(0.1, -0.05, 10.5), 0.2);
  ekf.predict(0.004);  // the filter now holds the prediction
  const DisturbanceEkf::State xm = ekf.state();
  const DisturbanceEkf::Covariance Pm = ekf.covariance();
  Odometry z;
  z.t = 0.004;
  z.p = xm.head<3>() + Eigen::Vector3d(0.01, -0.02, 0.005);
  z.v = xm.segment<3>(3) + Eigen::Vector3d(0.03, 0.01, -0.02);
  z.rpy = xm.segment<3>(6) + Eigen::Vector3d(0.004, -0.003, 0.002);
  const auto res = ekf.update(z);
  ASSERT_EQ(res.status, Status::Ok) << res.message.c_str();

  // oracle: dynamic-size dense algebra, explicit inverse
  const auto& s = ekf.settings();
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(9, 13);
  H.leftCols(9).setIdentity();
  Eigen::VectorXd rd(9);
  rd << Eigen::Vector3d::Constant(s.r_position * s.r_position), Eigen::Vector3d::Constant(s.r_velocity * s.r_velocity),
      Eigen::Vector3d::Constant(s.r_attitude * s.r_attitude);
  const Eigen::MatrixXd R = rd.asDiagonal();
  const Eigen::MatrixXd P = Pm;
  Eigen::VectorXd y(9);
  y << z.p - xm.head<3>(), z.v - xm.segment<3>(3), z.rpy - xm.segment<3>(6);
  const Eigen::MatrixXd S = H * P * H.transpose() + R;
  const Eigen::MatrixXd K = P * H.transpose() * S.inverse();
  const Eigen::VectorXd xp = Eigen::VectorXd(xm) + K * y;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(13, 13);
  const Eigen::MatrixXd Pp = (I - K * H) * P * (I - K * H).transpose() + K * R * K.transpose();
  EXPECT_NEAR(res.nis, y.dot(S.inverse() * y), 1e-9 * (1 + res.nis));
  EXPECT_LT((Eigen::VectorXd(ekf.state()) - xp).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((Eigen::MatrixXd(ekf.covariance()) - Pp).cwiseAbs().maxCoeff(), 1e-12);
  // for the optimal gain, Joseph equals the short form (I - K H) P
  EXPECT_LT((Pp - (I - K * H) * P).cwiseAbs().maxCoeff(), 1e-10);
}

// Monte Carlo consistency with known noise: the truth is the filter's own discrete model driven by
// white noise of exactly the covariance the filter assumes, at irregular rates (100..400 Hz), in
// closed loop with a PD law. The average NEES of the disturbance estimate over 200 runs lies in
// the two-sided 95 % chi-square bounds, and the average NIS is 9.
TEST(DisturbanceEkf, NeesOfTheDisturbanceIsInsideChiSquareBounds) {
  DisturbanceEkfSettings st;
  st.gate_threshold = 0.0;  // no gating: the test checks the Gaussian filter itself
  const int runs = 200;
  const double t_end = 2.5;
  std::mt19937 rng(2024);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> udt(0.0025, 0.01);
  double nees3 = 0.0, nees4 = 0.0, nis_sum = 0.0, nees3_time = 0.0;
  long nis_count = 0, nees_time_count = 0;
  DisturbanceEkf ekf(st);
  for (int run = 0; run < runs; ++run) {
    ekf.reset();
    DisturbanceEkf::State xt = DisturbanceEkf::State::Zero();
    xt.head<3>() = Eigen::Vector3d(n01(rng), n01(rng), 5 + n01(rng));
    xt.segment<3>(3) = 0.5 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    xt.segment<3>(6) = Eigen::Vector3d(0.05 * n01(rng), 0.05 * n01(rng), n01(rng));
    for (int i = 0; i < 3; ++i) xt(9 + i) = st.initial_external(i) + st.p0_external * n01(rng);
    xt(12) = st.initial_thrust_scale + st.p0_thrust_scale * n01(rng);
    double t = 0.0;
    auto measure = [&]() {
      Odometry z;
      z.t = t;
      for (int i = 0; i < 3; ++i) {
        z.p(i) = xt(i) + st.r_position * n01(rng);
        z.v(i) = xt(3 + i) + st.r_velocity * n01(rng);
        z.rpy(i) = xt(6 + i) + st.r_attitude * n01(rng);
      }
      return z;
    };
    ASSERT_TRUE(ekf.update(measure()));
    while (t < t_end) {
      const DisturbanceEkf::State& xh = ekf.state();
      const Model::Input u = pd_command(st.vehicle, xh.head<3>(), xh.segment<3>(3), excitation(t));
      ASSERT_TRUE(ekf.set_command(t, u, 0.0));
      const double dt = udt(rng);
      xt = ekf.transition(xt, u, 0.0, dt, nullptr);
      const DisturbanceEkf::State q = ekf.process_noise_diagonal(dt);
      for (int i = 0; i < 13; ++i) xt(i) += std::sqrt(q(i)) * n01(rng);
      t += dt;
      const auto r = ekf.update(measure());
      ASSERT_EQ(r.status, Status::Ok) << r.message.c_str();
      nis_sum += r.nis;
      ++nis_count;
      if (t > 1.0) {
        nees3_time += ekf.nees_external(xt.segment<3>(9));
        ++nees_time_count;
      }
    }
    nees3 += ekf.nees_external(xt.segment<3>(9));
    nees4 += ekf.nees_disturbance(xt.segment<3>(9), xt(12));
  }
  nees3 /= runs;
  nees4 /= runs;
  const double lo3 = chi2_quantile(3.0 * runs, -1.96) / runs, hi3 = chi2_quantile(3.0 * runs, 1.96) / runs;
  const double lo4 = chi2_quantile(4.0 * runs, -1.96) / runs, hi4 = chi2_quantile(4.0 * runs, 1.96) / runs;
  EXPECT_GT(nees3, lo3);
  EXPECT_LT(nees3, hi3);
  EXPECT_GT(nees4, lo4);
  EXPECT_LT(nees4, hi4);
  // time average too (correlated samples: only a loose check)
  EXPECT_NEAR(nees3_time / nees_time_count, 3.0, 0.5);
  EXPECT_NEAR(nis_sum / nis_count, 9.0, 0.3);
  RecordProperty("anees_external", std::to_string(nees3));
  RecordProperty("anees_disturbance", std::to_string(nees4));
}

// Constant true disturbance (1.5, -1, 0) m/s^2 and 20 % extra mass (s = 1/1.2): in hover with the
// compensating command, the filter's equivalent acceleration converges to a + (s - 1) T z_B.
TEST(DisturbanceEkf, ConvergesToTheEquivalentDisturbanceInOpenLoopHover) {
  DisturbanceEkf ekf;
  const Model model(ekf.settings().vehicle);
  Model::Param w_true;
  w_true << 1.5, -1.0, 0.0, 1.0 / 1.2;
  // the attitude and thrust that hold the vehicle still under the true disturbance
  Eigen::Vector3d tvec = Eigen::Vector3d(0, 0, model.params.gravity) - w_true.head<3>();
  const double pitch = std::atan2(tvec.x(), tvec.z());
  const double roll = std::atan2(-tvec.y(), std::hypot(tvec.x(), tvec.z()));
  const Model::Input u(roll / model.params.k_roll, pitch / model.params.k_pitch, tvec.norm() / w_true(3));
  Model::State x = Model::State::Zero();
  x(6) = roll;
  x(7) = pitch;
  double t = 0.0;
  Odometry z;
  for (int k = 0; k < 400; ++k) {  // 4 s at 100 Hz
    z.t = t;
    z.p = x.head<3>();
    z.v = x.segment<3>(3);
    z.rpy = x.segment<3>(6);
    ASSERT_EQ(ekf.update(z).status, Status::Ok);
    ekf.set_command(t, u);
    x = model.step(x, u, w_true, 0.01);
    t += 0.01;
  }
  EXPECT_LT(x.head<3>().norm(), 1e-9);  // truly at rest
  const Eigen::Vector3d expected = w_true.head<3>() * 1.2 + Eigen::Vector3d(0, 0, -0.2 * model.params.gravity);
  const Eigen::Vector3d est = ekf.equivalent_acceleration(u(2));
  EXPECT_LT((est - expected).norm(), 0.01 * expected.norm()) << est.transpose();
  EXPECT_NEAR(expected.x(), 1.8, 1e-12);
  EXPECT_NEAR(expected.z(), -1.96132, 1e-5);
}

TEST(DisturbanceEkf, NanAndOutOfOrderOdometryIsRejectedAndCounted) {
  DisturbanceEkf ekf;
  Odometry z;
  z.t = 1.0;
  EXPECT_EQ(ekf.health(1.0), Status::NotReady);
  z.p.x() = NAN;
  EXPECT_EQ(ekf.update(z).status, Status::InvalidInput);
  EXPECT_FALSE(ekf.initialized());
  z.p.x() = 0.0;
  ASSERT_EQ(ekf.update(z).status, Status::Ok);
  const DisturbanceEkf::State x0 = ekf.state();
  z.t = 1.0;  // duplicate
  EXPECT_EQ(ekf.update(z).status, Status::Rejected);
  z.t = 0.5;  // older
  auto r = ekf.update(z);
  EXPECT_EQ(r.status, Status::Rejected);
  EXPECT_NE(r.message.view().find("out of order"), std::string_view::npos);
  z.t = NAN;
  EXPECT_EQ(ekf.update(z).status, Status::InvalidInput);
  z.t = 1.01;
  z.rpy.y() = INFINITY;
  EXPECT_EQ(ekf.update(z).status, Status::InvalidInput);
  EXPECT_EQ(ekf.stats().rejected_order, 2);
  EXPECT_EQ(ekf.stats().rejected_invalid, 3);
  EXPECT_EQ(ekf.stats().updates, 1);
  EXPECT_EQ(ekf.state(), x0);
  EXPECT_EQ(ekf.set_command(1.0, Model::Input(NAN, 0, 9.8)).status, Status::InvalidInput);
  EXPECT_EQ(ekf.stats().invalid_commands, 1);
  EXPECT_TRUE(ekf.command().allFinite());
}

TEST(DisturbanceEkf, StaleAfterTimeoutAndReinitializedAfterALongGap) {
  DisturbanceEkf ekf;
  Odometry z;
  z.t = 0.0;
  ASSERT_TRUE(ekf.update(z));
  ekf.set_command(0.0, ekf.model().hover_input());
  EXPECT_EQ(ekf.health(0.05), Status::Ok);
  EXPECT_EQ(ekf.health(0.2), Status::Stale);
  ekf.predict(0.2);  // predicting alone does not make it fresh
  EXPECT_EQ(ekf.health(0.2), Status::Stale);
  z.t = 2.0;
  z.p = Eigen::Vector3d(5, 0, 0);
  ASSERT_TRUE(ekf.update(z));
  EXPECT_EQ(ekf.stats().reinitializations, 1);
  EXPECT_EQ(ekf.state().head<3>(), Eigen::Vector3d(5, 0, 0));
  EXPECT_EQ(ekf.health(2.0), Status::Ok);
  EXPECT_TRUE(ekf.state().allFinite());
  ekf.reset();
  EXPECT_EQ(ekf.health(2.0), Status::NotReady);
  EXPECT_EQ(ekf.stats().updates, 0);
}

TEST(DisturbanceEkf, OutliersAreGatedAndAPersistentJumpIsAcceptedEventually) {
  DisturbanceEkfSettings st;
  st.max_consecutive_rejections = 5;
  DisturbanceEkf ekf(st);
  Odometry z;
  ASSERT_TRUE(ekf.update(z));
  ekf.set_command(0.0, ekf.model().hover_input());
  for (int k = 1; k <= 50; ++k) {
    z.t = 0.01 * k;
    ASSERT_TRUE(ekf.update(z));
  }
  const DisturbanceEkf::State before = ekf.state();
  z.t = 0.51;
  z.p.x() = 3.0;  // a 3 m jump: NIS in the thousands
  auto r = ekf.update(z);
  EXPECT_EQ(r.status, Status::Rejected);
  EXPECT_GT(r.nis, st.gate_threshold);
  EXPECT_EQ(ekf.stats().rejected_gate, 1);
  EXPECT_NEAR((ekf.state() - before).head<3>().norm(), 0.0, 1e-3);  // only the prediction moved it
  for (int k = 52; k <= 60; ++k) {
    z.t = 0.01 * k;
    ekf.update(z);
  }
  EXPECT_EQ(ekf.stats().rejected_gate, 5);
  EXPECT_GE(ekf.stats().forced_updates, 1);
  EXPECT_GT(ekf.state().x(), 1.0);  // it re-synchronized toward the persistent measurement
}

TEST(DisturbanceEkf, EstimatesStayBounded) {
  DisturbanceEkfSettings st;
  st.a_ext_max = 4.0;
  st.s_max = 1.3;
  st.gate_threshold = 0.0;
  DisturbanceEkf ekf(st);
  Odometry z;
  ASSERT_TRUE(ekf.update(z));
  ekf.set_command(0.0, Model::Input(0, 0, 9.8066));
  // the vehicle "falls up" at 30 m/s^2: far beyond what the bounds allow
  for (int k = 1; k <= 200; ++k) {
    const double t = 0.01 * k;
    z.t = t;
    z.p = Eigen::Vector3d(15.0 * t * t, 0, 15.0 * t * t);
    z.v = Eigen::Vector3d(30.0 * t, 0, 30.0 * t);
    ekf.update(z);
  }
  EXPECT_LE(ekf.external_acceleration().cwiseAbs().maxCoeff(), 4.0);
  EXPECT_LE(ekf.thrust_scale(), 1.3);
  EXPECT_GE(ekf.thrust_scale(), st.s_min);
  EXPECT_TRUE(ekf.covariance().allFinite());
}

TEST(DisturbanceEkf, ThrustScaleHeldWhenNotEstimated) {
  DisturbanceEkfSettings st;
  st.estimate_thrust_scale = false;
  st.initial_thrust_scale = 0.9;
  DisturbanceEkf ekf(st);
  Odometry z;
  ASSERT_TRUE(ekf.update(z));
  ekf.set_command(0.0, Model::Input(0.1, 0, 12.0));
  for (int k = 1; k <= 100; ++k) {
    z.t = 0.01 * k;
    z.v.z() = 0.5 * z.t;
    ekf.update(z);
  }
  EXPECT_EQ(ekf.thrust_scale(), 0.9);
  EXPECT_EQ(ekf.covariance()(12, 12), 0.0);
}

TEST(DisturbanceEkf, InvalidSettingsAreRejected) {
  DisturbanceEkfSettings st;
  st.r_position = -1.0;
  DisturbanceEkf ekf;
  auto r = ekf.set_settings(st);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("r_position"), std::string_view::npos);
  EXPECT_THROW(DisturbanceEkf bad(st), std::invalid_argument);
  st = {};
  st.s_min = 2.0;
  st.s_max = 1.0;
  EXPECT_EQ(st.validate().status, Status::InvalidInput);
}

}  // namespace
