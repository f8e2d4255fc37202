// Predictive intercept planning cost: a full candidate search (InterceptPlanner::plan) and a
// re-plan on the committed intercept time (plan_at), from a learned 35 m figure eight at 8 m/s.
#include <benchmark/benchmark.h>

#include <memory>

#include "flytrap/mission/predictive_intercept.hpp"
#include "../tests/support/lemniscate_track.hpp"

namespace {
struct Fixture {
  std::unique_ptr<flytrap::est::PathLearner> learner = std::make_unique<flytrap::est::PathLearner>();
  double now = 0;
  Fixture() {
    const auto c = flytrap::test::tilted_lemniscate(8, 10, 35, 35, Eigen::Vector3d(50, 20, 11));
    const auto tr = flytrap::test::simulate_track(c, 8.0, 40.0, 15.0, 0.15, 0.02, 21);
    for (size_t i = 0; i < tr.tau.size(); ++i) learner->add(flytrap::Stamp(tr.tau[i]), tr.measured[i]);
    learner->fit();
    now = tr.tau.back();
  }
};

void BM_InterceptPlan(benchmark::State& state) {
  Fixture f;
  flytrap::mission::InterceptPlanner planner;
  flytrap::mission::InterceptPlan plan;
  flytrap::mission::InterceptPlanner::reserve(plan);
  const Eigen::Vector3d p0(50, 5, 4), z = Eigen::Vector3d::Zero();
  for (auto _ : state) benchmark::DoNotOptimize(planner.plan(*f.learner, f.now, p0, z, z, plan));
  state.counters["candidates"] = plan.candidates_tried;
  state.counters["ok"] = static_cast<bool>(plan);
}
BENCHMARK(BM_InterceptPlan)->Unit(benchmark::kMicrosecond);

void BM_InterceptReplanCommitted(benchmark::State& state) {
  Fixture f;
  flytrap::mission::InterceptPlanner planner;
  flytrap::mission::InterceptPlan plan;
  flytrap::mission::InterceptPlanner::reserve(plan);
  const Eigen::Vector3d p0(50, 5, 4), z = Eigen::Vector3d::Zero();
  planner.plan(*f.learner, f.now, p0, z, z, plan);
  const double tau = plan.t_intercept;
  for (auto _ : state) benchmark::DoNotOptimize(planner.plan_at(*f.learner, f.now, tau, p0, z, z, plan));
}
BENCHMARK(BM_InterceptReplanCommitted)->Unit(benchmark::kMicrosecond);
}  // namespace
