// Soft state bounds (exact L1 penalties) in RtiSolver:
// - the QP of one iteration (input box + soft regimes: outside = linear term, kink = equality on
//   the state) equals a dense KKT solve of the same QP (1e-9), with the kink multipliers
//   (oracle: tests/control/dense_qp_oracle.hpp, shared with the QP test);
// - exactness of the L1 penalty on a small case: with rho above the multiplier the bound holds
//   exactly and the solution does not depend on rho; with rho below it the bound is violated and
//   the multiplier saturates at rho;
// - bad soft-bound data gives a status and a finite command.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>

#include "dense_qp_oracle.hpp"
#include "flytrap/control/rti_solver.hpp"

namespace {

using flytrap::Status;
using flytrap::nmpc::NodeReference;
using flytrap::nmpc::RtiSettings;
using flytrap::nmpc::RtiSolver;
using flytrap::nmpc::TrackingOcp;
using flytrap::test::dense_qp_solve;
using flytrap::test::DenseQpSolution;
using State = RtiSolver::State;
using Input = RtiSolver::Input;
constexpr int NX = 9, NU = 3;
constexpr double kInf = std::numeric_limits<double>::infinity();

// (not NodeReference{p, {}, {}, 0.0}: `{}` default-constructs an Eigen vector, uninitialised)
void set_step_reference(TrackingOcp& ocp, const Eigen::Vector3d& p) {
  NodeReference r;  // v = a = 0, yaw = 0
  r.p = p;
  for (int k = 0; k < ocp.horizon(); ++k) ocp.set_reference(k, r);
  ocp.set_terminal_reference(r);
}

TEST(RtiSoftBounds, QpEqualsDenseKktWithKinksAndOutsideRegimes) {
  std::mt19937 rng(77);
  std::normal_distribution<double> n01;
  int total_kinks = 0, total_out = 0, total_fixed_inputs = 0;
  for (int trial = 0; trial < 8; ++trial) {
    SCOPED_TRACE(::testing::Message() << "trial " << trial);
    TrackingOcp ocp(12, 0.1);
    if (trial % 2) {
      ocp.rate_weight << 10.0, 10.0, 0.5;  // soft bounds on the augmented (rate) recursion too
      ocp.u_prev << 0.0, 0.0, 9.8;
    }
    if (trial % 4 == 3) ocp.set_tilt_limit(8.0 * M_PI / 180.0);
    // step towards (6, 2, -2) with an arena wall x <= 3 and an altitude band z in [-0.8, 0.8]
    set_step_reference(ocp, Eigen::Vector3d(6.0, 2.0, -2.0));
    const double rho = trial < 4 ? 1e4 : 4.0;  // kinks (large rho) or outside regimes (small)
    ocp.set_soft_position_box(Eigen::Vector3d(-kInf, -kInf, -kInf), Eigen::Vector3d(3.0, kInf, kInf), rho);
    ocp.set_soft_altitude_band(-0.8, 0.8, rho);
    ASSERT_TRUE(ocp.validate());
    RtiSolver solver(ocp);
    State x0 = State::Zero();
    x0(0) = 2.0;
    x0(3) = 3.0;
    // a few SQP iterations give a point whose QP has kinks / outside regimes; then perturb it
    RtiSolver warm(ocp);
    ASSERT_TRUE(warm.initialize(x0));
    warm.solve(x0);
    std::vector<State> xs(warm.states(), warm.states() + 13);
    std::vector<Input> us(warm.inputs(), warm.inputs() + 12);
    for (auto& x : xs) x += 0.01 * State::NullaryExpr([&] { return n01(rng); });
    for (auto& u : us) u += 0.005 * Input::NullaryExpr([&] { return n01(rng); });
    ASSERT_TRUE(solver.initialize(xs.data(), us.data()));
    ASSERT_TRUE(solver.prepare());
    const State d0 = 0.01 * State::NullaryExpr([&] { return n01(rng); });
    ASSERT_EQ(solver.solve_qp(d0), Status::Converged);
    const DenseQpSolution dq = dense_qp_solve(solver, ocp, d0);
    total_kinks += dq.kinks;
    total_out += dq.outside;
    total_fixed_inputs += dq.fixed_inputs;
    const int N = 12;
    EXPECT_LT(flytrap::test::relative_primal_error(solver, dq), 1e-9);
    const Eigen::VectorXd kink_mu = dq.kink_mu();
    // kink multipliers equal the dense ones and lie in [0, rho] (upper) / [-rho, 0] (lower);
    // every regime is consistent with the new point
    int j = 0;
    const double tol = 1e-9;
    for (int k = 1; k <= N; ++k) {
      const State& dx = k < N ? solver.qp_stage(k).dx : solver.qp_terminal().dx;
      const State& qe = k < N ? solver.qp_stage(k).qe : solver.qp_terminal().qe;
      for (int i = 0; i < NX; ++i) {
        if (ocp.soft_weight(i) <= 0.0) continue;
        const double xn = solver.state(k)(i) + dx(i), lo = ocp.soft_lower(i), hi = ocp.soft_upper(i);
        switch (solver.soft_regime(k, i)) {
          case 0: EXPECT_TRUE(xn >= lo - tol && xn <= hi + tol) << k << "," << i; break;
          case 2: EXPECT_GE(xn, hi - tol); break;
          case -2: EXPECT_LE(xn, lo + tol); break;
          case 1:
            EXPECT_NEAR(xn, hi, 1e-10);
            EXPECT_NEAR(qe(i), kink_mu(j++), 1e-7 * (1.0 + rho));
            EXPECT_TRUE(qe(i) >= -tol * rho && qe(i) <= rho * (1 + tol));
            break;
          default:
            EXPECT_NEAR(xn, lo, 1e-10);
            EXPECT_NEAR(qe(i), kink_mu(j++), 1e-7 * (1.0 + rho));
            EXPECT_TRUE(qe(i) <= tol * rho && qe(i) >= -rho * (1 + tol));
        }
      }
    }
  }
  EXPECT_GT(total_kinks, 0);
  EXPECT_GT(total_out, 0);
  EXPECT_GT(total_fixed_inputs, 0);
}

// Climb from z = 0 to a reference at z = 3 with a soft ceiling z <= 1: the hard-constrained
// solution rides the ceiling. With rho above the largest multiplier the ceiling holds exactly
// (to the solver's tolerance) and the solution is independent of rho; with rho below it the
// ceiling is crossed and the multipliers saturate at rho.
TEST(RtiSoftBounds, L1PenaltyIsExactAboveTheMultiplier) {
  TrackingOcp ocp(20, 0.1);
  set_step_reference(ocp, Eigen::Vector3d(0.0, 0.0, 3.0));
  RtiSettings tight;
  tight.kkt_tolerance = 1e-10;
  tight.max_sqp_iterations = 60;
  tight.max_qp_iterations = 200;
  const State x0 = State::Zero();
  auto solve_with = [&](double rho, std::vector<State>* xs, double* max_mu) {
    ocp.set_soft_altitude_band(-kInf, 1.0, rho);
    RtiSolver solver(ocp, tight);
    EXPECT_TRUE(solver.initialize(x0));
    const auto& info = solver.solve(x0);
    EXPECT_EQ(info.status, Status::Converged) << info.message.c_str();
    EXPECT_LT(info.residual, 1e-9);
    xs->assign(solver.states(), solver.states() + 21);
    *max_mu = 0.0;
    for (int k = 1; k <= 20; ++k) *max_mu = std::max(*max_mu, std::abs(solver.soft_multiplier(k)(2)));
    return info.soft_kinks;
  };
  std::vector<State> a, b, c;
  double mu_a = 0, mu_b = 0, mu_c = 0;
  const int kinks = solve_with(1e4, &a, &mu_a);
  solve_with(1e5, &b, &mu_b);
  EXPECT_GT(kinks, 0);
  EXPECT_LT(mu_a, 1e4);  // the weight exceeds the multiplier ...
  double max_z = -kInf, diff = 0.0;
  for (int k = 1; k <= 20; ++k) {
    max_z = std::max(max_z, a[k](2));
    diff = std::max(diff, (a[k] - b[k]).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(max_z, 1.0 + 1e-10);  // ... so the bound holds exactly
  EXPECT_GT(max_z, 1.0 - 1e-10);  // and is active
  EXPECT_LT(diff, 1e-9);          // and the solution does not depend on rho
  EXPECT_NEAR(mu_a, mu_b, 1e-6 * mu_a);
  // a weight below the multiplier: the ceiling is crossed, the multiplier saturates at rho
  const double rho_small = 0.25 * mu_a;
  solve_with(rho_small, &c, &mu_c);
  double max_zc = -kInf;
  for (int k = 1; k <= 20; ++k) max_zc = std::max(max_zc, c[k](2));
  EXPECT_GT(max_zc, 1.0 + 1e-3);
  EXPECT_NEAR(mu_c, rho_small, 1e-9 * rho_small);
}

TEST(RtiSoftBounds, BadSoftDataGivesStatusAndFiniteCommand) {
  TrackingOcp ocp(10, 0.1);
  RtiSolver solver(ocp);
  const State x0 = State::Zero();
  auto expect_invalid = [&](const char* what) {
    const auto& info = solver.solve(x0);
    EXPECT_EQ(info.status, Status::InvalidInput) << what;
    EXPECT_FALSE(info.message.empty()) << what;
    EXPECT_TRUE(info.u.allFinite()) << what;
    const auto& fb = solver.feedback(x0);
    EXPECT_EQ(fb.status, Status::InvalidInput) << what;
    EXPECT_TRUE(fb.u.allFinite()) << what;
    EXPECT_FALSE(solver.prepare()) << what;
  };
  ocp.set_soft_altitude_band(-1.0, 1.0, -5.0);
  expect_invalid("negative weight");
  ocp.set_soft_altitude_band(1.0, -1.0, 5.0);
  expect_invalid("min > max");
  ocp.set_soft_altitude_band(-kInf, kInf, 5.0);
  expect_invalid("weight without a finite bound");
  ocp.set_soft_altitude_band(-1.0, 1.0, std::nan(""));
  expect_invalid("NaN weight");
  ocp.set_soft_altitude_band(-1.0, 1.0, 5.0);
  const auto& ok = solver.solve(x0);
  EXPECT_EQ(ok.status, Status::Converged) << ok.message.c_str();
}

}  // namespace
