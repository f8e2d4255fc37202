#pragma once
// ADAPTER (mission-owned stand-in): turns a detector's pixel output into a world-frame position
// with a covariance, used until flytrap::perception (camera model, box ranging, EPnP) is wired in.
//   ray (camera FLU): d_c = (1, (c_x - u) / f_x, (c_y - v) / f_y) / |.|,  d_w = R_wc d_c
//   box ranging (an object of known size 2 r_w x 2 r_h): depth = f sqrt((2 r_w)(2 r_h) / (w h))
//   (geometric mean of the two sides: the log-size errors of the two sides average), range =
//   depth / (d_c)_x. Covariance: sigma_along = rel_sigma * range along the ray; across it, per
//   image axis, the pixel noise and the box centre's jitter, a fraction of the box's size and so
//   of the object's size in metres whatever the range:
//     s_h^2 = (range pixel_sigma / f)^2 + (center_rel_sigma 2 r_w)^2   (image x, horizontal)
//     s_v^2 = (range pixel_sigma / f)^2 + (center_rel_sigma 2 r_h)^2   (image y, vertical)
//   R = s_a^2 d d^T + s_h^2 e_h e_h^T + s_v^2 e_v e_v^T (e_h, e_v: the camera's y and z axes
//   made orthogonal to d). With the pixel term alone the target's 0.5 m box was taken 3x too
//   precise across the ray at the 4 m follow distance (the detector's centre jitter at mean IOU
//   0.573 is 17 % of the box), its track's velocity was overconfident, and after each restart
//   it ran metres off with a sigma under 1 m (docs/results.md, eighth session).
// Point detections (long range) have no size: they are intersected with the horizontal plane
// z = assumed_altitude (clamped to max_range) with a large along-ray sigma.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "flytrap/core/validate.hpp"
#include "flytrap/sim/camera.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::mission::detail {

struct RangedDetection {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  Eigen::Vector3d ray = Eigen::Vector3d::UnitX();  ///< world unit vector camera -> object
  double range = 0.0;
  bool ranged = false;  ///< true when the range came from the box size
};

struct RangingSettings {
  double rel_range_sigma = 0.16;  ///< along-ray 1-sigma as a fraction of the range (box ranging)
  double pixel_sigma = 4.0;       ///< across-ray 1-sigma [px]
  double center_rel_sigma = 0.2;  ///< box centre jitter, 1-sigma as a fraction of the box size
  double border_px = 2.0;         ///< boxes this close to the image border are not ranged
  double assumed_altitude = 11.0; ///< point detections: plane of the target [m]
  double point_rel_sigma = 0.35;  ///< point detections: along-ray sigma / range
  double max_range = 80.0;

  [[nodiscard]] Result validate() const {
    return first_error({check_positive(rel_range_sigma, "rel_range_sigma"), check_positive(pixel_sigma, "pixel_sigma"),
                        check_non_negative(center_rel_sigma, "center_rel_sigma"),
                        check_non_negative(border_px, "border_px"), check_finite(assumed_altitude, "assumed_altitude"),
                        check_positive(point_rel_sigma, "point_rel_sigma"), check_positive(max_range, "max_range")});
  }
};

inline Eigen::Matrix3d ray_covariance(const Eigen::Vector3d& d, double s_along, double s_across) {
  return s_across * s_across * Eigen::Matrix3d::Identity() +
         (s_along * s_along - s_across * s_across) * d * d.transpose();
}

/// Along the ray d: s_along; across it s_h along the camera's y axis (image x) and s_v along the
/// camera's z axis (image y), both made orthogonal to d.
inline Eigen::Matrix3d box_covariance(const Eigen::Vector3d& d, const Eigen::Matrix3d& R_wc, double s_along,
                                      double s_h, double s_v) {
  const Eigen::Vector3d eh = (R_wc.col(1) - R_wc.col(1).dot(d) * d).normalized();
  const Eigen::Vector3d ev = d.cross(eh);
  return s_along * s_along * d * d.transpose() + s_h * s_h * eh * eh.transpose() + s_v * s_v * ev * ev.transpose();
}

/// Box (short-range) detection of an object with half sizes (r_w, r_h).
inline bool range_box(const sim::Detection& det, const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& cam,
                      const sim::CameraIntrinsics& K, double r_w, double r_h, const RangingSettings& s,
                      RangedDetection& out) {
  const double w = det.box[2] - det.box[0], h = det.box[3] - det.box[1];
  const Eigen::Vector2d c = det.point;
  const Eigen::Vector3d dc = Eigen::Vector3d(1.0, (K.cx - c.x()) / K.fx, (K.cy - c.y()) / K.fy);
  const Eigen::Vector3d dcn = dc.normalized();
  out.ray = R_wc * dcn;
  const bool clipped = det.box[0] <= s.border_px || det.box[1] <= s.border_px ||
                       det.box[2] >= K.width - s.border_px || det.box[3] >= K.height - s.border_px;
  if (!(w > 0.5 && h > 0.5) || clipped) return false;
  const double depth = std::sqrt(K.fx * K.fy * (2 * r_w) * (2 * r_h) / (w * h));
  out.range = std::min(depth * dc.norm(), s.max_range);
  out.position = cam + out.range * out.ray;
  const double px = out.range * s.pixel_sigma / K.fx;
  out.covariance = box_covariance(out.ray, R_wc, s.rel_range_sigma * out.range,
                                  std::hypot(px, s.center_rel_sigma * 2 * r_w), std::hypot(px, s.center_rel_sigma * 2 * r_h));
  out.ranged = true;
  return out.position.allFinite();
}

/// Point (long-range) detection: bearing only, intersected with the assumed target plane.
inline bool range_point(const sim::Detection& det, const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& cam,
                        const sim::CameraIntrinsics& K, const RangingSettings& s, RangedDetection& out) {
  const Eigen::Vector3d dc(1.0, (K.cx - det.point.x()) / K.fx, (K.cy - det.point.y()) / K.fy);
  out.ray = R_wc * dc.normalized();
  double range = s.max_range * 0.5;
  if (out.ray.z() > 0.05) range = std::clamp((s.assumed_altitude - cam.z()) / out.ray.z(), 5.0, s.max_range);
  out.range = range;
  out.position = cam + range * out.ray;
  out.covariance = ray_covariance(out.ray, s.point_rel_sigma * range, range * s.pixel_sigma / K.fx);
  out.ranged = false;
  return out.position.allFinite();
}

}  // namespace flytrap::mission::detail
