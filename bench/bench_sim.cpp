// sim::World cost: one physics tick (400 Hz), one 100 Hz control step (4 ticks), and the parts
// (target evaluation, pendulum, interceptor RK4, reset). Real-time factor = 1 / (400 * tick).
#include <benchmark/benchmark.h>

#include "flytrap/sim/world.hpp"

using namespace flytrap::sim;

namespace {
Command flying(double t) {
  Command c;
  c.attitude.thrust = t < 2.0 ? 4.8 * 9.81 * 1.3 : 4.8 * 9.81;
  c.attitude.pitch = 0.05;
  c.gimbal.yaw = 0.3 * t;
  return c;
}

void run_world(benchmark::State& st, WindPreset wind, double dt) {
  Scenario sc;
  sc.wind.preset = wind;
  World w;
  if (!w.reset(sc)) st.SkipWithError("reset failed");
  for (int i = 0; i < 400; ++i) w.step(0.0025, flying(w.time()));
  for (auto _ : st) {
    w.step(dt, flying(w.time()));
    benchmark::DoNotOptimize(w.outputs().imu.size());
    if (w.time() > 800.0) {
      st.PauseTiming();
      w.reset(sc);
      st.ResumeTiming();
    }
  }
  const double ticks = dt * 400.0;
  st.counters["us_per_tick"] = benchmark::Counter(ticks * static_cast<double>(st.iterations()) * 1e-6,
                                                  benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.counters["realtime_factor"] =
      benchmark::Counter(dt * static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
}
}  // namespace

static void BM_WorldTick400Hz(benchmark::State& st) { run_world(st, WindPreset::Calm, 0.0025); }
static void BM_WorldTick400HzModerateWind(benchmark::State& st) { run_world(st, WindPreset::Moderate, 0.0025); }
static void BM_WorldStep100Hz(benchmark::State& st) { run_world(st, WindPreset::Light, 0.01); }
BENCHMARK(BM_WorldTick400Hz);
BENCHMARK(BM_WorldTick400HzModerateWind);
BENCHMARK(BM_WorldStep100Hz);

static void BM_TargetState(benchmark::State& st) {
  Scenario sc;
  World w;
  w.reset(sc);
  double t = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(w.target_at(t).position);
    t += 0.0025;
  }
}
BENCHMARK(BM_TargetState);

static void BM_InterceptorTick(benchmark::State& st) {
  InterceptorModel m;
  m.setup(InterceptorConfig{}, 9.81, 400.0);
  m.reset_flying(Vec3(50, 20, 10), Vec3::Zero(), 0.0);
  AttitudeCommand c;
  c.thrust = 4.8 * 9.81;
  c.roll = 0.01;
  for (auto _ : st) {
    m.tick(c, Vec3(1, 0, 0));
    benchmark::DoNotOptimize(m.state().position);
  }
}
BENCHMARK(BM_InterceptorTick);

static void BM_WorldReset(benchmark::State& st) {
  Scenario sc;
  World w;
  for (auto _ : st) {
    ++sc.seed;
    benchmark::DoNotOptimize(w.reset(sc).status);
  }
}
BENCHMARK(BM_WorldReset)->Unit(benchmark::kMillisecond);
