// RtiSolver: closed loop against the model at 100 Hz on the reference problem, SQP convergence to
// the KKT tolerance, failure handling and bad input.
#include <gtest/gtest.h>

#include <random>

#include "closed_loop.hpp"
#include "flytrap/control/rti_solver.hpp"

namespace {

using flytrap::Status;
using flytrap::nmpc::NodeReference;
using flytrap::nmpc::RtiSettings;
using flytrap::nmpc::RtiSolver;
using flytrap::nmpc::TrackingOcp;
using flytrap::test::circle;
using flytrap::test::Ref3;
using flytrap::test::run_closed_loop;
using State = RtiSolver::State;

State hover_at(const Eigen::Vector3d& p) {
  State x = State::Zero();
  x.head<3>() = p;
  return x;
}

TEST(RtiClosedLoop, Step5mSettlesBelowOneMillimetre) {
  TrackingOcp ocp;
  const auto ref = [](double) { return Ref3{Eigen::Vector3d(5, 0, 0), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()}; };
  const auto st = run_closed_loop(ocp, ref, hover_at(Eigen::Vector3d::Zero()), 15.0, 5.0);
  EXPECT_LT(st.final_err, 1e-3);
  EXPECT_EQ(st.failures, 0);
  EXPECT_LE(st.max_input_violation, 1e-12);
}

TEST(RtiClosedLoop, CircleR25At8mpsBelowOneCentimetreRms) {
  TrackingOcp ocp;
  const auto ref = [](double t) { return circle(t, 25.0, 8.0); };
  const auto st = run_closed_loop(ocp, ref, hover_at(Eigen::Vector3d(25, 0, 0)), 30.0, 10.0);
  EXPECT_LT(st.rms, 0.01) << "max " << st.max;
  EXPECT_EQ(st.failures, 0);
  EXPECT_LE(st.max_input_violation, 1e-12);
}

TEST(RtiClosedLoop, CircleR10At8mpsOneRadianTiltBelowThreeCentimetresRms) {
  TrackingOcp ocp;
  ocp.set_tilt_limit(1.0);
  const auto ref = [](double t) { return circle(t, 10.0, 8.0); };
  const auto st = run_closed_loop(ocp, ref, hover_at(Eigen::Vector3d(10, 0, 0)), 30.0, 10.0);
  EXPECT_LT(st.rms, 0.03) << "max " << st.max;
  EXPECT_EQ(st.failures, 0);
  EXPECT_LE(st.max_input_violation, 1e-12);
}

TEST(RtiClosedLoop, CircleR10At8mps25DegreeLimitStaysInTheBox) {
  // Infeasible reference (needs ~33 deg of tilt): the inputs saturate, the solver never fails.
  TrackingOcp ocp;
  const auto ref = [](double t) { return circle(t, 10.0, 8.0); };
  const auto st = run_closed_loop(ocp, ref, hover_at(Eigen::Vector3d(10, 0, 0)), 30.0, 10.0);
  EXPECT_EQ(st.failures, 0);
  EXPECT_LE(st.max_input_violation, 1e-12);
  const double b = 25.0 * M_PI / 180.0;  // attitude stays within k * box on each axis
  EXPECT_LE(st.max_tilt, std::acos(std::cos(0.75 * b) * std::cos(0.78 * b)) + 1e-9);
  EXPECT_GT(st.rms, 0.5);  // and it cannot track it (the peer: 7.1 m)
}

TEST(RtiClosedLoop, SqpModeTracksTheCircleToo) {
  TrackingOcp ocp;
  const auto ref = [](double t) { return circle(t, 25.0, 8.0); };
  const auto st = run_closed_loop(ocp, ref, hover_at(Eigen::Vector3d(25, 0, 0)), 15.0, 10.0, true);
  EXPECT_LT(st.rms, 0.01);
  EXPECT_EQ(st.failures, 0);
}

// Reference problem: circle R = 25 m at 8 m/s from a state 0.37 m off the circle.
TrackingOcp circle_ocp(double t0) {
  TrackingOcp ocp;
  for (int k = 0; k < ocp.horizon(); ++k) {
    const Ref3 r = circle(t0 + 0.1 * k, 25.0, 8.0);
    ocp.set_reference(k, NodeReference{r.p, r.v, r.a, 0.0});
  }
  const Ref3 r = circle(t0 + 0.1 * ocp.horizon(), 25.0, 8.0);
  ocp.set_terminal_reference(NodeReference{r.p, r.v, r.a, 0.0});
  return ocp;
}

TEST(RtiSqp, ConvergesToKktToleranceColdAndWarm) {
  TrackingOcp ocp = circle_ocp(0.0);
  RtiSolver solver(ocp);
  State x0 = State::Zero();
  const Ref3 r0 = circle(0.0, 25.0, 8.0);
  x0.head<3>() = r0.p + Eigen::Vector3d(0.3, -0.2, 0.1);
  x0.segment<3>(3) = r0.v;
  x0(6) = ocp.stage_reference(0)(6);
  x0(7) = ocp.stage_reference(0)(7);
  const auto& cold = solver.solve(x0);
  ASSERT_EQ(cold.status, Status::Converged) << cold.message.c_str();
  EXPECT_LE(cold.residual, 1e-9);
  EXPECT_GT(cold.active_bounds, 0);  // the 25 degree box is active at the first nodes
  const int cold_it = cold.iterations;
  // Independent check of the residual: dynamics of the returned plan.
  EXPECT_LT(ocp.dynamics_violation(x0, solver.states(), solver.inputs()), 1e-9);
  for (int k = 0; k < ocp.horizon(); ++k) {
    EXPECT_LE((solver.input(k) - ocp.u_max).maxCoeff(), 0.0);
    EXPECT_LE((ocp.u_min - solver.input(k)).maxCoeff(), 0.0);
  }
  // The optimum does not move when perturbed along feasible directions: the cost of the plan is
  // below that of random feasible perturbations (rolled out through the dynamics).
  std::mt19937 rng(5);
  std::normal_distribution<double> n01;
  const double J = ocp.cost(solver.states(), solver.inputs());
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<State> xs(ocp.horizon() + 1);
    std::vector<RtiSolver::Input> us(ocp.horizon());
    xs[0] = x0;
    for (int k = 0; k < ocp.horizon(); ++k) {
      us[k] = (solver.input(k) + 1e-3 * RtiSolver::Input::NullaryExpr([&] { return n01(rng); }))
                  .cwiseMax(ocp.u_min).cwiseMin(ocp.u_max);
      xs[k + 1] = ocp.model.step(xs[k], us[k], ocp.params(k), ocp.dt);
    }
    EXPECT_GE(ocp.cost(xs.data(), us.data()), J - 1e-9);
  }
  // Warm: next control step (shift by 0.01 s, new references), converges in fewer iterations.
  for (int k = 0; k < ocp.horizon(); ++k) {
    const Ref3 r = circle(0.01 + 0.1 * k, 25.0, 8.0);
    ocp.set_reference(k, NodeReference{r.p, r.v, r.a, 0.0});
  }
  const State x1 = ocp.model.step(x0, cold.u, ocp.params(0), 0.01);
  const auto& warm = solver.solve(x1);
  ASSERT_EQ(warm.status, Status::Converged) << warm.message.c_str();
  EXPECT_LE(warm.residual, 1e-9);
  EXPECT_LT(warm.iterations, cold_it);
}

