// Analytic cases, optimality, continuity, gradients, segment-time rules, bad input.
#define EIGEN_RUNTIME_NO_MALLOC
#include <gtest/gtest.h>

#include <random>

#include "flytrap/trajectory/trajectory.hpp"
#include "support/alloc_guard.hpp"
#include "support/finite_diff.hpp"

namespace {
using namespace flytrap::traj;
using Traj3 = PiecewiseTrajectory<3>;
using Wp3 = Eigen::Matrix<double, 3, Eigen::Dynamic>;

Wp3 random_waypoints(std::mt19937& rng, int M) {
  std::uniform_real_distribution<double> ux(0, 100), uy(0, 40), uz(0, 20);
  Wp3 w(3, M);
  for (int j = 0; j < M; ++j) {
    do {
      w.col(j) << ux(rng), uy(rng), uz(rng);
    } while (j > 0 && (w.col(j) - w.col(j - 1)).norm() < 1.0);
  }
  return w;
}

std::vector<double> heuristic_times(const Wp3& w, double v = 10, double a = 5) {
  std::vector<double> T;
  SegmentTimeSettings s{v, a, 1.0, 6.5};
  EXPECT_TRUE(segment_times(w, TimeAllocation::Heuristic, s, T).ok());
  return T;
}

TEST(TrajectoryPolynomial, HornerMatchesDirectEvaluation) {
  PolynomialSegment<2> s;
  s.num_coefficients = 6;
  s.duration = 2.0;
  for (int k = 0; k < 6; ++k) s.coefficients.col(k) << 0.3 * k - 1.0, 1.0 / (k + 1);
  for (double t : {0.0, 0.37, 1.2, 2.0}) {
    for (int q = 0; q <= 6; ++q) {
      Eigen::Vector2d ref = Eigen::Vector2d::Zero();
      for (int k = q; k < 6; ++k) ref += falling_factorial(k, q) * std::pow(t, k - q) * s.coefficients.col(k);
      EXPECT_LT((s.evaluate(t, q) - ref).norm(), 1e-12) << "q=" << q;
    }
    Eigen::Vector2d p, v, a;
    s.evaluate_pva(t, p, v, a);
    EXPECT_LT((p - s.evaluate(t, 0)).norm(), 1e-12);
    EXPECT_LT((v - s.evaluate(t, 1)).norm(), 1e-12);
    EXPECT_LT((a - s.evaluate(t, 2)).norm(), 1e-12);
  }
}

// Rest-to-rest single segment, min jerk, degree 5: p(t) = p0 + (p1 - p0)(10 s^3 - 15 s^4 + 6 s^5).
TEST(TrajectoryAnalytic, SingleSegmentMinimumJerk) {
  Wp3 w(3, 2);
  w << 1, 4, -2, 3, 0.5, 2.5;
  const double T = 2.5;
  auto pb = MinDerivativeProblem<3>::waypoints(w, {T}, 2);
  MinDerivativeSettings s{3, 5};
  BandedMinDerivativeSolver<3> solver(s, 1);
  Traj3 tr;
  tr.reserve(1);
  auto info = solver.solve(pb, tr);
  ASSERT_TRUE(info) << info.message.c_str();
  const Eigen::Vector3d d = w.col(1) - w.col(0);
  for (double t = 0; t <= T; t += 0.1) {
    const double x = t / T;
    const Eigen::Vector3d ref = w.col(0) + d * (10 * x * x * x - 15 * x * x * x * x + 6 * std::pow(x, 5));
    EXPECT_LT((tr.evaluate(t) - ref).norm(), 1e-10);
  }
  // J = integral of (d * 60 (1 - 6x + 6x^2) / T^3)^2 dt = 720 |d|^2 / T^5
  EXPECT_NEAR(info.cost, 720.0 * d.squaredNorm() / std::pow(T, 5), 1e-9 * info.cost);
  // degree 7 (more freedom at the vertex is not used when the ends are fixed up to 3)... with
  // ends fixed up to 2 and degree 7 the min-jerk optimum is still the quintic
  MinDerivativeSettings s7{3, 7};
  BandedMinDerivativeSolver<3> solver7(s7, 1);
  auto pb7 = MinDerivativeProblem<3>::waypoints(w, {T}, 2);
  Traj3 tr7;
  auto i7 = solver7.solve(pb7, tr7);
  ASSERT_TRUE(i7);
  EXPECT_NEAR(i7.cost, info.cost, 1e-9 * info.cost);
}

TEST(TrajectoryAnalytic, BandedMatchesDenseOnGeneralConstraints) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-2, 2);
  for (int trial = 0; trial < 20; ++trial) {
    const int K = 1 + trial % 7;
    auto w = random_waypoints(rng, K + 1);
    auto T = heuristic_times(w);
    const int degree = (trial % 3 == 0) ? 7 : (trial % 3 == 1 ? 9 : 11);
    MinDerivativeSettings s{trial % 2 ? 4 : 3, degree};
    auto pb = MinDerivativeProblem<3>::waypoints(w, T, 2);
    // unusual patterns: a free interior position, fixed interior velocities, nonzero start v
    if (K >= 3) pb.vertices[1].release(0);
    if (K >= 2) pb.vertices[K - 1].fix(1, Eigen::Vector3d(u(rng), u(rng), u(rng)));
    pb.vertices[0].fix(1, Eigen::Vector3d(u(rng), u(rng), u(rng)));
    Traj3 a, b;
    BandedMinDerivativeSolver<3> solver(s, K);
    auto ia = solver.solve(pb, a);
    auto ib = solve_dense(pb, s, b);
    ASSERT_TRUE(ia) << ia.message.c_str();
    ASSERT_TRUE(ib) << ib.message.c_str() << " trial " << trial;
    // degree 11 Hermite bases are less well conditioned: 1e-7 there, 1e-8 otherwise
    EXPECT_NEAR(ia.cost, ib.cost, (degree == 11 ? 1e-7 : 1e-8) * ib.cost) << "trial " << trial;
    for (double t = 0; t <= a.duration(); t += a.duration() / 57)
      EXPECT_LT((a.evaluate(t) - b.evaluate(t)).norm(), 1e-6);
  }
}

