// Ipopt backend of the NMPC tracking OCP: against our RtiSolver's SQP (cost, first input),
// independent KKT residuals, finite-difference checks of the sparse NLP derivatives, warm start,
// soft bounds and the rate penalty (multipliers as certificates), bad input.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "flytrap/backends/ipopt/nmpc_ipopt.hpp"
#include "flytrap/control/rti_solver.hpp"
#include "problems.hpp"
#include "support/finite_diff.hpp"

namespace {

using flytrap::Status;
using flytrap::nmpc::IpoptOcpSolver;
using flytrap::nmpc::IpoptSettings;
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

// Multipliers of the soft rows as N x NX arrays for independent_kkt.
void soft_multipliers(const IpoptOcpSolver& ip, const TrackingOcp& ocp, std::vector<State>& hi,
                      std::vector<State>& lo) {
  const int N = ocp.horizon();
  hi.assign(N, State::Zero());
  lo.assign(N, State::Zero());
  const auto& L = ip.layout();
  for (int k = 1; k <= N; ++k)
    for (int a = 0; a < L.S; ++a) {
      hi[k - 1](L.soft_index[a]) = ip.soft_multiplier_upper(k, a);
      lo[k - 1](L.soft_index[a]) = ip.soft_multiplier_lower(k, a);
    }
}

void expect_agree_with_sqp(int N, int problems, unsigned seed0) {
  TrackingOcp ocp(N, 0.1);
  RtiSolver rti(ocp, tight_sqp());
  IpoptOcpSolver ipopt(ocp);
  int with_active_bounds = 0;
  for (int p = 0; p < problems; ++p) {
    SCOPED_TRACE(::testing::Message() << "N " << N << " problem " << p);
    const State x0 = flytrap::test::random_problem(ocp, seed0 + p);
    ASSERT_TRUE(rti.initialize(x0));
    const auto& ri = rti.solve(x0);
    ASSERT_EQ(ri.status, Status::Converged) << ri.message.c_str();
    const double rti_cost = ri.cost;
    const Input rti_u0 = rti.input(0);
    const auto& ii = ipopt.solve(x0);
    ASSERT_EQ(ii.status, Status::Converged) << ii.message.c_str();
    EXPECT_NEAR(ii.cost, rti_cost, 1e-6 * std::abs(rti_cost));
    EXPECT_LT((ipopt.input(0) - rti_u0).cwiseAbs().maxCoeff(), 1e-5);
    EXPECT_LT((ii.u - rti_u0).cwiseAbs().maxCoeff(), 1e-5);
    // independent first-order conditions of both plans
    const auto k_ip = flytrap::test::independent_kkt(ocp, x0, ipopt.states(), ipopt.inputs());
    const auto k_rti = flytrap::test::independent_kkt(ocp, x0, rti.states(), rti.inputs());
    EXPECT_LT(k_ip.defect, 1e-9);
    EXPECT_LT(k_ip.projected_gradient, 1e-6);
    EXPECT_LT(k_rti.defect, 1e-9);
    EXPECT_LT(k_rti.projected_gradient, 1e-6);
    // the backend's own residual is small too (and consistent with the independent one)
    EXPECT_LT(ii.residual, 1e-7);
    EXPECT_NEAR(ii.cost, ocp.cost(ipopt.states(), ipopt.inputs()), 1e-9 * std::abs(ii.cost));
    with_active_bounds += ii.active_bounds > 0;
  }
  // the random set exercises the input box (not only interior optima)
  EXPECT_GE(with_active_bounds, problems / 5);
}

TEST(IpoptNmpc, MatchesOurSqpOn50RandomProblems) { expect_agree_with_sqp(20, 50, 1000); }

TEST(IpoptNmpc, MatchesOurSqpAtOtherHorizons) {
  expect_agree_with_sqp(10, 5, 2000);
  expect_agree_with_sqp(40, 5, 3000);
}

// The TNLP's objective gradient and sparse constraint Jacobian against central differences of
// its own eval_f / eval_g, with soft bounds and the rate penalty on; and the GN Hessian equals
// J^T W J assembled densely.
TEST(IpoptNmpc, SparseDerivativesMatchFiniteDifferences) {
  TrackingOcp ocp(6, 0.1);
  const State x0 = flytrap::test::random_problem(ocp, 7);
  ocp.rate_weight = Input(5.0, 5.0, 0.5);
  ocp.u_prev = Input(0.05, -0.02, 9.5);
  ocp.set_soft_position_box(Eigen::Vector3d(-20, -20, 0.2), Eigen::Vector3d(20, 20, 30), 300.0);
  Ipopt::SmartPtr<flytrap::nmpc::detail::OcpTnlp> nlp = new flytrap::nmpc::detail::OcpTnlp(ocp);
  nlp->x0 = x0;
  Ipopt::Index n, m, nj, nh;
  Ipopt::TNLP::IndexStyleEnum style;
  ASSERT_TRUE(nlp->get_nlp_info(n, m, nj, nh, style));
  EXPECT_EQ(n, 6 * 12 + 9 + 6 * 3);
  EXPECT_EQ(m, 7 * 9 + 2 * 6 * 3);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-0.3, 0.3);
  Eigen::VectorXd z(n);
  for (int i = 0; i < n; ++i) z(i) = U(rng);
  for (int k = 0; k < 6; ++k) z(nlp->layout().u(k) + 2) += 9.8;
  for (int q = nlp->layout().n_traj; q < n; ++q) z(q) = std::abs(z(q));

