#pragma once
// The mission finite state machine as data (the paper's "Mission Control System"): a table of
// transitions (from, event, guard, action, to) and a table of per-state profiles (which detectors
// run, gimbal mode, velocity factor f_v of the paper's T_seg rule, NMPC weight profile). Changing
// the mission means editing a table, not code: `StateMachine` takes any transition table.
//
// Semantics: `dispatch(e, ctx)` scans the table in order and fires the first row whose `from`
// equals the current state, whose `event` equals `e` and whose guard (if any) accepts `ctx`; the
// row's action (if any) runs on `ctx`, then the state changes to `to`. Events with no matching row
// are ignored (returns false). Guards and actions are plain function pointers (no allocation).

#include <array>
#include <cstdint>
#include <span>

#include "flytrap/mission/events.hpp"

namespace flytrap::mission {

/// Which parts of the mission the trial includes.
enum class Task : std::uint8_t { Ball, Balloons, Both };

/// What guards read and actions write: the mission's bookkeeping.
struct FsmContext {
  double time_s = 0.0;             ///< mission time
  double ball_deadline_s = 1e9;    ///< when the ball task's time is up
  Task task = Task::Ball;
  bool catch_feasible = true;      ///< set by guidance: the ball estimate allows a catch attempt
  int attempts = 0;                ///< catch attempts started
  int misses = 0;                  ///< catch attempts ended without a catch
  bool ball_caught = false;
  bool ball_task_done = false;     ///< caught, or its time ran out
  int balloons_left = 0;           ///< balloons still standing (known to the mission)
  int balloons_popped = 0;
  double catch_time_s = -1.0;      ///< time of SUCCESSFUL_CATCH
};

using Guard = bool (*)(const FsmContext&);
using Action = void (*)(FsmContext&);

/// One row of the transition table.
struct Transition {
  State from;
  Event event;
  Guard guard;   ///< nullptr: always
  Action action; ///< nullptr: none
  State to;
};

/// The gimbal's job in a state.
enum class GimbalMode : std::uint8_t { Stowed, SearchUp, TrackTarget, TrackBall, LookDown };
/// NMPC weight set (the paper's "aggressive NMPC weights" when close to the target).
enum class ControlProfile : std::uint8_t { Smooth, Normal, Aggressive };

/// What a state turns on: detectors (interleaved execution policy), gimbal, speed, gains.
struct StateProfile {
  State state;
  bool long_range_detector;
  bool short_range_detector;
  GimbalMode gimbal;
  double velocity_factor;  ///< f_v in the paper's T_seg (1 slow/precise, 4 fast tracking)
  ControlProfile control;
};

// ---- guards and actions of the default mission ---------------------------------------------
namespace guards {
inline bool catch_feasible(const FsmContext& c) { return c.catch_feasible; }
inline bool wants_ball(const FsmContext& c) { return c.task != Task::Balloons; }
inline bool balloons_only(const FsmContext& c) { return c.task == Task::Balloons; }
inline bool balloons_pending(const FsmContext& c) {
  return c.task != Task::Ball && c.balloons_left > 0;
}
inline bool no_balloons_pending(const FsmContext& c) { return !balloons_pending(c); }
/// Guards of BALLOON_POPPED run before its action decrements the count.
inline bool more_balloons(const FsmContext& c) { return c.balloons_left > 1; }
inline bool no_more_balloons(const FsmContext& c) { return c.balloons_left <= 1; }
}  // namespace guards

namespace actions {
inline void start_attempt(FsmContext& c) { ++c.attempts; }
inline void record_miss(FsmContext& c) { ++c.misses; }
inline void record_catch(FsmContext& c) {
  c.ball_caught = true;
  c.ball_task_done = true;
  c.catch_time_s = c.time_s;
}
inline void record_lucky_catch(FsmContext& c) {  // caught while following (counts one attempt)
  ++c.attempts;
  record_catch(c);
}
inline void end_ball_task(FsmContext& c) { c.ball_task_done = true; }
inline void record_pop(FsmContext& c) {
  ++c.balloons_popped;
  if (c.balloons_left > 0) --c.balloons_left;
}
}  // namespace actions

/// The default Challenge 1 mission (see docs/mission.md for the diagram).
inline constexpr std::array<Transition, 39> kDefaultTransitions{{
    {State::START_STATE, Event::START_MISSION, nullptr, nullptr, State::TAKE_OFF},
    {State::TAKE_OFF, Event::TAKE_OFF_DONE, guards::wants_ball, nullptr, State::SEARCH},
    {State::TAKE_OFF, Event::TAKE_OFF_DONE, guards::balloons_only, nullptr, State::SEARCH_BALLOONS},
    // search -> follow
    {State::SEARCH, Event::LONG_RANGE_UAV_DETECTED, nullptr, nullptr, State::FOLLOW_LONG_RANGE},
    {State::SEARCH, Event::SHORT_RANGE_UAV_DETECTED, nullptr, nullptr, State::FOLLOW_SHORT_RANGE},
    {State::FOLLOW_LONG_RANGE, Event::SHORT_RANGE_UAV_DETECTED, nullptr, nullptr,
     State::FOLLOW_SHORT_RANGE},
    {State::FOLLOW_LONG_RANGE, Event::DETECTION_LOST, nullptr, nullptr, State::SEARCH},
    {State::FOLLOW_SHORT_RANGE, Event::DETECTION_LOST, nullptr, nullptr, State::SEARCH},
    // follow -> catch, and the retry loop
    {State::FOLLOW_SHORT_RANGE, Event::BALL_DETECTED, guards::catch_feasible,
     actions::start_attempt, State::CATCH_BALL},
    {State::CATCH_BALL, Event::SUCCESSFUL_CATCH, nullptr, actions::record_catch, State::DELIVER},
    {State::FOLLOW_SHORT_RANGE, Event::SUCCESSFUL_CATCH, nullptr, actions::record_lucky_catch,
     State::DELIVER},
    // the ball can still swing into the cage after a missed pass has lost the track: the laser
    // sees it in whatever state the FSM has reached by then
    {State::FOLLOW_LONG_RANGE, Event::SUCCESSFUL_CATCH, nullptr, actions::record_lucky_catch,
     State::DELIVER},
    {State::SEARCH, Event::SUCCESSFUL_CATCH, nullptr, actions::record_lucky_catch, State::DELIVER},
    {State::CATCH_BALL, Event::CATCH_MISSED, nullptr, actions::record_miss,
     State::FOLLOW_SHORT_RANGE},
    // ball task time up: balloons if pending, else land
    {State::SEARCH, Event::TRIAL_TIME_UP, guards::balloons_pending, actions::end_ball_task,
     State::SEARCH_BALLOONS},
    {State::FOLLOW_LONG_RANGE, Event::TRIAL_TIME_UP, guards::balloons_pending,
     actions::end_ball_task, State::SEARCH_BALLOONS},
    {State::FOLLOW_SHORT_RANGE, Event::TRIAL_TIME_UP, guards::balloons_pending,
     actions::end_ball_task, State::SEARCH_BALLOONS},
    {State::CATCH_BALL, Event::TRIAL_TIME_UP, guards::balloons_pending, actions::end_ball_task,
     State::SEARCH_BALLOONS},
    {State::SEARCH, Event::TRIAL_TIME_UP, nullptr, actions::end_ball_task, State::LAND},
    {State::FOLLOW_LONG_RANGE, Event::TRIAL_TIME_UP, nullptr, actions::end_ball_task, State::LAND},
    {State::FOLLOW_SHORT_RANGE, Event::TRIAL_TIME_UP, nullptr, actions::end_ball_task, State::LAND},
    {State::CATCH_BALL, Event::TRIAL_TIME_UP, nullptr, actions::end_ball_task, State::LAND},
    {State::TAKE_OFF, Event::TRIAL_TIME_UP, nullptr, actions::end_ball_task, State::LAND},
    // deliver
    {State::DELIVER, Event::DELIVERED, guards::balloons_pending, nullptr, State::SEARCH_BALLOONS},
    {State::DELIVER, Event::DELIVERED, nullptr, nullptr, State::LAND},
    {State::DELIVER, Event::TRIAL_TIME_UP, nullptr, nullptr, State::LAND},
    // balloon sub-mission: search, approach, burst
    {State::SEARCH_BALLOONS, Event::BALLOON_DETECTED, nullptr, nullptr, State::APPROACH_BALLOON},
    {State::APPROACH_BALLOON, Event::APPROACH_DONE, nullptr, nullptr, State::BURST_BALLOON},
    {State::APPROACH_BALLOON, Event::BALLOON_LOST, nullptr, nullptr, State::SEARCH_BALLOONS},
    {State::APPROACH_BALLOON, Event::BALLOON_POPPED, guards::more_balloons, actions::record_pop,
     State::SEARCH_BALLOONS},
    {State::APPROACH_BALLOON, Event::BALLOON_POPPED, guards::no_more_balloons, actions::record_pop,
     State::LAND},
    {State::BURST_BALLOON, Event::BALLOON_POPPED, guards::more_balloons, actions::record_pop,
     State::SEARCH_BALLOONS},
    {State::BURST_BALLOON, Event::BALLOON_POPPED, guards::no_more_balloons, actions::record_pop,
     State::LAND},
    {State::BURST_BALLOON, Event::CATCH_MISSED, nullptr, nullptr, State::SEARCH_BALLOONS},
    {State::SEARCH_BALLOONS, Event::ALL_BALLOONS_DONE, nullptr, nullptr, State::LAND},
    {State::SEARCH_BALLOONS, Event::TRIAL_TIME_UP, nullptr, nullptr, State::LAND},
    {State::APPROACH_BALLOON, Event::TRIAL_TIME_UP, nullptr, nullptr, State::LAND},
    {State::BURST_BALLOON, Event::TRIAL_TIME_UP, nullptr, nullptr, State::LAND},
    {State::LAND, Event::LANDED, nullptr, nullptr, State::DONE},
}};

/// The default per-state profiles (the paper: both detectors in SEARCH, the long-range detector
/// off in FOLLOW_SHORT_RANGE and CATCH_BALL; f_v = 1 for search and precise moves, 4 for fast
/// tracking; aggressive NMPC weights close to the target).
inline constexpr std::array<StateProfile, kNumStates> kDefaultProfiles{{
    {State::START_STATE, false, false, GimbalMode::Stowed, 1.0, ControlProfile::Smooth},
    {State::TAKE_OFF, false, false, GimbalMode::SearchUp, 1.0, ControlProfile::Smooth},
    {State::SEARCH, true, true, GimbalMode::SearchUp, 1.0, ControlProfile::Smooth},
    {State::FOLLOW_LONG_RANGE, true, true, GimbalMode::TrackTarget, 4.0, ControlProfile::Normal},
    {State::FOLLOW_SHORT_RANGE, false, true, GimbalMode::TrackTarget, 4.0,
     ControlProfile::Aggressive},
    {State::CATCH_BALL, false, true, GimbalMode::TrackBall, 1.0, ControlProfile::Aggressive},
    {State::DELIVER, false, false, GimbalMode::Stowed, 4.0, ControlProfile::Normal},
    {State::SEARCH_BALLOONS, false, true, GimbalMode::LookDown, 1.0, ControlProfile::Smooth},
    {State::APPROACH_BALLOON, false, true, GimbalMode::LookDown, 1.0, ControlProfile::Normal},
    {State::BURST_BALLOON, false, true, GimbalMode::LookDown, 1.0, ControlProfile::Normal},
    {State::LAND, false, false, GimbalMode::Stowed, 1.0, ControlProfile::Smooth},
    {State::DONE, false, false, GimbalMode::Stowed, 1.0, ControlProfile::Smooth},
}};

/// A table-driven state machine. Holds a view of the table (the table must outlive it).
class StateMachine {
 public:
  explicit StateMachine(std::span<const Transition> table = kDefaultTransitions,
                        std::span<const StateProfile> profiles = kDefaultProfiles,
                        State initial = State::START_STATE) noexcept
      : table_(table), profiles_(profiles), state_(initial), initial_(initial) {}