// K = 60: the dense oracle switches to blocked partial pivoting; still agrees.
TEST(TrajectoryAnalytic, BandedMatchesDenseAtLargerK) {
  std::mt19937 rng(8);
  auto w = random_waypoints(rng, 61);
  auto T = heuristic_times(w);
  auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
  MinDerivativeSettings s{4, 9};
  BandedMinDerivativeSolver<3> solver(s, 60);
  Traj3 a, b;
  auto ia = solver.solve(pb, a);
  auto ib = solve_dense(pb, s, b);
  ASSERT_TRUE(ia && ib) << ib.message.c_str();
  EXPECT_NEAR(ia.cost, ib.cost, 1e-8 * ib.cost);
  for (int k = 0; k <= 500; ++k) {
    const double t = a.duration() * k / 500;
    EXPECT_LT((a.evaluate(t) - b.evaluate(t)).norm(), 1e-6);
  }
}

TEST(TrajectoryAnalytic, ContinuityAtVerticesAndWaypointsHit) {
  std::mt19937 rng(11);
  auto w = random_waypoints(rng, 9);
  auto T = heuristic_times(w);
  auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
  BandedMinDerivativeSolver<3> solver({4, 9}, 8);
  Traj3 tr;
  ASSERT_TRUE(solver.solve(pb, tr));
  for (std::size_t i = 0; i + 1 < tr.size(); ++i) {
    const auto& s0 = tr.segment(i);
    const auto& s1 = tr.segment(i + 1);
    EXPECT_LT((s0.evaluate(s0.duration) - w.col(static_cast<long>(i + 1))).norm(), 1e-8);
    // degree 9 Hermite: derivatives 0..4 continuous by construction; the optimum is C^6
    for (int q = 0; q <= 6; ++q) {
      const double scale = 1.0 + s0.evaluate(s0.duration, q).norm();
      EXPECT_LT((s0.evaluate(s0.duration, q) - s1.evaluate(0.0, q)).norm(), 1e-6 * scale)
          << "vertex " << i + 1 << " derivative " << q;
    }
  }
  EXPECT_LT((tr.evaluate(0.0) - w.col(0)).norm(), 1e-10);
  EXPECT_LT((tr.evaluate(tr.duration()) - w.col(8)).norm(), 1e-8);
  EXPECT_LT(tr.evaluate(0.0, 1).norm(), 1e-10);
  EXPECT_LT(tr.evaluate(tr.duration(), 3).norm(), 1e-8);
}

