// Quadrotor model and tracking OCP: Jacobians against central finite differences, the exact
// discretization against a fine integration, the CARE terminal weight against the reference.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <limits>
#include <random>

#include "flytrap/control/detail/fast_step.hpp"
#include "flytrap/control/quadrotor_model.hpp"
#include "flytrap/control/tracking_ocp.hpp"
#include "support/finite_diff.hpp"

namespace {

using flytrap::nmpc::QuadrotorModel;
using flytrap::nmpc::QuadrotorParams;
using flytrap::nmpc::TrackingOcp;
using Model = QuadrotorModel<double>;
using flytrap::test::jacobian_fd;
using flytrap::test::relative_error;

struct Sample {
  Model::State x;
  Model::Input u;
  Model::Param w;
};

Sample random_sample(std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Sample s;
  for (int i = 0; i < 9; ++i) s.x(i) = 5.0 * U(rng);
  s.x(6) = 0.5 * U(rng);
  s.x(7) = 0.5 * U(rng);
  s.x(8) = 3.0 * U(rng);
  s.u << 0.4 * U(rng), 0.4 * U(rng), 12.0 + 6.0 * U(rng);
  s.w << U(rng), U(rng), U(rng), 1.0 + 0.3 * U(rng);
  return s;
}

Model drag_model() {
  QuadrotorParams q = QuadrotorParams::reference();
  q.drag = Eigen::Vector3d(0.05, 0.08, 0.02);  // larger than nominal so drag terms are exercised
  return Model(q);
}

TEST(QuadrotorModel, ContinuousJacobiansMatchFiniteDifferences) {
  const Model m = drag_model();
  std::mt19937 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Sample s = random_sample(rng);
    Model::MatXX fx;
    Model::MatXU fu;
    Model::MatXP fw;
    m.jacobians(s.x, s.u, s.w, fx, fu, fw);
    const Eigen::MatrixXd fx_fd = jacobian_fd([&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      return m.f(x, s.u, s.w);
    }, s.x);
    const Eigen::MatrixXd fu_fd = jacobian_fd([&](const Eigen::VectorXd& u) -> Eigen::VectorXd {
      return m.f(s.x, u, s.w);
    }, s.u);
    const Eigen::MatrixXd fw_fd = jacobian_fd([&](const Eigen::VectorXd& w) -> Eigen::VectorXd {
      return m.f(s.x, s.u, w);
    }, s.w);
    EXPECT_LT(relative_error(fx, fx_fd), 1e-7) << trial;
    EXPECT_LT(relative_error(fu, fu_fd), 1e-7) << trial;
    EXPECT_LT(relative_error(fw, fw_fd), 1e-7) << trial;
  }
}

TEST(QuadrotorModel, DiscreteSensitivitiesMatchFiniteDifferences) {
  const Model m = drag_model();
  std::mt19937 rng(12);
  for (int trial = 0; trial < 20; ++trial) {
    const Sample s = random_sample(rng);
    const double dt = trial % 2 ? 0.1 : 0.05;
    Model::MatXX A;
    Model::MatXU B;
    Model::MatXP P;
    const Model::State xn = m.step(s.x, s.u, s.w, dt, &A, &B, &P);
    EXPECT_LT((xn - m.step(s.x, s.u, s.w, dt)).norm(), 1e-15);
    const Eigen::MatrixXd A_fd = jacobian_fd([&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      return m.step(x, s.u, s.w, dt);
    }, s.x);
    const Eigen::MatrixXd B_fd = jacobian_fd([&](const Eigen::VectorXd& u) -> Eigen::VectorXd {
      return m.step(s.x, u, s.w, dt);
    }, s.u);
    const Eigen::MatrixXd P_fd = jacobian_fd([&](const Eigen::VectorXd& w) -> Eigen::VectorXd {
      return m.step(s.x, s.u, w, dt);
    }, s.w);
    EXPECT_LT(relative_error(A, A_fd), 1e-8) << trial;
    EXPECT_LT(relative_error(B, B_fd), 1e-8) << trial;
    EXPECT_LT(relative_error(P, P_fd), 1e-8) << trial;
  }
}

