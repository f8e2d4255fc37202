#pragma once
// Bounding boxes -> 3-D target positions (the paper's "Target Position Estimation").
//
// Trigonometry, exactly the paper's equations, per image axis (horizontal: width, vertical: height):
//   F = FOV/2,  R = resolution/2,  f = R / tan F
//   gamma(x) = atan(x tan F / R)        (x: pixel coordinate relative to the image centre)
//   alpha_1 = gamma(x_1), alpha_2 = gamma(x_2)   (the two box edges)
//   beta = alpha_2 - alpha_1,  alpha = (alpha_1 + alpha_2) / 2,  d = r / tan(beta / 2)
// with r the half-size of the object's ellipsoid along that axis (r_w = width/2, r_h = height/2).
// The final estimate is (d, alpha_x, alpha_y) with d the average of the width and height ranges;
// as a point in the camera optical frame: p = d (tan alpha_x, tan alpha_y, 1) / ||.||.
//
// EPnP: the four box corners matched to a rectangle of the object's size in the plane parallel
// to the image (epnp.hpp, box_corner_pnp). Fusion: both estimates are functions of the same four
// box edges e = (x_min, y_min, x_max, y_max), so their first-order covariances AND cross-covariance
// follow from one edge-noise model Sigma_e (central-difference Jacobians J_T, J_E of the two
// estimators): P_T = J_T Sigma_e J_T^T, P_E = J_E Sigma_e J_E^T, P_TE = J_T Sigma_e J_E^T. The
// fused estimate is the best linear combination (Bar-Shalom and Campo; it reduces to
// inverse-variance weighting P = (P_T^-1 + P_E^-1)^-1 when P_TE = 0):
//   K = (P_T - P_TE) (P_T + P_E - P_TE - P_TE^T)^-1,  x = x_T + K (x_E - x_T),
//   P = P_T - K (P_T - P_TE)^T.
// Edge-noise model: sigma_edge = sigma_px + k sqrt(w_px h_px) (a detector's localization error
// grows with the object's scale and is isotropic in pixels); tests calibrate k to the paper's mean
// IOU of 0.573 for the short-range detector.
// Long range: a point only, no size, so the distance is fixed (`long_range_distance`) along the
// bearing ray; the covariance is long along the ray.
//
// Usage:
//   flytrap::perception::TargetLocalizer loc(camera);                 // default sizes / noise
//   flytrap::perception::TargetMeasurement m;
//   if (loc.localize(detection, T_world_camera, m)) kf.update(m.stamp, m.position, m.covariance);
//   loc.localize(point_detection, T_world_camera, m);                 // long range: bearing only

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/perception/camera.hpp"
#include "flytrap/perception/detection.hpp"
#include "flytrap/perception/epnp.hpp"