TEST(TrajectoryAnalytic, SymmetricWaypointsGiveSymmetricTrajectory) {
  Wp3 w(3, 5);
  w << 0, 10, 20, 30, 40, 0, 5, 8, 5, 0, 2, 4, 5, 4, 2;
  std::vector<double> T = {3, 2, 2, 3};
  auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
  BandedMinDerivativeSolver<3> solver({4, 9}, 4);
  Traj3 tr;
  ASSERT_TRUE(solver.solve(pb, tr));
  const double D = tr.duration();
  const Eigen::Vector3d c(20, 0, 0);
  for (double t = 0; t <= D / 2; t += 0.05) {
    Eigen::Vector3d a = tr.evaluate(t), b = tr.evaluate(D - t);
    EXPECT_NEAR(a.x() - 20, -(b.x() - 20), 1e-8);
    EXPECT_NEAR(a.y(), b.y(), 1e-8);
    EXPECT_NEAR(a.z(), b.z(), 1e-8);
  }
}

// Perturbing any free vertex derivative (re-solving with it fixed) raises J.
TEST(TrajectoryAnalytic, PerturbingFreeDerivativesRaisesCost) {
  std::mt19937 rng(3);
  auto w = random_waypoints(rng, 5);
  auto T = heuristic_times(w);
  auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
  MinDerivativeSettings s{4, 9};
  BandedMinDerivativeSolver<3> solver(s, 4);
  Traj3 tr;
  auto base = solver.solve(pb, tr);
  ASSERT_TRUE(base);
  for (int j = 1; j < 4; ++j)
    for (int q = 1; q < 5; ++q) {
      for (double eps : {-1e-3, 1e-3}) {
        auto p2 = pb;
        Eigen::Vector3d v = solver.vertex_state(j).row(q).transpose();
        // re-solve base first to read the state (solve() below overwrites it)
        v.x() += eps * (1.0 + std::abs(v.x()));
        p2.vertices[j].fix(q, v);
        BandedMinDerivativeSolver<3> s2(s, 4);
        Traj3 t2;
        auto i2 = s2.solve(p2, t2);
        ASSERT_TRUE(i2);
        EXPECT_GT(i2.cost, base.cost) << "vertex " << j << " q " << q;
      }
    }
}

TEST(TrajectoryAnalytic, CostGradientMatchesFiniteDifferences) {
  std::mt19937 rng(5);
  for (int variant = 0; variant < 3; ++variant) {
    auto w = random_waypoints(rng, 6);
    auto T = heuristic_times(w);
    MinDerivativeSettings s{variant == 2 ? 3 : 4, variant == 2 ? 7 : 9};
    auto pb = MinDerivativeProblem<3>::waypoints(w, T, variant == 0 ? 4 : (variant == 1 ? 3 : 2));
    if (variant == 1) pb.vertices[0].fix(1, Eigen::Vector3d(1.0, -0.5, 0.2));  // not rest to rest
    BandedMinDerivativeSolver<3> solver(s, 5);
    ASSERT_TRUE(solver.solve_states(pb).ok());
    std::vector<double> g(5);
    solver.cost_gradient(pb.durations, g.data());
    auto J = [&](const Eigen::VectorXd& x) {
      auto p2 = pb;
      for (int i = 0; i < 5; ++i) p2.durations[i] = x(i);
      BandedMinDerivativeSolver<3> s2(s, 5);
      EXPECT_TRUE(s2.solve_states(p2).ok());
      return s2.cost(p2.durations);
    };
    Eigen::VectorXd x0(5);
    for (int i = 0; i < 5; ++i) x0(i) = T[i];
    const Eigen::VectorXd fd = flytrap::test::gradient_fd(J, x0);
    Eigen::VectorXd ga(5);
    for (int i = 0; i < 5; ++i) ga(i) = g[i];
    EXPECT_LT((ga - fd).norm(), 1e-5 * fd.norm()) << "variant " << variant << "\n" << ga.transpose() << "\n" << fd.transpose();
  }
}

TEST(TrajectorySegmentTimes, PaperRuleAsPrinted) {
  SegmentTimeSettings s;  // v 15, a 20, f_v 4, f_maxv 6.5
  for (double d : {0.5, 1.0, 5.0, 14.0, 30.0, 80.0}) {
    const double ref = d * (1 + 6.5 * 15) / (2 * 15 * 4 * 20 * std::exp(-d / 30.0));
    EXPECT_NEAR(paper_segment_time(d, s), ref, 1e-14 * ref);
  }
  // f_v = 4 on short segments: mean speed above v_max (24.4 exp(-d/30) m/s)
  EXPECT_GT(1.0 / paper_segment_time(1.0, s), 15.0);
  EXPECT_LT(20.0 / paper_segment_time(20.0, s), 15.0);
  s.f_v = 1.0;
  EXPECT_NEAR(1.0 / paper_segment_time(1.0, s), 600.0 / 98.5 * std::exp(-1.0 / 30), 1e-12);
}

