// The 100 Hz controller call (observer update + OCP fill + one real-time iteration + yaw law) in
// closed loop, and the disturbance EKF's odometry update (predict over dt + correct). The plant
// is stepped between calls outside the timed region: manual timing around the measured call, with
// the thread's CPU clock (CLOCK_THREAD_CPUTIME_ID) so that a shared, loaded machine does not
// inflate the figure with time the thread spent descheduled; the EKF benchmarks report both
// Google Benchmark's wall time and CPU time.
//
//   BM_NmpcControllerStep/0: calm air, hover-free 8 m/s circle (R = 25 m)
//   BM_NmpcControllerStep/1: the same with a_ext = (1.5, -1, 0) and 20 % extra mass
//   BM_DisturbanceEkfUpdate/<dt_us>: one odometry update after dt of prediction
//   BM_DisturbanceEkfPredict: the prediction alone (one 2.5 ms step: model, Jacobian, covariance)
#include <benchmark/benchmark.h>

#include <ctime>

#include "flytrap/control/disturbance_ekf.hpp"
#include "flytrap/control/nmpc_controller.hpp"
#include "flytrap/control/reference.hpp"
#include "plant.hpp"

namespace {

using namespace flytrap;

double thread_cpu_s() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void BM_NmpcControllerStep(benchmark::State& st) {
  nmpc::NmpcController ctrl;
  test::PlantSettings ps;
  if (st.range(0) == 1) {
    ps.external = Eigen::Vector3d(1.5, -1.0, 0.0);
    ps.thrust_scale = 1.0 / 1.2;
  }
  ps.sigma_p = 0.005;
  ps.sigma_v = 0.01;
  test::Plant plant(ps, 1);
  const nmpc::CircleReference ref{Eigen::Vector3d(0, 0, 10), 25.0, 8.0};
  plant.state().head<3>() = ref.sample(0).p;
  plant.state().segment<3>(3) = ref.sample(0).v;
  auto advance = [&](const nmpc::NmpcOutput& out) {
    for (int i = 0; i < 4; ++i) plant.step(out.command.u, out.command.yaw_rate, 0.0025);
  };
  for (int k = 0; k < 200; ++k) advance(ctrl.step(plant.odometry(), ref));  // settle
  long failures = 0;
  for (auto _ : st) {
    const nmpc::Odometry z = plant.odometry();
    const double t0 = thread_cpu_s();
    const auto& out = ctrl.step(z, ref);
    const double t1 = thread_cpu_s();
    benchmark::DoNotOptimize(out.command.thrust);
    st.SetIterationTime(t1 - t0);
    failures += !usable(out.status);
    advance(out);
    if (plant.time() > 60.0) {  // keep the run bounded: restart on the circle
      plant = test::Plant(ps, 1);
      plant.state().head<3>() = ref.sample(0).p;
      plant.state().segment<3>(3) = ref.sample(0).v;
      ctrl.reset();
    }
  }
  st.counters["failures"] = static_cast<double>(failures);
}
BENCHMARK(BM_NmpcControllerStep)->Arg(0)->Arg(1)->UseManualTime()->Unit(benchmark::kMicrosecond);

void BM_DisturbanceEkfUpdate(benchmark::State& st) {
  const double dt = static_cast<double>(st.range(0)) * 1e-6;
  nmpc::DisturbanceEkf ekf;
  nmpc::Odometry z;
  z.p = Eigen::Vector3d(0, 0, 10);
  ekf.update(z);
  const nmpc::DisturbanceEkf::Input u(0.05, -0.03, 9.9);
  ekf.set_command(0.0, u, 0.1);
  double t = 0.0;
  for (auto _ : st) {
    t += dt;
    z.t = t;
    z.p.x() = 0.001 * std::sin(t);
    z.v.x() = 0.001 * std::cos(t);
    const auto r = ekf.update(z);
    benchmark::DoNotOptimize(r.nis);
  }
  st.counters["rejected"] = static_cast<double>(ekf.stats().rejected_gate);
}
BENCHMARK(BM_DisturbanceEkfUpdate)->Arg(2500)->Arg(10000)->Unit(benchmark::kMicrosecond);

void BM_DisturbanceEkfPredict(benchmark::State& st) {
  nmpc::DisturbanceEkf ekf;
  nmpc::Odometry z;
  ekf.update(z);
  ekf.set_command(0.0, nmpc::DisturbanceEkf::Input(0.05, -0.03, 9.9), 0.1);
  double t = 0.0;
  for (auto _ : st) {
    t += 0.0025;
    ekf.predict(t);
    benchmark::DoNotOptimize(ekf.state().data());
    if (t > 1.0) {  // bound the covariance growth: re-initialize now and then
      st.PauseTiming();
      ekf.reset();
      z.t = t = 0.0;
      ekf.update(z);
      st.ResumeTiming();
    }
  }
}
BENCHMARK(BM_DisturbanceEkfPredict)->Unit(benchmark::kMicrosecond);

}  // namespace