TEST(RtiSolverFailures, BadInputGivesStatusAndFiniteCommand) {
  TrackingOcp ocp;
  RtiSolver solver(ocp);
  State x0 = State::Zero();
  EXPECT_EQ(solver.prepare().status, Status::NotReady);
  x0(3) = std::nan("");
  const auto& r1 = solver.feedback(x0);
  EXPECT_EQ(r1.status, Status::InvalidInput);
  EXPECT_TRUE(r1.u.allFinite());
  EXPECT_TRUE(r1.safe_command);
  EXPECT_NEAR(r1.u(2), 9.8066, 1e-12);  // hover
  x0(3) = 0.0;
  EXPECT_TRUE(usable(solver.feedback(x0).status));
  // a NaN reference after initialization: prepare fails, feedback returns the shifted plan
  ocp.stage_reference(3)(1) = std::numeric_limits<double>::infinity();
  const auto pr = solver.prepare();
  EXPECT_EQ(pr.status, Status::InvalidInput);
  EXPECT_NE(pr.message.view().find("node 3"), std::string_view::npos) << pr.message.c_str();
  const auto& r2 = solver.feedback(x0);
  EXPECT_EQ(r2.status, Status::InvalidInput);
  EXPECT_TRUE(r2.u.allFinite());
  ocp.set_reference(3, NodeReference{});
  // inconsistent bounds and bad horizon / dt
  ocp.u_min(0) = 1.0;
  ocp.u_max(0) = -1.0;
  EXPECT_EQ(solver.feedback(x0).status, Status::InvalidInput);
  EXPECT_TRUE(solver.feedback(x0).u.allFinite());
  ocp.set_input_bounds_from_vehicle();
  ocp.dt = -0.1;
  EXPECT_EQ(solver.feedback(x0).status, Status::InvalidInput);
  ocp.dt = 0.1;
  EXPECT_TRUE(usable(solver.feedback(x0).status));
  TrackingOcp empty(0, 0.1);
  RtiSolver bad(empty);
  EXPECT_EQ(bad.feedback(x0).status, Status::InvalidInput);
  EXPECT_TRUE(bad.feedback(x0).u.allFinite());
  RtiSettings s;
  s.kkt_tolerance = -1.0;
  RtiSolver bad_settings(ocp, s);
  EXPECT_EQ(bad_settings.feedback(x0).status, Status::InvalidInput);
}

TEST(RtiSolverFailures, BudgetsReportStatusAndKeepTheCommandUsable) {
  TrackingOcp ocp = circle_ocp(0.0);
  RtiSettings s;
  s.max_sqp_iterations = 1;
  RtiSolver solver(ocp, s);
  const auto& r = solver.solve(hover_at(Eigen::Vector3d(25, 0, 0)));
  EXPECT_EQ(r.status, Status::MaxIterations);
  EXPECT_TRUE(usable(r.status));
  EXPECT_TRUE(r.u.allFinite());
  RtiSettings t;
  t.max_time_s = 1e-9;
  RtiSolver timed(ocp, t);
  const auto& rt = timed.solve(hover_at(Eigen::Vector3d(25, 0, 0)));
  EXPECT_EQ(rt.status, Status::Timeout);
  EXPECT_TRUE(rt.u.allFinite());
  EXPECT_LE((rt.u - ocp.u_max).maxCoeff(), 0.0);
}

TEST(RtiSolverFailures, ExtremeStateNeverProducesNaN) {
  TrackingOcp ocp;
  RtiSolver solver(ocp);
  State x0 = State::Zero();
  x0.head<3>() << 1e6, -1e6, 1e5;
  x0.segment<3>(3) << 300, -200, 100;
  x0(6) = 1.5;
  const auto& r = solver.feedback(x0);
  EXPECT_TRUE(r.u.allFinite());
  EXPECT_LE((r.u - ocp.u_max).maxCoeff(), 0.0);
  EXPECT_LE((ocp.u_min - r.u).maxCoeff(), 0.0);
}

}  // namespace