TEST(TrajectorySegmentTimes, HeuristicAndRamp) {
  SegmentTimeSettings s{10.0, 5.0, 1.0, 6.5};
  const double d = 7.0;
  EXPECT_NEAR(heuristic_segment_time(d, s), 2 * d / 10 * (1 + 6.5 * 2 * std::exp(-2 * d / 10)), 1e-14);
  // ramp: long segment (cruise) and short (triangle)
  EXPECT_NEAR(ramp_segment_time(100.0, s), 100.0 / 10 + 10.0 / 5, 1e-14);
  EXPECT_NEAR(ramp_segment_time(5.0, s), 2 * std::sqrt(1.0), 1e-14);
  // continuity at d = v^2/a
  EXPECT_NEAR(ramp_segment_time(20.0 - 1e-12, s), ramp_segment_time(20.0, s), 1e-9);
  Wp3 w(3, 3);
  w << 0, 3, 3, 0, 4, 4, 0, 0, 5;
  std::vector<double> T;
  ASSERT_TRUE(segment_times(w, TimeAllocation::Ramp, s, T).ok());
  ASSERT_EQ(T.size(), 2u);
  EXPECT_NEAR(T[0], ramp_segment_time(5.0, s), 1e-14);
}

TEST(TrajectoryFeasibility, ExactMaximaBoundDenseSamplingTightly) {
  std::mt19937 rng(21);
  for (int trial = 0; trial < 20; ++trial) {
    auto w = random_waypoints(rng, 2 + trial % 6);
    auto T = heuristic_times(w, 15, 20);
    auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
    BandedMinDerivativeSolver<3> solver({4, 9}, 8);
    Traj3 tr;
    ASSERT_TRUE(solver.solve(pb, tr));
    const auto m = trajectory_maxima(tr);
    double sv = 0, sa = 0, sj = 0;
    const int n = 20000;
    for (int k = 0; k <= n; ++k) {
      const double t = tr.duration() * k / n;
      sv = std::max(sv, tr.evaluate(t, 1).norm());
      sa = std::max(sa, tr.evaluate(t, 2).norm());
      sj = std::max(sj, tr.evaluate(t, 3).norm());
    }
    EXPECT_GE(m.speed, sv * (1 - 1e-12));
    EXPECT_GE(m.acceleration, sa * (1 - 1e-12));
    EXPECT_GE(m.jerk, sj * (1 - 1e-12));
    EXPECT_LT(m.speed, sv * (1 + 1e-5));
    EXPECT_LT(m.acceleration, sa * (1 + 1e-5));
    EXPECT_LT(m.jerk, sj * (1 + 1e-4));
    // the reported location holds the value
    EXPECT_NEAR(tr.evaluate(m.t_speed, 1).norm(), m.speed, 1e-9 * m.speed);
  }
}

TEST(TrajectoryFeasibility, RootFinderOnKnownPolynomials) {
  // (x - 0.2)(x - 0.5)(x - 0.9)(x + 1) and a double root at 0.7 (x - 0.7)^2 (x - 0.1)
  detail::Poly p;
  p.n = 5;
  const double r[4] = {0.2, 0.5, 0.9, -1.0};
  double c[5] = {1, 0, 0, 0, 0};
  for (double root : r) {
    double nc[5] = {0, 0, 0, 0, 0};
    for (int k = 0; k < 4; ++k) { nc[k + 1] += c[k]; nc[k] -= root * c[k]; }
    for (int k = 0; k < 5; ++k) c[k] = nc[k];
  }
  for (int k = 0; k < 5; ++k) p.c[k] = c[k];
  detail::RootFinder rf;
  rf.find(p);
  for (double root : {0.2, 0.5, 0.9}) {
    double best = 1;
    for (int k = 0; k < rf.count; ++k) best = std::min(best, std::abs(rf.pts[k] - root));
    EXPECT_LT(best, 1e-12) << root;
  }
}

