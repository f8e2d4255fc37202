#pragma once
// Seeded random NMPC problems and an independent KKT check for the backend tests.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "flytrap/control/tracking_ocp.hpp"

namespace flytrap::test {

using nmpc::TrackingOcp;
using State = TrackingOcp::State;
using Input = TrackingOcp::Input;

/// Random initial state near hover and a smooth random reference (constant-acceleration
/// segment), random disturbance parameters; seeded, reproducible. Some problems drive the inputs
/// into their bounds (large offsets).
inline State random_problem(TrackingOcp& ocp, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  State x0 = State::Zero();
  for (int i = 0; i < 3; ++i) x0(i) = 3.0 * U(rng);
  for (int i = 3; i < 6; ++i) x0(i) = 2.0 * U(rng);
  x0(6) = 0.2 * U(rng);
  x0(7) = 0.2 * U(rng);
  x0(8) = 0.8 * U(rng);
  TrackingOcp::Param w = TrackingOcp::Model::nominal_params();
  w.head<3>() = Eigen::Vector3d(0.8 * U(rng), 0.8 * U(rng), 0.5 * U(rng));
  w(3) = 1.0 + 0.1 * U(rng);
  ocp.set_all_params(w);
  const Eigen::Vector3d p0(4.0 * U(rng), 4.0 * U(rng), 1.5 * U(rng));
  const Eigen::Vector3d v0(2.0 * U(rng), 2.0 * U(rng), 0.5 * U(rng));
  const Eigen::Vector3d a0(1.0 * U(rng), 1.0 * U(rng), 0.3 * U(rng));
  const double yaw = x0(8);
  const int N = ocp.horizon();
  for (int k = 0; k <= N; ++k) {
    const double t = k * ocp.dt;
    nmpc::NodeReference r;
    r.p = p0 + v0 * t + 0.5 * a0 * t * t;
    r.v = v0 + a0 * t;
    r.a = a0;
    r.yaw = yaw;
    if (k < N)
      ocp.set_reference(k, r);
    else
      ocp.set_terminal_reference(r);
  }
  return x0;
}

/// Independent first-order optimality check of a plan (xs[0..N], us[0..N-1]) of `ocp` from x0,
/// computed only from the model's sensitivities (QuadrotorModel::step) and the OCP's residual
/// Jacobians: dynamics defects, and the projected reduced gradient
///   lambda_N = dl_N/dx_N (+ soft terms), lambda_k = dl_k/dx_k + A_k^T lambda_{k+1} (+ soft),
///   g_k = dl_k/du_k + B_k^T lambda_{k+1} (+ rate terms),  r = max |u - clip(u - g, u_min, u_max)|.
/// Soft bounds enter through the multipliers mu_hi, mu_lo (N x NX each, node k at row k - 1),
/// which are then certificates: the check also requires 0 <= mu <= rho, mu_hi + mu_lo <= rho,
/// and complementarity (mu_hi > 0 only at or above hi, mu_hi < rho only at or below hi, same
/// for lo) within `tol_x`.
struct KktReport {
  double defect = 0.0, projected_gradient = 0.0, certificate = 0.0;
  double max() const { return std::max({defect, projected_gradient, certificate}); }
};

inline KktReport independent_kkt(const TrackingOcp& ocp, const State& x0, const State* xs, const Input* us,
                                 const std::vector<State>* mu_hi = nullptr,
                                 const std::vector<State>* mu_lo = nullptr, double tol_x = 1e-6) {
  const int N = ocp.horizon();
  constexpr int NY = TrackingOcp::NY;
  KktReport rep;
  rep.defect = ocp.dynamics_violation(x0, xs, us);
  auto soft_term = [&](int k) {  // k in 1..N: d(L1 part)/dx_k with the given multipliers
    State s = State::Zero();
    if (!mu_hi || !mu_lo) return s;
    const State& h = (*mu_hi)[k - 1];
    const State& l = (*mu_lo)[k - 1];
    for (int i = 0; i < TrackingOcp::NX; ++i) {
      const double rho = ocp.soft_weight(i);
      if (rho <= 0.0) continue;
      s(i) = h(i) - l(i);
      const double x = xs[k](i);
      double c = 0.0;
      c = std::max({c, -h(i), -l(i), h(i) + l(i) - rho});
      if (h(i) > tol_x) c = std::max(c, ocp.soft_upper(i) - x - tol_x);  // mu_hi > 0 => x >= hi
      if (h(i) < rho - tol_x) c = std::max(c, x - ocp.soft_upper(i) - tol_x);
      if (l(i) > tol_x) c = std::max(c, x - ocp.soft_lower(i) - tol_x);
      if (l(i) < rho - tol_x) c = std::max(c, ocp.soft_lower(i) - x - tol_x);
      rep.certificate = std::max(rep.certificate, c);
    }
    return s;
  };
  State lam = State::Zero();
  lam.head<6>() = ocp.terminal_weight * ocp.terminal_residual(xs[N]);
  lam += soft_term(N);
  Eigen::Matrix<double, NY, TrackingOcp::NX> jx;
  Eigen::Matrix<double, NY, TrackingOcp::NU> ju;
  TrackingOcp::Model::MatXX A;
  TrackingOcp::Model::MatXU B;
  for (int k = N - 1; k >= 0; --k) {
    ocp.model.step(xs[k], us[k], ocp.params(k), ocp.dt, &A, &B);
    const TrackingOcp::StageRef r = ocp.stage_residual(k, xs[k], us[k], &jx, &ju);
    const TrackingOcp::StageRef wr = ocp.stage_weight.cwiseProduct(r);
    Input g = ju.transpose() * wr + B.transpose() * lam;
    g += ocp.rate_weight.cwiseProduct(us[k] - (k == 0 ? ocp.u_prev : us[k - 1]));
    if (k + 1 < N) g -= ocp.rate_weight.cwiseProduct(us[k + 1] - us[k]);
    for (int j = 0; j < TrackingOcp::NU; ++j) {
      const double p = std::clamp(us[k](j) - g(j), ocp.u_min(j), ocp.u_max(j));
      rep.projected_gradient = std::max(rep.projected_gradient, std::abs(us[k](j) - p));
      // the plan itself must respect the box
      rep.defect = std::max({rep.defect, ocp.u_min(j) - us[k](j), us[k](j) - ocp.u_max(j)});
    }
    lam = (jx.transpose() * wr + A.transpose() * lam).eval();
    if (k >= 1) lam += soft_term(k);
  }
  return rep;
}

}  // namespace flytrap::test
