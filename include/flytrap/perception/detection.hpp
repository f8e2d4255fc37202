#pragma once
// Detector outputs. Short-range detector (Tiny YOLO v3 in the paper): boxes with a class and a
// confidence. Long-range UAV detector: a single image point (no size, so no range).
//
// Usage:
//   flytrap::perception::Detection d{flytrap::Stamp(t), ObjectClass::Ball, 0.8, {600, 300, 640, 340}};
//   if (flytrap::Result r = flytrap::perception::validate(d, camera); !r) { /* reject, count */ }
//   ObjectClass c;  parse_object_class("balloon", c);   // also "uav"/"drone", "ball", or 0/1/2

#include <Eigen/Core>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <string_view>

#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/perception/camera.hpp"

namespace flytrap::perception {

enum class ObjectClass : std::uint8_t { Uav = 0, Ball = 1, Balloon = 2 };
inline constexpr int kNumObjectClasses = 3;

constexpr std::string_view to_string(ObjectClass c) noexcept {
  switch (c) {
    case ObjectClass::Uav: return "uav";
    case ObjectClass::Ball: return "ball";
    case ObjectClass::Balloon: return "balloon";
  }
  return "unknown";
}
constexpr bool valid_class(ObjectClass c) noexcept {
  return static_cast<unsigned>(c) < static_cast<unsigned>(kNumObjectClasses);
}

/// Parse a class name (case-insensitive: uav, drone, ball, balloon) or index (0, 1, 2).
inline Result parse_object_class(std::string_view s, ObjectClass& out) noexcept {
  char buf[16] = {};
  std::size_t n = 0;
  for (char ch : s) {
    if (std::isspace(static_cast<unsigned char>(ch))) continue;
    if (n + 1 >= sizeof buf) return Result::error(Status::InvalidInput, "unknown class (too long)");
    buf[n++] = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  }
  const std::string_view t(buf, n);
  if (t == "uav" || t == "drone" || t == "0") out = ObjectClass::Uav;
  else if (t == "ball" || t == "1") out = ObjectClass::Ball;
  else if (t == "balloon" || t == "2") out = ObjectClass::Balloon;
  else return Result::error(Status::InvalidInput, "unknown class '%s'", buf);
  return Result::success();
}

/// Axis-aligned box in pixels (u right, v down).
struct BoundingBox {
  double x_min = 0, y_min = 0, x_max = 0, y_max = 0;
  [[nodiscard]] double width() const noexcept { return x_max - x_min; }
  [[nodiscard]] double height() const noexcept { return y_max - y_min; }
  [[nodiscard]] Eigen::Vector2d center() const noexcept {
    return {0.5 * (x_min + x_max), 0.5 * (y_min + y_max)};
  }
  [[nodiscard]] double area() const noexcept { return width() * height(); }
};

/// Intersection over union (0 for disjoint or degenerate boxes).
inline double iou(const BoundingBox& a, const BoundingBox& b) noexcept {
  const double iw = std::fmin(a.x_max, b.x_max) - std::fmax(a.x_min, b.x_min);
  const double ih = std::fmin(a.y_max, b.y_max) - std::fmax(a.y_min, b.y_min);
  if (!(iw > 0 && ih > 0)) return 0.0;
  const double inter = iw * ih;
  const double uni = a.area() + b.area() - inter;
  return uni > 0 ? inter / uni : 0.0;
}

/// Short-range detection.
struct Detection {
  Stamp stamp;
  ObjectClass cls = ObjectClass::Uav;
  double confidence = 0.0;
  BoundingBox box;
};

/// Long-range detection: a point only.
struct PointDetection {
  Stamp stamp;
  ObjectClass cls = ObjectClass::Uav;
  double confidence = 0.0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

/// Physical size of each object class (width and height of the ellipsoid / rectangle, m).
/// Defaults: target UAV (DJI M100/F450 class with the tether mount) 0.65 x 0.30, the Challenge 1
/// ball 0.15, balloons 0.45. Assumptions, not from the paper: set them for your objects.
struct ObjectSizes {
  Eigen::Vector2d uav{0.65, 0.30};
  Eigen::Vector2d ball{0.15, 0.15};
  Eigen::Vector2d balloon{0.45, 0.45};
  [[nodiscard]] const Eigen::Vector2d& of(ObjectClass c) const noexcept {
    return c == ObjectClass::Ball ? ball : (c == ObjectClass::Balloon ? balloon : uav);
  }
};

/// Boundary check of a detection: finite stamp and box, known class, confidence in [0, 1],
/// positive size, box inside the image (tolerance `tol_px`: truncated boxes would bias ranging).
inline Result validate(const Detection& d, const Camera& cam, double tol_px = 1.0) noexcept {
  if (!d.stamp.valid()) return Result::error(Status::InvalidInput, "detection stamp not finite");
  if (!valid_class(d.cls))
    return Result::error(Status::InvalidInput, "unknown class %d", static_cast<int>(d.cls));
  if (!(d.confidence >= 0.0 && d.confidence <= 1.0))
    return Result::error(Status::InvalidInput, "confidence %g outside [0, 1]", d.confidence);
  const BoundingBox& b = d.box;
  if (!(std::isfinite(b.x_min) && std::isfinite(b.x_max) && std::isfinite(b.y_min) &&
        std::isfinite(b.y_max)))
    return Result::error(Status::InvalidInput, "box is not finite");
  if (!(b.width() > 0 && b.height() > 0))
    return Result::error(Status::InvalidInput, "box has zero or negative size (%g x %g)",
                         b.width(), b.height());
  if (!cam.inside({b.x_min, b.y_min}, tol_px) || !cam.inside({b.x_max, b.y_max}, tol_px))
    return Result::error(Status::InvalidInput, "box [%g %g %g %g] outside the %dx%d image",
                         b.x_min, b.y_min, b.x_max, b.y_max, cam.width(), cam.height());
  return Result::success();
}

inline Result validate(const PointDetection& d, const Camera& cam, double tol_px = 1.0) noexcept {
  if (!d.stamp.valid()) return Result::error(Status::InvalidInput, "detection stamp not finite");
  if (!valid_class(d.cls))
    return Result::error(Status::InvalidInput, "unknown class %d", static_cast<int>(d.cls));
  if (!(d.confidence >= 0.0 && d.confidence <= 1.0))
    return Result::error(Status::InvalidInput, "confidence %g outside [0, 1]", d.confidence);
  if (!d.pixel.allFinite()) return Result::error(Status::InvalidInput, "pixel is not finite");
  if (!cam.inside(d.pixel, tol_px))
    return Result::error(Status::InvalidInput, "pixel (%g, %g) outside the image", d.pixel.x(),
                         d.pixel.y());
  return Result::success();
}

}  // namespace flytrap::perception
