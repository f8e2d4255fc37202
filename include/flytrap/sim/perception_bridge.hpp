#pragma once
// Bridge from the simulator's detection / camera structs to flytrap::perception's types.
//
// The sim keeps its own plain structs (sim::Detection, sim::DetectionFrame, sim::CameraIntrinsics:
// they existed first and the mission layer uses them); the conventions are the same as
// perception's: pixels u right, v down from the top-left corner; the sim's camera frame
// (DetectionFrame::camera_rotation, camera FLU -> world) is perception's gimbal frame, so the
// optical-frame pose is R_wc * gimbal_to_optical(). test_perception_bridge.cpp checks that both
// projections agree pixel for pixel.

#include "flytrap/perception/camera.hpp"
#include "flytrap/perception/detection.hpp"
#include "flytrap/sim/camera.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::sim {

inline perception::ObjectClass to_perception(ObjectClass c) noexcept {
  return static_cast<perception::ObjectClass>(static_cast<std::uint8_t>(c));
}

inline perception::Camera to_perception(const CameraIntrinsics& k) noexcept {
  return perception::Camera::from_intrinsics(k.fx, k.fy, k.cx, k.cy, k.width, k.height);
}

/// Optical-frame (z forward, x right, y down) pose of the camera at the frame's capture.
inline perception::Pose optical_pose(const DetectionFrame& f) noexcept {
  return {f.camera_rotation * perception::gimbal_to_optical(), f.camera_position};
}

/// A short-range detection as perception's box detection (stamp = the frame's capture time).
inline perception::Detection to_perception_box(const Detection& d, double stamp) noexcept {
  perception::Detection p;
  p.stamp = Stamp(stamp);
  p.cls = to_perception(d.object_class);
  p.confidence = d.confidence;
  p.box = perception::BoundingBox{d.box[0], d.box[1], d.box[2], d.box[3]};
  return p;
}

/// A long-range detection as perception's point detection.
inline perception::PointDetection to_perception_point(const Detection& d, double stamp) noexcept {
  perception::PointDetection p;
  p.stamp = Stamp(stamp);
  p.cls = to_perception(d.object_class);
  p.confidence = d.confidence;
  p.pixel = d.point;
  return p;
}

}  // namespace flytrap::sim
