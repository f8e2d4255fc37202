// Path learning cost: a warm refit after 0.5 s of new detections (the mission's replanning
// cadence), a cold one (while fits are rejected), and a prediction. Window sizes 300, 600, 1200 observations (20, 40, 80 s at 15 Hz) and
// 4096, the learner's default capacity (the mission feeds it at 10 Hz: full after 410 s of track).
#include <benchmark/benchmark.h>

#include <memory>
#include <numbers>
#include <random>

#include "flytrap/estimation/path_learning.hpp"

namespace {
using flytrap::Stamp;
using flytrap::est::Lemniscate;
using flytrap::est::PathLearner;

struct Feed {
  Lemniscate c;
  double t = 0.3, tau = 0.0;
  std::mt19937 rng{5};
  std::normal_distribution<double> n01{0.0, 1.0};
  Feed() {
    c.center = Eigen::Vector3d(50, 20, 12);
    c.a = c.b = 35;
  }
  Eigen::Vector3d next() {  // 8 m/s at 15 Hz with 0.2 m noise
    Eigen::Vector3d d;
    const Eigen::Vector3d p = c.point(t, &d);
    t += 8.0 / 15.0 / d.norm();
    tau += 1.0 / 15.0;
    return p + 0.2 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
  }
};

// A full window (twice the capacity fed), then each iteration times one refit after ~0.5 s of
// new detections (8 at 15 Hz).
void refit_after_new_detections(benchmark::State& state, const flytrap::est::PathLearnerSettings& st) {
  auto learner = std::make_unique<PathLearner>(st);
  Feed feed;
  for (int i = 0; i < 2 * st.capacity; ++i) learner->add(Stamp(feed.tau), feed.next());
  learner->fit();
  for (auto _ : state) {
    state.PauseTiming();
    for (int i = 0; i < 8; ++i) learner->add(Stamp(feed.tau), feed.next());
    state.ResumeTiming();
    benchmark::DoNotOptimize(learner->fit());
  }
  state.counters["accepted"] = learner->last_fit().accepted;
  state.counters["iterations"] = learner->last_fit().iterations;
  state.counters["rms_m"] = learner->last_fit().rms;
}

void BM_PathLearnerWarmFit(benchmark::State& state) {
  flytrap::est::PathLearnerSettings st;
  st.capacity = static_cast<int>(state.range(0));
  refit_after_new_detections(state, st);
}
BENCHMARK(BM_PathLearnerWarmFit)->Arg(300)->Arg(600)->Arg(1200)->Arg(4096)->Unit(benchmark::kMicrosecond);

// A cold refit: what every refit costs while the fits are being rejected (a fit is warm-started
// only from an accepted one). Here acceptance is made impossible (accept_rms = 1 mm), so each
// fit() scans every stored point's curve parameter afresh and runs the cold Gauss-Newton.
void BM_PathLearnerColdFit(benchmark::State& state) {
  flytrap::est::PathLearnerSettings st;
  st.capacity = static_cast<int>(state.range(0));
  st.accept_rms = 1e-3;
  refit_after_new_detections(state, st);
}
BENCHMARK(BM_PathLearnerColdFit)->Arg(150)->Arg(300)->Arg(600)->Arg(1200)->Unit(benchmark::kMicrosecond);

// The same cold refit with the mission's five starting shapes (PathLearnerSettings::cold_starts,
// used until a fit is first accepted: the mission's learner then holds 100-300 samples).
void BM_PathLearnerColdFitFiveStarts(benchmark::State& state) {
  flytrap::est::PathLearnerSettings st;
  st.capacity = static_cast<int>(state.range(0));
  st.accept_rms = 1e-3;
  st.cold_starts = 5;
  refit_after_new_detections(state, st);
}
BENCHMARK(BM_PathLearnerColdFitFiveStarts)->Arg(150)->Arg(300)->Unit(benchmark::kMicrosecond);

void BM_PathLearnerPredict(benchmark::State& state) {
  auto learner = std::make_unique<PathLearner>();
  Feed feed;
  for (int i = 0; i < 900; ++i) learner->add(Stamp(feed.tau), feed.next());
  learner->fit();
  double h = 0;
  for (auto _ : state) {
    h = h > 4 ? 0 : h + 0.01;
    benchmark::DoNotOptimize(learner->predict_ball(feed.tau + h, 1.45));
  }
}
BENCHMARK(BM_PathLearnerPredict);
}  // namespace
