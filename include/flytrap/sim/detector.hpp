#pragma once
// Detector models calibrated to the paper's tables (Sec. "Feature extractors results"):
//   long-range UAV detector:  precision 0.477, recall 0.497, 15.2 Hz, a point only, far range;
//   short-range Tiny-YOLOv3:  precision 0.90, recall 0.81, mean IOU 0.573, 22.5 Hz, < 15-20 m,
//                             classes uav / ball / balloon.
// Only objects whose centre projects inside the image (in front of the camera) and whose range
// is in [min_range, max_range] can be detected.
//
// Misses (bursty): per object a two-state Markov chain advanced once per processed frame.
// Good state: detected with p_g; bad state: never. With mean burst length L_b (frames):
//   P(bad -> good) = 1 / L_b,  pi_good = recall / p_g,  P(good -> bad) = (1 / L_b) pi_bad / pi_good,
// so the stationary detection probability is exactly `recall`.
// False positives: Poisson per frame with mean lambda = (1 / precision - 1) * recall * n_visible
// (so E[TP] / (E[TP] + E[FP]) = precision), or background_fp_rate when nothing is in view.
// Boxes: the truth box (projected ellipsoid: half-width fx r_w / depth, half-height fy r_h / depth)
// is perturbed  cx += s w n1, cy += s h n2, w *= exp(s n3), h *= exp(s n4) (n ~ N(0,1)); s is
// calibrated at setup (bisection over 4000 common random samples) so that E[IOU] = mean_iou.
// Long-range points: the projected centre + N(0, pixel_noise^2) per axis.

#include <algorithm>
#include <array>
#include <cmath>

#include "flytrap/core/ring_buffer.hpp"
#include "flytrap/sim/camera.hpp"
#include "flytrap/sim/random.hpp"
#include "flytrap/sim/scenario.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::sim {

/// Something the camera can see: centre and the half-extents of its visual ellipsoid.
struct DetectableObject {
  int truth_id = 0;
  ObjectClass object_class = ObjectClass::Uav;
  Vec3 center = Vec3::Zero();
  double half_width = 0.25;   ///< horizontal radius r_w [m]
  double half_height = 0.15;  ///< vertical radius r_h [m]
};

inline constexpr int kMaxObjects = 2 + static_cast<int>(kMaxBalloons);

/// Intersection over union of two [x_min, y_min, x_max, y_max] boxes.
inline double box_iou(const Vec4& a, const Vec4& b) noexcept {
  const double iw = std::min(a[2], b[2]) - std::max(a[0], b[0]);
  const double ih = std::min(a[3], b[3]) - std::max(a[1], b[1]);
  if (iw <= 0 || ih <= 0) return 0.0;
  const double inter = iw * ih;
  const double ua = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
  return ua > 0 ? inter / ua : 0.0;
}

class DetectorModel {
 public:
  Result setup(const DetectorConfig& cfg, DetectorKind kind, const CameraIntrinsics& cam, Rng rng) {
    cfg_ = cfg;
    kind_ = kind;
    cam_ = cam;
    rng_ = rng;
    period_ = 1.0 / cfg.rate;
    next_frame_ = 0.0;
    const double pi_good = cfg.recall / cfg.p_detect_good;
    p_bad_good_ = 1.0 / cfg.burst_length;
    p_good_bad_ = pi_good > 0 ? p_bad_good_ * (1.0 - pi_good) / pi_good : 1.0;
    if (p_good_bad_ > 1.0)
      return Result::error(Status::InvalidInput, "detector burst_length too short for its recall");
    for (int i = 0; i < kMaxObjects; ++i) good_[i] = rng_.uniform() < pi_good;
    box_sigma_ = kind == DetectorKind::ShortRange ? calibrate_box_sigma(cfg.mean_iou) : 0.0;
    pending_.clear();
    return Result::success();
  }

