#pragma once
// The discrete map of QuadrotorModel<double>::step and its exact sensitivities A = dx+/dx,
// B = dx+/du, specialised for the solver's linearization (same mathematics, fewer operations):
//
// - the attitude is exact (exponential), so roll and pitch take only three distinct values over the
//   four RK4 stages (t, t + dt/2 twice, t + dt): the rotation, its body-frame derivative axes and
//   the drag matrix R D R^T are computed once per distinct attitude (7 sincos instead of 24 sin/cos);
// - the exponentials exp(-t / tau) depend only on dt and the vehicle: computed once per
//   linearization (StepConstants), not per interval;
// - the forward sensitivities are carried only on the 9 columns that the translational dynamics
//   can depend on ([v, roll, pitch, yaw, roll_ref, pitch_ref, T]; none depends on p, and the
//   parameter sensitivities are not needed), with fixed-size coefficient-based (lazy) products;
// - the attitude derivative uses d/dθ R = R [ω]x with the body axis ω of each Euler angle
//   (roll: e1, pitch: Rx(roll)^T e2, yaw: R^T e3), so dF/dθ = sT R (ω x t_b + D (ω x v_b)),
//   t_b = e3 - D v_b, v_b = R^T v (the same expression as QuadrotorModel::translational).
// tests/control/test_model.cpp checks it against QuadrotorModel::step (values and Jacobians).

#include <Eigen/Core>
#include <cmath>

#include "flytrap/control/quadrotor_model.hpp"