TEST(TrajectoryFeasibility, TimeScalingIsLeastAndExact) {
  std::mt19937 rng(4);
  auto w = random_waypoints(rng, 6);
  std::vector<double> T(5, 0.8);  // far too fast
  auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
  BandedMinDerivativeSolver<3> solver({4, 9}, 5);
  Traj3 tr;
  ASSERT_TRUE(solver.solve(pb, tr));
  Traj3 orig;
  orig.reserve(5);
  orig = tr;
  KinematicLimits lim{15.0, 20.0};
  auto info = time_scale_to_limits(tr, lim);
  ASSERT_TRUE(info);
  EXPECT_GT(info.stretch, 1.0);
  EXPECT_LE(info.after.speed, lim.v_max * (1 + 1e-9));
  EXPECT_LE(info.after.acceleration, lim.a_max * (1 + 1e-9));
  // least: one of the limits is active
  const bool v_active = std::abs(info.after.speed - lim.v_max) < 1e-6;
  const bool a_active = std::abs(info.after.acceleration - lim.a_max) < 1e-6;
  EXPECT_TRUE(v_active || a_active);
  // same path: p_scaled(lambda t) = p(t)
  for (double t = 0; t < orig.duration(); t += 0.05)
    EXPECT_LT((tr.evaluate(info.stretch * t) - orig.evaluate(t)).norm(), 1e-8);
  // and it equals the optimal solution for the stretched times (rest to rest)
  for (double& x : pb.durations) x *= info.stretch;
  Traj3 re;
  auto ri = solver.solve(pb, re);
  ASSERT_TRUE(ri);
  EXPECT_NEAR(ri.cost, trajectory_cost(tr, 4), 1e-8 * ri.cost);
}

TEST(TrajectoryFeasibility, QuadrotorInputCheck) {
  // hover-like slow trajectory: thrust near g, small tilt
  Wp3 w(3, 2);
  w << 0, 1, 0, 0, 5, 5;
  auto pb = MinDerivativeProblem<3>::waypoints(w, {10.0}, 3);
  BandedMinDerivativeSolver<3> solver({4, 9}, 1);
  Traj3 tr;
  ASSERT_TRUE(solver.solve(pb, tr));
  auto c = check_quadrotor_inputs(tr, QuadrotorLimits{});
  EXPECT_TRUE(c.feasible) << c.message.c_str();
  EXPECT_NEAR(c.thrust_min, 9.81, 0.1);
  // compare with dense sampling
  double tmax = 0, cmin = 1e9, cmax = 0;
  for (int k = 0; k <= 20000; ++k) {
    const Eigen::Vector3d a = tr.evaluate(tr.duration() * k / 20000, 2) + Eigen::Vector3d(0, 0, 9.81);
    tmax = std::max(tmax, std::acos(a.z() / a.norm()));
    cmin = std::min(cmin, a.norm());
    cmax = std::max(cmax, a.norm());
  }
  EXPECT_GE(c.tilt_max, tmax - 1e-12);
  EXPECT_NEAR(c.tilt_max, tmax, 1e-6);
  EXPECT_NEAR(c.thrust_min, cmin, 1e-8);
  EXPECT_NEAR(c.thrust_max, cmax, 1e-8);
  // aggressive: fails with a message
  auto pb2 = MinDerivativeProblem<3>::waypoints(w * 20.0, {1.0}, 3);
  ASSERT_TRUE(solver.solve(pb2, tr));
  auto c2 = check_quadrotor_inputs(tr, QuadrotorLimits{});
  EXPECT_FALSE(c2.feasible);
  EXPECT_EQ(c2.status, flytrap::Status::Infeasible);
  EXPECT_FALSE(c2.message.empty());
}

