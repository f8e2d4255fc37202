// Real-time factor of the full mission stack (sim at 400 Hz + estimator + perception adapters +
// FSM + guidance + NMPC at 100 Hz): simulated seconds per wall second, one core.
#include <benchmark/benchmark.h>

#include <memory>

#include "flytrap/mission/mission.hpp"

using namespace flytrap;

static void run_segment(benchmark::State& state, mission::ControllerKind kind) {
  sim::Scenario sc;
  sc.seed = 2;
  sc.target.speed_fast = sc.target.speed_slow = 8.0;
  sc.duration = 60.0;
  mission::MissionSettings ms;
  ms.controller = kind;
  ms.log_rate = 0;
  double sim_s = 0, wall_s = 0;
  for (auto _ : state) {
    auto runner = std::make_unique<mission::MissionRunner>();
    if (!runner->setup(sc, ms)) state.SkipWithError("setup failed");
    const auto& r = runner->run();
    sim_s += r.sim_time_s;
    wall_s += r.wall_time_s;
    benchmark::DoNotOptimize(r.attempts);
  }
  state.counters["realtime_factor"] = wall_s > 0 ? sim_s / wall_s : 0;
  state.counters["sim_s"] = sim_s;
}

static void BM_MissionRealtimeFactor_Nmpc(benchmark::State& s) { run_segment(s, mission::ControllerKind::Nmpc); }
static void BM_MissionRealtimeFactor_Pid(benchmark::State& s) { run_segment(s, mission::ControllerKind::Pid); }
BENCHMARK(BM_MissionRealtimeFactor_Nmpc)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MissionRealtimeFactor_Pid)->Unit(benchmark::kSecond)->Iterations(1);