namespace flytrap::nmpc::detail {

/// Per-(dt, vehicle) constants of the exact attitude response at t in {0, dt/2, dt}.
struct StepConstants {
  double er[3] = {1, 1, 1}, ep[3] = {1, 1, 1};
  double dt = 0.0;
  void update(const QuadrotorParams& q, double h) noexcept {
    dt = h;
    er[0] = ep[0] = 1.0;
    er[1] = std::exp(-0.5 * h / q.tau_roll);
    ep[1] = std::exp(-0.5 * h / q.tau_pitch);
    er[2] = std::exp(-h / q.tau_roll);
    ep[2] = std::exp(-h / q.tau_pitch);
  }
};

/// x+ = phi(x, u, w) with A, B (both required). Equals QuadrotorModel<double>::step to rounding.
/// `trig0`, if given, receives cos / sin of the initial roll and pitch (cr, sr, cp, sp), which the
/// caller's Gauss-Newton terms need as well.
inline Eigen::Matrix<double, 9, 1> fast_step(const QuadrotorParams& q, const StepConstants& sc,
                                             const Eigen::Matrix<double, 9, 1>& x,
                                             const Eigen::Vector3d& u, const Eigen::Vector4d& w,
                                             Eigen::Matrix<double, 9, 9>& A,
                                             Eigen::Matrix<double, 9, 3>& B,
                                             double* trig0 = nullptr) noexcept {
  using Vec3 = Eigen::Vector3d;
  using Mat3 = Eigen::Matrix3d;
  using Sens = Eigen::Matrix<double, 3, 9>;  // columns: v0 v1 v2 roll pitch yaw rr pr T
  constexpr int cR = 3, cP = 4, cY = 5, cRR = 6, cPR = 7, cT = 8;
  const double dt = sc.dt, kr = q.k_roll, kp = q.k_pitch;
  const double r0 = x(6), p0 = x(7), yaw = x(8);
  const double rr = u(0), pr = u(1), T = u(2);
  const Vec3 a = w.head<3>();
  const double s = w(3), sT = s * T;
  const Vec3 v0 = x.segment<3>(3);
  const Vec3& d = q.drag;
  const double cy = std::cos(yaw), sy = std::sin(yaw);

  // Per distinct attitude i (t = 0, dt/2, dt): R, R D R^T, the body axes of the Euler angles.
  Mat3 Ri[3], Fvi[3];  // rotation and dF/dv = -sT R D R^T per distinct attitude
  Vec3 ax_pitch[3], ax_yaw[3];
  for (int i = 0; i < 3; ++i) {
    const double roll = sc.er[i] * r0 + kr * (1.0 - sc.er[i]) * rr;
    const double pitch = sc.ep[i] * p0 + kp * (1.0 - sc.ep[i]) * pr;
    const double cr = std::cos(roll), sr = std::sin(roll), cp = std::cos(pitch), sp = std::sin(pitch);
    if (i == 0 && trig0) {
      trig0[0] = cr;
      trig0[1] = sr;
      trig0[2] = cp;
      trig0[3] = sp;
    }
    Mat3& R = Ri[i];
    R(0, 0) = cy * cp;
    R(0, 1) = cy * sp * sr - sy * cr;
    R(0, 2) = cy * sp * cr + sy * sr;
    R(1, 0) = sy * cp;
    R(1, 1) = sy * sp * sr + cy * cr;
    R(1, 2) = sy * sp * cr - cy * sr;
    R(2, 0) = -sp;
    R(2, 1) = cp * sr;
    R(2, 2) = cp * cr;
    Fvi[i].noalias() = (R * (-sT * d).asDiagonal()).lazyProduct(R.transpose());
    ax_pitch[i] = Vec3(0.0, cr, -sr);
    ax_yaw[i] = R.row(2).transpose();  // R^T e3
  }
  static constexpr int att_of_stage[4] = {0, 1, 1, 2};
  const double cst[4] = {0.0, 0.5 * dt, 0.5 * dt, dt};
  const double bw[4] = {1.0, 2.0, 2.0, 1.0};

  Vec3 vs = v0, ksum = Vec3::Zero(), vsum = Vec3::Zero(), kprev = Vec3::Zero();
  Sens dvs = Sens::Zero(), dksum = Sens::Zero(), dvsum = Sens::Zero(), dkprev = Sens::Zero();
  dvs.leftCols<3>().setIdentity();
  for (int st = 0; st < 4; ++st) {
    const int ia = att_of_stage[st];
    const Mat3& R = Ri[ia];
    if (st > 0) {
      vs = v0 + cst[st] * kprev;
      dvs = cst[st] * dkprev;
      dvs.leftCols<3>() += Mat3::Identity();
    }
    const Vec3 vb = R.transpose().lazyProduct(vs);
    const Vec3 dvb = d.cwiseProduct(vb);
    Vec3 tb = -dvb;
    tb(2) += 1.0;                         // t_b = e3 - D v_b
    const Vec3 tdir = R.lazyProduct(tb);  // z_B - R D R^T v
    Vec3 k = sT * tdir + a;
    k(2) -= q.gravity;
    ksum += bw[st] * k;
    vsum += bw[st] * vs;
    kprev = k;
    // partials: Fv = -sT R D R^T, Fang = sT R [w x t_b + D (w x v_b)] for the three axes, FT = s tdir
    Mat3 C;
    const Vec3 e1 = Vec3::UnitX();
    C.col(0) = e1.cross(tb) + d.cwiseProduct(e1.cross(vb));
    C.col(1) = ax_pitch[ia].cross(tb) + d.cwiseProduct(ax_pitch[ia].cross(vb));
    C.col(2) = ax_yaw[ia].cross(tb) + d.cwiseProduct(ax_yaw[ia].cross(vb));
    Mat3 Fang;
    Fang.noalias() = R.lazyProduct(C);
    Fang *= sT;
    Sens dk;
    if (st == 0) {  // dvs = [I 0]
      dk.leftCols<3>() = Fvi[ia];
      dk.rightCols<6>().setZero();
    } else {
      dk.noalias() = Fvi[ia].lazyProduct(dvs);
    }
    const double er = sc.er[ia], ep = sc.ep[ia];
    dk.col(cR) += Fang.col(0) * er;
    dk.col(cRR) += Fang.col(0) * (kr * (1.0 - er));
    dk.col(cP) += Fang.col(1) * ep;
    dk.col(cPR) += Fang.col(1) * (kp * (1.0 - ep));
    dk.col(cY) += Fang.col(2);
    dk.col(cT) += s * tdir;
    dksum += bw[st] * dk;
    dvsum += bw[st] * dvs;
    dkprev = dk;
  }
  const double h6 = dt / 6.0;
  Eigen::Matrix<double, 9, 1> xn;
  xn.segment<3>(0) = x.segment<3>(0) + h6 * vsum;
  xn.segment<3>(3) = v0 + h6 * ksum;
  xn(6) = sc.er[2] * r0 + kr * (1.0 - sc.er[2]) * rr;
  xn(7) = sc.ep[2] * p0 + kp * (1.0 - sc.ep[2]) * pr;
  xn(8) = yaw;
  A.setZero();
  A.block<3, 3>(0, 0).setIdentity();
  A.block<3, 6>(0, 3) = h6 * dvsum.leftCols<6>();
  A.block<3, 6>(3, 3) = h6 * dksum.leftCols<6>();
  A.block<3, 3>(3, 3) += Mat3::Identity();
  A(6, 6) = sc.er[2];
  A(7, 7) = sc.ep[2];
  A(8, 8) = 1.0;
  B.setZero();
  B.block<3, 3>(0, 0) = h6 * dvsum.rightCols<3>();
  B.block<3, 3>(3, 0) = h6 * dksum.rightCols<3>();
  B(6, 0) = kr * (1.0 - sc.er[2]);
  B(7, 1) = kp * (1.0 - sc.ep[2]);
  return xn;
}

}  // namespace flytrap::nmpc::detail
