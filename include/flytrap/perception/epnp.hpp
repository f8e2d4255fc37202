#pragma once
// EPnP (Lepetit, Moreno-Noguer, Fua, IJCV 2009), our own implementation, for n >= 4 points,
// planar or not, followed by an optional Gauss-Newton refinement of the reprojection error.
//
// Math. World points p_i are written as barycentric combinations of control points c_j
// (nc = 4, or 3 for planar sets): p_i = sum_j alpha_ij c_j with sum_j alpha_ij = 1; the control
// points are the centroid plus the principal axes scaled by sqrt(eigenvalue). In the camera frame
// the same alphas hold, and each normalized image point m_i = (x_i, y_i) gives two linear
// equations in the 3 nc camera-frame control coordinates x:
//   sum_j alpha_ij (c_j^x - x_i c_j^z) = 0,  sum_j alpha_ij (c_j^y - y_i c_j^z) = 0,  i.e. M x = 0.
// x = sum_k beta_k v_k over the N smallest right singular vectors of M (eigenvectors of M^T M);
// the betas follow from the rigid distances ||c_a - c_b||^2 = ||c^w_a - c^w_b||^2 (linearized for
// N = 1, 2, 3, then Gauss-Newton on the betas); each candidate gives camera points, an absolute-
// orientation (SVD) pose, and the one with the smallest reprojection error wins. Refinement:
// Gauss-Newton on sum ||pi(R p_i + t) - m_i||^2 with R <- Exp(w) R, t <- t + dt.
// Everything is fixed-size: no heap allocation for any n.
//
// The paper's box-corner case (Target Position Estimation): the four bounding-box corners matched
// to a rectangle of the object's size in the plane through the object centre parallel to the
// image plane. `box_corner_pnp` solves it with the rotation known (the plane is parallel to the
// image, axes aligned), leaving the EPnP algebraic system linear in the translation (3 unknowns,
// 8 equations, closed form); `BoxPnpMethod::FullEpnp` runs the general solver on the corners and
// keeps its translation (which fits a tilt to any aspect-ratio error; see docs/perception.md).
//
// Usage:
//   flytrap::perception::PnpResult r = flytrap::perception::solve_epnp(camera, object_pts, pixels);
//   if (r) { p_cam = r.R * p_obj + r.t; }    // object_pts: 3 x n, pixels: 2 x n

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <limits>

#include "flytrap/core/rotation.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/perception/camera.hpp"
#include "flytrap/perception/detection.hpp"

namespace flytrap::perception {

/// Largest point count solve_epnp accepts (its normalized-point buffer lives on the stack).
inline constexpr Eigen::Index kEpnpMaxPoints = 256;

struct EpnpSettings {
  bool refine = true;          ///< Gauss-Newton on the reprojection error after EPnP
  int max_refine_iterations = 15;
  int beta_iterations = 8;     ///< Gauss-Newton steps on the betas
  double planar_ratio = 1e-9;  ///< smallest / largest spread eigenvalue below this: planar
};

struct PnpResult {
  Status status = Status::NotReady;
  Message message;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< object -> camera
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double reprojection_rms_px = 0.0;
  bool planar = false;
  int refine_iterations = 0;
  explicit operator bool() const noexcept { return succeeded(status); }
};

namespace detail {

/// Sum of squared normalized reprojection residuals (and count of points behind the camera).
inline double reprojection_cost(const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& P,
                                const Eigen::Ref<const Eigen::Matrix2Xd>& m, double fx,
                                double fy) noexcept {
  double c = 0;
  for (Eigen::Index i = 0; i < P.cols(); ++i) {
    const Eigen::Vector3d pc = R * P.col(i) + t;
    if (!(pc.z() > 0)) return std::numeric_limits<double>::infinity();
    const double ex = fx * (pc.x() / pc.z() - m(0, i)), ey = fy * (pc.y() / pc.z() - m(1, i));
    c += ex * ex + ey * ey;
  }
  return c;
}

/// Rigid alignment pc = R pw + t (Kabsch / Umeyama without scale) from paired point sets given as
/// a functor returning (pw_i, pc_i).
template <typename Pairs>
void absolute_orientation(Eigen::Index n, Pairs pairs, Eigen::Matrix3d& R, Eigen::Vector3d& t) noexcept {
  Eigen::Vector3d mw = Eigen::Vector3d::Zero(), mc = Eigen::Vector3d::Zero();
  Eigen::Vector3d pw, pc;
  for (Eigen::Index i = 0; i < n; ++i) {
    pairs(i, pw, pc);
    mw += pw;
    mc += pc;
  }
  mw /= double(n);
  mc /= double(n);
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    pairs(i, pw, pc);
    H.noalias() += (pw - mw) * (pc - mc).transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1;
  R = svd.matrixV() * D * svd.matrixU().transpose();
  t = mc - R * mw;
}

template <int NC>
struct EpnpCore {
  static constexpr int D = 3 * NC;
  static constexpr int NP = NC * (NC - 1) / 2;
  using MatD = Eigen::Matrix<double, D, D>;
  using VecD = Eigen::Matrix<double, D, 1>;