// The solver's specialised linearization (detail/fast_step.hpp) is the same map as
// QuadrotorModel::step with the same exact sensitivities (to rounding: 1e-12 relative), on random
// states, inputs and parameters (drag in all three axes, yaw and large tilts included), both vehicles.
TEST(QuadrotorModel, FastStepEqualsStepAndItsSensitivities) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (const QuadrotorParams& base : {QuadrotorParams::reference(), QuadrotorParams::matrice210()}) {
    QuadrotorParams q = base;
    q.drag << 0.03, 0.02, 0.01;
    const Model m(q);
    for (int trial = 0; trial < 50; ++trial) {
      Model::State x;
      for (int i = 0; i < 9; ++i) x(i) = 5.0 * U(rng);
      x(6) *= 0.15;
      x(7) *= 0.15;
      const Model::Input u(0.6 * U(rng), 0.6 * U(rng), 10.0 + 5.0 * U(rng));
      const Model::Param w(U(rng), U(rng), U(rng), 1.0 + 0.2 * U(rng));
      const double dt = trial % 2 ? 0.1 : 0.01;
      Model::MatXX A, A2;
      Model::MatXU B, B2;
      const Model::State xn = m.step(x, u, w, dt, &A, &B, nullptr);
      flytrap::nmpc::detail::StepConstants sc;
      sc.update(q, dt);
      const Model::State xn2 = flytrap::nmpc::detail::fast_step(q, sc, x, u, w, A2, B2);
      EXPECT_LT((xn2 - xn).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + xn.cwiseAbs().maxCoeff()));
      EXPECT_LT((A2 - A).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + A.cwiseAbs().maxCoeff()));
      EXPECT_LT((B2 - B).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + B.cwiseAbs().maxCoeff()));
    }
  }
}

