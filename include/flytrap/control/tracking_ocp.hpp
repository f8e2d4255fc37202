#pragma once
// The NMPC tracking optimal control problem, one description shared by every solver (our
// RtiSolver, the Ipopt and NLopt backends):
//
//   min_{x_0..N, u_0..N-1}  sum_{k=0}^{N-1} 1/2 ||h(x_k, u_k) - y_k||^2_W
//                         + 1/2 ||h_N(x_N) - y_N||^2_{P_N}
//                         + sum_{k=0}^{N-1} 1/2 ||u_k - u_{k-1}||^2_{Rd}     (optional; u_{-1} = u_prev)
//                         + sum_{k=1}^{N} sum_i rho_i max(0, lo_i - x_k,i, x_k,i - hi_i)   (optional)
//   s.t.  x_0 = x0,  x_{k+1} = phi(x_k, u_k, w_k)  (QuadrotorModel::step, dt),  u_min <= u_k <= u_max
//
//   h(x, u) = [p; v; roll; pitch; roll_ref; pitch_ref; cos(pitch) cos(roll) T - g]      (NY = 11)
//   h_N(x)  = [p; v]                                                                      (NYN = 6)
//   W = diag(Q, R), Q = diag(80, 80, 120, 80, 80, 100, 10, 10), R = diag(50, 50, 1)  (reference)
//   P_N: stabilizing solution of the continuous-time Riccati equation of the 6-state linear model
//        A = [0 I; 0 -diag(drag)], B = [0; [0 g 0; -g 0 0; 0 0 1]], Q = diag(q_pos, q_vel), R.
//
// The soft state bounds are exact L1 penalties: for rho large enough (above the multiplier of the
// hard constraint) the solution equals the hard-constrained one when that is feasible, and the
// problem stays feasible when it is not.
//
// Per-node data (allocated once by the constructor / resize): stage references y_k (built from
// p, v, a references with feed-forward attitude and thrust), terminal reference y_N, and model
// parameters w_k (external acceleration and thrust scale: what the disturbance observer feeds in).

#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/QR>
#include <cmath>
#include <limits>
#include <vector>

#include "flytrap/control/quadrotor_model.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::nmpc {

/// Reference of one node: position, velocity and acceleration (world), and heading.
struct NodeReference {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  double yaw = 0.0;
};

/// Feed-forward attitude and thrust that produce the acceleration `a` at velocity `v` with heading
/// `yaw` under parameters `w`: solves s T (z_B - R D R^T v) = a + g e3 - a_ext for (roll, pitch, T)
/// by a fixed-point iteration on the (small) drag term (a contraction of rate ~|drag| |v|). Returns (roll, pitch, T).
/// Works in the heading frame (Rz(yaw)^T), where the body axes follow from the thrust direction
/// without trigonometry: z_B = (sin p cos r, -sin r, cos p cos r), x_B = (cos p, 0, -sin p),
/// y_B = z_B x x_B. (It runs for every node of every solve: with sines, cosines and arctangents
/// in the loop it was a seventh of a mission's run time.)
inline Eigen::Vector3d feed_forward_attitude(const QuadrotorParams& q, const Eigen::Vector3d& a,
                                             const Eigen::Vector3d& v, double yaw,
                                             const Eigen::Vector4d& w) {
  const double s = w(3) > 1e-6 ? w(3) : 1e-6;
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  const auto heading = [cy, sy](const Eigen::Vector3d& x) {  // Rz(yaw)^T x
    return Eigen::Vector3d(cy * x.x() + sy * x.y(), -sy * x.x() + cy * x.y(), x.z());
  };
  Eigen::Vector3d t = a - w.head<3>();
  t.z() += q.gravity;
  const double tol = 1e-10 * (1.0 + t.norm());
  t = heading(t);
  const Eigen::Vector3d vh = heading(v);
  Eigen::Vector3d drag_acc = Eigen::Vector3d::Zero();  // s T R D R^T v, heading frame
  Eigen::Vector3d tt = t;                               // = s T z_B, heading frame
  for (int it = 0; it < 30; ++it) {
    tt = t + drag_acc;
    const double rho = std::sqrt(tt.x() * tt.x() + tt.z() * tt.z()), n = tt.norm();
    const double cp = rho > 0 ? tt.z() / rho : 1.0, sp = rho > 0 ? tt.x() / rho : 0.0;
    const double cr = n > 0 ? rho / n : 1.0, sr = n > 0 ? -tt.y() / n : 0.0;
    const Eigen::Vector3d xb(cp, 0.0, -sp), yb(sp * sr, cr, cp * sr), zb(sp * cr, -sr, cp * cr);
    const Eigen::Vector3d next =
        n * (q.drag.x() * xb.dot(vh) * xb + q.drag.y() * yb.dot(vh) * yb + q.drag.z() * zb.dot(vh) * zb);
    const double change = (next - drag_acc).norm();
    drag_acc = next;
    if (change < tol) break;  // contraction ~ |drag| |v|: a few iterations
  }
  const double pitch = std::atan2(tt.x(), tt.z());
  const double roll = std::atan2(-tt.y(), std::sqrt(tt.x() * tt.x() + tt.z() * tt.z()));
  return {roll, pitch, tt.norm() / s};
}