  /// Perturbation scale s of the box model that gives E[IOU] = target (bisection, fixed samples).
  static double calibrate_box_sigma(double target_iou) {
    constexpr int kN = 4000;
    // common random numbers, drawn once (thread-safe static initialisation)
    static const std::array<Eigen::Vector4d, kN> z = [] {
      std::array<Eigen::Vector4d, kN> a;
      Rng r(make_stream(0x5eedu, Stream::Calibration));
      for (auto& v : a)
        for (int i = 0; i < 4; ++i) v[i] = r.normal();
      return a;
    }();
    auto mean_iou = [&](double s) {
      const Vec4 truth(-0.5, -0.5, 0.5, 0.5);
      double acc = 0;
      for (const auto& n : z) acc += box_iou(truth, perturb(truth, s, n));
      return acc / kN;
    };
    double lo = 0.0, hi = 3.0;
    for (int it = 0; it < 40; ++it) {
      const double mid = 0.5 * (lo + hi);
      (mean_iou(mid) > target_iou ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  }

  static Vec4 perturb(const Vec4& b, double s, const Eigen::Vector4d& n) noexcept {
    const double w = b[2] - b[0], h = b[3] - b[1];
    const double cx = 0.5 * (b[0] + b[2]) + s * w * n[0];
    const double cy = 0.5 * (b[1] + b[3]) + s * h * n[1];
    const double hw = 0.5 * w * std::exp(s * n[2]), hh = 0.5 * h * std::exp(s * n[3]);
    return Vec4(cx - hw, cy - hh, cx + hw, cy + hh);
  }

  /// True when a frame is due at time t (the world calls this once per physics tick). When the
  /// detector is disabled the frame slots pass unused.
  bool due(double t, double tick) noexcept {
    if (t + 0.5 * tick < next_frame_) return false;
    next_frame_ += period_;
    if (next_frame_ < t) next_frame_ = t + period_;  // after a long disable: resynchronise
    return true;
  }

  /// Processes one frame captured at time t from a camera at `cam_pos` with rotation `R_wc`
  /// (camera FLU -> world); the frame is queued until stamp + latency.
  void capture(double t, const Mat3& R_wc, const Vec3& cam_pos, const DetectableObject* objects,
               int n_objects) noexcept {
    DetectionFrame f;
    f.kind = kind_;
    f.stamp = t;
    f.arrival = t + cfg_.latency;
    f.camera_rotation = R_wc;
    f.camera_position = cam_pos;
    int n_visible = 0;
    for (int i = 0; i < n_objects; ++i) {
      const DetectableObject& o = objects[i];
      const int id = std::clamp(o.truth_id, 0, kMaxObjects - 1);
      // advance the burst chain
      if (good_[id]) {
        if (rng_.uniform() < p_good_bad_) good_[id] = false;
      } else {
        if (rng_.uniform() < p_bad_good_) good_[id] = true;
      }
      if (!classes_allow(o.object_class)) continue;
      Vec4 truth;
      Vec2 center;
      if (!visible(o, R_wc, cam_pos, truth, center)) continue;
      ++n_visible;
      const bool detected = good_[id] && rng_.uniform() < cfg_.p_detect_good;
      if (!detected) continue;
      Detection d;
      d.object_class = o.object_class;
      d.truth_id = o.truth_id;
      d.confidence = rng_.uniform(0.4, 1.0);
      if (kind_ == DetectorKind::ShortRange) {
        Eigen::Vector4d nz(rng_.normal(), rng_.normal(), rng_.normal(), rng_.normal());
        d.box = clip(perturb(truth, box_sigma_, nz));
        d.point = Vec2(0.5 * (d.box[0] + d.box[2]), 0.5 * (d.box[1] + d.box[3]));
      } else {
        d.point = center + Vec2(rng_.normal(cfg_.pixel_noise), rng_.normal(cfg_.pixel_noise));
        d.box = Vec4(d.point.x(), d.point.y(), d.point.x(), d.point.y());
      }
      f.detections.push_back(d);
    }
    const double lambda = n_visible > 0 ? (1.0 / cfg_.precision - 1.0) * cfg_.recall * n_visible
                                        : cfg_.background_fp_rate;
    const int n_fp = rng_.poisson(lambda);
    for (int k = 0; k < n_fp; ++k) {
      Detection d;
      d.truth_id = -1;
      d.confidence = rng_.uniform(0.25, 0.6);
      const Vec2 c(rng_.uniform(0.0, cam_.width), rng_.uniform(0.0, cam_.height));
      if (kind_ == DetectorKind::ShortRange) {
        d.object_class = random_class();
        const double w = std::exp(rng_.uniform(std::log(8.0), std::log(120.0)));
        const double h = w * rng_.uniform(0.6, 1.4);
        d.box = clip(Vec4(c.x() - 0.5 * w, c.y() - 0.5 * h, c.x() + 0.5 * w, c.y() + 0.5 * h));
        d.point = Vec2(0.5 * (d.box[0] + d.box[2]), 0.5 * (d.box[1] + d.box[3]));
      } else {
        d.object_class = ObjectClass::Uav;
        d.point = c;
        d.box = Vec4(c.x(), c.y(), c.x(), c.y());
      }
      f.detections.push_back(d);
    }
    pending_.push_back(f);
  }

  /// Moves frames that have arrived by time t into `out`.
  template <class Out>
  void deliver(double t, double eps, Out& out) noexcept {
    while (!pending_.empty() && pending_.front().arrival <= t + eps) {
      out.push_back(pending_.front());
      pending_.pop_front();
    }
  }

  /// Truth box / centre pixel of an object when it is detectable (in range, centre in the image).
  bool visible(const DetectableObject& o, const Mat3& R_wc, const Vec3& cam_pos, Vec4& box,
               Vec2& center) const noexcept {
    const Vec3 d = o.center - cam_pos;
    const double range = d.norm();
    if (range < cfg_.min_range || range > cfg_.max_range) return false;
    const Vec3 pc = R_wc.transpose() * d;
    if (!cam_.project(pc, center) || !cam_.inside(center)) return false;
    const double hw = cam_.fx * o.half_width / pc.x(), hh = cam_.fy * o.half_height / pc.x();
    box = Vec4(center.x() - hw, center.y() - hh, center.x() + hw, center.y() + hh);
    return true;
  }

  [[nodiscard]] double box_sigma() const noexcept { return box_sigma_; }
  [[nodiscard]] const DetectorConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] DetectorKind kind() const noexcept { return kind_; }

 private:
  [[nodiscard]] bool classes_allow(ObjectClass c) const noexcept {
    if (kind_ == DetectorKind::LongRange) return c == ObjectClass::Uav;
    if (c == ObjectClass::Ball) return cfg_.detect_ball;
    if (c == ObjectClass::Balloon) return cfg_.detect_balloons;
    return true;
  }
  ObjectClass random_class() noexcept {
    const double u = rng_.uniform();
    if (cfg_.detect_ball && u < 0.25) return ObjectClass::Ball;
    if (cfg_.detect_balloons && u > 0.65) return ObjectClass::Balloon;
    return ObjectClass::Uav;
  }
  [[nodiscard]] Vec4 clip(const Vec4& b) const noexcept {
    return Vec4(std::clamp(b[0], 0.0, double(cam_.width)), std::clamp(b[1], 0.0, double(cam_.height)),
                std::clamp(b[2], 0.0, double(cam_.width)), std::clamp(b[3], 0.0, double(cam_.height)));
  }

  DetectorConfig cfg_;
  DetectorKind kind_ = DetectorKind::ShortRange;
  CameraIntrinsics cam_;
  Rng rng_;
  double period_ = 1.0 / 22.5, next_frame_ = 0.0, box_sigma_ = 0.0;
  double p_bad_good_ = 0.3, p_good_bad_ = 0.1;
  std::array<bool, kMaxObjects> good_{};
  RingBuffer<DetectionFrame, 8> pending_;
};

}  // namespace flytrap::sim
