#pragma once
// Closed-loop harness of the tests: the model as plant (exact attitude + RK4, 0.01 s) under the
// NMPC at 100 Hz; references sampled per node from a scenario function.
#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <vector>

#include "flytrap/control/rti_solver.hpp"

namespace flytrap::test {

struct Ref3 {
  Eigen::Vector3d p, v, a;
};

struct LoopStats {
  double rms = 0, max = 0, final_err = 0, max_tilt = 0, max_input_violation = 0;
  int failures = 0, steps = 0, max_qp = 0;
};

inline LoopStats run_closed_loop(nmpc::TrackingOcp& ocp, const std::function<Ref3(double)>& ref,
                                 const nmpc::RtiSolver::State& x0, double duration, double settle,
                                 bool sqp = false, nmpc::RtiSettings settings = {}) {
  using namespace flytrap::nmpc;
  RtiSolver solver(ocp, settings);
  const double Ts = 0.01;
  RtiSolver::State x = x0;
  const int N = ocp.horizon();
  LoopStats st;
  double sum2 = 0.0;
  int n = 0;
  const int steps = static_cast<int>(std::lround(duration / Ts));
  const auto set_refs = [&](double t) {
    for (int k = 0; k < N; ++k) {
      const Ref3 r = ref(t + k * ocp.dt);
      ocp.set_reference(k, NodeReference{r.p, r.v, r.a, 0.0});
    }
    const Ref3 r = ref(t + N * ocp.dt);
    ocp.set_terminal_reference(NodeReference{r.p, r.v, r.a, 0.0});
  };
  for (int i = 0; i <= steps; ++i) {
    const double t = i * Ts;
    const double e = (x.head<3>() - ref(t).p).norm();
    if (t >= settle - 1e-9) {
      sum2 += e * e;
      ++n;
      st.max = std::max(st.max, e);
    }
    st.final_err = e;
    if (i == steps) break;
    set_refs(t);
    if (solver.initialized()) solver.prepare();
    const RtiInfo& info = sqp ? solver.solve(x) : solver.feedback(x);
    if (!usable(info.status)) ++st.failures;
    st.max_qp = std::max(st.max_qp, info.qp_iterations);
    const Eigen::Vector3d u = info.u;
    for (int j = 0; j < 3; ++j)
      st.max_input_violation = std::max({st.max_input_violation, u(j) - ocp.u_max(j), ocp.u_min(j) - u(j)});
    x = ocp.model.step(x, u, ocp.params(0), Ts);
    st.max_tilt = std::max(st.max_tilt, std::acos(std::cos(x(6)) * std::cos(x(7))));
    ++st.steps;
  }
  st.rms = n > 0 ? std::sqrt(sum2 / n) : 0.0;
  return st;
}

inline Ref3 circle(double t, double R, double speed) {
  const double w = speed / R;
  return {Eigen::Vector3d(R * std::cos(w * t), R * std::sin(w * t), 0.0),
          Eigen::Vector3d(-R * w * std::sin(w * t), R * w * std::cos(w * t), 0.0),
          Eigen::Vector3d(-R * w * w * std::cos(w * t), -R * w * w * std::sin(w * t), 0.0)};
}

}  // namespace flytrap::test