/// Terminal weight: stabilizing solution of A^T P + P A - P B R^-1 B^T P + Q = 0 for the 6-state
/// linear model of the header comment (Q = diag(q_pos, q_vel), R = diag(r)), by the matrix sign
/// function of the Hamiltonian (quadratically convergent, real arithmetic). Setup-time only.
inline Eigen::Matrix<double, 6, 6> terminal_weight_care(const QuadrotorParams& q,
                                                        const Eigen::Matrix<double, 6, 1>& q_pv,
                                                        const Eigen::Vector3d& r) {
  using M6 = Eigen::Matrix<double, 6, 6>;
  using M12 = Eigen::Matrix<double, 12, 12>;
  M6 A = M6::Zero();
  A.topRightCorner<3, 3>().setIdentity();
  A.bottomRightCorner<3, 3>() = Eigen::Matrix3d((-q.drag).asDiagonal());
  Eigen::Matrix<double, 6, 3> B = Eigen::Matrix<double, 6, 3>::Zero();
  B(3, 1) = q.gravity;   // vx' = g pitch
  B(4, 0) = -q.gravity;  // vy' = -g roll
  B(5, 2) = 1.0;         // vz' = T
  const M6 G = B * r.cwiseInverse().asDiagonal() * B.transpose();
  M12 Z;
  Z << A, -G, -M6(q_pv.asDiagonal()), -A.transpose();
  for (int it = 0; it < 100; ++it) {
    const Eigen::PartialPivLU<M12> lu(Z);
    const double c = std::pow(std::abs(lu.determinant()), 1.0 / 12.0);
    const M12 Zn = 0.5 * (Z / c + c * lu.inverse());
    const double change = (Zn - Z).norm() / Zn.norm();
    Z = Zn;
    if (change < 1e-14) break;
  }
  Eigen::Matrix<double, 12, 6> lhs, rhs;
  lhs << Z.topRightCorner<6, 6>(), Z.bottomRightCorner<6, 6>() + M6::Identity();
  rhs << Z.topLeftCorner<6, 6>() + M6::Identity(), Z.bottomLeftCorner<6, 6>();
  M6 P = -lhs.colPivHouseholderQr().solve(rhs);
  return 0.5 * (P + P.transpose());
}

/// The tracking OCP (see the header comment). Plain data plus evaluation helpers; per-node
/// storage is sized by the constructor / resize and never reallocated by the setters.
class TrackingOcp {
 public:
  using Model = QuadrotorModel<double>;
  static constexpr int NX = Model::NX, NU = Model::NU, NP = Model::NP;
  static constexpr int NY = 11, NYN = 6;
  using State = Model::State;
  using Input = Model::Input;
  using Param = Model::Param;
  using StageRef = Eigen::Matrix<double, NY, 1>;
  using TerminalRef = Eigen::Matrix<double, NYN, 1>;
  using StageWeight = Eigen::Matrix<double, NY, 1>;  ///< diagonal of W = diag(Q, R)
  using TerminalWeight = Eigen::Matrix<double, NYN, NYN>;

