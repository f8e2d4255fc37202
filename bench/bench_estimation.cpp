// Estimation and perception adapters: IMU prediction, each update (incl. a 100 ms delayed RTK
// replay), EPnP, box ranging + fusion, target-filter step.
#include <benchmark/benchmark.h>

#include <memory>
#include <random>

#include "flytrap/estimation/state_estimator.hpp"
#include "flytrap/estimation/target_filter.hpp"
#include "flytrap/perception/box_ranging.hpp"
#include "flytrap/perception/epnp.hpp"

using flytrap::Stamp;
using namespace flytrap::est;
using namespace flytrap::perception;

namespace {
constexpr double kDt = 0.0025;
std::unique_ptr<StateEstimator> make_ekf(double rtk_delay = 0.0) {
  StateEstimatorSettings s;
  s.rtk.delay = rtk_delay;
  s.rtk.gating = s.vio.gating = s.sonar.gating = false;
  auto e = std::make_unique<StateEstimator>(s);
  e->initialize(Stamp(0), {0, 0, 3}, {0, 0, 0}, Eigen::Quaterniond::Identity());
  return e;
}
}  // namespace

static void BM_ImuPrediction(benchmark::State& st) {
  auto e = make_ekf();
  long k = 0;
  for (auto _ : st) {
    ++k;
    e->predict({Stamp(k * kDt), {0.01, -0.02, 9.81}, {0.001, 0.002, -0.001}});
    benchmark::DoNotOptimize(e->state().p.data());
  }
}
BENCHMARK(BM_ImuPrediction);

template <int Kind>
static void BM_Update(benchmark::State& st) {
  auto e = make_ekf();
  long k = 0;
  for (auto _ : st) {
    ++k;
    st.PauseTiming();
    e->predict({Stamp(k * kDt), {0, 0, 9.81}, {0, 0, 0}});
    st.ResumeTiming();
    if constexpr (Kind == 0) e->update_rtk({Stamp(k * kDt), {0.001, 0, 3}});
    if constexpr (Kind == 1) e->update_vio({Stamp(k * kDt), {0.01, 0, 0}});
    if constexpr (Kind == 2) e->update_sonar({Stamp(k * kDt), 3.0});
    benchmark::DoNotOptimize(e->state().p.data());
  }
}
BENCHMARK(BM_Update<0>)->Name("BM_RtkUpdate");
BENCHMARK(BM_Update<1>)->Name("BM_VioUpdateBody");
BENCHMARK(BM_Update<2>)->Name("BM_SonarUpdate");

static void BM_RtkUpdateDelayed100ms(benchmark::State& st) {
  // 40 IMU steps re-propagated (and any buffered measurements re-applied) per fix.
  auto e = make_ekf(0.1);
  long k = 0;
  for (int i = 0; i < 60; ++i) e->predict({Stamp(++k * kDt), {0, 0, 9.81}, {0, 0, 0}});
  for (auto _ : st) {
    st.PauseTiming();
    for (int i = 0; i < 40; ++i) e->predict({Stamp(++k * kDt), {0, 0, 9.81}, {0, 0, 0}});
    st.ResumeTiming();
    e->update_rtk({Stamp(k * kDt), {0.001, 0, 3}});
    benchmark::DoNotOptimize(e->state().p.data());
  }
}
BENCHMARK(BM_RtkUpdateDelayed100ms);

static void BM_Epnp(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const Camera cam;
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> U(-1, 1);
  Eigen::Matrix3Xd obj(3, n);
  Eigen::Matrix2Xd px(2, n);
  for (int i = 0; i < n; ++i) {
    obj.col(i) = Eigen::Vector3d(U(rng), U(rng), U(rng));
    Eigen::Vector2d uv;
    cam.project(obj.col(i) + Eigen::Vector3d(0.2, -0.1, 6), uv);
    px.col(i) = uv + 0.5 * Eigen::Vector2d(U(rng), U(rng));
  }
  for (auto _ : st) {
    PnpResult r = solve_epnp(cam, obj, px);
    benchmark::DoNotOptimize(r.t.data());
  }
}
BENCHMARK(BM_Epnp)->Arg(4)->Arg(6)->Arg(10)->Arg(20);

static void BM_BoxCornerPnp(benchmark::State& st) {
  const Camera cam;
  const BoundingBox b{600, 330, 680, 370};
  for (auto _ : st) {
    PnpResult r = box_corner_pnp(cam, b, 0.65, 0.3);
    benchmark::DoNotOptimize(r.t.data());
  }
}
BENCHMARK(BM_BoxCornerPnp);

static void BM_LocalizeFused(benchmark::State& st) {
  // Trigonometry + box EPnP + their Jacobians (covariances) + fusion + world transform.
  const Camera cam;
  TargetLocalizer loc(cam);
  const Pose T;
  const Detection d{Stamp(1), ObjectClass::Uav, 0.8, {600, 330, 680, 370}};
  TargetMeasurement m;
  for (auto _ : st) {
    loc.localize(d, T, m);
    benchmark::DoNotOptimize(m.position.data());
  }
}
BENCHMARK(BM_LocalizeFused);

static void BM_TargetFilterStep(benchmark::State& st) {
  TargetFilterSettings s;
  s.model = st.range(0) ? MotionModel::ConstantAcceleration : MotionModel::ConstantVelocity;
  s.gate_probability = 0.999999;
  TargetFilter kf(s);
  long k = 0;
  const Eigen::Matrix3d R = 0.04 * Eigen::Matrix3d::Identity();
  for (auto _ : st) {
    ++k;
    kf.update(Stamp(k * 0.033), Eigen::Vector3d(0.1 * k * 0.033, 0, 5), R);
    benchmark::DoNotOptimize(kf.predict(Stamp(k * 0.033 + 0.5)).position.data());
  }
}
BENCHMARK(BM_TargetFilterStep)->Arg(0)->Arg(1);
