#pragma once
// Mission states and events (the paper's "Mission Control System", Table of FSM events), and the
// k-of-n frame counters that turn per-frame detector outputs into events.
//
//   LONG_RANGE_UAV_DETECTED  : 3 detections in the last 5 long-range frames
//   SHORT_RANGE_UAV_DETECTED : 2 detections in the last 4 short-range frames
//   BALL_DETECTED            : the short-range detector reports the ball (k of n, default 2 of 4)
//   DETECTION_LOST           : 5 consecutive frames without a detection of the followed object
//   SUCCESSFUL_CATCH         : the upward laser inside the gripper sees the ball
//
// Everything here is a plain value type, fixed size, allocation-free.

#include <array>
#include <cstdint>
#include <string_view>
#include <tuple>

#include "flytrap/core/status.hpp"

namespace flytrap::mission {

/// The paper's FSM states, plus deliver and the balloon sub-mission (the paper's other task).
enum class State : std::uint8_t {
  START_STATE,         ///< landed; sensors and cameras initialised
  TAKE_OFF,            ///< climb to the search altitude (the paper folds this into START_STATE)
  SEARCH,              ///< slow semi-ellipse near the long border, low altitude, camera 10 deg up
  FOLLOW_LONG_RANGE,   ///< 5 m towards each long-range detection in x-y, low constant altitude
  FOLLOW_SHORT_RANGE,  ///< towards the detection keeping a set distance, slow-down under 6 m
  CATCH_BALL,          ///< gripper onto the predicted ball from below, CHOMP around the target
  DELIVER,             ///< carry the ball to the delivery zone
  SEARCH_BALLOONS,     ///< balloon sub-mission: sweep the arena low, short-range detector on
  APPROACH_BALLOON,    ///< fly to a stand-off point in front of the detected balloon
  BURST_BALLOON,       ///< push the needle plates through the balloon
  LAND,                ///< land at a given position; the mission ends
  DONE,                ///< landed (terminal)
};
inline constexpr int kNumStates = 12;

/// Events (the paper's table, plus the internal ones the FSM needs to close its loops).
enum class Event : std::uint8_t {
  START_MISSION,
  TAKE_OFF_DONE,
  LONG_RANGE_UAV_DETECTED,
  SHORT_RANGE_UAV_DETECTED,
  BALL_DETECTED,
  DETECTION_LOST,
  SUCCESSFUL_CATCH,
  CATCH_MISSED,       ///< the catch plan ended (ball passed the gripper) without a catch
  DELIVERED,          ///< the vehicle is over the delivery zone with the ball
  TRIAL_TIME_UP,      ///< the trial (or task) time ran out
  BALLOON_DETECTED,
  BALLOON_LOST,
  BALLOON_POPPED,
  APPROACH_DONE,      ///< the balloon stand-off point is reached
  ALL_BALLOONS_DONE,  ///< no balloon left (or balloon time up)
  LANDED,
};
inline constexpr int kNumEvents = 16;

constexpr std::string_view to_string(State s) noexcept {
  switch (s) {
    case State::START_STATE: return "START_STATE";
    case State::TAKE_OFF: return "TAKE_OFF";
    case State::SEARCH: return "SEARCH";
    case State::FOLLOW_LONG_RANGE: return "FOLLOW_LONG_RANGE";
    case State::FOLLOW_SHORT_RANGE: return "FOLLOW_SHORT_RANGE";
    case State::CATCH_BALL: return "CATCH_BALL";
    case State::DELIVER: return "DELIVER";
    case State::SEARCH_BALLOONS: return "SEARCH_BALLOONS";
    case State::APPROACH_BALLOON: return "APPROACH_BALLOON";
    case State::BURST_BALLOON: return "BURST_BALLOON";
    case State::LAND: return "LAND";
    case State::DONE: return "DONE";
  }
  return "UNKNOWN";
}

constexpr std::string_view to_string(Event e) noexcept {
  switch (e) {
    case Event::START_MISSION: return "START_MISSION";
    case Event::TAKE_OFF_DONE: return "TAKE_OFF_DONE";
    case Event::LONG_RANGE_UAV_DETECTED: return "LONG_RANGE_UAV_DETECTED";
    case Event::SHORT_RANGE_UAV_DETECTED: return "SHORT_RANGE_UAV_DETECTED";
    case Event::BALL_DETECTED: return "BALL_DETECTED";
    case Event::DETECTION_LOST: return "DETECTION_LOST";
    case Event::SUCCESSFUL_CATCH: return "SUCCESSFUL_CATCH";
    case Event::CATCH_MISSED: return "CATCH_MISSED";
    case Event::DELIVERED: return "DELIVERED";
    case Event::TRIAL_TIME_UP: return "TRIAL_TIME_UP";
    case Event::BALLOON_DETECTED: return "BALLOON_DETECTED";
    case Event::BALLOON_LOST: return "BALLOON_LOST";
    case Event::BALLOON_POPPED: return "BALLOON_POPPED";
    case Event::APPROACH_DONE: return "APPROACH_DONE";
    case Event::ALL_BALLOONS_DONE: return "ALL_BALLOONS_DONE";
    case Event::LANDED: return "LANDED";
  }
  return "UNKNOWN";
}

/// "k detections in the last n frames" (n <= 32). `push(hit)` records one processed frame and
/// returns true on the frame where the window first reaches k hits (a rising edge), so one burst
/// of detections raises one event. `satisfied()` is the level.
class KOfNCounter {
 public:
  constexpr KOfNCounter() noexcept = default;
  constexpr KOfNCounter(int k, int n) noexcept : k_(k), n_(n < 1 ? 1 : (n > 32 ? 32 : n)) {}

