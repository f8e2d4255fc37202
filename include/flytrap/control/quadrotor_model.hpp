#pragma once
// Attitude-command quadrotor model used by the NMPC (paper Sec. "Motion Control System"; the
// formulation of ETH's mav_nonlinear_mpc, Kamel et al. 2017, see docs/control.md).
//
//   state  x = [p (3, world ENU), v (3, world), roll, pitch, yaw]            (NX = 9)
//   input  u = [roll_ref, pitch_ref, T]   T: thrust per unit mass, m/s^2     (NU = 3)
//   params w = [a_ext (3, world, m/s^2), s (thrust scale, 1 = nominal)]    (NP = 4)
//
//   p'     = v
//   v'     = s T z_B - g e3 - s T R D R^T v + a_ext,   R = Rz(yaw) Ry(pitch) Rx(roll), z_B = R e3,
//                                                       D = diag(drag)
//   roll'  = (k_roll  roll_ref  - roll)  / tau_roll
//   pitch' = (k_pitch pitch_ref - pitch) / tau_pitch
//   yaw'   = 0   (yaw is controlled outside the horizon by a P law)
//
// The drag is the rotor drag, proportional to thrust and to the body-frame velocity; unlike the
// peer's code (which subtracts the body-frame vector from a world-frame derivative) it is rotated
// back to the world frame. The thrust scale s models a mass change: s = m_nominal / m_actual.
//
// Discretization (`step`): the attitude is linear and first order with a zero-order-hold input, so
// it is integrated exactly (exponential); (p, v) are integrated by one classical RK4 step whose
// stages use the exact attitude at t, t + dt/2, t + dt. The sensitivities returned are the exact
// derivatives of this discrete map (forward mode through the RK4 stages).

#include <Eigen/Core>
#include <cmath>

#include "flytrap/core/rotation.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::nmpc {

/// Physical constants of an attitude-command vehicle. All SI; angles in radians.
struct QuadrotorParams {
  double tau_roll = 0.257;   ///< s, closed-loop roll time constant
  double tau_pitch = 0.259;  ///< s
  double k_roll = 0.75;      ///< roll gain (steady-state roll / roll_ref)
  double k_pitch = 0.78;     ///< pitch gain
  Eigen::Vector3d drag{0.01, 0.01, 0.0};  ///< rotor drag coefficients (dx, dy, dz), 1/m... per thrust
  double gravity = 9.8066;   ///< m/s^2
  double mass = 1.56;        ///< kg (only used to convert forces; the model is per unit mass)
  double thrust_min = 5.0;   ///< m/s^2, lower bound on T
  double thrust_max = 20.0;  ///< m/s^2, upper bound on T
  double tilt_max = 25.0 * 3.14159265358979323846 / 180.0;  ///< rad, |roll_ref|, |pitch_ref| bound

  /// The peer vehicle of the reference formulation (mav_nonlinear_mpc's identified model, see
  /// ../shared/reference/nmpc/README.md): tau 0.257 / 0.259 s, gains 0.75 / 0.78, drag
  /// (0.01, 0.01, 0), g 9.8066, input box |roll_ref|, |pitch_ref| <= 25 deg, 5 <= T <= 20 m/s^2.
  /// Mass 1.56 kg (an AscTec Firefly class hexacopter, the platform of that work; not used by the
  /// per-unit-mass dynamics).
  static QuadrotorParams reference() { return QuadrotorParams{}; }

  /// A DJI Matrice 210 v2 class vehicle (the paper's platform). Sources:
  /// - tau 0.28 s (both axes) and gains 1.0: middle of the 0.25..0.30 s range and the ~1.0 gain
  ///   given for this class in ../shared/reference/nmpc/README.md (DJI's attitude loop tracks the
  ///   commanded angle without steady-state error).
  /// - tilt 35 deg: DJI's documented maximum tilt in P-mode for the M210 v2 (and the README).
  /// - mass 4.8 kg: the README's figure (M210 v2 RTK with TB55 batteries plus payload).
  /// - thrust: thrust-to-weight 2.0 (README: 1.8..2.2) gives T_max = 2 g = 19.6 m/s^2; T_min
  ///   = 0.5 g keeps the props spinning (same ratio as the reference's 5 m/s^2).
  /// - drag (0.01, 0.01, 0): same order as the peer's identified value (no published value for the
  ///   M210; identify it from flight logs).
  static QuadrotorParams matrice210() {
    QuadrotorParams q;
    q.tau_roll = 0.28;
    q.tau_pitch = 0.28;
    q.k_roll = 1.0;
    q.k_pitch = 1.0;
    q.drag = Eigen::Vector3d(0.01, 0.01, 0.0);
    q.mass = 4.8;
    q.thrust_min = 0.5 * q.gravity;
    q.thrust_max = 2.0 * q.gravity;
    q.tilt_max = 35.0 * 3.14159265358979323846 / 180.0;
    return q;
  }