TEST(QuadrotorModel, StepMatchesFineIntegrationOfF) {
  // The discrete map (exact attitude + RK4 on p, v) against 1000 RK4 substeps of f.
  const Model m = drag_model();
  std::mt19937 rng(13);
  for (int trial = 0; trial < 10; ++trial) {
    const Sample s = random_sample(rng);
    const double dt = 0.1;
    Model::State x = s.x;
    const int n = 1000;
    const double h = dt / n;
    for (int i = 0; i < n; ++i) {
      const auto k1 = m.f(x, s.u, s.w);
      const auto k2 = m.f(x + 0.5 * h * k1, s.u, s.w);
      const auto k3 = m.f(x + 0.5 * h * k2, s.u, s.w);
      const auto k4 = m.f(x + h * k3, s.u, s.w);
      x += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    const Model::State xd = m.step(s.x, s.u, s.w, dt);
    // one RK4 step of 0.1 s on the translational part: local error O(dt^5) ~ 1e-5
    EXPECT_LT((xd - x).cwiseAbs().maxCoeff(), 2e-4) << trial;
    EXPECT_NEAR(xd(6), x(6), 1e-12);  // attitude is exact
    EXPECT_NEAR(xd(7), x(7), 1e-12);
  }
}

TEST(QuadrotorModel, HoverIsAnEquilibrium) {
  const Model m(QuadrotorParams::reference());
  Model::State x = Model::State::Zero();
  x.head<3>() << 1, 2, 3;
  x(8) = 0.7;
  Model::Param w = Model::nominal_params();
  w << 0.0, 0.0, 0.5, 0.8;
  const Model::State xn = m.step(x, m.hover_input(w), w, 0.1);
  EXPECT_LT((xn - x).norm(), 1e-12);
}

TEST(QuadrotorParams, PresetsValidate) {
  EXPECT_TRUE(QuadrotorParams::reference().validate());
  EXPECT_TRUE(QuadrotorParams::matrice210().validate());
  QuadrotorParams q;
  q.tau_roll = 0.0;
  EXPECT_EQ(q.validate().status, flytrap::Status::InvalidInput);
  q = QuadrotorParams{};
  q.thrust_min = 30.0;
  EXPECT_EQ(q.validate().status, flytrap::Status::InvalidInput);
  q = QuadrotorParams{};
  q.drag(0) = std::nan("");
  EXPECT_FALSE(q.validate());
}

TEST(TrackingOcp, TerminalWeightMatchesReferenceRiccati) {
  const TrackingOcp ocp;
  const auto& P = ocp.terminal_weight;
  EXPECT_NEAR(P(0, 0), 86.21, 0.01);
  EXPECT_NEAR(P(1, 1), 86.21, 0.01);
  EXPECT_NEAR(P(2, 2), 120.95, 0.01);
  EXPECT_NEAR(P(3, 3), 6.945, 0.001);
  EXPECT_NEAR(P(4, 4), 6.945, 0.001);
  EXPECT_NEAR(P(5, 5), 11.04, 0.01);
  EXPECT_NEAR(P(0, 3), 6.449, 0.001);
  EXPECT_NEAR(P(1, 4), 6.449, 0.001);
  EXPECT_NEAR(P(2, 5), 10.954, 0.001);
  // And it solves the CARE to round-off.
  const auto& q = ocp.model.params;
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
  A.topRightCorner<3, 3>().setIdentity();
  A.bottomRightCorner<3, 3>() = Eigen::Matrix3d((-q.drag).asDiagonal());
  Eigen::Matrix<double, 6, 3> B = Eigen::Matrix<double, 6, 3>::Zero();
  B(3, 1) = q.gravity;
  B(4, 0) = -q.gravity;
  B(5, 2) = 1.0;
  const Eigen::Matrix<double, 6, 6> Q = ocp.stage_weight.head<6>().asDiagonal();
  const Eigen::Matrix3d Ri = ocp.stage_weight.tail<3>().cwiseInverse().asDiagonal();
  const Eigen::Matrix<double, 6, 6> res =
      A.transpose() * P + P * A - P * B * Ri * B.transpose() * P + Q;
  EXPECT_LT(res.cwiseAbs().maxCoeff(), 1e-9);
  // Stabilizing: A - B R^-1 B^T P is Hurwitz.
  const Eigen::Matrix<double, 6, 6> Acl = A - B * Ri * B.transpose() * P;
  EXPECT_LT(Acl.eigenvalues().real().maxCoeff(), 0.0);
}

TEST(TrackingOcp, StageResidualJacobiansMatchFiniteDifferences) {
  TrackingOcp ocp;
  std::mt19937 rng(14);
  for (int trial = 0; trial < 10; ++trial) {
    const Sample s = random_sample(rng);
    Eigen::Matrix<double, 11, 9> jx;
    Eigen::Matrix<double, 11, 3> ju;
    ocp.stage_residual(3, s.x, s.u, &jx, &ju);
    const Eigen::MatrixXd jx_fd = jacobian_fd([&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      return ocp.stage_residual(3, x, s.u);
    }, s.x);
    const Eigen::MatrixXd ju_fd = jacobian_fd([&](const Eigen::VectorXd& u) -> Eigen::VectorXd {
      return ocp.stage_residual(3, s.x, u);
    }, s.u);
    EXPECT_LT(relative_error(jx, jx_fd), 1e-8);
    EXPECT_LT(relative_error(ju, ju_fd), 1e-8);
  }
}

TEST(TrackingOcp, FeedForwardProducesTheReferenceAcceleration) {
  // For any acceleration, heading, velocity and disturbance, the feed-forward attitude and thrust
  // in the model give back the requested acceleration (drag included).
  TrackingOcp ocp;
  std::mt19937 rng(15);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    if (trial == 10) ocp.model.params.drag << 0.03, 0.02, 0.01;  // every axis's drag, z's too
    flytrap::nmpc::NodeReference r;
    r.a << 3 * U(rng), 3 * U(rng), 2 * U(rng);
    r.v << 8 * U(rng), 8 * U(rng), 2 * U(rng);
    r.yaw = 3 * U(rng);
    Model::Param w;
    w << 0.5 * U(rng), 0.5 * U(rng), 0.5 * U(rng), 1.0 + 0.2 * U(rng);
    const Eigen::Vector3d ff = flytrap::nmpc::feed_forward_attitude(ocp.model.params, r.a, r.v, r.yaw, w);
    const Eigen::Vector3d acc =
        ocp.model.translational(r.v, ff(0), ff(1), r.yaw, ff(2), w.head<3>(), w(3), nullptr);
    EXPECT_LT((acc - r.a).norm(), 1e-8) << trial;  // fixed point on the small drag term, to its 1e-10 tolerance
  }
  ocp.model.params.drag << 0.01, 0.01, 0.0;
  ocp.set_reference(0, flytrap::nmpc::NodeReference{});
  EXPECT_NEAR(ocp.stage_reference(0).tail<5>().norm(), 0.0, 1e-12);  // hover: zero attitude, 0 = T - g
  EXPECT_NEAR(ocp.reference_input(0)(2), ocp.model.params.gravity, 1e-12);
}