  constexpr bool push(bool hit) noexcept {
    const bool before = satisfied();
    bits_ = ((bits_ << 1) | (hit ? 1u : 0u)) & mask();
    if (frames_ < n_) ++frames_;
    return !before && satisfied();
  }
  [[nodiscard]] constexpr int hits() const noexcept { return __builtin_popcount(bits_); }
  [[nodiscard]] constexpr bool satisfied() const noexcept { return hits() >= k_; }
  [[nodiscard]] constexpr int k() const noexcept { return k_; }
  [[nodiscard]] constexpr int n() const noexcept { return n_; }
  constexpr void reset() noexcept { bits_ = 0; frames_ = 0; }

 private:
  [[nodiscard]] constexpr std::uint32_t mask() const noexcept {
    return n_ >= 32 ? 0xffffffffu : ((1u << n_) - 1u);
  }
  int k_ = 1;
  int n_ = 1;
  int frames_ = 0;
  std::uint32_t bits_ = 0;
};

/// "m consecutive frames without a detection". `push(hit)` returns true on the frame where the
/// run of misses reaches m (once per run).
class MissCounter {
 public:
  constexpr MissCounter() noexcept = default;
  constexpr explicit MissCounter(int m) noexcept : m_(m < 1 ? 1 : m) {}
  constexpr bool push(bool hit) noexcept {
    if (hit) {
      misses_ = 0;
      return false;
    }
    ++misses_;
    return misses_ == m_;
  }
  [[nodiscard]] constexpr int misses() const noexcept { return misses_; }
  [[nodiscard]] constexpr bool lost() const noexcept { return misses_ >= m_; }
  constexpr void reset() noexcept { misses_ = 0; }

 private:
  int m_ = 5;
  int misses_ = 0;
};

/// The counters' sizes (the paper's table).
struct EventSettings {
  int long_range_k = 3, long_range_n = 5;    ///< LONG_RANGE_UAV_DETECTED
  int short_range_k = 2, short_range_n = 4;  ///< SHORT_RANGE_UAV_DETECTED
  int ball_k = 2, ball_n = 4;                ///< BALL_DETECTED
  int lost_frames = 5;                       ///< DETECTION_LOST
  int balloon_k = 2, balloon_n = 4;          ///< BALLOON_DETECTED

