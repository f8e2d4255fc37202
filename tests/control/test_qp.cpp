// Oracle: the Riccati / primal-dual active-set QP of one Gauss-Newton iteration against a dense
// KKT solve of the same QP, with and without active input bounds, with and without the input-rate
// penalty (whose terms the dense oracle assembles itself from the OCP: coupling blocks between
// du_k and du_{k-1}); QP KKT residuals asserted. The oracle (tests/control/dense_qp_oracle.hpp) is
// shared with the soft-bound test.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "dense_qp_oracle.hpp"
#include "flytrap/control/rti_solver.hpp"

namespace {

using flytrap::nmpc::NodeReference;
using flytrap::nmpc::RtiSolver;
using flytrap::nmpc::TrackingOcp;
using flytrap::test::dense_qp_solve;
using flytrap::test::DenseQpSolution;
constexpr int NU = 3;

struct Case {
  double tilt_deg;
  double step;
  bool expect_active;
  bool rate = false;
};

class RiccatiVsDense : public ::testing::TestWithParam<Case> {};

TEST_P(RiccatiVsDense, SameSolutionAndKktHolds) {
  const Case c = GetParam();
  std::mt19937 rng(21);
  std::normal_distribution<double> n01;
  for (int trial = 0; trial < 6; ++trial) {
    TrackingOcp ocp(12, 0.1);
    ocp.set_tilt_limit(c.tilt_deg * M_PI / 180.0);
    if (c.rate) {
      ocp.rate_weight << 20.0 + 5.0 * trial, 10.0, 0.5 * (1 + trial % 3);
      ocp.u_prev << 0.05 * n01(rng), 0.05 * n01(rng), 9.81 + 0.3 * n01(rng);
    }
    if (c.expect_active) {
      ocp.u_min(2) = 8.0;
      ocp.u_max(2) = 11.5;
    }
    for (int k = 0; k < 12; ++k) {
      NodeReference r;
      r.p << c.step, 0.3 * c.step, -0.2 * c.step;
      r.v << 0.5 * n01(rng), 0.5 * n01(rng), 0.0;
      ocp.set_reference(k, r);
    }
    NodeReference rN;
    rN.p << c.step, 0.3 * c.step, -0.2 * c.step;
    ocp.set_terminal_reference(rN);
    RtiSolver solver(ocp);
    RtiSolver::State x0 = RtiSolver::State::Zero();
    x0(8) = 0.3 * n01(rng);
    ASSERT_TRUE(solver.initialize(x0));
    // perturb the guess so the defects c_k are non-zero
    std::vector<RtiSolver::State> xs(solver.states(), solver.states() + 13);
    std::vector<RtiSolver::Input> us(solver.inputs(), solver.inputs() + 12);
    const double pert = c.expect_active ? 1.0 : 0.1;
    for (auto& x : xs) x += pert * 0.05 * RtiSolver::State::NullaryExpr([&] { return n01(rng); });
    for (auto& u : us) u += pert * 0.02 * RtiSolver::Input::NullaryExpr([&] { return n01(rng); });
    ASSERT_TRUE(solver.initialize(xs.data(), us.data()));
    ASSERT_TRUE(solver.prepare());
    RtiSolver::State d0 = pert * 0.1 * RtiSolver::State::NullaryExpr([&] { return n01(rng); });
    ASSERT_EQ(solver.solve_qp(d0), flytrap::Status::Converged);
    const DenseQpSolution dq = dense_qp_solve(solver, ocp, d0);
    if (c.expect_active) EXPECT_GT(dq.fixed_inputs, 0);
    else EXPECT_EQ(dq.fixed_inputs, 0);
    EXPECT_EQ(dq.kinks + dq.outside, 0);  // no soft bounds here: the QP is the box QP alone
    const int N = 12;
    EXPECT_LT(flytrap::test::relative_primal_error(solver, dq), 1e-9) << "trial " << trial;
    // Optimality certificate of the box QP (convex): stationarity with the Riccati costates and
    // bound multipliers, primal feasibility of the box, signs of the multipliers.
    double stat = 0.0, primal = 0.0, sign = 0.0;
    for (int k = 0; k < N; ++k) {
      const auto& st = solver.qp_stage(k);
      const auto& lam_next = (k + 1 < N) ? solver.qp_stage(k + 1).lambda : solver.qp_terminal().lambda;
      Eigen::Matrix<double, 9, 1> rx = st.Q * st.dx + st.S.transpose() * st.du + st.q +
                                       st.A.transpose() * lam_next - st.lambda;
      Eigen::Matrix<double, 3, 1> gu = st.S * st.dx + st.R * st.du + st.r + st.B.transpose() * lam_next;
      if (c.rate) {  // gradient of the rate terms of stages k and k + 1 w.r.t. du_k
        const Eigen::Vector3d du_prev = k > 0 ? solver.qp_stage(k - 1).du : Eigen::Vector3d::Zero();
        const Eigen::Vector3d u_prev = k > 0 ? solver.input(k - 1) : ocp.u_prev;
        gu += ocp.rate_weight.cwiseProduct(solver.input(k) + st.du - u_prev - du_prev);
        if (k + 1 < N)
          gu -= ocp.rate_weight.cwiseProduct(solver.input(k + 1) + solver.qp_stage(k + 1).du -
                                             solver.input(k) - st.du);
      }
      stat = std::max(stat, rx.cwiseAbs().maxCoeff());
      // the input gradient: zero on free components, g on fixed ones (nu = -g)
      for (int j = 0; j < NU; ++j) {
        const double u = solver.input(k)(j) + st.du(j);
        primal = std::max({primal, u - ocp.u_max(j), ocp.u_min(j) - u});
        if (st.active[j] == 0) stat = std::max(stat, std::abs(gu(j)));
        else {
          EXPECT_NEAR(gu(j), st.g(j), 1e-8);
          sign = std::max(sign, st.active[j] > 0 ? gu(j) : -gu(j));  // upper: g <= 0; lower: g >= 0
        }
      }
      // dynamics
      const auto& dxn = (k + 1 < N) ? solver.qp_stage(k + 1).dx : solver.qp_terminal().dx;
      stat = std::max(stat, (st.A * st.dx + st.B * st.du + st.c - dxn).cwiseAbs().maxCoeff());
    }
    const auto& t = solver.qp_terminal();
    stat = std::max(stat, (t.Q * t.dx + t.q - t.lambda).cwiseAbs().maxCoeff());
    EXPECT_LT(stat, 1e-8) << trial;
    EXPECT_LT(primal, 1e-10) << trial;
    EXPECT_LT(sign, 1e-9) << trial;
  }
}

INSTANTIATE_TEST_SUITE_P(Bounds, RiccatiVsDense,
                         ::testing::Values(Case{25.0, 0.05, false}, Case{25.0, 5.0, true},
                                           Case{3.0, 8.0, true}, Case{25.0, 0.05, false, true},
                                           Case{25.0, 5.0, true, true}, Case{3.0, 8.0, true, true}));

}  // namespace
