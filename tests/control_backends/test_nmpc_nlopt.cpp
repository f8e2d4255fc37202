// NLopt backend (single shooting, adjoint gradients): gradient and constraint Jacobian against
// central differences, the same optimum as our SQP and Ipopt, soft bounds, bad input.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "flytrap/backends/ipopt/nmpc_ipopt.hpp"
#include "flytrap/backends/nlopt/nmpc_nlopt.hpp"
#include "flytrap/control/rti_solver.hpp"
#include "problems.hpp"
#include "support/finite_diff.hpp"

namespace {

using flytrap::Status;
using flytrap::nmpc::IpoptOcpSolver;
using flytrap::nmpc::NloptAlgorithm;
using flytrap::nmpc::NloptOcpSolver;
using flytrap::nmpc::NloptSettings;
using flytrap::nmpc::RtiSettings;
using flytrap::nmpc::RtiSolver;
using flytrap::nmpc::TrackingOcp;
using flytrap::test::Input;
using flytrap::test::State;

TEST(NloptNmpc, ObjectiveGradientMatchesCentralDifferences) {
  for (unsigned seed : {1u, 2u, 3u}) {
    SCOPED_TRACE(seed);
    TrackingOcp ocp(8, 0.1);
    const State x0 = flytrap::test::random_problem(ocp, seed);
    if (seed >= 2) {  // rate penalty and soft bounds (slack variables) on
      ocp.rate_weight = Input(5.0, 5.0, 0.5);
      ocp.u_prev = Input(0.1, -0.05, 9.0);
      ocp.set_soft_position_box(Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(1, 1, 1), 100.0);
    }
    NloptOcpSolver nl(ocp);
    const int n = nl.num_variables();
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> U(-0.9, 0.9);
    Eigen::VectorXd w(n);
    for (int i = 0; i < n; ++i) w(i) = U(rng);
    for (int i = 8 * 3; i < n; ++i) w(i) = std::abs(w(i));
    auto f = [&](const Eigen::VectorXd& v) { return nl.objective(x0, v.data(), nullptr); };
    Eigen::VectorXd g(n);
    const double f0 = nl.objective(x0, w.data(), g.data());
    EXPECT_NEAR(f0, f(w), 1e-12 * std::abs(f0));
    const Eigen::VectorXd g_fd = flytrap::test::gradient_fd(f, w);
    EXPECT_LT(flytrap::test::relative_error(g, g_fd), 1e-7) << "analytic\n" << g.transpose() << "\nfd\n"
                                                           << g_fd.transpose();
    if (nl.num_soft() > 0) {
      const int mc = 2 * 8 * nl.num_soft();
      auto c = [&](const Eigen::VectorXd& v) {
        Eigen::VectorXd out(mc);
        nl.constraints(x0, v.data(), out.data(), nullptr);
        return out;
      };
      Eigen::VectorXd cv(mc);
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> jac(mc, n);
      nl.constraints(x0, w.data(), cv.data(), jac.data());
      EXPECT_LT(flytrap::test::relative_error(Eigen::MatrixXd(jac), flytrap::test::jacobian_fd(c, w)), 1e-7);
    }
  }
}

// 50 seeded problems: NLopt (Auto = L-BFGS with bounds, single shooting) reaches the SQP optimum within its own
// tolerance: cost to 1e-7 relative, first input to 1e-3, independent projected gradient small
// relative to the gradient scale of the problem.
TEST(NloptNmpc, ReachesTheSqpOptimumOn50RandomProblems) {
  TrackingOcp ocp(20, 0.1);
  RtiSettings rs;
  rs.kkt_tolerance = 1e-10;
  rs.max_sqp_iterations = 100;
  RtiSolver rti(ocp, rs);
  NloptOcpSolver nl(ocp);
  double worst_cost = 0.0, worst_u0 = 0.0;
  for (int p = 0; p < 50; ++p) {
    SCOPED_TRACE(p);
    const State x0 = flytrap::test::random_problem(ocp, 1000 + p);
    ASSERT_TRUE(rti.initialize(x0));
    ASSERT_EQ(rti.solve(x0).status, Status::Converged);
    const double c_rti = rti.info().cost;
    const auto& info = nl.solve(x0);
    ASSERT_TRUE(flytrap::usable(info.status)) << info.message.c_str();
    const double rel = (info.cost - c_rti) / std::abs(c_rti);
    EXPECT_GT(rel, -1e-9) << "NLopt cannot beat the optimum";
    EXPECT_LT(rel, 1e-7);
    const double du = (nl.input(0) - rti.input(0)).cwiseAbs().maxCoeff();
    EXPECT_LT(du, 1e-3);
    worst_cost = std::max(worst_cost, rel);
    worst_u0 = std::max(worst_u0, du);
    const auto rep = flytrap::test::independent_kkt(ocp, x0, nl.states(), nl.inputs());
    EXPECT_LT(rep.defect, 1e-12);  // single shooting: the plan is a rollout
    EXPECT_LT(rep.projected_gradient, 1e-2);
    EXPECT_NEAR(info.residual, rep.projected_gradient, 1e-6 + 1e-3 * rep.projected_gradient);
  }
  RecordProperty("worst_relative_cost", std::to_string(worst_cost));
  RecordProperty("worst_first_input", std::to_string(worst_u0));
}

TEST(NloptNmpc, MmaAndLbfgsAgreeWithSlsqp) {
  TrackingOcp ocp(20, 0.1);
  for (unsigned p = 0; p < 3; ++p) {
    SCOPED_TRACE(p);
    const State x0 = flytrap::test::random_problem(ocp, 60 + p);
    NloptSettings ss;
    ss.algorithm = NloptAlgorithm::Slsqp;
    NloptOcpSolver slsqp(ocp, ss);
    const double c_ref = slsqp.solve(x0).cost;
    for (auto alg : {NloptAlgorithm::Mma, NloptAlgorithm::Lbfgs}) {
      NloptSettings s;
      s.algorithm = alg;
      NloptOcpSolver nl(ocp, s);
      const auto& info = nl.solve(x0);
      ASSERT_TRUE(flytrap::usable(info.status)) << info.message.c_str();
      EXPECT_NEAR(info.cost, c_ref, 1e-6 * std::abs(c_ref));
    }
  }
}

// Soft position box and rate penalty: NLopt (slacks + inequality constraints) and Ipopt agree.
TEST(NloptNmpc, SoftBoundsMatchIpopt) {
  TrackingOcp ocp(10, 0.1);
  for (unsigned p = 0; p < 3; ++p) {
    SCOPED_TRACE(p);
    const State x0 = flytrap::test::random_problem(ocp, 300 + p);
    ocp.soft_weight.setZero();
    const Eigen::Vector3d ref_end = ocp.terminal_reference().head<3>();
    Eigen::Vector3d lo = x0.head<3>().cwiseMin(ref_end) - Eigen::Vector3d::Constant(5.0);
    Eigen::Vector3d hi = x0.head<3>().cwiseMax(ref_end) + Eigen::Vector3d::Constant(5.0);
    // cut the x axis 1 m short of the reference's end point: the penalty must be active
    if (ref_end.x() >= x0.x())
      hi.x() = ref_end.x() - 1.0, lo.x() = std::min(lo.x(), hi.x() - 1.0);
    else
      lo.x() = ref_end.x() + 1.0, hi.x() = std::max(hi.x(), lo.x() + 1.0);
    ocp.set_soft_position_box(lo, hi, 200.0);
    ocp.rate_weight = Input(10.0, 10.0, 0.2);
    IpoptOcpSolver ipopt(ocp);
    const auto& ii = ipopt.solve(x0);
    ASSERT_EQ(ii.status, Status::Converged);
    NloptOcpSolver nl(ocp);
    const auto& ni = nl.solve(x0, ipopt.inputs());  // warm: the same optimum must be kept
    ASSERT_TRUE(flytrap::usable(ni.status)) << ni.message.c_str();
    EXPECT_NEAR(ni.cost, ii.cost, 1e-7 * std::abs(ii.cost));
    const auto& nc = nl.solve(x0);  // cold
    ASSERT_TRUE(flytrap::usable(nc.status)) << nc.message.c_str();
    EXPECT_NEAR(nc.cost, ii.cost, 1e-5 * std::abs(ii.cost));
    EXPECT_GE(nc.cost, ii.cost - 1e-9 * std::abs(ii.cost));
  }
}

TEST(NloptNmpc, BadInputGivesStatusMessageAndFiniteCommand) {
  TrackingOcp ocp(10, 0.1);
  const State x0 = flytrap::test::random_problem(ocp, 5);
  auto expect_invalid = [&](const flytrap::nmpc::RtiInfo& info, const TrackingOcp& o, const char* what) {
    SCOPED_TRACE(what);
    EXPECT_EQ(info.status, Status::InvalidInput);
    EXPECT_FALSE(info.message.empty());
    EXPECT_TRUE(info.u.allFinite());
    EXPECT_TRUE(info.safe_command);
    EXPECT_TRUE((info.u.array() >= o.u_min.array()).all() && (info.u.array() <= o.u_max.array()).all());
  };
  NloptOcpSolver nl(ocp);
  State bad = x0;
  bad(0) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(nl.solve(bad), ocp, "NaN state");

  TrackingOcp ocp_b = ocp;
  ocp_b.u_min(0) = 0.5;  // > u_max(0)
  NloptOcpSolver nl_b(ocp_b);
  const auto& ib = nl_b.solve(x0);
  EXPECT_EQ(ib.status, Status::InvalidInput);
  EXPECT_FALSE(ib.message.empty());
  EXPECT_TRUE(ib.u.allFinite());

  TrackingOcp ocp_dt = ocp;
  ocp_dt.dt = -1.0;
  NloptOcpSolver nl_dt(ocp_dt);
  expect_invalid(nl_dt.solve(x0), ocp_dt, "dt < 0");

  TrackingOcp ocp_soft = ocp;
  ocp_soft.set_soft_altitude_band(0.0, 50.0, 100.0);
  NloptSettings lb;
  lb.algorithm = NloptAlgorithm::Lbfgs;
  NloptOcpSolver nl_soft(ocp_soft, lb);
  expect_invalid(nl_soft.solve(x0), ocp_soft, "L-BFGS with soft bounds");

  std::vector<Input> us(10, ocp.model.hover_input());
  us[2](2) = std::numeric_limits<double>::infinity();
  expect_invalid(nl.solve(x0, us.data()), ocp, "Inf guess");

  NloptSettings bs;
  bs.max_evaluations = 0;
  NloptOcpSolver nl_s(ocp, bs);
  expect_invalid(nl_s.solve(x0), ocp, "bad settings");

  const auto& ok = nl.solve(x0);
  EXPECT_TRUE(flytrap::usable(ok.status)) << ok.message.c_str();
  EXPECT_FALSE(ok.safe_command);
}

}  // namespace
