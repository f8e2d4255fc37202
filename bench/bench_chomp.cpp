// CHOMP planner benchmarks (docs/planning.md has the table and the command).
//   BM_Chomp100Iterations/N : exactly 100 covariant iterations (line search included), one
//                             cylinder on the straight line, 3-D, paper weights.
//   BM_ChompSolve/N         : a full solve to convergence with the default settings (symmetry
//                             break, escalation, clearance check and projection included).
//   BM_ChompCostGradient/N  : one fused cost + gradient evaluation of the four paper terms.
#include <benchmark/benchmark.h>

#include "flytrap/planning/planning.hpp"

namespace fc = flytrap::chomp;

namespace {

fc::Bounds arena() {
  fc::Bounds b;
  b.lower = {0, 0, 0};
  b.upper = {100, 40, 20};
  return b;
}

fc::Obstacle target() {
  fc::Obstacle o;
  o.center = {50, 20, 10};  // on the line start -> goal
  o.radius = 1.0;
  return o;
}

void BM_Chomp100Iterations(benchmark::State& state) {
  fc::PaperPlannerSettings s;
  s.chomp.num_points = static_cast<int>(state.range(0));
  s.chomp.max_iterations = 100;
  s.chomp.stage_iterations = 100;
  s.chomp.step_tolerance = 0.0;
  s.chomp.gradient_tolerance = 0.0;
  s.chomp.max_escalations = 0;
  s.chomp.time_budget_s = 0.0;
  fc::PaperPlanner planner(s);
  const fc::Obstacle obs[] = {target()};
  for (auto _ : state) {
    const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena());
    benchmark::DoNotOptimize(r.path.data());
    if (r.iterations != 100) {
      state.SkipWithError("did not run exactly 100 iterations");
      break;
    }
  }
  state.counters["evals"] = planner.result().evaluations;
  state.counters["s_per_point_iter"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * 100.0 * static_cast<double>(state.range(0)),
      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Chomp100Iterations)->Arg(50)->Arg(100)->Arg(400)->Unit(benchmark::kMicrosecond);

void BM_ChompSolve(benchmark::State& state) {
  fc::PaperPlannerSettings s;
  s.chomp.num_points = static_cast<int>(state.range(0));
  s.chomp.time_budget_s = 0.0;
  fc::PaperPlanner planner(s);
  const fc::Obstacle obs[] = {target()};
  int iterations = 0, evals = 0;
  for (auto _ : state) {
    const auto& r = planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena());
    benchmark::DoNotOptimize(r.path.data());
    iterations = r.iterations;
    evals = r.evaluations;
    if (!flytrap::succeeded(r.status)) {
      state.SkipWithError(r.message.c_str());
      break;
    }
  }
  state.counters["iterations"] = iterations;
  state.counters["evals"] = evals;
}
BENCHMARK(BM_ChompSolve)->Arg(50)->Arg(100)->Arg(400)->Unit(benchmark::kMicrosecond);

void BM_ChompCostGradient(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  fc::PaperPlannerSettings s;
  s.chomp.num_points = n;
  s.chomp.max_iterations = 0;
  fc::PaperPlanner planner(s);
  const fc::Obstacle obs[] = {target()};
  planner.plan({10, 20, 10}, {90, 20, 10}, obs, arena());
  fc::Path<3> x(3, n), g(3, n);
  fc::straight_line<3>(Eigen::Vector3d(10, 20, 10), Eigen::Vector3d(90, 21, 10), x);
  for (auto _ : state) {
    g.setZero();
    benchmark::DoNotOptimize(planner.chomp().evaluate(x, &g));
    benchmark::DoNotOptimize(g.data());
  }
}
BENCHMARK(BM_ChompCostGradient)->Arg(50)->Arg(100)->Arg(400);

}  // namespace