  /// Finite positive time constants and gains, finite drag >= 0, ordered thrust limits with
  /// thrust_max > 0, tilt in (0, pi/2).
  [[nodiscard]] Result validate() const noexcept {
    if (auto r = first_error({check_positive(tau_roll, "tau_roll"), check_positive(tau_pitch, "tau_pitch"),
                              check_positive(k_roll, "k_roll"), check_positive(k_pitch, "k_pitch"),
                              check_finite(drag, "drag"), check_positive(gravity, "gravity"),
                              check_positive(mass, "mass"), check_bounds(thrust_min, thrust_max, "thrust"),
                              check_positive(thrust_max, "thrust_max"),
                              check_in_range(tilt_max, 1e-6, 1.5707963, "tilt_max")});
        !r)
      return r;
    if ((drag.array() < 0.0).any())
      return Result::error(Status::InvalidInput, "drag coefficients must be >= 0");
    if (!std::isfinite(thrust_min) || !std::isfinite(thrust_max))
      return Result::error(Status::InvalidInput, "thrust limits must be finite");
    return Result::success();
  }
};

/// The model of the header comment. Stateless apart from the constants; every function is const
/// and allocation-free (fixed-size Eigen types).
template <typename Scalar>
struct QuadrotorModel {
  static constexpr int NX = 9, NU = 3, NP = 4;
  /// State indices.
  static constexpr int kP = 0, kV = 3, kRoll = 6, kPitch = 7, kYaw = 8;
  /// Input indices.
  static constexpr int kRollRef = 0, kPitchRef = 1, kThrust = 2;
  /// Parameter indices.
  static constexpr int kAext = 0, kThrustScale = 3;

  using State = Eigen::Matrix<Scalar, NX, 1>;
  using Input = Eigen::Matrix<Scalar, NU, 1>;
  using Param = Eigen::Matrix<Scalar, NP, 1>;
  using MatXX = Eigen::Matrix<Scalar, NX, NX>;
  using MatXU = Eigen::Matrix<Scalar, NX, NU>;
  using MatXP = Eigen::Matrix<Scalar, NX, NP>;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat3 = Eigen::Matrix<Scalar, 3, 3>;

  QuadrotorParams params{};

  QuadrotorModel() = default;
  explicit QuadrotorModel(const QuadrotorParams& p) : params(p) {}

  /// Nominal parameters: no external acceleration, thrust scale 1.
  static Param nominal_params() {
    Param w = Param::Zero();
    w(kThrustScale) = Scalar(1);
    return w;
  }

  /// Hover input for the given parameters (T = (g - a_ext,z) / s, attitude zero).
  Input hover_input(const Param& w = nominal_params()) const {
    Input u = Input::Zero();
    u(kThrust) = (Scalar(params.gravity) - w(kAext + 2)) / w(kThrustScale);
    return u;
  }

  // ---- translational part: v' = F(v, roll, pitch, yaw, T, a_ext, s) -------------------------

  /// Partial derivatives of F. Fa (d/d a_ext) is the identity.
  struct TransJac {
    Mat3 Fv;    ///< dF/dv
    Mat3 Fang;  ///< dF/d(roll, pitch, yaw), columns
    Vec3 FT;    ///< dF/dT
    Vec3 Fs;    ///< dF/ds
  };

