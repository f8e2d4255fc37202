// Real-time factor of the full mission stack (sim at 400 Hz + estimator + perception adapters +
// FSM + guidance + NMPC at 100 Hz): simulated seconds per wall second, one core. And the target
// track filter's read-out, which the guidance calls several times per 10 ms tick.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "flytrap/mission/mission.hpp"

using namespace flytrap;

static void run_segment(benchmark::State& state, mission::ControllerKind kind, double bounds_weight = 0.0) {
  sim::Scenario sc;
  sc.seed = 2;
  sc.target.speed_fast = sc.target.speed_slow = 8.0;
  sc.duration = 60.0;
  mission::MissionSettings ms;
  ms.controller = kind;
  ms.nmpc_bounds_weight = bounds_weight;  // 0, the default since the fifteenth session: off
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
// the same trial with the NMPC's soft position bounds on (the default of the twelfth to the
// fourteenth session); it may fly differently, so compare the rates (this seed's does not)
static void BM_MissionRealtimeFactor_NmpcBounds(benchmark::State& s) {
  run_segment(s, mission::ControllerKind::Nmpc, 300.0);
}
BENCHMARK(BM_MissionRealtimeFactor_Nmpc)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MissionRealtimeFactor_NmpcBounds)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MissionRealtimeFactor_Pid)->Unit(benchmark::kSecond)->Iterations(1);

// A track filter that has followed a target at 8 m/s on a 15 m circle for 3 s at 20 Hz.
static mission::detail::TrackFilter followed_track() {
  mission::detail::TrackFilter f;
  const Eigen::Matrix3d R = 0.04 * Eigen::Matrix3d::Identity();
  for (int k = 0; k <= 60; ++k) {
    const double t = 0.05 * k, w = 8.0 / 15.0;
    f.update(t, Eigen::Vector3d(15 * std::cos(w * t), 15 * std::sin(w * t), 10), R);
  }
  return f;
}

// estimate(t) propagates the full 9x9 covariance to t (so that its sigma matches predict() and
// then estimate()); 50 ms after the last update, as in a tick between detector frames.
static void BM_TrackFilterEstimate(benchmark::State& state) {
  const mission::detail::TrackFilter f = followed_track();
  double t = 3.05;
  for (auto _ : state) {
    benchmark::DoNotOptimize(t);
    const mission::TrackEstimate e = f.estimate(t);
    benchmark::DoNotOptimize(e.position.data());
    benchmark::DoNotOptimize(e.position_sigma);
  }
}
BENCHMARK(BM_TrackFilterEstimate);

// For scale: one measurement update (predict to the frame's time, gate, Kalman update).
static void BM_TrackFilterUpdate(benchmark::State& state) {
  mission::detail::TrackFilter f = followed_track();
  const Eigen::Matrix3d R = 0.04 * Eigen::Matrix3d::Identity();
  double t = 3.0;
  for (auto _ : state) {
    t += 0.05;
    const double w = 8.0 / 15.0;
    benchmark::DoNotOptimize(f.update(t, Eigen::Vector3d(15 * std::cos(w * t), 15 * std::sin(w * t), 10), R));
  }
}
BENCHMARK(BM_TrackFilterUpdate);