  /// Horizon and step (paper: 20 steps of 0.1 s at 100 Hz), vehicle, reference weights.
  explicit TrackingOcp(int N = 20, double dt = 0.1,
                       const QuadrotorParams& vehicle = QuadrotorParams::reference())
      : dt(dt), model(vehicle) {
    stage_weight << 80, 80, 120, 80, 80, 100, 10, 10, 50, 50, 1;
    update_terminal_weight();
    set_input_bounds_from_vehicle();
    resize(N);
  }

  // ---- problem data (public: a plain description; call validate() after editing) ----------
  double dt = 0.1;                         ///< s, shooting interval
  Model model;                             ///< dynamics and vehicle constants
  StageWeight stage_weight;                ///< diag(Q (8), R (3))
  TerminalWeight terminal_weight;          ///< P_N on [p; v]
  Input u_min, u_max;                      ///< hard input box
  Input rate_weight = Input::Zero();       ///< diag(Rd) of the input-rate penalty (0 = off)
  Input u_prev = Input::Zero();            ///< u_{-1} for the rate penalty (last applied command)
  State soft_lower = State::Constant(-std::numeric_limits<double>::infinity());
  State soft_upper = State::Constant(std::numeric_limits<double>::infinity());
  State soft_weight = State::Zero();       ///< rho_i of the L1 penalty (0 = component unconstrained)

  int horizon() const noexcept { return N_; }

  /// Resize the per-node storage (setup time only; allocates). Resets references to hover at
  /// the origin and parameters to nominal.
  void resize(int N) {
    N_ = N < 0 ? 0 : N;
    y_.assign(static_cast<std::size_t>(N_), StageRef::Zero());
    w_.assign(static_cast<std::size_t>(N_ > 0 ? N_ : 1), Model::nominal_params());
    yN_.setZero();
    for (int k = 0; k < N_; ++k) set_reference(k, NodeReference{});
    set_terminal_reference(NodeReference{});
  }

  /// P_N from the CARE with the current stage weights and vehicle drag.
  void update_terminal_weight() {
    terminal_weight = terminal_weight_care(model.params, stage_weight.head<6>(), stage_weight.tail<3>());
  }

  /// Input box from the vehicle: |roll_ref|, |pitch_ref| <= tilt_max, thrust_min <= T <= thrust_max.
  void set_input_bounds_from_vehicle() {
    const auto& q = model.params;
    u_min << -q.tilt_max, -q.tilt_max, q.thrust_min;
    u_max << q.tilt_max, q.tilt_max, q.thrust_max;
  }
  /// Tilt limit (rad) on roll_ref and pitch_ref.
  void set_tilt_limit(double tilt) {
    u_min(0) = u_min(1) = -tilt;
    u_max(0) = u_max(1) = tilt;
  }