  /// v' and, if `J` is not null, its partials.
  Vec3 translational(const Vec3& v, Scalar roll, Scalar pitch, Scalar yaw, Scalar T, const Vec3& a,
                     Scalar s, TransJac* J) const {
    const Mat3 R = rotation_from_euler<Scalar>(roll, pitch, yaw);
    const Vec3 d = params.drag.template cast<Scalar>();
    const Vec3 vb = R.transpose() * v;                 // body-frame velocity
    const Vec3 dvb = d.cwiseProduct(vb);               // D R^T v
    const Vec3 zb = R.col(2);
    const Vec3 thrust_dir = zb - R * dvb;              // z_B - R D R^T v
    Vec3 out = (s * T) * thrust_dir + a;
    out(2) -= Scalar(params.gravity);
    if (J) {
      J->Fv.noalias() = -(s * T) * (R * d.asDiagonal() * R.transpose());
      J->FT = s * thrust_dir;
      J->Fs = T * thrust_dir;
      // dR/droll = R [e1]x, dR/dpitch = R [Rx^T e2]x, dR/dyaw = [e3]x R.
      using std::cos;
      using std::sin;
      const Vec3 e1 = Vec3::UnitX();
      const Vec3 ax_pitch(Scalar(0), cos(roll), -sin(roll));  // Rx(roll)^T e2
      const Vec3 e3 = Vec3::UnitZ();
      // d/dθ [R e3 - R D R^T v] = dR e3 - dR D R^T v - R D dR^T v.
      auto dcol = [&](const Mat3& dR) -> Vec3 {
        return dR.col(2) - dR * dvb - R * d.cwiseProduct(dR.transpose() * v);
      };
      const Mat3 dR_roll = R * skew(e1);
      const Mat3 dR_pitch = R * skew(ax_pitch);
      const Mat3 dR_yaw = skew(e3) * R;
      J->Fang.col(0) = (s * T) * dcol(dR_roll);
      J->Fang.col(1) = (s * T) * dcol(dR_pitch);
      J->Fang.col(2) = (s * T) * dcol(dR_yaw);
    }
    return out;
  }

  /// Continuous-time dynamics x' = f(x, u, w).
  State f(const State& x, const Input& u, const Param& w) const {
    State xd;
    xd.template segment<3>(kP) = x.template segment<3>(kV);
    xd.template segment<3>(kV) = translational(x.template segment<3>(kV), x(kRoll), x(kPitch), x(kYaw),
                                               u(kThrust), w.template segment<3>(kAext),
                                               w(kThrustScale), nullptr);
    xd(kRoll) = (Scalar(params.k_roll) * u(kRollRef) - x(kRoll)) / Scalar(params.tau_roll);
    xd(kPitch) = (Scalar(params.k_pitch) * u(kPitchRef) - x(kPitch)) / Scalar(params.tau_pitch);
    xd(kYaw) = Scalar(0);
    return xd;
  }

  /// Analytic Jacobians of f: df/dx (NX x NX), df/du (NX x NU), df/dw (NX x NP).
  void jacobians(const State& x, const Input& u, const Param& w, MatXX& fx, MatXU& fu,
                 MatXP& fw) const {
    TransJac J;
    translational(x.template segment<3>(kV), x(kRoll), x(kPitch), x(kYaw), u(kThrust),
                  w.template segment<3>(kAext), w(kThrustScale), &J);
    fx.setZero();
    fu.setZero();
    fw.setZero();
    fx.template block<3, 3>(kP, kV).setIdentity();
    fx.template block<3, 3>(kV, kV) = J.Fv;
    fx.template block<3, 3>(kV, kRoll) = J.Fang;
    fx(kRoll, kRoll) = Scalar(-1) / Scalar(params.tau_roll);
    fx(kPitch, kPitch) = Scalar(-1) / Scalar(params.tau_pitch);
    fu.template block<3, 1>(kV, kThrust) = J.FT;
    fu(kRoll, kRollRef) = Scalar(params.k_roll) / Scalar(params.tau_roll);
    fu(kPitch, kPitchRef) = Scalar(params.k_pitch) / Scalar(params.tau_pitch);
    fw.template block<3, 3>(kV, kAext).setIdentity();
    fw.template block<3, 1>(kV, kThrustScale) = J.Fs;
  }