  Eigen::Matrix<double, 3, NC> cw;  // control points, world
  Eigen::Matrix<double, 3, NC - 1> B;  // cw_j - cw_0, orthogonal columns
  Eigen::Matrix<double, D, 4> V;    // null-space basis (4 smallest eigenvectors; first 3 if NC=3)
  Eigen::Matrix<double, NP, 1> rho;
  std::array<std::array<int, 2>, NP> pairs{};

  Eigen::Matrix<double, NC, 1> alphas(const Eigen::Vector3d& p) const noexcept {
    Eigen::Matrix<double, NC, 1> a;
    const Eigen::Vector3d d = p - cw.col(0);
    double s = 0;
    for (int j = 1; j < NC; ++j) {
      a[j] = d.dot(B.col(j - 1)) / B.col(j - 1).squaredNorm();
      s += a[j];
    }
    a[0] = 1 - s;
    return a;
  }

  // camera control points from betas
  Eigen::Matrix<double, 3, NC> control_camera(const Eigen::Vector4d& beta, int N) const noexcept {
    VecD x = VecD::Zero();
    for (int k = 0; k < N; ++k) x += beta[k] * V.col(k);
    Eigen::Matrix<double, 3, NC> cc;
    for (int j = 0; j < NC; ++j) cc.col(j) = x.template segment<3>(3 * j);
    return cc;
  }

  void gauss_newton(Eigen::Vector4d& beta, int N, int iters) const noexcept {
    for (int it = 0; it < iters; ++it) {
      const Eigen::Matrix<double, 3, NC> cc = control_camera(beta, N);
      Eigen::Matrix4d JtJ = Eigen::Matrix4d::Zero();
      Eigen::Vector4d Jtr = Eigen::Vector4d::Zero();
      for (int q = 0; q < NP; ++q) {
        const int a = pairs[q][0], b = pairs[q][1];
        const Eigen::Vector3d dc = cc.col(a) - cc.col(b);
        const double r = dc.squaredNorm() - rho[q];
        Eigen::Vector4d J = Eigen::Vector4d::Zero();
        for (int k = 0; k < N; ++k) {
          const Eigen::Vector3d dv = V.col(k).template segment<3>(3 * a) - V.col(k).template segment<3>(3 * b);
          J[k] = 2 * dc.dot(dv);
        }
        JtJ.noalias() += J * J.transpose();
        Jtr += J * r;
      }
      for (int k = N; k < 4; ++k) JtJ(k, k) = 1;  // unused betas stay put
      JtJ.diagonal().head(N).array() += 1e-14 * JtJ.diagonal().head(N).sum() + 1e-300;
      const Eigen::Vector4d step = JtJ.ldlt().solve(-Jtr);
      if (!step.allFinite()) return;
      beta += step;
      if (step.norm() < 1e-15 * (1 + beta.norm())) return;
    }
  }