TEST(TrackingOcp, ValidateRejectsBadDescriptions) {
  TrackingOcp ocp;
  EXPECT_TRUE(ocp.validate());
  {
    TrackingOcp o = ocp;
    o.dt = 0.0;
    EXPECT_EQ(o.validate().status, flytrap::Status::InvalidInput);
  }
  {
    TrackingOcp o(0, 0.1);
    EXPECT_EQ(o.validate().status, flytrap::Status::InvalidInput);
  }
  {
    TrackingOcp o = ocp;
    o.u_min(2) = 25.0;
    const auto r = o.validate();
    EXPECT_EQ(r.status, flytrap::Status::InvalidInput);
    EXPECT_NE(r.message.view().find("inconsistent"), std::string_view::npos) << r.message.c_str();
  }
  {
    TrackingOcp o = ocp;
    o.stage_reference(4)(0) = std::nan("");
    EXPECT_EQ(o.validate().status, flytrap::Status::InvalidInput);
  }
  {
    TrackingOcp o = ocp;
    o.params(2)(3) = 0.0;
    EXPECT_EQ(o.validate().status, flytrap::Status::InvalidInput);
  }
  {
    TrackingOcp o = ocp;
    o.stage_weight(9) = 0.0;
    EXPECT_EQ(o.validate().status, flytrap::Status::InvalidInput);
  }
  {
    TrackingOcp o = ocp;
    o.set_soft_altitude_band(5.0, 1.0, 100.0);
    EXPECT_EQ(o.validate().status, flytrap::Status::InvalidInput);
  }
  {  // a weight on a component without a finite bound is rejected ...
    TrackingOcp o = ocp;
    o.soft_upper(0) = 3.0;
    o.soft_weight.head<2>().setConstant(50.0);
    EXPECT_EQ(o.validate().status, flytrap::Status::InvalidInput);
  }
  {  // ... and the box helper puts none there: only x (upper) and z (band) are penalized
    const double inf = std::numeric_limits<double>::infinity();
    TrackingOcp o = ocp;
    o.set_soft_position_box(Eigen::Vector3d(-inf, -inf, 0.5), Eigen::Vector3d(3.0, inf, 9.0), 50.0);
    EXPECT_TRUE(o.validate());
    EXPECT_EQ(o.soft_weight(0), 50.0);
    EXPECT_EQ(o.soft_weight(1), 0.0);
    EXPECT_EQ(o.soft_weight(2), 50.0);
  }
}

}  // namespace