  auto f = [&](const Eigen::VectorXd& v) {
    double val = 0;
    nlp->eval_f(n, v.data(), true, val);
    return val;
  };
  auto g = [&](const Eigen::VectorXd& v) {
    Eigen::VectorXd c(m);
    nlp->eval_g(n, v.data(), true, m, c.data());
    return c;
  };
  Eigen::VectorXd grad(n);
  nlp->eval_grad_f(n, z.data(), true, grad.data());
  EXPECT_LT(flytrap::test::relative_error(grad, flytrap::test::gradient_fd(f, z)), 1e-7);

  std::vector<Ipopt::Index> row(nj), col(nj);
  std::vector<double> val(nj);
  nlp->eval_jac_g(n, z.data(), true, m, nj, row.data(), col.data(), nullptr);
  nlp->eval_jac_g(n, z.data(), true, m, nj, nullptr, nullptr, val.data());
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(m, n);
  for (int e = 0; e < nj; ++e) {
    ASSERT_GE(row[e], 0);
    ASSERT_LT(row[e], m);
    ASSERT_GE(col[e], 0);
    ASSERT_LT(col[e], n);
    J(row[e], col[e]) += val[e];
  }
  const Eigen::MatrixXd J_fd = flytrap::test::jacobian_fd(g, z);
  EXPECT_LT(flytrap::test::relative_error(J, J_fd), 1e-7);
  // nothing outside the declared pattern
  Eigen::MatrixXd mask = Eigen::MatrixXd::Zero(m, n);
  for (int e = 0; e < nj; ++e) mask(row[e], col[e]) = 1;
  EXPECT_LT((J_fd.array() * (1 - mask.array())).abs().maxCoeff(), 1e-6);

  // Gauss-Newton Hessian: for the pure least-squares part, H = grad^2 f minus the residual
  // curvature (only h_10 = cos(pitch)cos(roll)T - g is nonlinear); check symmetric-lower
  // assembly against a finite-difference Hessian of f with that curvature removed: at a point
  // with zero thrust residual weight, the two coincide.
  ocp.stage_weight(10) = 0.0;
  std::vector<Ipopt::Index> hr(nh), hc(nh);
  std::vector<double> hv(nh);
  nlp->eval_h(n, z.data(), true, 1.0, m, nullptr, true, nh, hr.data(), hc.data(), nullptr);
  nlp->eval_h(n, z.data(), true, 1.0, m, nullptr, true, nh, nullptr, nullptr, hv.data());
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  for (int e = 0; e < nh; ++e) {
    ASSERT_GE(hr[e], hc[e]) << "lower triangle only";
    H(hr[e], hc[e]) += hv[e];
    if (hr[e] != hc[e]) H(hc[e], hr[e]) += hv[e];
  }
  auto gradf = [&](const Eigen::VectorXd& v) {
    Eigen::VectorXd gv(n);
    nlp->eval_grad_f(n, v.data(), true, gv.data());
    return gv;
  };
  EXPECT_LT(flytrap::test::relative_error(H, flytrap::test::jacobian_fd(gradf, z)), 1e-6);
}