  /// Soft arena box on the position (L1 weight rho per metre of violation). An axis with
  /// no finite bound gets no weight (validate() rejects a weight on an unbounded component).
  void set_soft_position_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double rho) {
    soft_lower.head<3>() = lo;
    soft_upper.head<3>() = hi;
    for (int i = 0; i < 3; ++i) soft_weight(i) = std::isfinite(lo(i)) || std::isfinite(hi(i)) ? rho : 0.0;
  }
  /// Soft altitude band z_min <= p_z <= z_max (overrides the z component of the box).
  void set_soft_altitude_band(double z_min, double z_max, double rho) {
    soft_lower(2) = z_min;
    soft_upper(2) = z_max;
    soft_weight(2) = rho;
  }
  bool has_soft_bounds() const noexcept { return (soft_weight.array() > 0.0).any(); }
  bool has_rate_penalty() const noexcept { return (rate_weight.array() > 0.0).any(); }

  // ---- references and parameters ------------------------------------------------------------

  /// Stage reference of node k in [0, N): p, v, feed-forward attitude (state and command
  /// = attitude / gain) and the vertical-acceleration target cos(pitch)cos(roll)T - g of the
  /// feed-forward, computed with the node's parameters (set those first).
  void set_reference(int k, const NodeReference& r) {
    const Eigen::Vector3d ff = feed_forward_attitude(model.params, r.a, r.v, r.yaw, w_[k]);
    StageRef& y = y_[k];
    y.segment<3>(0) = r.p;
    y.segment<3>(3) = r.v;
    y(6) = ff(0);
    y(7) = ff(1);
    y(8) = ff(0) / model.params.k_roll;
    y(9) = ff(1) / model.params.k_pitch;
    y(10) = std::cos(ff(1)) * std::cos(ff(0)) * ff(2) - model.params.gravity;
  }
  /// Terminal reference [p; v].
  void set_terminal_reference(const NodeReference& r) {
    yN_.head<3>() = r.p;
    yN_.tail<3>() = r.v;
  }
  /// Raw stage reference (11) of node k, for callers that build it themselves.
  StageRef& stage_reference(int k) { return y_[k]; }
  const StageRef& stage_reference(int k) const { return y_[k]; }
  TerminalRef& terminal_reference() { return yN_; }
  const TerminalRef& terminal_reference() const { return yN_; }
  /// Parameters of interval k in [0, N) (x_{k+1} = phi(x_k, u_k, w_k)).
  Param& params(int k) { return w_[k]; }
  const Param& params(int k) const { return w_[k]; }
  void set_all_params(const Param& w) {
    for (auto& wk : w_) wk = w;
  }
  /// Feed-forward input of node k (the input part of its reference, with the feed-forward thrust).
  Input reference_input(int k) const {
    const StageRef& y = y_[k];
    const double c = std::cos(y(7)) * std::cos(y(6));
    return Input(y(8), y(9), (y(10) + model.params.gravity) / (c > 1e-3 ? c : 1e-3));
  }

  // ---- evaluation (allocation-free) ---------------------------------------------------------

  /// Stage residual r = h(x, u) - y_k and optionally its Jacobians (NY x NX, NY x NU).
  template <typename Jx = Eigen::Matrix<double, NY, NX>, typename Ju = Eigen::Matrix<double, NY, NU>>
  StageRef stage_residual(int k, const State& x, const Input& u, Jx* jx = nullptr,
                          Ju* ju = nullptr) const {
    StageRef h;
    h.head<8>() = x.head<8>();
    h(8) = u(0);
    h(9) = u(1);
    const double cr = std::cos(x(6)), sr = std::sin(x(6)), cp = std::cos(x(7)), sp = std::sin(x(7));
    h(10) = cp * cr * u(2) - model.params.gravity;
    if (jx) {
      jx->setZero();
      for (int i = 0; i < 8; ++i) (*jx)(i, i) = 1.0;
      (*jx)(10, 6) = -cp * sr * u(2);
      (*jx)(10, 7) = -sp * cr * u(2);
    }
    if (ju) {
      ju->setZero();
      (*ju)(8, 0) = 1.0;
      (*ju)(9, 1) = 1.0;
      (*ju)(10, 2) = cp * cr;
    }
    return h - y_[k];
  }

  /// Terminal residual [p; v] - y_N (its Jacobian is [I_6 0]).
  TerminalRef terminal_residual(const State& x) const { return x.head<6>() - yN_; }

  /// L1 soft-bound penalty of one state (nodes 1..N).
  double soft_penalty(const State& x) const {
    double c = 0.0;
    for (int i = 0; i < NX; ++i)
      if (soft_weight(i) > 0.0)
        c += soft_weight(i) * std::max({0.0, soft_lower(i) - x(i), x(i) - soft_upper(i)});
    return c;
  }

  /// Objective of a trajectory xs[0..N], us[0..N-1] (the dynamics are not checked here).
  double cost(const State* xs, const Input* us) const {
    double J = 0.0;
    for (int k = 0; k < N_; ++k) {
      const StageRef r = stage_residual(k, xs[k], us[k]);
      J += 0.5 * r.dot(stage_weight.cwiseProduct(r));
      if (has_rate_penalty()) {
        const Input du = us[k] - (k == 0 ? u_prev : us[k - 1]);
        J += 0.5 * du.dot(rate_weight.cwiseProduct(du));
      }
      if (k > 0) J += soft_penalty(xs[k]);
    }
    const TerminalRef rN = terminal_residual(xs[N_]);
    J += 0.5 * rN.dot(terminal_weight * rN) + soft_penalty(xs[N_]);
    return J;
  }

  /// Largest violation of the dynamics x_{k+1} = phi(x_k, u_k, w_k) and of x_0 = x0 (inf-norm).
  double dynamics_violation(const State& x0, const State* xs, const Input* us) const {
    double e = (xs[0] - x0).cwiseAbs().maxCoeff();
    for (int k = 0; k < N_; ++k)
      e = std::max(e, (model.step(xs[k], us[k], w_[k], dt) - xs[k + 1]).cwiseAbs().maxCoeff());
    return e;
  }

  /// Checks the whole description: horizon >= 1, dt > 0, vehicle constants, finite non-negative
  /// weights with R > 0, symmetric finite P_N, ordered input bounds, finite references and
  /// parameters (thrust scale > 0), ordered soft bounds with finite non-negative weights.
  [[nodiscard]] Result validate() const noexcept {
    if (N_ < 1) return Result::error(Status::InvalidInput, "horizon N must be >= 1 (got %d)", N_);
    if (auto r = first_error({check_positive(dt, "dt"), model.params.validate(),
                              check_finite(stage_weight, "stage_weight"),
                              check_finite(terminal_weight, "terminal_weight"),
                              check_bounds(u_min, u_max, "input"), check_finite(u_min, "u_min"),
                              check_finite(u_max, "u_max"), check_finite(rate_weight, "rate_weight"),
                              check_finite(u_prev, "u_prev"), check_finite(soft_weight, "soft_weight"),
                              check_bounds(soft_lower, soft_upper, "soft state"),
                              check_finite(yN_, "terminal reference")});
        !r)
      return r;
    if ((stage_weight.array() < 0.0).any())
      return Result::error(Status::InvalidInput, "stage weights must be >= 0");
    if ((stage_weight.tail<3>().array() <= 0.0).any())
      return Result::error(Status::InvalidInput, "input weights R must be > 0");
    if ((rate_weight.array() < 0.0).any() || (soft_weight.array() < 0.0).any())
      return Result::error(Status::InvalidInput, "rate and soft weights must be >= 0");
    if ((terminal_weight - terminal_weight.transpose()).cwiseAbs().maxCoeff() >
        1e-9 * (1.0 + terminal_weight.cwiseAbs().maxCoeff()))
      return Result::error(Status::InvalidInput, "terminal weight is not symmetric");
    for (int i = 0; i < NX; ++i)
      if (soft_weight(i) > 0.0 && !(std::isfinite(soft_lower(i)) || std::isfinite(soft_upper(i))))
        return Result::error(Status::InvalidInput, "soft bound %d has a weight but no finite bound", i);
    for (int k = 0; k < N_; ++k) {
      if (auto r = check_finite(y_[k], "stage reference"); !r)
        return Result::error(Status::InvalidInput, "node %d: %s", k, r.message.c_str());
      if (auto r = check_finite(w_[k], "params"); !r)
        return Result::error(Status::InvalidInput, "node %d: %s", k, r.message.c_str());
      if (!(w_[k](3) > 0.0))
        return Result::error(Status::InvalidInput, "node %d: thrust scale must be > 0 (got %g)", k,
                             w_[k](3));
    }
    return Result::success();
  }

 private:
  int N_ = 0;
  std::vector<StageRef> y_;
  std::vector<Param> w_;
  TerminalRef yN_;
};

}  // namespace flytrap::nmpc