  // Initial betas for N = 1, 2, 3 from the linearized distance constraints.
  Eigen::Vector4d initial_beta(int N) const noexcept {
    Eigen::Vector4d beta = Eigen::Vector4d::Zero();
    auto dvk = [&](int k, int q) -> Eigen::Vector3d {
      const int a = pairs[q][0], b = pairs[q][1];
      return V.col(k).template segment<3>(3 * a) - V.col(k).template segment<3>(3 * b);
    };
    if (N == 1) {
      double num = 0, den = 0;
      for (int q = 0; q < NP; ++q) {
        const double s = dvk(0, q).squaredNorm();
        num += s * rho[q];
        den += s * s;
      }
      beta[0] = std::sqrt(std::fabs(num / den));
    } else if (N == 2) {
      Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
      Eigen::Vector3d r = Eigen::Vector3d::Zero();
      for (int q = 0; q < NP; ++q) {
        const Eigen::Vector3d d0 = dvk(0, q), d1 = dvk(1, q);
        const Eigen::Vector3d L(d0.dot(d0), 2 * d0.dot(d1), d1.dot(d1));
        A.noalias() += L * L.transpose();
        r += L * rho[q];
      }
      const Eigen::Vector3d b = A.ldlt().solve(r);  // (b11, b12, b22)
      beta[0] = std::sqrt(std::fabs(b[0]));
      beta[1] = std::sqrt(std::fabs(b[2])) * ((b[1] < 0) != (b[0] < 0) ? -1.0 : 1.0);
    } else {
      using Mat6 = Eigen::Matrix<double, 6, 6>;
      using Vec6 = Eigen::Matrix<double, 6, 1>;
      Mat6 A = Mat6::Zero();
      Vec6 r = Vec6::Zero();
      for (int q = 0; q < NP; ++q) {
        const Eigen::Vector3d d0 = dvk(0, q), d1 = dvk(1, q), d2 = dvk(2, q);
        Vec6 L;
        L << d0.dot(d0), 2 * d0.dot(d1), 2 * d0.dot(d2), d1.dot(d1), 2 * d1.dot(d2), d2.dot(d2);
        A.noalias() += L * L.transpose();
        r += L * rho[q];
      }
      A.diagonal().array() += 1e-12 * A.diagonal().sum();
      const Vec6 b = A.ldlt().solve(r);  // (b11, b12, b13, b22, b23, b33)
      beta[0] = std::sqrt(std::fabs(b[0]));
      const double s0 = b[0] < 0 ? -1.0 : 1.0;
      beta[1] = std::sqrt(std::fabs(b[3])) * ((b[1] * s0) < 0 ? -1.0 : 1.0);
      beta[2] = std::sqrt(std::fabs(b[5])) * ((b[2] * s0) < 0 ? -1.0 : 1.0);
    }
    return beta;
  }