TEST(IpoptNmpc, WarmStartFromSqpSolutionConvergesFastToTheSamePoint) {
  TrackingOcp ocp(20, 0.1);
  RtiSolver rti(ocp, tight_sqp());
  IpoptOcpSolver ipopt(ocp);
  const State x0 = flytrap::test::random_problem(ocp, 42);
  ASSERT_TRUE(rti.initialize(x0));
  ASSERT_EQ(rti.solve(x0).status, Status::Converged);
  const auto& cold = ipopt.solve(x0);
  ASSERT_EQ(cold.status, Status::Converged);
  const int cold_it = cold.iterations;
  const auto& warm = ipopt.solve(x0, rti.states(), rti.inputs());
  ASSERT_EQ(warm.status, Status::Converged) << warm.message.c_str();
  EXPECT_LT(warm.iterations, cold_it);
  EXPECT_LT((ipopt.input(0) - rti.input(0)).cwiseAbs().maxCoeff(), 1e-6);
  const int warm_it = warm.iterations;
  const auto& dual = ipopt.solve(x0, ipopt.states(), ipopt.inputs(), /*use_last_duals=*/true);
  ASSERT_EQ(dual.status, Status::Converged) << dual.message.c_str();
  EXPECT_LE(dual.iterations, warm_it);
  EXPECT_LT((ipopt.input(0) - rti.input(0)).cwiseAbs().maxCoeff(), 1e-6);
}

// Soft arena box (exact L1) and the rate penalty: not supported by RtiSolver yet, so Ipopt is
// checked by its multipliers as a certificate (independent stationarity, 0 <= mu <= rho,
// complementarity) and against the hard-constrained limit.
TEST(IpoptNmpc, SoftBoundsAndRatePenaltyHaveAValidKktCertificate) {
  TrackingOcp ocp(20, 0.1);
  for (unsigned p = 0; p < 6; ++p) {
    SCOPED_TRACE(p);
    const State x0 = flytrap::test::random_problem(ocp, 500 + p);
    ocp.soft_weight.setZero();
    ocp.soft_lower.setConstant(-std::numeric_limits<double>::infinity());
    ocp.soft_upper.setConstant(std::numeric_limits<double>::infinity());
    ocp.rate_weight.setZero();
    // a box that cuts the unconstrained optimum 0.3 m short of its largest x (so the penalty is
    // active at the constrained optimum), wide in y and z
    IpoptOcpSolver free_solver(ocp);
    ASSERT_EQ(free_solver.solve(x0).status, Status::Converged);
    double x_max = -1e9;
    for (int k = 1; k <= ocp.horizon(); ++k) x_max = std::max(x_max, free_solver.state(k).x());
    Eigen::Vector3d lo = x0.head<3>() - Eigen::Vector3d::Constant(30.0);
    Eigen::Vector3d hi = x0.head<3>() + Eigen::Vector3d::Constant(30.0);
    hi.x() = x_max - 0.3;
    ocp.set_soft_position_box(lo, hi, 200.0);
    ocp.rate_weight = (p % 2 == 0) ? Input(20.0, 20.0, 0.5) : Input::Zero();
    ocp.u_prev = ocp.model.hover_input();
    IpoptOcpSolver ipopt(ocp);
    const auto& info = ipopt.solve(x0);
    ASSERT_EQ(info.status, Status::Converged) << info.message.c_str();
    std::vector<State> mh, ml;
    soft_multipliers(ipopt, ocp, mh, ml);
    const auto rep = flytrap::test::independent_kkt(ocp, x0, ipopt.states(), ipopt.inputs(), &mh, &ml);
    EXPECT_LT(rep.defect, 1e-9);
    EXPECT_LT(rep.projected_gradient, 1e-6);
    EXPECT_LT(rep.certificate, 1e-6);
    EXPECT_LT(info.residual, 1e-7);
    // the penalty is really active somewhere (otherwise the test would not test it)
    double max_mu = 0.0;
    for (int k = 0; k < ocp.horizon(); ++k) max_mu = std::max({max_mu, mh[k].maxCoeff(), ml[k].maxCoeff()});
    EXPECT_GT(max_mu, 1.0);
    // the reported cost is TrackingOcp::cost of the plan (slacks at their minimum)
    EXPECT_NEAR(info.cost, ocp.cost(ipopt.states(), ipopt.inputs()), 1e-9 * std::abs(info.cost));
  }
}

