// Polynomial trajectory benchmarks. Run with
//   build/bench/bench_trajectory --benchmark_min_time=0.5
// Names are scripted: BM_MinSnapBanded/K, BM_MinSnapDense/K, BM_MinSnapCholmod/K,
// BM_TimeOptimization/10, BM_Sample10k/K (3-D, minimum snap, degree 9, rest to rest up to jerk,
// random waypoints in the 100 x 40 x 20 m arena, heuristic segment times).
#include <benchmark/benchmark.h>

#include <random>

#include "flytrap/trajectory/trajectory.hpp"
#if defined(FLYTRAP_HAS_SUITESPARSE)
#include "flytrap/backends/suitesparse/min_snap_cholmod.hpp"
#endif
#if defined(FLYTRAP_HAS_NLOPT)
#include "flytrap/backends/nlopt/trajectory_time_optimizer.hpp"
#endif

namespace {
using namespace flytrap::traj;

MinDerivativeProblem<3> make_problem(int K, std::uint32_t seed = 42) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(0, 100), uy(0, 40), uz(0, 20);
  Eigen::Matrix<double, 3, Eigen::Dynamic> w(3, K + 1);
  for (int j = 0; j <= K; ++j) {
    do {
      w.col(j) << ux(rng), uy(rng), uz(rng);
    } while (j > 0 && (w.col(j) - w.col(j - 1)).norm() < 1.0);
  }
  std::vector<double> T;
  segment_times(w, TimeAllocation::Heuristic, SegmentTimeSettings{10, 5, 1, 6.5}, T);
  return MinDerivativeProblem<3>::waypoints(w, T, 3);
}

const MinDerivativeSettings kSnap{4, 9};