namespace flytrap::perception {

/// Output of the paper's trigonometric ranging.
struct TrigRange {
  double alpha_x = 0, alpha_y = 0;  ///< angle of the box centre, horizontal (right +) / vertical (down +)
  double beta_x = 0, beta_y = 0;    ///< angles subtended by the box width / height
  double d_width = 0, d_height = 0, d = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< camera optical frame
};

/// The paper's equations. `size` = (width, height) of the object, m. Inputs assumed validated.
inline TrigRange trig_range(const Camera& cam, const BoundingBox& box,
                            const Eigen::Vector2d& size) noexcept {
  // Per axis: F = FOV/2 and R = resolution/2, so tan F / R = 1 / f (the paper's f = R / tan F).
  const double Fx = cam.hfov() / 2, Rx = cam.width() / 2.0;
  const double Fy = cam.vfov() / 2, Ry = cam.height() / 2.0;
  auto gamma = [](double x, double F, double R) { return std::atan(x * std::tan(F) / R); };
  TrigRange o;
  const double a1x = gamma(box.x_min - cam.cx(), Fx, Rx), a2x = gamma(box.x_max - cam.cx(), Fx, Rx);
  const double a1y = gamma(box.y_min - cam.cy(), Fy, Ry), a2y = gamma(box.y_max - cam.cy(), Fy, Ry);
  o.beta_x = a2x - a1x;
  o.beta_y = a2y - a1y;
  o.alpha_x = 0.5 * (a1x + a2x);
  o.alpha_y = 0.5 * (a1y + a2y);
  o.d_width = (size.x() / 2) / std::tan(o.beta_x / 2);
  o.d_height = (size.y() / 2) / std::tan(o.beta_y / 2);
  o.d = 0.5 * (o.d_width + o.d_height);
  o.position = o.d * Eigen::Vector3d(std::tan(o.alpha_x), std::tan(o.alpha_y), 1.0).normalized();
  return o;
}

enum class RangingMethod : std::uint8_t { Trigonometry, Epnp, Fused, LongRangeBearing };

struct PositionEstimate {
  Status status = Status::NotReady;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      ///< camera optical frame
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  explicit operator bool() const noexcept { return succeeded(status); }
};

/// Edge noise of a detector: sigma_edge = sigma_px + scale_fraction * sqrt(w_px h_px).
struct BoxNoiseModel {
  double sigma_px = 1.0;
  double scale_fraction = 0.08;
  [[nodiscard]] double sigma(const BoundingBox& b) const noexcept {
    return sigma_px + scale_fraction * std::sqrt(std::fmax(b.area(), 0.0));
  }
};

namespace detail {
inline BoundingBox perturb(const BoundingBox& b, int k, double h) noexcept {
  BoundingBox o = b;
  (k == 0 ? o.x_min : k == 1 ? o.y_min : k == 2 ? o.x_max : o.y_max) += h;
  return o;
}
/// Central-difference Jacobian (3 x 4) of a box -> position map.
template <typename F>
Eigen::Matrix<double, 3, 4> box_jacobian(const BoundingBox& b, F f, double h) noexcept {
  Eigen::Matrix<double, 3, 4> J;
  for (int k = 0; k < 4; ++k) J.col(k) = (f(perturb(b, k, h)) - f(perturb(b, k, -h))) / (2 * h);
  return J;
}
}  // namespace detail

/// Fuse two correlated estimates of the same point (cross-covariance Pab = E[ea eb^T]).
inline PositionEstimate fuse(const PositionEstimate& a, const PositionEstimate& b,
                             const Eigen::Matrix3d& Pab = Eigen::Matrix3d::Zero()) noexcept {
  if (!a) return b;
  if (!b) return a;
  PositionEstimate o;
  // S = cov(x_b - x_a). Directions where the two estimates (almost) coincide to first order carry
  // no extra information: a pseudo-inverse ignores them instead of amplifying round-off.
  const Eigen::Matrix3d S = a.covariance + b.covariance - Pab - Pab.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
  const double floor = 1e-3 * std::fmax(a.covariance.trace(), b.covariance.trace());
  Eigen::Vector3d inv = Eigen::Vector3d::Zero();
  for (int i = 0; i < 3; ++i)
    if (es.eigenvalues()[i] > floor) inv[i] = 1.0 / es.eigenvalues()[i];
  const Eigen::Matrix3d Sinv = es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
  const Eigen::Matrix3d C = a.covariance - Pab;
  const Eigen::Matrix3d K = C * Sinv;
  o.position = a.position + K * (b.position - a.position);
  o.covariance = a.covariance - K * C.transpose();
  o.covariance = 0.5 * (o.covariance + o.covariance.transpose()).eval();
  o.status = o.position.allFinite() && o.covariance.allFinite() ? Status::Ok : Status::NumericalIssue;
  return o;
}

struct LocalizerSettings {
  ObjectSizes sizes;
  BoxNoiseModel noise;
  RangingMethod method = RangingMethod::Fused;  ///< Trigonometry, Epnp or Fused for boxes
  BoxPnpMethod pnp = BoxPnpMethod::FrontoParallel;
  double box_tolerance_px = 1.0;        ///< boxes may overhang the image by this much
  double long_range_distance = 30.0;    ///< m, assumed range of long-range point detections
  double long_range_range_sigma = 15.0; ///< m, along the ray
  double long_range_pixel_sigma = 5.0;  ///< px, across the ray
  double min_confidence = 0.0;          ///< detections below are rejected (Status::Rejected)
  double jacobian_step_px = 0.25;