  /// Fire the first matching row; returns true if the state machine took a transition.
  bool dispatch(Event e, FsmContext& ctx) noexcept {
    for (const Transition& t : table_) {
      if (t.from != state_ || t.event != e) continue;
      if (t.guard != nullptr && !t.guard(ctx)) continue;
      if (t.action != nullptr) t.action(ctx);
      previous_ = state_;
      state_ = t.to;
      ++transitions_;
      return true;
    }
    return false;
  }
  /// True when some row would fire for (state, e) under ctx (without firing it).
  [[nodiscard]] bool would_fire(Event e, const FsmContext& ctx) const noexcept {
    for (const Transition& t : table_)
      if (t.from == state_ && t.event == e && (t.guard == nullptr || t.guard(ctx))) return true;
    return false;
  }

  [[nodiscard]] State state() const noexcept { return state_; }
  [[nodiscard]] State previous() const noexcept { return previous_; }
  [[nodiscard]] int transitions() const noexcept { return transitions_; }
  [[nodiscard]] bool done() const noexcept { return state_ == State::DONE; }
  /// The profile of the current state (a neutral one if the table lacks it).
  [[nodiscard]] StateProfile profile() const noexcept { return profile_of(state_); }
  [[nodiscard]] StateProfile profile_of(State s) const noexcept {
    for (const StateProfile& p : profiles_)
      if (p.state == s) return p;
    return {s, false, false, GimbalMode::Stowed, 1.0, ControlProfile::Normal};
  }
  [[nodiscard]] std::span<const Transition> table() const noexcept { return table_; }
  void reset() noexcept {
    state_ = previous_ = initial_;
    transitions_ = 0;
  }

 private:
  std::span<const Transition> table_;
  std::span<const StateProfile> profiles_;
  State state_;
  State previous_ = State::START_STATE;
  State initial_;
  int transitions_ = 0;
};

}  // namespace flytrap::mission
