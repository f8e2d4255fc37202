// NMPC solvers side by side on the reference problem (../shared/reference/nmpc/README.md):
// quadrotor attitude-command model, 0.1 s nodes, Q/R of the reference, 25 degree / 5..20 m/s^2
// input box, N = 10, 20, 40.
//
// Closed-loop benchmarks (steady state at 100 Hz; the plant is the model; only the solver calls
// are timed, with manual timing on the thread CPU clock):
//   BM_NmpcRti/N             prepare() + feedback(x0): one real-time iteration, circle R = 25 m at 8 m/s
//   BM_NmpcFeedback/N        feedback(x0) alone (latency after the state arrives)
//   BM_NmpcRtiBoundsActive/N one real-time iteration on circle R = 10 m at 8 m/s with the 25 degree
//                            box: the tilt bounds are active at every node
// Snapshot benchmarks (the same problem every iteration: the state and references of t = 5 s on
// the R = 25 m circle, and the warm start = the previous control step's solution shifted by 0.01 s):
//   BM_NmpcRtiRate/N         as BM_NmpcRti with the input-rate penalty on (u_prev = last command)
//   BM_NmpcRtiSoft/N         as BM_NmpcRti with soft arena walls 0.2 m inside the circle (exact L1,
//                            rho = 1000): the walls cut the reference, kinks along the horizon
//   BM_NmpcSqpWarm/N         our SQP to KKT < 1e-9 from the warm start
//   BM_NmpcSqpCold/N         our SQP to KKT < 1e-9 from a feed-forward rollout
//   BM_IpoptSqpEquivalent/N  Ipopt to the same tolerance from the same warm start (primal)
//   BM_NloptSolve/N          NLopt (SLSQP, single shooting, adjoint gradients) from the warm start
// Counters: iterations, KKT residual, QP sweeps, active bounds.
#include <benchmark/benchmark.h>

#include <time.h>

#include <cmath>
#include <vector>

#include "flytrap/control/rti_solver.hpp"
#include "flytrap/core/time.hpp"

#if defined(FLYTRAP_HAS_IPOPT) && __has_include("flytrap/backends/ipopt/nmpc_ipopt.hpp")
#include "flytrap/backends/ipopt/nmpc_ipopt.hpp"
#define FLYTRAP_BENCH_IPOPT 1
#endif
#if defined(FLYTRAP_HAS_NLOPT) && __has_include("flytrap/backends/nlopt/nmpc_nlopt.hpp")
#include "flytrap/backends/nlopt/nmpc_nlopt.hpp"
#define FLYTRAP_BENCH_NLOPT 1
#endif

