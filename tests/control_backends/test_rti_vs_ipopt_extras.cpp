// RtiSolver (SQP mode) against Ipopt with the OCP's optional terms that our solver handles on its
// Riccati structure: the input-rate penalty (u_{-1} = ocp.u_prev). Cost to 1e-6 relative, first
// input to 1e-5, independent first-order conditions (problems.hpp) of both plans.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "flytrap/backends/ipopt/nmpc_ipopt.hpp"
#include "flytrap/control/rti_solver.hpp"
#include "problems.hpp"

namespace {

using flytrap::Status;
using flytrap::nmpc::IpoptOcpSolver;
using flytrap::nmpc::RtiSettings;
using flytrap::nmpc::RtiSolver;
using flytrap::nmpc::TrackingOcp;
using flytrap::test::Input;
using flytrap::test::State;

RtiSettings tight_sqp() {
  RtiSettings s;
  s.kkt_tolerance = 1e-10;
  s.max_sqp_iterations = 100;
  return s;
}

TEST(RtiVsIpoptExtras, RatePenaltyMatchesIpoptOnSeededProblems) {
  TrackingOcp ocp(20, 0.1);
  RtiSolver rti(ocp, tight_sqp());
  IpoptOcpSolver ipopt(ocp);
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  int with_active = 0;
  for (int p = 0; p < 12; ++p) {
    SCOPED_TRACE(::testing::Message() << "problem " << p);
    const State x0 = flytrap::test::random_problem(ocp, 7000 + p);
    ocp.rate_weight << 5.0 + 40.0 * (0.5 + 0.5 * U(rng)), 5.0 + 40.0 * (0.5 + 0.5 * U(rng)),
        0.2 + 2.0 * (0.5 + 0.5 * U(rng));
    ocp.u_prev << 0.2 * U(rng), 0.2 * U(rng), 9.81 + 1.5 * U(rng);
    if (p % 3 == 2) ocp.set_tilt_limit(5.0 * M_PI / 180.0);  // bounds active with the rate terms
    else ocp.set_input_bounds_from_vehicle();
    ASSERT_TRUE(ocp.validate());
    ASSERT_TRUE(rti.initialize(x0));
    const auto& ri = rti.solve(x0);
    ASSERT_EQ(ri.status, Status::Converged) << ri.message.c_str();
    EXPECT_LT(ri.residual, 1e-9);
    const double rti_cost = ri.cost;
    const Input rti_u0 = rti.input(0);
    with_active += ri.active_bounds > 0;
    EXPECT_NEAR(rti_cost, ocp.cost(rti.states(), rti.inputs()), 1e-12 * std::abs(rti_cost));
    const auto& ii = ipopt.solve(x0);
    ASSERT_EQ(ii.status, Status::Converged) << ii.message.c_str();
    EXPECT_NEAR(ii.cost, rti_cost, 1e-6 * std::abs(rti_cost));
    EXPECT_LT((ipopt.input(0) - rti_u0).cwiseAbs().maxCoeff(), 1e-5);
    const auto k_ip = flytrap::test::independent_kkt(ocp, x0, ipopt.states(), ipopt.inputs());
    const auto k_rti = flytrap::test::independent_kkt(ocp, x0, rti.states(), rti.inputs());
    EXPECT_LT(k_rti.defect, 1e-9);
    EXPECT_LT(k_rti.projected_gradient, 1e-6);
    EXPECT_LT(k_ip.projected_gradient, 1e-6);
  }
  EXPECT_GE(with_active, 3);
}

// Soft state bounds (exact L1 penalties: arena box and altitude band), with and without the rate
// penalty: our SQP (kink equalities on the Riccati factors) and Ipopt (slack formulation) agree;
// our soft multipliers are a valid certificate for the independent KKT check.
TEST(RtiVsIpoptExtras, SoftStateBoundsMatchIpoptOnSeededProblems) {
  TrackingOcp ocp(20, 0.1);
  // the soft-bounded components are fixed at construction of the Ipopt solver: x, y, z
  ocp.set_soft_position_box(Eigen::Vector3d(-1.0, -1.5, -0.4), Eigen::Vector3d(1.0, 1.5, 0.4), 50.0);
  RtiSolver rti(ocp, tight_sqp());
  IpoptOcpSolver ipopt(ocp);
  std::mt19937 rng(515);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  int with_kinks = 0, with_outside = 0;
  for (int p = 0; p < 10; ++p) {
    SCOPED_TRACE(::testing::Message() << "problem " << p);
    const State x0 = flytrap::test::random_problem(ocp, 9100 + p);
    const double rho = p % 2 ? 300.0 : 3.0;  // above / below typical multipliers
    ocp.set_soft_position_box(Eigen::Vector3d(-1.0 + 0.3 * U(rng), -1.5, -0.4),
                              Eigen::Vector3d(1.0 + 0.3 * U(rng), 1.5, 0.4), rho);
    ocp.set_soft_altitude_band(-0.4 + 0.2 * U(rng), 0.4 + 0.2 * U(rng), rho);
    if (p % 3 == 1) {
      ocp.rate_weight << 20.0, 20.0, 1.0;
      ocp.u_prev << 0.0, 0.0, 9.8;
    } else {
      ocp.rate_weight.setZero();
    }
    ASSERT_TRUE(ocp.validate());
    ASSERT_TRUE(rti.initialize(x0));
    const auto& ri = rti.solve(x0);
    ASSERT_EQ(ri.status, Status::Converged) << ri.message.c_str();
    EXPECT_LT(ri.residual, 1e-9);
    const double rti_cost = ri.cost;
    const Input rti_u0 = rti.input(0);
    int out = 0;
    for (int k = 1; k <= 20; ++k)
      for (int i = 0; i < 3; ++i) out += std::abs(rti.soft_regime(k, i)) == 2;
    with_kinks += ri.soft_kinks > 0;
    with_outside += out > 0;
    const auto& ii = ipopt.solve(x0);
    ASSERT_EQ(ii.status, Status::Converged) << ii.message.c_str();
    EXPECT_NEAR(ii.cost, rti_cost, 1e-6 * std::abs(rti_cost));
    EXPECT_LT((ipopt.input(0) - rti_u0).cwiseAbs().maxCoeff(), 1e-5);
    std::vector<State> mu_hi(20, State::Zero()), mu_lo(20, State::Zero());
    for (int k = 1; k <= 20; ++k) {
      mu_hi[k - 1] = rti.soft_multiplier(k).cwiseMax(0.0);
      mu_lo[k - 1] = (-rti.soft_multiplier(k)).cwiseMax(0.0);
    }
    const auto kk = flytrap::test::independent_kkt(ocp, x0, rti.states(), rti.inputs(), &mu_hi, &mu_lo, 1e-9);
    EXPECT_LT(kk.defect, 1e-9);
    EXPECT_LT(kk.projected_gradient, 1e-6);
    EXPECT_LT(kk.certificate, 1e-9);
  }
  EXPECT_GE(with_kinks, 3);
  EXPECT_GE(with_outside, 3);
}

// The rate penalty does what it says: for min f + w g the optimal g is non-increasing in w, here
// g = sum_k ||u_k - u_{k-1}||^2 (Rd = w I); a tiny w gives back the solution without the penalty.
TEST(RtiVsIpoptExtras, RateTermDecreasesAsItsWeightGrows) {
  TrackingOcp ocp(20, 0.1);
  RtiSolver rti(ocp, tight_sqp());
  const State x0 = flytrap::test::random_problem(ocp, 99);
  ocp.u_prev << 0.1, -0.1, 9.0;
  ocp.rate_weight.setZero();
  auto rate_sum = [&] {
    double g = 0.0;
    for (int k = 0; k < ocp.horizon(); ++k)
      g += (rti.input(k) - (k == 0 ? ocp.u_prev : rti.input(k - 1))).squaredNorm();
    return g;
  };
  ASSERT_TRUE(rti.initialize(x0));
  ASSERT_EQ(rti.solve(x0).status, Status::Converged);
  const Input u_free = rti.input(0);
  const double g_free = rate_sum();
  double last = g_free;
  for (double w : {1e-9, 1.0, 10.0, 100.0, 1000.0}) {
    ocp.rate_weight.setConstant(w);
    ASSERT_TRUE(rti.initialize(x0));
    ASSERT_EQ(rti.solve(x0).status, Status::Converged) << w;
    const double g = rate_sum();
    if (w == 1e-9) {
      EXPECT_LT((rti.input(0) - u_free).cwiseAbs().maxCoeff(), 1e-6);
    }
    EXPECT_LE(g, last * (1.0 + 1e-9)) << w;
    last = g;
  }
  EXPECT_LT(last, 0.5 * g_free);
}

}  // namespace