  /// Every window 1 <= k <= n <= 32 frames (KOfNCounter's bit window), lost_frames in [1, 1000].
  [[nodiscard]] Result validate() const {
    const std::array<std::tuple<int, int, const char*>, 4> windows{
        {{long_range_k, long_range_n, "long_range"}, {short_range_k, short_range_n, "short_range"},
         {ball_k, ball_n, "ball"}, {balloon_k, balloon_n, "balloon"}}};
    for (const auto& [k, n, name] : windows)
      if (!(k >= 1 && k <= n && n <= 32))
        return Result::error(Status::InvalidInput, "%s_k = %d, %s_n = %d: need 1 <= k <= n <= 32", name, k, name, n);
    if (!(lost_frames >= 1 && lost_frames <= 1000))
      return Result::error(Status::InvalidInput, "lost_frames = %d outside [1, 1000]", lost_frames);
    return Result::success();
  }
};

/// Which detector processed a frame and what it found (the mission's view of one frame).
struct FrameResult {
  enum class Detector : std::uint8_t { LongRange, ShortRange } detector = Detector::LongRange;
  bool uav = false;      ///< the target UAV was detected
  bool ball = false;     ///< the ball was detected (short range only)
  bool balloon = false;  ///< a balloon was detected (short range only)
};

/// Up to 4 events raised by one frame.
struct EventBatch {
  std::array<Event, 4> events{};
  int count = 0;
  constexpr void add(Event e) noexcept {
    if (count < 4) events[static_cast<std::size_t>(count++)] = e;
  }
  [[nodiscard]] constexpr bool contains(Event e) const noexcept {
    for (int i = 0; i < count; ++i)
      if (events[static_cast<std::size_t>(i)] == e) return true;
    return false;
  }
};

/// Turns detector frames into FSM events with the k-of-n counters. DETECTION_LOST counts the
/// frames of the detector that is tracking (`set_tracking`: the long-range one while following at
/// long range, the short-range one otherwise) without the target UAV (or the ball) being seen:
/// the short-range detector cannot see a target 40 m away, so its empty frames must not end a
/// long-range follow.
class EventGenerator {
 public:
  explicit EventGenerator(const EventSettings& s = {}) noexcept
      : settings_(s),
        long_(s.long_range_k, s.long_range_n),
        short_(s.short_range_k, s.short_range_n),
        ball_(s.ball_k, s.ball_n),
        balloon_(s.balloon_k, s.balloon_n),
        lost_long_(s.lost_frames),
        lost_short_(s.lost_frames),
        balloon_lost_(s.lost_frames) {}

  /// Which detector's empty frames raise DETECTION_LOST.
  void set_tracking(FrameResult::Detector d) noexcept {
    if (d != tracking_) {
      tracking_ = d;
      lost_long_.reset();
      lost_short_.reset();
    }
  }
  [[nodiscard]] FrameResult::Detector tracking() const noexcept { return tracking_; }

  /// One processed frame -> the events it raises.
  EventBatch push(const FrameResult& f) noexcept {
    EventBatch out;
    const bool seen = f.uav || f.ball;
    bool lost = false;
    if (f.detector == FrameResult::Detector::LongRange) {
      if (long_.push(f.uav)) out.add(Event::LONG_RANGE_UAV_DETECTED);
      lost = lost_long_.push(seen) && tracking_ == FrameResult::Detector::LongRange;
    } else {
      lost = lost_short_.push(seen) && tracking_ == FrameResult::Detector::ShortRange;
      if (short_.push(f.uav || f.ball)) out.add(Event::SHORT_RANGE_UAV_DETECTED);
      if (ball_.push(f.ball)) out.add(Event::BALL_DETECTED);
      if (balloon_.push(f.balloon)) out.add(Event::BALLOON_DETECTED);
      if (balloon_lost_.push(f.balloon)) out.add(Event::BALLOON_LOST);
    }
    if (lost) out.add(Event::DETECTION_LOST);
    return out;
  }
  /// Level queries (used by guards).
  [[nodiscard]] bool long_range_locked() const noexcept { return long_.satisfied(); }
  [[nodiscard]] bool short_range_locked() const noexcept { return short_.satisfied(); }
  [[nodiscard]] bool ball_locked() const noexcept { return ball_.satisfied(); }
  [[nodiscard]] bool target_lost() const noexcept {
    return tracking_ == FrameResult::Detector::LongRange ? lost_long_.lost() : lost_short_.lost();
  }
  void reset() noexcept {
    long_.reset();
    short_.reset();
    ball_.reset();
    balloon_.reset();
    lost_long_.reset();
    lost_short_.reset();
    balloon_lost_.reset();
  }
  [[nodiscard]] const EventSettings& settings() const noexcept { return settings_; }

 private:
  EventSettings settings_;
  KOfNCounter long_, short_, ball_, balloon_;
  MissCounter lost_long_, lost_short_, balloon_lost_;
  FrameResult::Detector tracking_ = FrameResult::Detector::ShortRange;
};

}  // namespace flytrap::mission