  PnpResult solve(const Eigen::Vector3d& c0, const Eigen::Matrix3d& axes,
                  const Eigen::Vector3d& spread, const Eigen::Ref<const Eigen::Matrix3Xd>& P,
                  const Eigen::Ref<const Eigen::Matrix2Xd>& m, double fx, double fy) noexcept {
    const Eigen::Index n = P.cols();
    cw.col(0) = c0;
    for (int j = 1; j < NC; ++j) {
      // largest spread first: axes are ascending eigenvectors
      const int e = 3 - j;
      const double s = std::sqrt(std::fmax(spread[e], 0.0));
      B.col(j - 1) = s * axes.col(e);
      cw.col(j) = c0 + B.col(j - 1);
    }
    int q = 0;
    for (int a = 0; a < NC; ++a)
      for (int b = a + 1; b < NC; ++b) {
        pairs[q] = {a, b};
        rho[q] = (cw.col(a) - cw.col(b)).squaredNorm();
        ++q;
      }
    MatD MtM = MatD::Zero();
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Matrix<double, NC, 1> a = alphas(P.col(i));
      VecD r1 = VecD::Zero(), r2 = VecD::Zero();
      for (int j = 0; j < NC; ++j) {
        r1[3 * j] = a[j];
        r1[3 * j + 2] = -a[j] * m(0, i);
        r2[3 * j + 1] = a[j];
        r2[3 * j + 2] = -a[j] * m(1, i);
      }
      MtM.noalias() += r1 * r1.transpose();
      MtM.noalias() += r2 * r2.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<MatD> es(MtM);
    V.setZero();
    const int nv = NC == 4 ? 4 : 3;
    for (int k = 0; k < nv; ++k) V.col(k) = es.eigenvectors().col(k);

    PnpResult best;
    best.status = Status::NumericalIssue;
    best.message.assign("epnp: no candidate with positive depth");
    double best_cost = std::numeric_limits<double>::infinity();
    const int maxN = NC == 4 ? 3 : 2;
    for (int N = 1; N <= maxN; ++N) {
      Eigen::Vector4d beta = initial_beta(N);
      gauss_newton(beta, nv, beta_iterations_);
      Eigen::Matrix<double, 3, NC> cc = control_camera(beta, nv);
      // Depth sign: the points must lie in front of the camera.
      double zsum = 0;
      for (Eigen::Index i = 0; i < n; ++i) zsum += (cc * alphas(P.col(i))).z();
      if (zsum < 0) cc = -cc;
      Eigen::Matrix3d R;
      Eigen::Vector3d t;
      absolute_orientation(
          n,
          [&](Eigen::Index i, Eigen::Vector3d& pw, Eigen::Vector3d& pc) {
            pw = P.col(i);
            pc = cc * alphas(pw);
          },
          R, t);
      const double cost = reprojection_cost(R, t, P, m, fx, fy);
      if (cost < best_cost) {
        best_cost = cost;
        best.R = R;
        best.t = t;
        best.status = Status::Ok;
        best.message = Message();
      }
    }
    return best;
  }
  int beta_iterations_ = 8;
};

/// Gauss-Newton (with step halving) on the reprojection error; returns iterations used.
inline int refine_pose(Eigen::Matrix3d& R, Eigen::Vector3d& t,
                       const Eigen::Ref<const Eigen::Matrix3Xd>& P,
                       const Eigen::Ref<const Eigen::Matrix2Xd>& m, double fx, double fy,
                       int max_iter) noexcept {
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  double cost = reprojection_cost(R, t, P, m, fx, fy);
  int it = 0;
  for (; it < max_iter; ++it) {
    Mat6 JtJ = Mat6::Zero();
    Vec6 Jtr = Vec6::Zero();
    for (Eigen::Index i = 0; i < P.cols(); ++i) {
      const Eigen::Vector3d rp = R * P.col(i);
      const Eigen::Vector3d pc = rp + t;
      const double iz = 1.0 / pc.z();
      Eigen::Matrix<double, 2, 3> dpi;
      dpi << fx * iz, 0, -fx * pc.x() * iz * iz, 0, fy * iz, -fy * pc.y() * iz * iz;
      Eigen::Matrix<double, 2, 6> J;
      J.leftCols<3>() = -dpi * skew(rp);
      J.rightCols<3>() = dpi;
      const Eigen::Vector2d r(fx * (pc.x() * iz - m(0, i)), fy * (pc.y() * iz - m(1, i)));
      JtJ.noalias() += J.transpose() * J;
      Jtr.noalias() += J.transpose() * r;
    }
    JtJ.diagonal().array() += 1e-12 * JtJ.diagonal().sum();
    const Vec6 step = JtJ.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    double lambda = 1.0;
    bool improved = false;
    for (int h = 0; h < 8; ++h, lambda *= 0.5) {
      const Eigen::Matrix3d Rn = quaternion_exp(Eigen::Vector3d(lambda * step.head<3>())).toRotationMatrix() * R;
      const Eigen::Vector3d tn = t + lambda * step.tail<3>();
      const double cn = reprojection_cost(Rn, tn, P, m, fx, fy);
      if (cn <= cost) {
        R = Rn;
        t = tn;
        improved = cn < cost;
        cost = cn;
        break;
      }
    }
    if (!improved || step.norm() < 1e-15) break;
  }
  return it;
}

}  // namespace detail

/// General EPnP: object points (3 x n, object frame) and their pixels (2 x n), n >= 4.
/// Returns R, t mapping object to camera optical frame.
inline PnpResult solve_epnp(const Camera& cam, const Eigen::Ref<const Eigen::Matrix3Xd>& object,
                            const Eigen::Ref<const Eigen::Matrix2Xd>& pixels,
                            const EpnpSettings& settings = {}) noexcept {
  PnpResult out;
  const Eigen::Index n = object.cols();
  if (n < 4 || pixels.cols() != n) {
    out.status = Status::InvalidInput;
    out.message.assign("epnp: needs n >= 4 matched points (got %ld object, %ld image)",
                       static_cast<long>(n), static_cast<long>(pixels.cols()));
    return out;
  }
  if (!object.allFinite() || !pixels.allFinite()) {
    out.status = Status::InvalidInput;
    out.message.assign("epnp: non-finite input point");
    return out;
  }
  Eigen::Vector3d c0 = object.rowwise().mean();
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) C.noalias() += (object.col(i) - c0) * (object.col(i) - c0).transpose();
  C /= double(n);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  const Eigen::Vector3d ev = es.eigenvalues();  // ascending
  if (!(ev[2] > 0) || ev[1] < settings.planar_ratio * ev[2]) {
    out.status = Status::InvalidInput;
    out.message.assign("epnp: object points are collinear or coincident");
    return out;
  }
  // The core works on normalized coordinates m = ((u - cx) / fx, (v - cy) / fy), kept in a
  // fixed-capacity stack buffer (no heap), and reports pixel residuals through fx, fy.
  const double fx = cam.fx(), fy = cam.fy(), cx = cam.cx(), cy = cam.cy();
  constexpr Eigen::Index kStack = kEpnpMaxPoints;
  if (n > kStack) {
    out.status = Status::InvalidInput;
    out.message.assign("epnp: at most %ld points supported (got %ld)", static_cast<long>(kStack),
                       static_cast<long>(n));
    return out;
  }
  Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::ColMajor, 2, kStack> m(2, n);
  for (Eigen::Index i = 0; i < n; ++i) m.col(i) << (pixels(0, i) - cx) / fx, (pixels(1, i) - cy) / fy;
  const Eigen::Ref<const Eigen::Matrix2Xd> mref(m);