namespace {

using namespace flytrap::nmpc;
using State = RtiSolver::State;
using Input = RtiSolver::Input;

NodeReference circle(double t, double R, double speed) {
  const double w = speed / R;
  NodeReference r;
  r.p << R * std::cos(w * t), R * std::sin(w * t), 0.0;
  r.v << -R * w * std::sin(w * t), R * w * std::cos(w * t), 0.0;
  r.a << -R * w * w * std::cos(w * t), -R * w * w * std::sin(w * t), 0.0;
  return r;
}

void set_refs(TrackingOcp& ocp, double t, double R) {
  for (int k = 0; k < ocp.horizon(); ++k) ocp.set_reference(k, circle(t + ocp.dt * k, R, 8.0));
  ocp.set_terminal_reference(circle(t + ocp.dt * ocp.horizon(), R, 8.0));
}

State on_circle(const TrackingOcp& ocp, double R) {
  State x = State::Zero();
  const NodeReference r = circle(0.0, R, 8.0);
  x.head<3>() = r.p;
  x.segment<3>(3) = r.v;
  x(6) = ocp.stage_reference(0)(6);
  x(7) = ocp.stage_reference(0)(7);
  return x;
}

// Thread CPU time: the manual timings below exclude preemption on a shared, loaded machine.
double thread_cpu_s() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Closed loop at 100 Hz; times prepare+feedback (or feedback only).
void closed_loop(benchmark::State& state, double R, bool feedback_only, bool rate = false,
                 bool soft = false) {
  const int N = static_cast<int>(state.range(0));
  TrackingOcp ocp(N, 0.1);
  if (soft) {  // arena walls 0.2 m inside the circle (|x|, |y| <= R - 0.2), altitude band, rho 1000
    ocp.set_soft_position_box(Eigen::Vector3d(-R + 0.2, -R + 0.2, -1.0), Eigen::Vector3d(R - 0.2, R - 0.2, 1.0),
                              1000.0);
  }
  if (rate) {  // input-rate penalty (12-state augmented Riccati), u_prev = last command
    ocp.rate_weight << 20.0, 20.0, 1.0;
    ocp.u_prev << 0.0, 0.0, ocp.model.params.gravity;
  }
  RtiSolver solver(ocp);
  set_refs(ocp, 0.0, R);
  State x = on_circle(ocp, R);
  double t = 0.0;
  // settle 5 s first
  for (int i = 0; i < 500; ++i, t += 0.01) {
    set_refs(ocp, t, R);
    if (solver.initialized()) solver.prepare();
    const Eigen::Vector3d u = solver.feedback(x).u;
    x = ocp.model.step(x, u, ocp.params(0), 0.01);
    if (rate) ocp.u_prev = u;
  }
  double active = 0, sweeps = 0, fails = 0, kinks = 0;
  for (auto _ : state) {
    set_refs(ocp, t, R);
    double t0 = thread_cpu_s();
    solver.prepare();
    if (feedback_only) t0 = thread_cpu_s();
    const RtiInfo& info = solver.feedback(x);
    state.SetIterationTime(thread_cpu_s() - t0);
    active += info.active_bounds;
    kinks += info.soft_kinks;
    sweeps += info.qp_iterations;
    fails += !flytrap::usable(info.status);
    x = ocp.model.step(x, info.u, ocp.params(0), 0.01);
    if (rate) ocp.u_prev = info.u;
    t += 0.01;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["active_bounds"] = active / n;
  state.counters["qp_sweeps"] = sweeps / n;
  if (soft) state.counters["soft_kinks"] = kinks / n;
  state.counters["failures"] = fails;
}

void BM_NmpcRti(benchmark::State& s) { closed_loop(s, 25.0, false); }
void BM_NmpcFeedback(benchmark::State& s) { closed_loop(s, 25.0, true); }
void BM_NmpcRtiBoundsActive(benchmark::State& s) { closed_loop(s, 10.0, false); }
void BM_NmpcRtiRate(benchmark::State& s) { closed_loop(s, 25.0, false, true); }
void BM_NmpcRtiSoft(benchmark::State& s) { closed_loop(s, 25.0, false, false, true); }

// Snapshot of t = 5 s on the R = 25 m circle: the OCP, the state, the warm start.
struct Snapshot {
  TrackingOcp ocp;
  State x;
  std::vector<State> xs;
  std::vector<Input> us;
  explicit Snapshot(int N) : ocp(N, 0.1) {
    RtiSolver solver(ocp);
    set_refs(ocp, 0.0, 25.0);
    x = on_circle(ocp, 25.0);
    double t = 0.0;
    for (int i = 0; i < 500; ++i, t += 0.01) {
      set_refs(ocp, t, 25.0);
      const RtiInfo& info = solver.solve(x);
      x = ocp.model.step(x, info.u, ocp.params(0), 0.01);
    }
    set_refs(ocp, t, 25.0);
    solver.shift(0.1);  // the previous step's solution shifted by the control period
    xs.assign(solver.states(), solver.states() + N + 1);
    us.assign(solver.inputs(), solver.inputs() + N);
  }
};

void report(benchmark::State& state, double iters, double kkt, double fails) {
  const double n = static_cast<double>(state.iterations());
  state.counters["iterations"] = iters / n;
  state.counters["kkt"] = kkt;
  state.counters["failures"] = fails;
}

void BM_NmpcSqpWarm(benchmark::State& state) {
  Snapshot snap(static_cast<int>(state.range(0)));
  RtiSolver solver(snap.ocp);
  double iters = 0, kkt = 0, fails = 0;
  for (auto _ : state) {
    state.PauseTiming();
    solver.initialize(snap.xs.data(), snap.us.data());
    state.ResumeTiming();
    const RtiInfo& info = solver.solve(snap.x);
    iters += info.iterations;
    kkt = std::max(kkt, info.residual);
    fails += info.status != flytrap::Status::Converged;
  }
  report(state, iters, kkt, fails);
}

void BM_NmpcSqpCold(benchmark::State& state) {
  Snapshot snap(static_cast<int>(state.range(0)));
  RtiSolver solver(snap.ocp);
  double iters = 0, kkt = 0, fails = 0;
  for (auto _ : state) {
    solver.initialize(snap.x);  // rollout with the feed-forward inputs (part of the timed cost)
    const RtiInfo& info = solver.solve(snap.x);
    iters += info.iterations;
    kkt = std::max(kkt, info.residual);
    fails += info.status != flytrap::Status::Converged;
  }
  report(state, iters, kkt, fails);
}

void BM_IpoptSqpEquivalent(benchmark::State& state) {
#ifdef FLYTRAP_BENCH_IPOPT
  Snapshot snap(static_cast<int>(state.range(0)));
  IpoptSettings s;
  IpoptOcpSolver ipopt(snap.ocp, s);
  double iters = 0, kkt = 0, fails = 0;
  for (auto _ : state) {
    const RtiInfo& info = ipopt.solve(snap.x, snap.xs.data(), snap.us.data());
    iters += info.iterations;
    kkt = std::max(kkt, info.residual);
    fails += info.status != flytrap::Status::Converged;
  }
  report(state, iters, kkt, fails);
#else
  state.SkipWithError("Ipopt backend not built (flytrap::ipopt)");
#endif
}

void BM_NloptSolve(benchmark::State& state) {
#ifdef FLYTRAP_BENCH_NLOPT
  Snapshot snap(static_cast<int>(state.range(0)));
  NloptSettings s;
  NloptOcpSolver nl(snap.ocp, s);
  double iters = 0, kkt = 0, fails = 0;
  for (auto _ : state) {
    const RtiInfo& info = nl.solve(snap.x, snap.us.data());
    iters += info.iterations;
    kkt = std::max(kkt, info.residual);
    fails += !flytrap::usable(info.status);
  }
  report(state, iters, kkt, fails);
#else
  state.SkipWithError("NLopt backend not built (flytrap::nlopt)");
#endif
}

#define FLYTRAP_NMPC_SIZES ->Arg(10)->Arg(20)->Arg(40)
BENCHMARK(BM_NmpcRti) FLYTRAP_NMPC_SIZES->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NmpcFeedback) FLYTRAP_NMPC_SIZES->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NmpcRtiBoundsActive) FLYTRAP_NMPC_SIZES->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NmpcRtiRate) FLYTRAP_NMPC_SIZES->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NmpcRtiSoft) FLYTRAP_NMPC_SIZES->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NmpcSqpWarm) FLYTRAP_NMPC_SIZES->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NmpcSqpCold) FLYTRAP_NMPC_SIZES->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_IpoptSqpEquivalent) FLYTRAP_NMPC_SIZES->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NloptSolve) FLYTRAP_NMPC_SIZES->Unit(benchmark::kMicrosecond);

}  // namespace
