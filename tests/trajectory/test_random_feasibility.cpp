// 1000 random problems in the 100 x 40 x 20 m arena: every time-optimized and every
// time-scaled trajectory respects v_max and a_max (exact peaks, cross-checked by sampling).
#include <gtest/gtest.h>

#include "random_problems.hpp"

#if defined(FLYTRAP_HAS_NLOPT)
#include "flytrap/backends/nlopt/trajectory_time_optimizer.hpp"
#endif

namespace {
using namespace flytrap::traj;
using flytrap::traj::testing::arena_waypoints;
using flytrap::traj::testing::sampled_peaks;

constexpr int kProblems = 1000;
constexpr double kV = 15.0, kA = 20.0;

// end_tol: the paper's times put 0.2 s segments next to 100 s ones (T grows like d exp(d/30));
// the long segment's monomial coefficients then cancel to ~1e-6 m at the shared vertex (the
// dense oracle reports those systems singular). 1e-6 m elsewhere.
template <typename Optimize>
void run_random(std::uint32_t seed, Optimize&& optimize, const char* who, double end_tol = 1e-6) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> uk(2, 10);
  int infeasible_start = 0;
  for (int n = 0; n < kProblems; ++n) {
    const int K = uk(rng);
    auto w = arena_waypoints(rng, K + 1);
    std::vector<double> T;
    // the most used library's default: the heuristic times at these limits
    ASSERT_TRUE(segment_times(w, TimeAllocation::Heuristic, SegmentTimeSettings{kV, kA, 4, 6.5}, T).ok());
    auto pb = MinDerivativeProblem<3>::waypoints(w, T, 3);
    PiecewiseTrajectory<3> tr;
    tr.reserve(static_cast<std::size_t>(K));
    auto info = optimize(pb, tr, infeasible_start);
    ASSERT_TRUE(info) << who << " problem " << n << ": " << info.message.c_str();
    const auto m = trajectory_maxima(tr);
    ASSERT_LE(m.speed, kV * (1 + 1e-6)) << who << " problem " << n;
    ASSERT_LE(m.acceleration, kA * (1 + 1e-6)) << who << " problem " << n;
    double sv, sa;
    sampled_peaks(tr, 400, sv, sa);
    ASSERT_LE(sv, kV * (1 + 1e-6));
    ASSERT_LE(sa, kA * (1 + 1e-6));
    ASSERT_LT((tr.evaluate(tr.duration()) - w.col(K)).norm(), end_tol) << who << " problem " << n;
  }
  ::testing::Test::RecordProperty(std::string(who) + "_infeasible_before", infeasible_start);
  std::printf("[ %s ] %d of %d start trajectories infeasible before the pass\n", who, infeasible_start, kProblems);
}

TEST(TrajectoryRandomFeasibility, TimeScaledHeuristicTrajectories) {
  BandedMinDerivativeSolver<3> solver({4, 9}, 10);
  run_random(1001, [&](MinDerivativeProblem<3>& pb, PiecewiseTrajectory<3>& tr, int& bad) {
    auto i = solver.solve(pb, tr);
    EXPECT_TRUE(i);
    if (!within_limits(trajectory_maxima(tr), KinematicLimits{kV, kA}, 1e-6)) ++bad;
    return time_scale_to_limits(tr, KinematicLimits{kV, kA});
  }, "scaled");
}

TEST(TrajectoryRandomFeasibility, TimeScaledPaperTrajectories) {
  BandedMinDerivativeSolver<3> solver({4, 9}, 10);
  run_random(1002, [&](MinDerivativeProblem<3>& pb, PiecewiseTrajectory<3>& tr, int& bad) {
    std::vector<double> T(pb.durations.size());
    for (std::size_t i = 0; i < T.size(); ++i) {
      const double d = (pb.vertices[i + 1].value.col(0) - pb.vertices[i].value.col(0)).norm();
      pb.durations[i] = paper_segment_time(d, SegmentTimeSettings{});
    }
    EXPECT_TRUE(solver.solve(pb, tr));
    if (!within_limits(trajectory_maxima(tr), KinematicLimits{kV, kA}, 1e-6)) ++bad;
    return time_scale_to_limits(tr, KinematicLimits{kV, kA});
  }, "paper_scaled", 1e-5);
}

TEST(TrajectoryRandomFeasibility, TimeOptimizedCore) {
  TimeOptimizer<3> opt;
  ASSERT_TRUE(opt.setup({4, 9}, 10).ok());
  TimeOptimizationSettings st;
  st.rho = 1e3;
  st.limits = {kV, kA};
  run_random(1003, [&](MinDerivativeProblem<3>& pb, PiecewiseTrajectory<3>& tr, int&) {
    return opt.optimize(pb, st, tr);
  }, "optimized_core");
}

#if defined(FLYTRAP_HAS_NLOPT)
TEST(TrajectoryRandomFeasibility, TimeOptimizedNlopt) {
  nlopt_backend::NloptTimeOptimizer<3> opt;
  ASSERT_TRUE(opt.setup({4, 9}, 10).ok());
  TimeOptimizationSettings st;
  st.rho = 1e3;
  st.limits = {kV, kA};
  run_random(1004, [&](MinDerivativeProblem<3>& pb, PiecewiseTrajectory<3>& tr, int&) {
    return opt.optimize(pb, st, tr);
  }, "optimized_nlopt");
}

TEST(TrajectoryNlopt, AgreesWithCoreOptimizer) {
  std::mt19937 rng(77);
  for (int trial = 0; trial < 10; ++trial) {
    auto w = arena_waypoints(rng, 8);
    std::vector<double> T;
    ASSERT_TRUE(segment_times(w, TimeAllocation::Heuristic, SegmentTimeSettings{10, 5, 1, 6.5}, T).ok());
    auto pa = MinDerivativeProblem<3>::waypoints(w, T, 3);
    auto pn = pa;
    TimeOptimizationSettings st;
    st.rho = 50.0;
    st.limits = {1e6, 1e6};  // inactive: both must find the same smooth optimum
    st.max_iterations = 300;
    TimeOptimizer<3> core;
    nlopt_backend::NloptTimeOptimizer<3> nl;
    ASSERT_TRUE(core.setup({4, 9}, 7).ok());
    ASSERT_TRUE(nl.setup({4, 9}, 7).ok());
    PiecewiseTrajectory<3> ta, tn;
    auto ia = core.optimize(pa, st, ta);
    auto in = nl.optimize(pn, st, tn);
    ASSERT_TRUE(ia) << ia.message.c_str();
    ASSERT_TRUE(in) << in.message.c_str();
    EXPECT_NEAR(ia.objective, in.objective, 1e-6 * ia.objective) << trial;
    for (int i = 0; i < 7; ++i) EXPECT_NEAR(pa.durations[i], pn.durations[i], 1e-3 * pa.durations[i]);
  }
}
#endif

}  // namespace