void BM_MinSnapBanded(benchmark::State& state) {
  const int K = static_cast<int>(state.range(0));
  const auto pb = make_problem(K);
  BandedMinDerivativeSolver<3> solver(kSnap, K);
  PiecewiseTrajectory<3> tr;
  tr.reserve(static_cast<std::size_t>(K));
  for (auto _ : state) {
    auto info = solver.solve(pb, tr);  // assemble + eliminate + factor + back-substitute + coefficients
    benchmark::DoNotOptimize(info.cost);
  }
  state.counters["time_per_segment"] = benchmark::Counter(K, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_MinSnapBanded)->Arg(3)->Arg(10)->Arg(50)->Arg(200)->Arg(1000)->Unit(benchmark::kMicrosecond);

void BM_MinSnapDense(benchmark::State& state) {
  const int K = static_cast<int>(state.range(0));
  const auto pb = make_problem(K);
  PiecewiseTrajectory<3> tr;
  for (auto _ : state) {
    auto info = solve_dense(pb, kSnap, tr);
    benchmark::DoNotOptimize(info.cost);
  }
}
// K = 1000 is left out: the dense KKT matrix would be 15000 x 15000 (1.8 GB, minutes per solve)
BENCHMARK(BM_MinSnapDense)->Arg(3)->Arg(10)->Arg(50)->Arg(200)->Unit(benchmark::kMicrosecond);

#if defined(FLYTRAP_HAS_SUITESPARSE)
void BM_MinSnapCholmod(benchmark::State& state) {
  const int K = static_cast<int>(state.range(0));
  const auto pb = make_problem(K);
  suitesparse::CholmodMinDerivativeSolver<3> solver;
  solver.setup(kSnap);
  PiecewiseTrajectory<3> tr;
  tr.reserve(static_cast<std::size_t>(K));
  for (auto _ : state) {
    auto info = solver.solve(pb, tr);  // symbolic analysis reused after the first call
    benchmark::DoNotOptimize(info.cost);
  }
}
BENCHMARK(BM_MinSnapCholmod)->Arg(3)->Arg(10)->Arg(50)->Arg(200)->Arg(1000)->Unit(benchmark::kMicrosecond);
#endif

// K = 10, paper's limits (15 m/s, 20 m/s^2) active; starts from the heuristic times each call.
void BM_TimeOptimization(benchmark::State& state) {
  const int K = static_cast<int>(state.range(0));
  const auto pb0 = make_problem(K, 7);
  TimeOptimizer<3> opt;
  opt.setup(kSnap, K);
  PiecewiseTrajectory<3> tr;
  tr.reserve(static_cast<std::size_t>(K));
  TimeOptimizationSettings st;
  st.rho = 1e3;
  st.limits = {15.0, 20.0};
  auto pb = pb0;
  int evals = 0, feasible = 1;
  for (auto _ : state) {
    pb.durations = pb0.durations;  // same size: no allocation
    auto info = opt.optimize(pb, st, tr);
    evals = info.evaluations;
    feasible &= (info.maxima.speed <= 15.0 * (1 + 1e-9) && info.maxima.acceleration <= 20.0 * (1 + 1e-9)) ? 1 : 0;
    benchmark::DoNotOptimize(info.objective);
  }
  state.counters["solves"] = evals;
  state.counters["feasible"] = feasible;
}
BENCHMARK(BM_TimeOptimization)->Arg(10)->Unit(benchmark::kMicrosecond);

#if defined(FLYTRAP_HAS_NLOPT)
void BM_TimeOptimizationNlopt(benchmark::State& state) {
  const int K = static_cast<int>(state.range(0));
  const auto pb0 = make_problem(K, 7);
  nlopt_backend::NloptTimeOptimizer<3> opt;
  opt.setup(kSnap, K);
  PiecewiseTrajectory<3> tr;
  tr.reserve(static_cast<std::size_t>(K));
  TimeOptimizationSettings st;
  st.rho = 1e3;
  st.limits = {15.0, 20.0};
  auto pb = pb0;
  for (auto _ : state) {
    pb.durations = pb0.durations;
    auto info = opt.optimize(pb, st, tr);
    benchmark::DoNotOptimize(info.objective);
  }
}
BENCHMARK(BM_TimeOptimizationNlopt)->Arg(10)->Unit(benchmark::kMicrosecond);
#endif

// 10,000 (p, v, a) samples at sorted times over a K-segment trajectory.
void BM_Sample10k(benchmark::State& state) {
  const int K = static_cast<int>(state.range(0));
  const auto pb = make_problem(K);
  BandedMinDerivativeSolver<3> solver(kSnap, K);
  PiecewiseTrajectory<3> tr;
  tr.reserve(static_cast<std::size_t>(K));
  solver.solve(pb, tr);
  constexpr int n = 10000;
  std::vector<double> times(n);
  for (int k = 0; k < n; ++k) times[k] = tr.duration() * k / (n - 1);
  Eigen::Matrix<double, 3, Eigen::Dynamic> P(3, n), V(3, n), A(3, n);
  for (auto _ : state) {
    tr.sample(times.data(), n, &P, &V, &A);
    benchmark::DoNotOptimize(P.data());
    benchmark::DoNotOptimize(V.data());
    benchmark::DoNotOptimize(A.data());
    benchmark::ClobberMemory();
  }
  state.counters["time_per_point"] = benchmark::Counter(n, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Sample10k)->Arg(3)->Arg(10)->Arg(50)->Arg(200)->Arg(1000)->Unit(benchmark::kMicrosecond);

// Random-time lookups through evaluate/state (binary search), for reference.
void BM_StateRandomTime(benchmark::State& state) {
  const int K = static_cast<int>(state.range(0));
  const auto pb = make_problem(K);
  BandedMinDerivativeSolver<3> solver(kSnap, K);
  PiecewiseTrajectory<3> tr;
  tr.reserve(static_cast<std::size_t>(K));
  solver.solve(pb, tr);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ut(0, tr.duration());
  std::vector<double> times(4096);
  for (double& t : times) t = ut(rng);
  std::size_t k = 0;
  Eigen::Vector3d p, v, a;
  for (auto _ : state) {
    tr.state(times[k++ & 4095], p, v, a);
    benchmark::DoNotOptimize(p.data());
    benchmark::DoNotOptimize(a.data());
  }
}
BENCHMARK(BM_StateRandomTime)->Arg(10)->Arg(1000);

}  // namespace
