#pragma once
// The paper's Interleaved Execution Policy (Feature Extraction System flowchart).
// Counters: NUM_FRAMES (frames received), NUM_CON_DET (consecutive short-range runs with a
// detection), MISSED_FRAMES (consecutive short-range frames without one). Constants: F_t (a
// short-range run every F_t frames while in LONG_RANGE_MODE), D_min, M_max.
//   every frame:  NUM_FRAMES += 1
//   LONG_RANGE_MODE:  run the long-range detector; if NUM_FRAMES mod F_t == 0 also run the
//                     short-range detector: detection ? NUM_CON_DET += 1 : NUM_CON_DET = 0;
//                     NUM_CON_DET == D_min -> SHORT_RANGE_MODE (MISSED_FRAMES = 0)
//   SHORT_RANGE_MODE: run the short-range detector only: detection ? MISSED_FRAMES = 0
//                     : MISSED_FRAMES += 1;  MISSED_FRAMES == M_max -> LONG_RANGE_MODE
//                     (NUM_CON_DET = 0)
// The paper leaves the constants "experimentally defined"; the defaults below are ours. Misses are
// counted consecutively (a detection resets MISSED_FRAMES), our reading of "frames without a
// detection".
//
// Usage, per camera frame:
//   flytrap::perception::InterleavedDetectorPolicy policy;
//   auto plan = policy.begin_frame();
//   if (plan.run_long_range) { ... }   if (plan.run_short_range) { found = ...; }
//   policy.end_frame(found);           // mode() is now the mode for the next frame

#include <stdexcept>

#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/perception/mode.hpp"

namespace flytrap::perception {

struct InterleavedPolicySettings {
  int F_t = 5;    ///< short-range run every F_t frames in LONG_RANGE_MODE
  int D_min = 2;  ///< consecutive short-range detections to enter SHORT_RANGE_MODE
  int M_max = 5;  ///< consecutive missed frames to fall back to LONG_RANGE_MODE
  [[nodiscard]] Result validate() const noexcept {
    return first_error({check_in_range(F_t, 1, 1e6, "F_t"), check_in_range(D_min, 1, 1e6, "D_min"),
                        check_in_range(M_max, 1, 1e6, "M_max")});
  }
};

struct FramePlan {
  long frame = 0;              ///< NUM_FRAMES after the increment
  PerceptionMode mode = PerceptionMode::LongRange;  ///< the mode this frame runs in
  bool run_long_range = false;
  bool run_short_range = false;
};

class InterleavedDetectorPolicy {
 public:
  explicit InterleavedDetectorPolicy(const InterleavedPolicySettings& s = {}) : s_(s) {
    if (Result r = s_.validate(); !r) throw std::invalid_argument(r.message.c_str());
  }

  /// Start a frame: which detectors run.
  FramePlan begin_frame() noexcept {
    ++num_frames_;
    plan_.frame = num_frames_;
    plan_.mode = mode_;
    plan_.run_long_range = mode_ == PerceptionMode::LongRange;
    plan_.run_short_range = mode_ == PerceptionMode::ShortRange || (num_frames_ % s_.F_t == 0);
    open_ = true;
    return plan_;
  }

  /// Finish the frame with the short-range detector's outcome (ignored when it did not run).
  /// NotReady when called without begin_frame().
  Result end_frame(bool short_range_detected) noexcept {
    if (!open_) return Result::error(Status::NotReady, "end_frame without begin_frame");
    open_ = false;
    if (!plan_.run_short_range) return Result::success();
    if (mode_ == PerceptionMode::LongRange) {
      num_con_det_ = short_range_detected ? num_con_det_ + 1 : 0;
      if (num_con_det_ >= s_.D_min) {
        mode_ = PerceptionMode::ShortRange;
        missed_frames_ = 0;
      }
    } else {
      missed_frames_ = short_range_detected ? 0 : missed_frames_ + 1;
      if (missed_frames_ >= s_.M_max) {
        mode_ = PerceptionMode::LongRange;
        num_con_det_ = 0;
      }
    }
    return Result::success();
  }

  [[nodiscard]] PerceptionMode mode() const noexcept { return mode_; }
  [[nodiscard]] long num_frames() const noexcept { return num_frames_; }
  [[nodiscard]] int num_con_det() const noexcept { return num_con_det_; }
  [[nodiscard]] int missed_frames() const noexcept { return missed_frames_; }
  [[nodiscard]] const InterleavedPolicySettings& settings() const noexcept { return s_; }
  void reset() noexcept {
    mode_ = PerceptionMode::LongRange;
    num_frames_ = 0;
    num_con_det_ = missed_frames_ = 0;
    open_ = false;
  }

 private:
  InterleavedPolicySettings s_;
  PerceptionMode mode_ = PerceptionMode::LongRange;
  long num_frames_ = 0;
  int num_con_det_ = 0, missed_frames_ = 0;
  bool open_ = false;
  FramePlan plan_;
};

}  // namespace flytrap::perception