TEST(IpoptNmpc, BadInputGivesStatusMessageAndFiniteCommand) {
  TrackingOcp ocp(10, 0.1);
  State x0 = flytrap::test::random_problem(ocp, 9);
  IpoptOcpSolver ipopt(ocp);
  auto expect_invalid = [&](const flytrap::nmpc::RtiInfo& info, const char* what) {
    SCOPED_TRACE(what);
    EXPECT_EQ(info.status, Status::InvalidInput);
    EXPECT_FALSE(info.message.empty());
    EXPECT_TRUE(info.u.allFinite());
    EXPECT_TRUE(info.safe_command);
    EXPECT_TRUE((info.u.array() >= ocp.u_min.array()).all() && (info.u.array() <= ocp.u_max.array()).all());
  };
  State bad = x0;
  bad(4) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(ipopt.solve(bad), "NaN state");
  bad(4) = std::numeric_limits<double>::infinity();
  expect_invalid(ipopt.solve(bad), "Inf state");

  std::vector<State> xs(11, x0);
  std::vector<Input> us(10, ocp.model.hover_input());
  us[3](1) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(ipopt.solve(x0, xs.data(), us.data()), "NaN guess");

  TrackingOcp ocp_b = ocp;
  ocp_b.u_min(2) = 25.0;  // > u_max(2) = 20
  IpoptOcpSolver ip_b(ocp_b);
  expect_invalid(ip_b.solve(x0), "min > max");
  EXPECT_NE(std::string(ip_b.info().message.c_str()).find("input"), std::string::npos);

  TrackingOcp ocp_dt = ocp;
  ocp_dt.dt = 0.0;
  IpoptOcpSolver ip_dt(ocp_dt);
  expect_invalid(ip_dt.solve(x0), "dt = 0");
  ocp_dt.dt = -0.1;
  expect_invalid(ip_dt.solve(x0), "dt < 0");

  TrackingOcp ocp_ref = ocp;
  ocp_ref.stage_reference(4)(0) = std::numeric_limits<double>::quiet_NaN();
  IpoptOcpSolver ip_ref(ocp_ref);
  expect_invalid(ip_ref.solve(x0), "NaN reference");

  TrackingOcp ocp_n = ocp;
  IpoptOcpSolver ip_n(ocp_n);
  ocp_n.resize(12);
  expect_invalid(ip_n.solve(x0), "horizon changed");

  IpoptSettings bad_settings;
  bad_settings.tol = -1.0;
  IpoptOcpSolver ip_s(ocp, bad_settings);
  expect_invalid(ip_s.solve(x0), "bad settings");

  // after a failure the same object still solves a good problem
  const auto& ok = ipopt.solve(x0);
  EXPECT_EQ(ok.status, Status::Converged) << ok.message.c_str();
  EXPECT_FALSE(ok.safe_command);
  // and a later failure falls back to that plan's first input
  bad(4) = std::numeric_limits<double>::quiet_NaN();
  const Input u_ok = ipopt.input(0);
  const auto& f2 = ipopt.solve(bad);
  EXPECT_EQ(f2.status, Status::InvalidInput);
  EXPECT_LT((f2.u - u_ok).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(IpoptNmpc, IterationBudgetIsReportedNotHidden) {
  TrackingOcp ocp(20, 0.1);
  const State x0 = flytrap::test::random_problem(ocp, 77);
  IpoptSettings s;
  s.max_iterations = 2;
  IpoptOcpSolver ipopt(ocp, s);
  const auto& info = ipopt.solve(x0);
  EXPECT_EQ(info.status, Status::MaxIterations);
  EXPECT_FALSE(info.message.empty());
  EXPECT_TRUE(info.u.allFinite());
  EXPECT_GT(info.residual, 1e-6);
}

}  // namespace