  [[nodiscard]] Result validate() const noexcept {
    auto pos2 = [](const Eigen::Vector2d& v, const char* n) {
      return (std::isfinite(v.x()) && std::isfinite(v.y()) && v.x() > 0 && v.y() > 0)
                 ? Result::success()
                 : Result::error(Status::InvalidInput, "%s must be finite and > 0", n);
    };
    return first_error({pos2(sizes.uav, "sizes.uav"), pos2(sizes.ball, "sizes.ball"),
                        pos2(sizes.balloon, "sizes.balloon"),
                        check_non_negative(noise.sigma_px, "noise.sigma_px"),
                        check_non_negative(noise.scale_fraction, "noise.scale_fraction"),
                        check_positive(noise.sigma_px + noise.scale_fraction, "noise"),
                        check_non_negative(box_tolerance_px, "box_tolerance_px"),
                        check_positive(long_range_distance, "long_range_distance"),
                        check_positive(long_range_range_sigma, "long_range_range_sigma"),
                        check_positive(long_range_pixel_sigma, "long_range_pixel_sigma"),
                        check_in_range(min_confidence, 0, 1, "min_confidence"),
                        check_positive(jacobian_step_px, "jacobian_step_px")});
  }
};

/// A target measurement in the world frame, ready for est::TargetFilter::update.
struct TargetMeasurement {
  Stamp stamp;
  ObjectClass cls = ObjectClass::Uav;
  double confidence = 0;
  RangingMethod method = RangingMethod::Fused;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();    ///< world
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  ///< world
  Eigen::Vector3d position_camera = Eigen::Vector3d::Zero();
  double range = 0;  ///< ||position_camera||
};

struct LocalizerStats {
  long accepted = 0, invalid = 0, low_confidence = 0, failed = 0;
};

class TargetLocalizer {
 public:
  explicit TargetLocalizer(const Camera& cam = {}, const LocalizerSettings& s = {}) : cam_(cam), s_(s) {
    if (const Result r = cam_.validate(); !r) throw std::invalid_argument(r.message.c_str());
    if (const Result r = s_.validate(); !r) throw std::invalid_argument(r.message.c_str());
  }

  /// Trigonometric estimate with its first-order covariance (camera frame).
  [[nodiscard]] PositionEstimate trigonometry(const BoundingBox& b, const Eigen::Vector2d& size) const noexcept {
    PositionEstimate e;
    e.position = trig_range(cam_, b, size).position;
    const auto J = detail::box_jacobian(b, [&](const BoundingBox& x) { return trig_range(cam_, x, size).position; },
                                        s_.jacobian_step_px);
    const double sg = s_.noise.sigma(b);
    e.covariance = sg * sg * J * J.transpose();
    e.status = e.position.allFinite() ? Status::Ok : Status::NumericalIssue;
    return e;
  }
  /// Box-corner EPnP estimate with its first-order covariance (camera frame).
  [[nodiscard]] PositionEstimate epnp(const BoundingBox& b, const Eigen::Vector2d& size) const noexcept {
    PositionEstimate e;
    const PnpResult r = box_corner_pnp(cam_, b, size.x(), size.y(), s_.pnp);
    if (!r) {
      e.status = r.status;
      return e;
    }
    e.position = r.t;
    const auto J = detail::box_jacobian(
        b, [&](const BoundingBox& x) { return box_corner_pnp(cam_, x, size.x(), size.y(), s_.pnp).t; },
        s_.jacobian_step_px);
    const double sg = s_.noise.sigma(b);
    e.covariance = sg * sg * J * J.transpose();
    e.status = Status::Ok;
    return e;
  }
  /// Trigonometry and EPnP fused with their cross-covariance (camera frame).
  [[nodiscard]] PositionEstimate fused(const BoundingBox& b, const Eigen::Vector2d& size) const noexcept {
    const PositionEstimate t = trigonometry(b, size), p = epnp(b, size);
    if (!p) return t;
    const double h = s_.jacobian_step_px;
    const auto Jt = detail::box_jacobian(b, [&](const BoundingBox& x) { return trig_range(cam_, x, size).position; }, h);
    const auto Je = detail::box_jacobian(
        b, [&](const BoundingBox& x) { return box_corner_pnp(cam_, x, size.x(), size.y(), s_.pnp).t; }, h);
    const double sg = s_.noise.sigma(b);
    return fuse(t, p, sg * sg * Jt * Je.transpose());
  }