  out.planar = ev[0] < settings.planar_ratio * ev[2];
  PnpResult r;
  if (out.planar) {
    detail::EpnpCore<3> core;
    core.beta_iterations_ = settings.beta_iterations;
    r = core.solve(c0, es.eigenvectors(), ev, object, mref, fx, fy);
  } else {
    detail::EpnpCore<4> core;
    core.beta_iterations_ = settings.beta_iterations;
    r = core.solve(c0, es.eigenvectors(), ev, object, mref, fx, fy);
  }
  r.planar = out.planar;
  if (!r) return r;
  if (settings.refine)
    r.refine_iterations =
        detail::refine_pose(r.R, r.t, object, mref, fx, fy, settings.max_refine_iterations);
  const double cost = detail::reprojection_cost(r.R, r.t, object, mref, fx, fy);
  if (!std::isfinite(cost)) {
    r.status = Status::NumericalIssue;
    r.message.assign("epnp: solution puts points behind the camera");
    return r;
  }
  r.reprojection_rms_px = std::sqrt(cost / double(n));
  return r;
}

enum class BoxPnpMethod : std::uint8_t { FrontoParallel, FullEpnp };

/// The paper's box-corner PnP: corners (x_min, y_min) ... matched to the rectangle (+-w/2, +-h/2, 0)
/// (object frame axes = camera axes, plane parallel to the image). Returns the object centre in
/// the camera optical frame in `t` (R = identity for FrontoParallel).
inline PnpResult box_corner_pnp(const Camera& cam, const BoundingBox& box, double width,
                                double height, BoxPnpMethod method = BoxPnpMethod::FrontoParallel,
                                const EpnpSettings& settings = {}) noexcept {
  Eigen::Matrix<double, 3, 4> obj;
  Eigen::Matrix<double, 2, 4> px;
  const double hw = 0.5 * width, hh = 0.5 * height;
  obj << -hw, hw, hw, -hw, -hh, -hh, hh, hh, 0, 0, 0, 0;
  px << box.x_min, box.x_max, box.x_max, box.x_min, box.y_min, box.y_min, box.y_max, box.y_max;
  if (method == BoxPnpMethod::FullEpnp) return solve_epnp(cam, obj, px, settings);
  PnpResult out;
  if (!(width > 0 && height > 0) || !(box.width() > 0 && box.height() > 0) ||
      !std::isfinite(box.x_min + box.x_max + box.y_min + box.y_max)) {
    out.status = Status::InvalidInput;
    out.message.assign("box pnp: sizes must be positive and finite");
    return out;
  }
  // EPnP's algebraic equations with R = I: (X_i + tx) - x_i (tz) = 0, (Y_i + ty) - y_i tz = 0
  // (Z_i = 0), x_i, y_i normalized: linear least squares in t (3 x 3 normal equations).
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int i = 0; i < 4; ++i) {
    const double x = (px(0, i) - cam.cx()) / cam.fx(), y = (px(1, i) - cam.cy()) / cam.fy();
    const Eigen::Vector3d r1(1, 0, -x), r2(0, 1, -y);
    A.noalias() += r1 * r1.transpose() + r2 * r2.transpose();
    b += -r1 * obj(0, i) - r2 * obj(1, i);
  }
  out.t = A.ldlt().solve(b);
  out.R.setIdentity();
  out.planar = true;
  if (!(out.t.z() > 0) || !out.t.allFinite()) {
    out.status = Status::NumericalIssue;
    out.message.assign("box pnp: non-positive depth");
    return out;
  }
  Eigen::Matrix<double, 2, 4> m;
  for (int i = 0; i < 4; ++i) m.col(i) << (px(0, i) - cam.cx()) / cam.fx(), (px(1, i) - cam.cy()) / cam.fy();
  out.reprojection_rms_px =
      std::sqrt(detail::reprojection_cost(out.R, out.t, obj, m, cam.fx(), cam.fy()) / 4.0);
  out.status = Status::Ok;
  return out;
}

}  // namespace flytrap::perception