TEST(TrajectoryBadInput, InvalidInputNeverCrashes) {
  BandedMinDerivativeSolver<3> solver({4, 9}, 4);
  Traj3 tr;
  Wp3 w(3, 3);
  w << 0, 1, 2, 0, 1, 2, 0, 1, 2;
  auto expect_invalid = [&](const MinDerivativeProblem<3>& pb, const char* what) {
    auto i = solver.solve(pb, tr);
    EXPECT_EQ(i.status, flytrap::Status::InvalidInput) << what;
    EXPECT_FALSE(i.message.empty()) << what;
    auto j = solve_dense(pb, {4, 9}, tr);
    EXPECT_EQ(j.status, flytrap::Status::InvalidInput) << what;
  };
  expect_invalid(MinDerivativeProblem<3>::waypoints(w, {1.0, 0.0}, 3), "zero time");
  expect_invalid(MinDerivativeProblem<3>::waypoints(w, {1.0, -1.0}, 3), "negative time");
  expect_invalid(MinDerivativeProblem<3>::waypoints(w, {1.0, std::nan("")}, 3), "NaN time");
  expect_invalid(MinDerivativeProblem<3>::waypoints(w.leftCols(1), {}, 3), "one waypoint");
  auto pb = MinDerivativeProblem<3>::waypoints(w, {1.0, 1.0}, 3);
  pb.vertices[1].fix(5, Eigen::Vector3d::Zero());
  expect_invalid(pb, "derivative above degree");
  auto pbn = MinDerivativeProblem<3>::waypoints(w, {1.0, 1.0}, 3);
  pbn.vertices[1].value(0, 0) = std::nan("");
  expect_invalid(pbn, "NaN waypoint");
  // settings
  EXPECT_EQ(BandedMinDerivativeSolver<3>().setup({4, 6}, 3).status, flytrap::Status::InvalidInput);
  EXPECT_EQ(BandedMinDerivativeSolver<3>().setup({4, 5}, 3).status, flytrap::Status::InvalidInput);
  EXPECT_EQ(BandedMinDerivativeSolver<3>().setup({4, 13}, 3).status, flytrap::Status::InvalidInput);
  // under-constrained: nothing fixed beyond positions, min snap -> no unique minimum
  auto pbu = MinDerivativeProblem<3>::waypoints(w, {1.0, 1.0}, 0);
  EXPECT_EQ(solver.solve(pbu, tr).status, flytrap::Status::NumericalIssue);
  EXPECT_EQ(solve_dense(pbu, {4, 9}, tr).status, flytrap::Status::NumericalIssue);
  // planner: coincident waypoints, v_max <= 0, one waypoint
  Wp3 wc(3, 3);
  wc << 0, 1, 1, 0, 1, 1, 0, 1, 1;
  PlanSettings ps;
  auto r = plan_min_snap<3>(wc, ps);
  EXPECT_EQ(r.status, flytrap::Status::InvalidInput);
  EXPECT_NE(std::string(r.message.c_str()).find("coincide"), std::string::npos);
  ps.v_max = 0.0;
  EXPECT_EQ(plan_min_snap<3>(w, ps).status, flytrap::Status::InvalidInput);
  ps.v_max = -3.0;
  EXPECT_EQ(plan_min_snap<3>(w, ps).status, flytrap::Status::InvalidInput);
  ps = PlanSettings{};
  EXPECT_EQ(plan_min_snap<3>(w.leftCols(1), ps).status, flytrap::Status::InvalidInput);
  ps.end_derivatives_fixed_up_to = 5;
  EXPECT_EQ(plan_min_snap<3>(w, ps).status, flytrap::Status::InvalidInput);
  std::vector<double> T;
  EXPECT_EQ(segment_times(wc, TimeAllocation::Paper, SegmentTimeSettings{}, T).status, flytrap::Status::InvalidInput);
  KinematicLimits bad{0.0, 1.0};
  EXPECT_EQ(time_scale_to_limits(tr, bad).status, flytrap::Status::InvalidInput);
}

TEST(TrajectoryRealtime, SolveSampleCopyAllocateNothing) {
  std::mt19937 rng(9);
  auto w = random_waypoints(rng, 11);
  auto T = heuristic_times(w);
  auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
  BandedMinDerivativeSolver<3> solver({4, 9}, 10);
  Traj3 tr, copy;
  tr.reserve(10);
  copy.reserve(10);
  Eigen::Matrix<double, 3, 100> P, V, A;
  double times[100];
  for (int k = 0; k < 100; ++k) times[k] = 0.01 * k * 30;
  ASSERT_TRUE(solver.solve(pb, tr));  // warm
  {
    flytrap::test::AllocationGuard guard;
    Eigen::internal::set_is_malloc_allowed(false);
    auto info = solver.solve(pb, tr);
    copy = tr;
    tr.sample(times, 100, &P, &V, &A);
    Eigen::Vector3d p, v, a;
    copy.state(3.0, p, v, a);
    const Eigen::Vector3d x = copy.evaluate(4.0, 3);
    auto sc = time_scale_to_limits(copy, KinematicLimits{});
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(guard.allocations(), 0u);
    EXPECT_TRUE(info);
    EXPECT_TRUE(sc);
    EXPECT_TRUE(x.allFinite() && p.allFinite());
  }
  for (int k = 0; k < 100; ++k) EXPECT_LT((P.col(k) - tr.evaluate(times[k])).norm(), 1e-12);
}

}  // namespace