  /// The checks both detection kinds pass before ranging (each failure is counted).
  template <typename Det>
  Result admit(const Det& d, const Pose& T_wc) noexcept {
    if (Result r = validate(d, cam_, s_.box_tolerance_px); !r) {
      ++st_.invalid;
      return r;
    }
    if (!T_wc.R.allFinite() || !T_wc.t.allFinite()) {
      ++st_.invalid;
      return Result::error(Status::InvalidInput, "camera pose is not finite");
    }
    if (d.confidence < s_.min_confidence) {
      ++st_.low_confidence;
      return Result::error(Status::Rejected, "confidence %.3f below %.3f", d.confidence, s_.min_confidence);
    }
    return Result::success();
  }

  /// Short-range detection -> world-frame measurement. InvalidInput for bad detections (counted),
  /// Rejected below min_confidence, NumericalIssue when the geometry fails.
  Result localize(const Detection& d, const Pose& T_wc, TargetMeasurement& out) noexcept {
    if (Result r = admit(d, T_wc); !r) return r;
    const Eigen::Vector2d& size = s_.sizes.of(d.cls);
    PositionEstimate e;
    switch (s_.method) {
      case RangingMethod::Trigonometry: e = trigonometry(d.box, size); break;
      case RangingMethod::Epnp: e = epnp(d.box, size); break;
      default: e = fused(d.box, size); break;
    }
    if (!e || !e.position.allFinite() || !e.covariance.allFinite() || !(e.position.z() > 0)) {
      ++st_.failed;
      return Result::error(Status::NumericalIssue, "ranging failed for box [%g %g %g %g]", d.box.x_min,
                           d.box.y_min, d.box.x_max, d.box.y_max);
    }
    fill(d.stamp, d.cls, d.confidence, s_.method == RangingMethod::LongRangeBearing ? RangingMethod::Fused : s_.method,
         e, T_wc, out);
    ++st_.accepted;
    return Result::success();
  }

  /// Long-range point detection -> world-frame waypoint at the assumed distance along the ray.
  Result localize(const PointDetection& d, const Pose& T_wc, TargetMeasurement& out) noexcept {
    if (Result r = admit(d, T_wc); !r) return r;
    const Eigen::Vector3d u = cam_.ray(d.pixel);
    PositionEstimate e;
    e.position = s_.long_range_distance * u;
    const double lat = s_.long_range_distance * s_.long_range_pixel_sigma / cam_.fx();
    const double rs = s_.long_range_range_sigma;
    e.covariance = lat * lat * (Eigen::Matrix3d::Identity() - u * u.transpose()) + rs * rs * u * u.transpose();
    e.status = Status::Ok;
    fill(d.stamp, d.cls, d.confidence, RangingMethod::LongRangeBearing, e, T_wc, out);
    ++st_.accepted;
    return Result::success();
  }

  [[nodiscard]] const Camera& camera() const noexcept { return cam_; }
  [[nodiscard]] const LocalizerSettings& settings() const noexcept { return s_; }
  [[nodiscard]] const LocalizerStats& stats() const noexcept { return st_; }

 private:
  static void fill(Stamp t, ObjectClass c, double conf, RangingMethod m, const PositionEstimate& e,
                   const Pose& T_wc, TargetMeasurement& out) noexcept {
    out.stamp = t;
    out.cls = c;
    out.confidence = conf;
    out.method = m;
    out.position_camera = e.position;
    out.range = e.position.norm();
    out.position = T_wc * e.position;
    out.covariance = T_wc.R * e.covariance * T_wc.R.transpose();
  }
  Camera cam_;
  LocalizerSettings s_;
  LocalizerStats st_;
};

}  // namespace flytrap::perception
