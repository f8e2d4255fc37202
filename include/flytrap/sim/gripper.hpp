#pragma once
// Contact geometry: the gripper cage, the needle plates, and the collision checks between the
// interceptor's hull and the target body, the ball's tether and the balloon poles.
//
// Gripper (paper Sec. "Gripper Design": a static cage of long fingers above the centre of mass,
// a rotating closing surface, a single-point laser looking up inside): modelled as a vertical
// cylinder in the body frame, centre `cage_center_body`, radius `cage_radius`, height
// `cage_height`. The ball is caught when its centre enters that cylinder (rising edge) with a
// speed relative to the interceptor below `max_capture_speed`; a faster entry bounces
// (capture_rejected). The laser reports the ball `laser_delay` later (SUCCESSFUL_CATCH).
// Hull: a cylinder of radius hull_radius, height hull_height about the CoM, kept vertical (the
// tilt, <= 35 deg, is neglected: conservative enough for a protection-covered M210).
// Target body: vertical cylinder (target.body_radius, target.body_height) about its position.

#include <algorithm>
#include <cmath>

#include "flytrap/sim/scenario.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::sim {

/// Signed clearance between two vertical cylinders (negative when they overlap): the larger of
/// the horizontal and the vertical separation.
inline double cylinder_clearance(const Vec3& c1, double r1, double h1, const Vec3& c2, double r2,
                                 double h2) noexcept {
  const double dh = (c1 - c2).head<2>().norm() - (r1 + r2);
  const double dv = std::abs(c1.z() - c2.z()) - 0.5 * (h1 + h2);
  return std::max(dh, dv);
}

/// True when point p lies in the vertical cylinder (centre c, radius r, height h).
inline bool in_cylinder(const Vec3& p, const Vec3& c, double r, double h) noexcept {
  return (p - c).head<2>().squaredNorm() <= r * r && std::abs(p.z() - c.z()) <= 0.5 * h;
}

/// Sphere (centre s, radius rs) against a vertical cylinder.
inline bool sphere_hits_cylinder(const Vec3& s, double rs, const Vec3& c, double r, double h) noexcept {
  const double dh = std::max(0.0, (s - c).head<2>().norm() - r);
  const double dv = std::max(0.0, std::abs(s.z() - c.z()) - 0.5 * h);
  return dh * dh + dv * dv <= rs * rs;
}

/// Sphere (centre s in the box's frame, radius rs) against an axis-aligned box (centre, half size).
inline bool sphere_hits_box(const Vec3& s, double rs, const Vec3& c, const Vec3& half) noexcept {
  const Vec3 d = ((s - c).cwiseAbs() - half).cwiseMax(0.0);
  return d.squaredNorm() <= rs * rs;
}

/// World position of the cage centre.
inline Vec3 cage_center_world(const InterceptorState& x, const GripperConfig& g) noexcept {
  return x.position + x.rotation * g.cage_center_body;
}

/// Ball centre inside the cage volume (cage axis along body z).
inline bool ball_in_cage(const Vec3& ball, const InterceptorState& x, const GripperConfig& g) noexcept {
  const Vec3 pb = x.rotation.transpose() * (ball - x.position) - g.cage_center_body;
  return pb.head<2>().squaredNorm() <= g.cage_radius * g.cage_radius && std::abs(pb.z()) <= 0.5 * g.cage_height;
}

/// The tether (segment attach -> ball) crosses the hull cylinder away from the gripper opening:
/// 16 sample points, each inside the hull and farther than cage_radius from the body z axis.
inline bool tether_hits_hull(const Vec3& attach, const Vec3& ball, const InterceptorState& x,
                             const InterceptorConfig& ic, const GripperConfig& g) noexcept {
  constexpr int kSamples = 16;
  for (int i = 0; i <= kSamples; ++i) {
    const Vec3 p = attach + (ball - attach) * (double(i) / kSamples);
    if (!in_cylinder(p, x.position, ic.hull_radius, ic.hull_height)) continue;
    const Vec3 pb = x.rotation.transpose() * (p - x.position) - g.cage_center_body;
    if (pb.head<2>().norm() > g.cage_radius) return true;
  }
  return false;
}

/// Balloon contact with the needles: the front plate (body-frame box) or, when the needles run
/// along the protections, the hull.
inline bool needles_pop(const Balloon& b, const InterceptorState& x, const InterceptorConfig& ic,
                        const GripperConfig& g) noexcept {
  const Vec3 sb = x.rotation.transpose() * (b.center - x.position);
  if (sphere_hits_box(sb, b.radius, g.needle_plate_center_body, g.needle_plate_half_size)) return true;
  return g.needles_on_hull && sphere_hits_cylinder(b.center, b.radius, x.position, ic.hull_radius, ic.hull_height);
}

/// The hull touches a pole (vertical segment from the base up to the balloon's bottom).
inline bool hull_hits_pole(const Balloon& b, double pole_radius, const InterceptorState& x,
                           const InterceptorConfig& ic) noexcept {
  const double dh = (x.position - b.pole_base).head<2>().norm() - ic.hull_radius - pole_radius;
  const double zlo = x.position.z() - 0.5 * ic.hull_height;
  return dh <= 0.0 && zlo <= b.pole_base.z() + b.pole_height;
}

}  // namespace flytrap::sim