  /// One discrete step of length dt (exact attitude, RK4 on p and v; see the header comment).
  /// A = dx+/dx, B = dx+/du, P = dx+/dw are filled when non-null (exact derivatives of the map).
  State step(const State& x, const Input& u, const Param& w, Scalar dt, MatXX* A = nullptr,
             MatXU* B = nullptr, MatXP* P = nullptr) const {
    using std::exp;
    // Sensitivity columns: z = [x (9), u (3), w (4)].
    constexpr int NZ = NX + NU + NP;
    using Sens = Eigen::Matrix<Scalar, 3, NZ>;
    const bool sens = A || B || P;
    const Scalar tr = Scalar(params.tau_roll), tp = Scalar(params.tau_pitch);
    const Scalar kr = Scalar(params.k_roll), kp = Scalar(params.k_pitch);
    const Scalar r0 = x(kRoll), p0 = x(kPitch), yaw = x(kYaw);
    const Scalar rr = u(kRollRef), pr = u(kPitchRef), T = u(kThrust);
    const Vec3 a = w.template segment<3>(kAext);
    const Scalar s = w(kThrustScale);
    const Vec3 v0 = x.template segment<3>(kV);

    // Exact attitude at tau in {0, dt/2, dt}: ang(t) = e(t) ang0 + k (1 - e(t)) ref.
    Scalar er[3], ep[3], rol[3], pit[3];
    const Scalar ts[3] = {Scalar(0), dt / Scalar(2), dt};
    for (int i = 0; i < 3; ++i) {
      er[i] = exp(-ts[i] / tr);
      ep[i] = exp(-ts[i] / tp);
      rol[i] = er[i] * r0 + kr * (Scalar(1) - er[i]) * rr;
      pit[i] = ep[i] * p0 + kp * (Scalar(1) - ep[i]) * pr;
    }
    static constexpr int att_of_stage[4] = {0, 1, 1, 2};
    const Scalar c[4] = {Scalar(0), dt / Scalar(2), dt / Scalar(2), dt};  // stage offsets
    const Scalar bw[4] = {Scalar(1), Scalar(2), Scalar(2), Scalar(1)};

    Vec3 vs = v0, ksum = Vec3::Zero(), vsum = Vec3::Zero(), kprev = Vec3::Zero();
    Sens dvs, dksum, dvsum, dkprev;
    if (sens) {
      dvs.setZero();
      dvs.template block<3, 3>(0, kV).setIdentity();
      dksum.setZero();
      dvsum.setZero();
      dkprev.setZero();
    }
    TransJac J;
    for (int st = 0; st < 4; ++st) {
      const int ia = att_of_stage[st];
      if (st > 0) {
        vs = v0 + c[st] * kprev;
        if (sens) {
          dvs = c[st] * dkprev;
          dvs.template block<3, 3>(0, kV) += Mat3::Identity();
        }
      }
      const Vec3 k = translational(vs, rol[ia], pit[ia], yaw, T, a, s, sens ? &J : nullptr);
      ksum += bw[st] * k;
      vsum += bw[st] * vs;
      kprev = k;
      if (sens) {
        Sens dk;
        dk.noalias() = J.Fv * dvs;
        // attitude at this stage: d roll/d roll0 = er, d roll/d rr = kr (1 - er)
        dk.col(kRoll) += J.Fang.col(0) * er[ia];
        dk.col(NX + kRollRef) += J.Fang.col(0) * (kr * (Scalar(1) - er[ia]));
        dk.col(kPitch) += J.Fang.col(1) * ep[ia];
        dk.col(NX + kPitchRef) += J.Fang.col(1) * (kp * (Scalar(1) - ep[ia]));
        dk.col(kYaw) += J.Fang.col(2);
        dk.col(NX + kThrust) += J.FT;
        dk.template block<3, 3>(0, NX + NU + kAext) += Mat3::Identity();
        dk.col(NX + NU + kThrustScale) += J.Fs;
        dksum += bw[st] * dk;
        dvsum += bw[st] * dvs;
        dkprev = dk;
      }
    }
    const Scalar h6 = dt / Scalar(6);
    State xn;
    xn.template segment<3>(kP) = x.template segment<3>(kP) + h6 * vsum;
    xn.template segment<3>(kV) = v0 + h6 * ksum;
    xn(kRoll) = rol[2];
    xn(kPitch) = pit[2];
    xn(kYaw) = yaw;
    if (sens) {
      Sens dp = h6 * dvsum;
      dp.template block<3, 3>(0, kP) += Mat3::Identity();
      Sens dv = h6 * dksum;
      dv.template block<3, 3>(0, kV) += Mat3::Identity();
      if (A) {
        A->setZero();
        A->template block<3, NX>(kP, 0) = dp.template leftCols<NX>();
        A->template block<3, NX>(kV, 0) = dv.template leftCols<NX>();
        (*A)(kRoll, kRoll) = er[2];
        (*A)(kPitch, kPitch) = ep[2];
        (*A)(kYaw, kYaw) = Scalar(1);
      }
      if (B) {
        B->setZero();
        B->template block<3, NU>(kP, 0) = dp.template middleCols<NU>(NX);
        B->template block<3, NU>(kV, 0) = dv.template middleCols<NU>(NX);
        (*B)(kRoll, kRollRef) = kr * (Scalar(1) - er[2]);
        (*B)(kPitch, kPitchRef) = kp * (Scalar(1) - ep[2]);
      }
      if (P) {
        P->setZero();
        P->template block<3, NP>(kP, 0) = dp.template rightCols<NP>();
        P->template block<3, NP>(kV, 0) = dv.template rightCols<NP>();
      }
    }
    return xn;
  }
};

}  // namespace flytrap::nmpc
