// Example benchmark wiring (the module benchmarks live beside it). Run with
//   build/bench/bench_core --benchmark_format=json
#include <benchmark/benchmark.h>

#include <random>

#include "flytrap/core/rotation.hpp"

static void BM_RotationFromEuler(benchmark::State& state) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  const double r = u(rng), p = u(rng), y = u(rng);
  for (auto _ : state) {
    Eigen::Matrix3d R = flytrap::rotation_from_euler(r, p, y);
    benchmark::DoNotOptimize(R);
  }
}
BENCHMARK(BM_RotationFromEuler);

static void BM_EulerRoundTrip(benchmark::State& state) {
  const Eigen::Matrix3d R = flytrap::rotation_from_euler(0.3, -0.2, 1.0);
  for (auto _ : state) {
    Eigen::Vector3d e = flytrap::euler_from_rotation(R);
    benchmark::DoNotOptimize(e);
  }
}
BENCHMARK(BM_EulerRoundTrip);
