// FSM, counters, search pattern and guidance: walked event by event (no simulator needed).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "flytrap/mission/events.hpp"
#include "flytrap/mission/fsm.hpp"
#include "flytrap/mission/guidance.hpp"
#include "flytrap/mission/reference.hpp"
#include "flytrap/mission/search_pattern.hpp"
#include "flytrap/sim/scenario.hpp"

using namespace flytrap::mission;
using flytrap::Result;
using flytrap::Status;

TEST(KOfN, ThreeOfFiveRisesOnceOnTheThirdHit) {
  KOfNCounter c(3, 5);
  EXPECT_FALSE(c.push(true));
  EXPECT_FALSE(c.push(false));
  EXPECT_FALSE(c.push(true));
  EXPECT_TRUE(c.push(true));   // 3 hits in the last 4 frames
  EXPECT_FALSE(c.push(true));  // still satisfied: no new edge
  EXPECT_TRUE(c.satisfied());
  // the window slides: 5 misses clear it
  for (int i = 0; i < 5; ++i) c.push(false);
  EXPECT_FALSE(c.satisfied());
  EXPECT_EQ(c.hits(), 0);
}

TEST(KOfN, HitsOutsideTheWindowDoNotCount) {
  KOfNCounter c(2, 4);
  EXPECT_FALSE(c.push(true));
  EXPECT_FALSE(c.push(false));
  EXPECT_FALSE(c.push(false));
  EXPECT_FALSE(c.push(false));
  EXPECT_FALSE(c.push(true));  // the first hit left the 4-frame window
  EXPECT_TRUE(c.push(true));
}

TEST(MissCounterTest, FiveConsecutiveMissesFireOnce) {
  MissCounter m(5);
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(m.push(false));
  EXPECT_TRUE(m.push(false));
  EXPECT_FALSE(m.push(false));  // once per run
  EXPECT_FALSE(m.push(true));
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(m.push(false));
  EXPECT_TRUE(m.push(false));
}

TEST(EventGeneratorTest, PaperThresholds) {
  EventGenerator g;
  using D = FrameResult::Detector;
  // long range: 3 of 5
  EXPECT_EQ(g.push({D::LongRange, true, false, false}).count, 0);
  EXPECT_EQ(g.push({D::LongRange, false, false, false}).count, 0);
  auto b = g.push({D::LongRange, true, false, false});
  EXPECT_FALSE(b.contains(Event::LONG_RANGE_UAV_DETECTED));
  b = g.push({D::LongRange, true, false, false});
  EXPECT_TRUE(b.contains(Event::LONG_RANGE_UAV_DETECTED));
  // short range: 2 of 4, ball 2 of 4
  b = g.push({D::ShortRange, true, false, false});
  EXPECT_FALSE(b.contains(Event::SHORT_RANGE_UAV_DETECTED));
  b = g.push({D::ShortRange, true, true, false});
  EXPECT_TRUE(b.contains(Event::SHORT_RANGE_UAV_DETECTED));
  EXPECT_FALSE(b.contains(Event::BALL_DETECTED));
  b = g.push({D::ShortRange, false, true, false});
  EXPECT_TRUE(b.contains(Event::BALL_DETECTED));
  // lost: 5 frames of the tracking detector without uav or ball
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(g.push({D::ShortRange, false, false, false}).contains(Event::DETECTION_LOST));
  EXPECT_FALSE(g.push({D::LongRange, false, false, false}).contains(Event::DETECTION_LOST));
  EXPECT_TRUE(g.push({D::ShortRange, false, false, false}).contains(Event::DETECTION_LOST));
  // while following at long range, empty short-range frames do not count
  g.set_tracking(D::LongRange);
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(g.push({D::ShortRange, false, false, false}).contains(Event::DETECTION_LOST));
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(g.push({D::LongRange, false, false, false}).contains(Event::DETECTION_LOST));
  EXPECT_TRUE(g.push({D::LongRange, false, false, false}).contains(Event::DETECTION_LOST));
}

namespace {
struct Walk {
  StateMachine fsm;
  FsmContext ctx;
  State fire(Event e) {
    fsm.dispatch(e, ctx);
    return fsm.state();
  }
};
}  // namespace

TEST(Fsm, BallMissionWalkedEventByEvent) {
  Walk w;
  EXPECT_EQ(w.fsm.state(), State::START_STATE);
  EXPECT_EQ(w.fire(Event::BALL_DETECTED), State::START_STATE);  // ignored
  EXPECT_EQ(w.fire(Event::START_MISSION), State::TAKE_OFF);
  EXPECT_EQ(w.fire(Event::TAKE_OFF_DONE), State::SEARCH);
  EXPECT_EQ(w.fire(Event::LONG_RANGE_UAV_DETECTED), State::FOLLOW_LONG_RANGE);
  EXPECT_EQ(w.fire(Event::DETECTION_LOST), State::SEARCH);
  EXPECT_EQ(w.fire(Event::LONG_RANGE_UAV_DETECTED), State::FOLLOW_LONG_RANGE);
  EXPECT_EQ(w.fire(Event::SHORT_RANGE_UAV_DETECTED), State::FOLLOW_SHORT_RANGE);
  // catch guard
  w.ctx.catch_feasible = false;
  EXPECT_EQ(w.fire(Event::BALL_DETECTED), State::FOLLOW_SHORT_RANGE);
  EXPECT_EQ(w.ctx.attempts, 0);
  w.ctx.catch_feasible = true;
  EXPECT_EQ(w.fire(Event::BALL_DETECTED), State::CATCH_BALL);
  EXPECT_EQ(w.ctx.attempts, 1);
  // the ball leaves the FOV: CATCH_BALL keeps flying its plan
  EXPECT_EQ(w.fire(Event::DETECTION_LOST), State::CATCH_BALL);
  // miss and retry
  EXPECT_EQ(w.fire(Event::CATCH_MISSED), State::FOLLOW_SHORT_RANGE);
  EXPECT_EQ(w.ctx.misses, 1);
  EXPECT_EQ(w.fire(Event::BALL_DETECTED), State::CATCH_BALL);
  EXPECT_EQ(w.ctx.attempts, 2);
  w.ctx.time_s = 42.0;
  EXPECT_EQ(w.fire(Event::SUCCESSFUL_CATCH), State::DELIVER);
  EXPECT_TRUE(w.ctx.ball_caught);
  EXPECT_DOUBLE_EQ(w.ctx.catch_time_s, 42.0);
  EXPECT_EQ(w.fire(Event::DELIVERED), State::LAND);
  EXPECT_EQ(w.fire(Event::LANDED), State::DONE);
  EXPECT_TRUE(w.fsm.done());
}

TEST(Fsm, ShortRangeLockFromSearchAndTimeUp) {
  Walk w;
  w.fire(Event::START_MISSION);
  w.fire(Event::TAKE_OFF_DONE);
  EXPECT_EQ(w.fire(Event::SHORT_RANGE_UAV_DETECTED), State::FOLLOW_SHORT_RANGE);
  EXPECT_EQ(w.fire(Event::DETECTION_LOST), State::SEARCH);
  EXPECT_EQ(w.fire(Event::TRIAL_TIME_UP), State::LAND);
  EXPECT_TRUE(w.ctx.ball_task_done);
  EXPECT_FALSE(w.ctx.ball_caught);
}

TEST(Fsm, BothTasksGoToBalloonsAfterTheBall) {
  Walk w;
  w.ctx.task = Task::Both;
  w.ctx.balloons_left = 2;
  w.fire(Event::START_MISSION);
  EXPECT_EQ(w.fire(Event::TAKE_OFF_DONE), State::SEARCH);
  EXPECT_EQ(w.fire(Event::TRIAL_TIME_UP), State::SEARCH_BALLOONS);
  EXPECT_EQ(w.fire(Event::BALLOON_DETECTED), State::APPROACH_BALLOON);
  EXPECT_EQ(w.fire(Event::BALLOON_LOST), State::SEARCH_BALLOONS);
  EXPECT_EQ(w.fire(Event::BALLOON_DETECTED), State::APPROACH_BALLOON);
  EXPECT_EQ(w.fire(Event::APPROACH_DONE), State::BURST_BALLOON);
  EXPECT_EQ(w.fire(Event::BALLOON_POPPED), State::SEARCH_BALLOONS);
  EXPECT_EQ(w.ctx.balloons_left, 1);
  EXPECT_EQ(w.fire(Event::BALLOON_DETECTED), State::APPROACH_BALLOON);
  EXPECT_EQ(w.fire(Event::APPROACH_DONE), State::BURST_BALLOON);
  EXPECT_EQ(w.fire(Event::BALLOON_POPPED), State::LAND);
  EXPECT_EQ(w.ctx.balloons_popped, 2);
}

TEST(Fsm, BalloonsOnlyAndMissedBurst) {
  Walk w;
  w.ctx.task = Task::Balloons;
  w.ctx.balloons_left = 3;
  w.fire(Event::START_MISSION);
  EXPECT_EQ(w.fire(Event::TAKE_OFF_DONE), State::SEARCH_BALLOONS);
  w.fire(Event::BALLOON_DETECTED);
  w.fire(Event::APPROACH_DONE);
  EXPECT_EQ(w.fire(Event::CATCH_MISSED), State::SEARCH_BALLOONS);  // the pass ended: search again
  EXPECT_EQ(w.fire(Event::ALL_BALLOONS_DONE), State::LAND);
}

TEST(Fsm, DeliverThenBalloonsWhenBothTasks) {
  Walk w;
  w.ctx.task = Task::Both;
  w.ctx.balloons_left = 1;
  w.fire(Event::START_MISSION);
  w.fire(Event::TAKE_OFF_DONE);
  w.fire(Event::SHORT_RANGE_UAV_DETECTED);
  EXPECT_EQ(w.fire(Event::SUCCESSFUL_CATCH), State::DELIVER);  // caught while following
  EXPECT_EQ(w.ctx.attempts, 1);
  EXPECT_EQ(w.fire(Event::DELIVERED), State::SEARCH_BALLOONS);
}

TEST(Fsm, ACatchAfterTheTrackIsLostStillDelivers) {
  // After a missed pass the FSM can be in FOLLOW_LONG_RANGE or SEARCH when the swinging ball
  // enters the cage (seed 48, 6 m/s, moderate wind: caught in SEARCH 0.4 s after the pass; the
  // event was ignored and the vehicle hunted a ball it held until the time was up).
  for (const bool long_range : {false, true}) {
    Walk w;
    w.fire(Event::START_MISSION);
    w.fire(Event::TAKE_OFF_DONE);
    if (long_range) ASSERT_EQ(w.fire(Event::LONG_RANGE_UAV_DETECTED), State::FOLLOW_LONG_RANGE);
    w.ctx.time_s = 47.1;
    EXPECT_EQ(w.fire(Event::SUCCESSFUL_CATCH), State::DELIVER) << long_range;
    EXPECT_TRUE(w.ctx.ball_caught);
    EXPECT_DOUBLE_EQ(w.ctx.catch_time_s, 47.1);
    EXPECT_EQ(w.ctx.attempts, 1);  // counted as an attempt, as a catch in FOLLOW_SHORT_RANGE
  }
}

TEST(Fsm, EveryRowIsReachableAndEveryStateHasAProfile) {
  // each row's source state is the target of some row (or the initial state)
  for (const Transition& t : kDefaultTransitions) {
    bool reachable = t.from == State::START_STATE;
    for (const Transition& u : kDefaultTransitions) reachable = reachable || u.to == t.from;
    EXPECT_TRUE(reachable) << to_string(t.from);
  }
  StateMachine fsm;
  for (int i = 0; i < kNumStates; ++i) {
    EXPECT_EQ(fsm.profile_of(static_cast<State>(i)).state, static_cast<State>(i));
    EXPECT_NE(to_string(static_cast<State>(i)), "UNKNOWN");
  }
  for (int i = 0; i < kNumEvents; ++i) EXPECT_NE(to_string(static_cast<Event>(i)), "UNKNOWN");
  // the paper's detector policy
  EXPECT_TRUE(fsm.profile_of(State::SEARCH).long_range_detector);
  EXPECT_TRUE(fsm.profile_of(State::SEARCH).short_range_detector);
  EXPECT_FALSE(fsm.profile_of(State::FOLLOW_SHORT_RANGE).long_range_detector);
  EXPECT_FALSE(fsm.profile_of(State::CATCH_BALL).long_range_detector);
  EXPECT_EQ(fsm.profile_of(State::FOLLOW_SHORT_RANGE).control, ControlProfile::Aggressive);
}

TEST(Fsm, CustomTableIsData) {
  // a two-state mission: the same engine, a different table
  static constexpr std::array<Transition, 2> table{{
      {State::START_STATE, Event::START_MISSION, nullptr, nullptr, State::SEARCH},
      {State::SEARCH, Event::TRIAL_TIME_UP, nullptr, actions::end_ball_task, State::DONE},
  }};
  StateMachine fsm(table);
  FsmContext ctx;
  EXPECT_FALSE(fsm.dispatch(Event::TAKE_OFF_DONE, ctx));
  EXPECT_TRUE(fsm.dispatch(Event::START_MISSION, ctx));
  EXPECT_TRUE(fsm.would_fire(Event::TRIAL_TIME_UP, ctx));
  EXPECT_TRUE(fsm.dispatch(Event::TRIAL_TIME_UP, ctx));
  EXPECT_TRUE(fsm.done());
  EXPECT_TRUE(ctx.ball_task_done);
}

TEST(Search, SemiEllipseNearTheLongBorderAtLowAltitude) {
  Arena arena;
  arena.min = {0, 0, 0};
  arena.max = {100, 40, 20};
  SearchSettings s;
  SearchPattern sp(arena, s);
  ASSERT_TRUE(sp.validate().ok());
  const double period = 2 * sp.half_perimeter() / s.speed;
  double max_speed = 0;
  for (double t = 0; t < period; t += 0.5) {
    Eigen::Vector3d p, v;
    sp.sample(t, p, v);
    EXPECT_TRUE(arena.contains(p, 1.0));
    EXPECT_NEAR(p.z(), s.altitude, 1e-12);
    EXPECT_LE(p.y(), s.border_margin + s.semi_axis_inward + 1e-9);  // near the y = 0 border
    EXPECT_GE(p.y(), s.border_margin - 1e-9);
    max_speed = std::max(max_speed, v.norm());
    // velocity is the derivative of position
    Eigen::Vector3d p2, v2;
    sp.sample(t + 1e-5, p2, v2);
    if (std::fmod(t, period / 2) > 0.1 && std::fmod(t, period / 2) < period / 2 - 0.1) {
      EXPECT_LT((p2 - p - v * 1e-5).norm(), 1e-6);
    }
  }
  EXPECT_LT(max_speed, 1.6 * s.speed);  // slow
  EXPECT_NEAR(sp.camera_pitch_up_rad(), 10.0 * M_PI / 180.0, 1e-12);
  SearchSettings bad;
  bad.speed = -1;
  EXPECT_FALSE(SearchPattern(arena, bad).validate().ok());
}

namespace {
struct GuidanceRig {  // the guidance with default (or the given) settings over the default arena
  explicit GuidanceRig(GuidanceSettings s = {}) : gs(s) {}
  Arena arena;
  SearchPattern sp{arena, {}};
  GuidanceSettings gs;
  ChaseStrategy chase;
  Guidance g{gs, sp, chase};
};
}  // namespace

TEST(GuidanceTest, FollowLongRangeStepsFiveMetresInXY) {
  GuidanceRig rig;
  const GuidanceSettings& gs = rig.gs;
  const Guidance& g = rig.g;
  GuidanceInput in;
  in.position = {0, 0, 3};
  const Goal goal = g.follow_long_range(in, Eigen::Vector3d(30, 40, 12));
  EXPECT_NEAR((goal.position - in.position).head<2>().norm(), 5.0, 1e-9);
  EXPECT_NEAR(goal.position.x(), 3.0, 1e-9);
  EXPECT_NEAR(goal.position.y(), 4.0, 1e-9);
  EXPECT_NEAR(goal.position.z(), gs.follow_altitude, 1e-12);
  EXPECT_NEAR(goal.max_speed, 4.0 / 6.5 * 15.0, 1e-9);  // the paper's f_v = 4 of f_maxv = 6.5
}

TEST(GuidanceTest, SearchFliesTowardsATrustedPredictionOfTheLostTarget) {
  GuidanceRig rig;
  GuidanceInput in;
  in.position = {20, 10, 3};
  // no prediction: the search pattern, whatever the vehicle's position
  const Goal pattern = rig.g.search(in, 12.0);
  Eigen::Vector3d p, v;
  rig.sp.sample(12.0, p, v);
  EXPECT_LT((pattern.position - p).norm(), 1e-12);
  // a prediction: 5 m towards it in x-y at the follow altitude, the nose towards it
  in.target_prediction = {50, 50, 12};
  const Goal g = rig.g.search(in, 12.0);
  EXPECT_NEAR(g.position.x(), 23.0, 1e-9);
  EXPECT_NEAR(g.position.y(), 14.0, 1e-9);
  EXPECT_NEAR(g.position.z(), rig.gs.follow_altitude, 1e-12);
  EXPECT_NEAR(g.yaw, std::atan2(40.0, 30.0), 1e-12);
  // a non-finite prediction is none
  in.target_prediction.z() = NAN;
  EXPECT_LT((rig.g.search(in, 12.0).position - p).norm(), 1e-12);
  GuidanceSettings bad;
  bad.reacquire_max_age = -1;
  EXPECT_FALSE(bad.validate().ok());
}

TEST(GuidanceTest, FollowShortRangeKeepsStandoffBehindAndBelow) {
  GuidanceRig rig;
  const GuidanceSettings& gs = rig.gs;
  const Guidance& g = rig.g;
  GuidanceInput in;
  in.position = {0, 0, 5};
  in.target.valid = true;
  in.target.position = {20, 0, 12};
  in.target.velocity = {6, 0, 0};
  const Goal goal = g.follow_short_range(in);
  const Eigen::Vector3d ball = in.target.position - Eigen::Vector3d(0, 0, gs.tether_length);
  const Eigen::Vector3d grip = goal.position + Eigen::Vector3d(0, 0, gs.gripper_height);
  EXPECT_NEAR(ball.x() - grip.x(), gs.standoff, 1e-9);       // behind along the motion
  EXPECT_NEAR(ball.z() - grip.z(), gs.below_ball, 1e-9);     // below
  EXPECT_TRUE(goal.velocity.isApprox(in.target.velocity));  // matched velocity
  EXPECT_GT(goal.max_speed, 6.0 + 2.9);                      // far: fast
  in.position = {17, 0, 10};                                 // 3 m away: slow-down
  EXPECT_NEAR(g.follow_short_range(in).max_speed, 6.0 + gs.closing_speed_near, 1e-9);
}

TEST(GuidanceTest, FollowShortRangeFeedsForwardNoVerticalAccelerationAndHoldsWhenBothTracksAreLost) {
  GuidanceSettings hold_settings;
  hold_settings.lost_sink_speed = 0.0;  // hold the altitude when both tracks are lost
  const GuidanceRig rig(hold_settings);
  GuidanceInput in;
  in.position = {10, 0, 8};
  in.velocity = {7, 1, 0.5};
  in.target.valid = true;
  in.target.position = {20, 0, 12};
  in.target.velocity = {6, 0, 0};
  // the estimate's vertical acceleration is its noisiest component (after a missed pass it lifted
  // the vertical reference into the target's body): only the horizontal part is fed forward
  in.target.acceleration = {1.0, -2.0, 4.0};
  const Goal goal = rig.g.follow_short_range(in);
  EXPECT_EQ(goal.acceleration, Eigen::Vector3d(1.0, -2.0, 0.0));
  // both tracks invalid: an invalid track's position (here 6 m above) is no goal; hold the
  // altitude and coast on horizontally
  in.target.valid = false;
  in.target.position = {12, 0, 14};
  const Goal hold = rig.g.follow_short_range(in);
  EXPECT_EQ(hold.position, in.position);
  EXPECT_EQ(hold.velocity, Eigen::Vector3d(7, 1, 0));
  EXPECT_EQ(hold.acceleration, Eigen::Vector3d::Zero());
  EXPECT_GE(hold.max_speed, in.velocity.norm());
}

TEST(GuidanceTest, FollowShortRangeSinksWhenBothTracksAreLost) {
  // Chase 8 m/s light seed 342 (fifteenth session): both tracks lost for 2.6 s right under a
  // target descending at 0.8-1.5 m/s; the vehicle held its altitude and the target came down
  // onto it. With lost_sink_speed the follow pose sinks at that rate towards follow_floor().
  GuidanceSettings gs;
  gs.lost_sink_speed = 1.5;
  gs.lost_sink_clearance = 1e3;  // all the way to the floor (the clearance: the next test)
  const GuidanceRig rig(gs);
  GuidanceInput in;
  in.position = {30, 20, 9.0};
  in.velocity = {6, 1, 0.8};  // still climbing out of a missed pass
  in.target.valid = false;
  in.target.started = true;
  in.target.position = {31, 20, 14.0};
  in.target.age_s = 0.6;  // lost a moment ago
  in.ball.valid = false;
  const Goal lost = rig.g.follow_short_range(in);
  EXPECT_DOUBLE_EQ(lost.position.z(), gs.follow_floor());
  EXPECT_EQ(lost.position.head<2>(), in.position.head<2>());
  EXPECT_EQ(lost.velocity, Eigen::Vector3d(6, 1, 0));  // coasts on horizontally
  EXPECT_DOUBLE_EQ(lost.max_vertical_speed, 1.5);
  // fly it (the vehicle on its reference, the goal rebuilt every tick from where it is): it
  // sinks at no more than the set rate, 1.5 m/s less the ramp in the first 2 s, and stops at
  // the floor, not under it
  ReferenceGenerator r;
  r.reset(0.0, in.position, in.velocity, 0.0);
  double fastest_sink = 0.0, lowest = in.position.z();
  double z_after_2s = 0.0;
  for (int k = 1; k <= 1000; ++k) {
    in.position = r.position();
    in.velocity = r.velocity();
    r.update(k * 0.01, 0.01, rig.g.follow_short_range(in), 2.0, 0.05);
    fastest_sink = std::max(fastest_sink, -r.velocity().z());
    lowest = std::min(lowest, r.position().z());
    if (k == 200) z_after_2s = r.position().z();
  }
  EXPECT_LE(fastest_sink, 1.5 + 1e-9);
  EXPECT_LT(z_after_2s, 9.0 - 2.0);  // 9 m less about 2.6 m: it sinks, it does not hold
  EXPECT_GT(lowest, gs.follow_floor() - 0.1);
  EXPECT_NEAR(r.position().z(), gs.follow_floor(), 0.1);
}

TEST(GuidanceTest, FollowShortRangeSinksOnlyToTheClearanceUnderTheLostTarget) {
  // lost_sink_clearance: the sink stops that far under the lost target's coasted height
  GuidanceSettings gs;
  gs.lost_sink_speed = 1.5;
  gs.lost_sink_clearance = 3.0;
  const GuidanceRig rig(gs);
  GuidanceInput in;
  in.velocity = {6, 1, 0.0};
  in.target.started = true;
  in.target.age_s = 0.6;  // lost a moment ago
  in.target.position = {31, 20, 14.0};
  in.position = {30, 20, 12.5};  // 1.5 m under it: sinks to 3 m under it
  Goal g = rig.g.follow_short_range(in);
  EXPECT_DOUBLE_EQ(g.position.z(), 11.0);
  EXPECT_DOUBLE_EQ(g.max_vertical_speed, 1.5);
  in.position.z() = 10.0;  // already 4 m under it: holds (never climbs while both are lost)
  EXPECT_DOUBLE_EQ(rig.g.follow_short_range(in).position.z(), 10.0);
  in.target.position.z() = 12.0;  // the coasted target descends: the goal goes down with it
  EXPECT_DOUBLE_EQ(rig.g.follow_short_range(in).position.z(), 9.0);
  in.target.position.z() = 4.0;  // never under the floor
  EXPECT_DOUBLE_EQ(rig.g.follow_short_range(in).position.z(), gs.follow_floor());
  in.target = TrackEstimate{};  // a track never started: to the floor
  EXPECT_DOUBLE_EQ(rig.g.follow_short_range(in).position.z(), gs.follow_floor());
}

TEST(GuidanceTest, FollowShortRangeMovesVerticallyWithTheBallNotWithALostTargetTrack) {
  // Chase 8 m/s light seed 362 (fifteenth session): after a missed pass the target's track was
  // lost, coasting upwards at 2.3 m/s, while the ball was still seen. The goal (from the ball)
  // was 1.6 m below the vehicle, but its velocity was the lost track's; fed forward at the
  // follow stiffness it lifted the reference at 1 m/s into the target's body.
  const GuidanceRig rig;
  GuidanceInput in;
  in.position = {20, 20, 10.5};
  in.velocity = {6, 0, 0.3};
  in.ball.valid = true;
  in.ball.position = {24, 20, 10.4};
  in.ball.velocity = {6.2, 0.4, 0.3};
  in.target.valid = false;
  in.target.position = {24, 20, 14.0};  // drifted 2 m above the truth
  in.target.velocity = {6.0, 0.0, 2.3};
  const Goal lost = rig.g.follow_short_range(in);
  EXPECT_EQ(lost.velocity, in.ball.velocity);  // all of it from the seen ball
  // fly the reference towards it for 1 s: it must not climb
  ReferenceGenerator r;
  r.reset(0.0, in.position, in.velocity, 0.0);
  double top = in.position.z();
  for (int k = 1; k <= 100; ++k) {
    Goal g = lost;
    g.position += lost.velocity * (k * 0.01);
    r.update(k * 0.01, 0.01, g, 2.0, 0.05);
    top = std::max(top, r.sample(k * 0.01).p.z());
  }
  EXPECT_LT(top, in.position.z() + 0.1);
  // a valid target gives the horizontal motion, the ball (the goal's height) the vertical
  in.target.valid = true;
  const Goal seen = rig.g.follow_short_range(in);
  EXPECT_EQ(seen.velocity, Eigen::Vector3d(6.0, 0.0, 0.3));
}

TEST(ReferenceTest, TracksAConstantVelocityGoalWithoutLag) {
  ReferenceGenerator r;
  r.reset(0.0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 0.0);
  Goal g;
  g.velocity = {5, 0, 0};
  g.max_speed = 10;
  g.max_accel = 6;
  g.stiffness = 1.5;
  const double dt = 0.01;
  double max_acc = 0;
  for (int k = 1; k <= 2000; ++k) {
    const double t = k * dt;
    g.position = Eigen::Vector3d(5 * t - 10, 0, 0);  // a goal 10 m behind... moving
    r.update(t, dt, g, 2.0, 0.05);
    max_acc = std::max(max_acc, r.sample(t).a.norm());
  }
  const double t = 20.0;
  EXPECT_NEAR(r.sample(t).p.x(), 5 * t - 10, 1e-3);
  EXPECT_NEAR(r.sample(t).v.x(), 5.0, 1e-3);
  EXPECT_LE(max_acc, 6.0 + 1e-9);
  // the horizon table extrapolates the moving goal
  EXPECT_NEAR(r.sample(t + 1.0).p.x(), 5 * (t + 1) - 10, 1e-2);
}

// Just after a catch the vehicle is under the target (the ball 1.45 m under it is in the cage),
// moving with it and rising into the ball; here the target also sinks at 0.6 m/s. Straight to
// the delivery zone (50 m behind) the capped reference spends its acceleration on braking and
// keeps rising into the sinking target; breaking away first (brake and sink) stops the rise
// sooner. The reference is flown perfectly here (the vehicle is where it is).
TEST(GuidanceTest, DeliverFirstBreaksAwayFromUnderTheTarget) {
  auto closest = [](double break_away_time) {
    GuidanceRig rig;
    rig.gs.break_away_time = break_away_time;
    const Guidance g{rig.gs, rig.sp, rig.chase};
    const Eigen::Vector3d target0(60, 20, 11.75), vt(5, 0, -0.6), zone(10, 20, 0);
    ReferenceGenerator r;
    r.reset(0.0, target0 - Eigen::Vector3d(0, 0, 1.75), Eigen::Vector3d(5, 0, 0.9), 0.0);
    double d_min = INFINITY;
    const double dt = 0.01;
    for (int k = 1; k <= 300; ++k) {
      const double t = k * dt;
      GuidanceInput in;
      in.time_s = in.state_time_s = t;
      in.position = r.position();
      in.velocity = r.velocity();
      r.update(t, dt, g.deliver(in, zone), 2.0, 0.05);
      d_min = std::min(d_min, (target0 + vt * t - r.position()).norm());
    }
    return d_min;
  };
  const double with = closest(GuidanceSettings{}.break_away_time), without = closest(0.0);
  std::printf("closest CoM to target in the first 3 s of DELIVER: %.2f m breaking away, %.2f m without\n", with, without);
  // measured: 1.40 m breaking away (the rise is stopped within ~0.6 s), 1.06 m without; the
  // keep-out's margin under a target is 1.3 m
  EXPECT_GT(with, 1.3);
  EXPECT_LT(without, 1.2);  // the scenario does close in without the break-away
}

TEST(GuidanceTest, ReferenceCapsAreWithinTheTiltLimit) {
  // The reference's acceleration caps must be what the vehicle can fly: level, the M210 class
  // interceptor reaches g tan(max tilt) minus its drag deceleration at that speed. With caps
  // above it the reference runs away from the vehicle (docs/results.md: 2-6 m tracking error in
  // the follow turns and 45 geofence violations in 100 trials with the earlier caps 8 / 10).
  const flytrap::sim::InterceptorConfig v;
  const GuidanceSettings gs;
  auto reach = [&](double speed) {
    const double drag = (v.drag_linear + v.drag_quadratic * speed) * speed / v.mass;
    return 9.81 * std::tan(v.max_tilt_deg * M_PI / 180.0) - drag;
  };
  EXPECT_LE(gs.ref_accel_fast, reach(10.0));  // following, up to the target's 8 m/s + closing
  EXPECT_LE(gs.ref_accel_catch, reach(8.0));  // catching, at the ball's speed
  EXPECT_LE(gs.ref_accel_search, reach(gs.v_max));
  GuidanceInput in;
  in.target.valid = in.ball.valid = true;
  in.target.velocity = in.ball.velocity = Eigen::Vector3d(8, 0, 0);
  in.target.position = Eigen::Vector3d(50, 20, 10);
  in.ball.position = in.target.position - Eigen::Vector3d(0, 0, gs.tether_length);
  in.position = in.ball.position - Eigen::Vector3d(5, 0, 2);
  EXPECT_EQ(follow_short_goal(in, gs).max_accel, gs.ref_accel_fast);
}

TEST(KeepOutTest, HoldsTheLastReliableHeightWhileTheEstimateCoasts) {
  // The collisions examined all came 0.5-2 s after a missed pass: the target out of view, its
  // coasting estimate drifting upwards, and the keep-out (then only for sigma < 1 m) letting go.
  TargetKeepOut k({.radius = 3.85, .below = 1.3, .memory = 2.0});
  const double floor = 2.0;
  TrackEstimate te;
  te.valid = true;
  te.position = {50, 20, 12};
  te.velocity = {8, 0, 0};
  te.position_sigma = 0.3;
  const Eigen::Vector3d under(50.5, 20, 10);
  EXPECT_DOUBLE_EQ(k.ceiling(0.0, te, under, floor), 12 - 1.3);
  EXPECT_EQ(k.ceiling(0.0, te, Eigen::Vector3d(55, 20, 10), floor), TargetKeepOut::kNone);  // 5 m off
  // out of view: sigma grows past 1 m and the estimate drifts up 3 m; the ceiling stays
  te.position_sigma = 1.5;
  te.position = {50 + 8 * 1.0, 20, 15};
  EXPECT_DOUBLE_EQ(k.ceiling(1.0, te, Eigen::Vector3d(58, 20, 10), floor), 12 - 1.3);
  // a coasting estimate lower than the last reliable one is taken as it is
  te.position.z() = 11.0;
  EXPECT_DOUBLE_EQ(k.ceiling(1.0, te, Eigen::Vector3d(58, 20, 10), floor), 11 - 1.3);
  // track dropped: the last reliable position moved on at its velocity, horizontally
  TrackEstimate lost;
  EXPECT_DOUBLE_EQ(k.ceiling(1.5, lost, Eigen::Vector3d(62, 20, 10), floor), 12 - 1.3);
  EXPECT_EQ(k.ceiling(1.5, lost, under, floor), TargetKeepOut::kNone);  // 12 m behind it by now
  EXPECT_NEAR(k.target().x(), 62, 1e-12);
  // the memory runs out
  EXPECT_EQ(k.ceiling(2.1, lost, Eigen::Vector3d(66.8, 20, 10), floor), TargetKeepOut::kNone);
}

TEST(KeepOutTest, MovesWithTheLastReliableVerticalVelocityAndIgnoresABogusLowTarget) {
  TargetKeepOut k({.radius = 3.85, .below = 1.3, .memory = 2.0});
  TrackEstimate te;
  te.valid = true;
  te.position = {50, 20, 12};
  te.velocity = {0, 0, -1.0};  // descending at 1 m/s when last seen well
  te.position_sigma = 0.3;
  const Eigen::Vector3d under(50, 20, 9);
  EXPECT_DOUBLE_EQ(k.ceiling(0.0, te, under, 2.0), 12 - 1.3);
  te.position_sigma = 2.0;
  te.position.z() = 13.0;  // coasting estimate drifted up
  EXPECT_NEAR(k.ceiling(1.5, te, under, 2.0), 12 - 1.5 - 1.3, 1e-12);
  // climbing at 1 m/s when last seen well: the ceiling rises with it, not with the drift
  te.position_sigma = 0.3;
  te.position.z() = 12.0;
  te.velocity.z() = 1.0;
  EXPECT_DOUBLE_EQ(k.ceiling(3.0, te, under, 2.0), 12 - 1.3);
  te.position_sigma = 2.0;
  te.position.z() = 16.0;
  EXPECT_NEAR(k.ceiling(4.0, te, under, 2.0), 12 + 1.0 - 1.3, 1e-12);
  // a reliable but implausibly low target would press the vehicle into the floor: ignored
  te.position_sigma = 0.3;
  te.position.z() = 3.5;
  EXPECT_EQ(k.ceiling(5.0, te, under, 2.0), TargetKeepOut::kNone);
  // ... also where the goal box reaches the ground (LAND): the floor is never under min_altitude
  te.position.z() = 3.7;
  TargetKeepOut landing({.radius = 3.85, .below = 1.3, .memory = 2.0, .min_altitude = 1.5});
  EXPECT_EQ(landing.ceiling(0.0, te, Eigen::Vector3d(50, 20, 2), -1.0), TargetKeepOut::kNone);
  te.position.z() = 3.9;  // 2.6 m ceiling: more than 1 m above min_altitude, kept
  EXPECT_DOUBLE_EQ(landing.ceiling(0.0, te, Eigen::Vector3d(50, 20, 2), -1.0), 3.9 - 1.3);
}

namespace {
// A reliable (sigma 0.3 m) estimate of a target over (50, 20) at height z climbing at vz.
TrackEstimate reliable_target(double z, double vz) {
  TrackEstimate te;
  te.valid = true;
  te.position = {50, 20, z};
  te.velocity = {0, 0, vz};
  te.position_sigma = 0.3;
  return te;
}
}  // namespace

TEST(KeepOutTest, TheRememberedHeightNeedNotRiseAndMaySinkWhileTheTargetIsUnreliable) {
  // Seed 251 at 8 m/s: a track 1 m too high, climbing when it was lost, lifted the remembered
  // ceiling at 2.7 m/s into the target. With max_unseen_climb = 0 neither climb nor drift lifts it.
  const Eigen::Vector3d under(50, 20, 9);
  {
    TargetKeepOut k({.radius = 3.85, .below = 1.3, .memory = 2.0, .max_unseen_climb = 0.0});
    TrackEstimate te = reliable_target(12, 2.7);
    EXPECT_DOUBLE_EQ(k.ceiling(0.0, te, under, 2.0), 12 - 1.3);
    te.position_sigma = 1.2;
    te.position.z() = 13.5;
    EXPECT_DOUBLE_EQ(k.ceiling(1.0, te, under, 2.0), 12 - 1.3);
    EXPECT_DOUBLE_EQ(k.ceiling(1.5, TrackEstimate{}, under, 2.0), 12 - 1.3);
  }
  TargetKeepOut k({.radius = 3.85, .below = 1.3, .memory = 4.0, .max_unseen_climb = 0.0, .unseen_sink = 1.5});
  TrackEstimate te = reliable_target(12, 0.5);
  EXPECT_DOUBLE_EQ(k.ceiling(0.0, te, under, 2.0), 12 - 1.3);
  te.position_sigma = 2.0;  // coasting, drifted up
  te.position.z() = 12.8;
  EXPECT_NEAR(k.ceiling(1.0, te, under, 2.0), 12 - 1.5 - 1.3, 1e-12);
  te.velocity.z() = -1.0;  // a descent seen well adds to the sink
  te.position_sigma = 0.3;
  te.position.z() = 12.0;
  EXPECT_DOUBLE_EQ(k.ceiling(2.0, te, under, 2.0), 12 - 1.3);
  EXPECT_NEAR(k.ceiling(3.0, TrackEstimate{}, under, 2.0), 12 - 2.5 - 1.3, 1e-12);
  // once the sunk ceiling would press the vehicle within 1 m of the floor the target is ignored
  EXPECT_NEAR(k.ceiling(5.0, TrackEstimate{}, under, 2.0), 12 - 7.5 - 1.3, 1e-12);
  EXPECT_EQ(k.ceiling(5.5, TrackEstimate{}, under, 2.0), TargetKeepOut::kNone);
}

// Seeds 35, 97 and 51 at 6 m/s: under the target the track's height ran 0.5-1.5 m high while its
// sigma (all axes) stayed under 1 m; the ceiling followed it up. With trust_vertical_sigma an
// estimate whose height is that uncertain is not remembered: the ceiling stays with the last
// well-measured height until the memory runs out, and a well-measured height is taken again.
TEST(KeepOutTest, TrustsAnEstimateOnlyWithAWellKnownHeightWhenAsked) {
  const Eigen::Vector3d under(50, 20, 9);
  TrackEstimate good = reliable_target(12, 0.0);
  good.vertical_sigma = 0.2;
  TrackEstimate high = reliable_target(13.5, 1.0);  // sigma 0.3 m overall ...
  high.position_sigma = 0.6;
  high.vertical_sigma = 0.6;  // ... but 0.6 m in height
  TargetKeepOut loose({.radius = 3.85, .below = 1.3, .memory = 2.0});
  ASSERT_DOUBLE_EQ(loose.ceiling(0.0, good, under, 2.0), 12 - 1.3);
  EXPECT_DOUBLE_EQ(loose.ceiling(0.5, high, under, 2.0), 13.5 - 1.3);  // the default trusts it
  TargetKeepOut strict({.radius = 3.85, .below = 1.3, .memory = 2.0, .max_unseen_climb = 0.0,
                        .trust_vertical_sigma = 0.3});
  ASSERT_DOUBLE_EQ(strict.ceiling(0.0, good, under, 2.0), 12 - 1.3);
  EXPECT_DOUBLE_EQ(strict.ceiling(0.5, high, under, 2.0), 12 - 1.3);
  EXPECT_DOUBLE_EQ(strict.ceiling(1.9, high, under, 2.0), 12 - 1.3);
  EXPECT_EQ(strict.ceiling(2.1, high, under, 2.0), TargetKeepOut::kNone);  // memory out, not renewed
  good.position.z() = 11.0;
  EXPECT_DOUBLE_EQ(strict.ceiling(2.2, good, under, 2.0), 11 - 1.3);
  // and the whole-position limit is a setting too
  TargetKeepOut tight({.radius = 3.85, .below = 1.3, .memory = 2.0, .trust_sigma = 0.25});
  EXPECT_EQ(tight.ceiling(0.0, good, under, 2.0), TargetKeepOut::kNone);  // sigma 0.3: never reliable
}

TEST(KeepOutTest, SettingsValidateNamesTheField) {
  EXPECT_TRUE(TargetKeepOut::Settings{}.validate().ok());
  const auto bad = [](TargetKeepOut::Settings s, const char* field) {
    const Result r = s.validate();
    EXPECT_EQ(r.status, Status::InvalidInput) << field;
    EXPECT_NE(r.message.view().find(field), std::string_view::npos) << r.message.c_str();
  };
  bad({.radius = 0.0}, "radius");
  bad({.memory = -1.0}, "memory");
  bad({.max_unseen_climb = NAN}, "max_unseen_climb");
  bad({.unseen_sink = INFINITY}, "unseen_sink");
  bad({.trust_sigma = 0.0}, "trust_sigma");
  bad({.trust_vertical_sigma = -1.0}, "trust_vertical_sigma");
}

TEST(KeepOutTest, LetsTheCageReachAWindSwungBallDuringACatchButNotTheTarget) {
  // Through CATCH_BALL the 1.3 m ceiling capped the sweep through a ball swung up by the wind
  // (catches 145 -> 104 of 300 at 6 m/s in moderate wind); with the ball passed in (a catch)
  // the cage may reach catch_rise above the ball, and the CoM stays catch_below under the target.
  const TargetKeepOut::Settings ks{.radius = 3.85, .below = 1.3, .memory = 2.0, .catch_rise = 0.5,
                                   .catch_below = 0.725, .gripper_height = 0.35};
  TrackEstimate te;
  te.valid = true;
  te.position = {50, 20, 12};
  te.position_sigma = 0.3;
  const Eigen::Vector3d under(50, 20, 10);
  const double top = 12 - 1.3;
  ASSERT_DOUBLE_EQ(TargetKeepOut(ks).ceiling(0.0, te, under, 2.0), top);
  TrackEstimate ball;
  ball.valid = true;
  ball.position = {50.3, 20, 12 - 1.45 + 0.3};  // swung 0.3 m up
  auto catching = [&](const Eigen::Vector3d& own) { return TargetKeepOut(ks).ceiling(0.0, te, own, 2.0, &ball); };
  EXPECT_DOUBLE_EQ(catching(under), ball.position.z() - 0.35 + 0.5);
  // away from the target there is still no ceiling
  EXPECT_EQ(catching(Eigen::Vector3d(55, 20, 10)), TargetKeepOut::kNone);
  // a ball hanging low is reached under the plain ceiling: unchanged
  ball.position.z() = 12 - 1.45 - 0.4;
  EXPECT_DOUBLE_EQ(catching(under), top);
  // a bogus high ball estimate does not lift the vehicle into the target
  ball.position.z() = 12.2;
  EXPECT_DOUBLE_EQ(catching(under), 12 - 0.725);
  // no ball estimate: nothing to relax
  ball.valid = false;
  EXPECT_DOUBLE_EQ(catching(under), top);
  // the coasting target (sigma > 1): the catch bound follows the held, remembered height
  TargetKeepOut k(ks);
  ASSERT_DOUBLE_EQ(k.ceiling(0.0, te, under, 2.0), top);
  ball.valid = true;
  TrackEstimate drifted = te;
  drifted.position_sigma = 1.5;
  drifted.position.z() = 14.0;  // drifted up 2 m while out of view
  EXPECT_DOUBLE_EQ(k.ceiling(0.5, drifted, under, 2.0, &ball), 12 - 0.725);
}

// ---- the chase (ChaseStrategy): a planned approach relative to the ball ---------------------
TEST(CatchPlanTest, QuinticMeetsItsBoundaryConditions) {
  const Eigen::Vector3d p0(-4, 0.3, -1.2), v0(0.5, -0.2, 0.1), a0(0.2, 0, -0.3);
  const Eigen::Vector3d p1(0, 0, 0), v1(1.5, 0, 1.5), a1(0, 0, 0);
  const double T = 2.7;
  const auto c = quintic(p0, v0, a0, p1, v1, a1, T);
  Eigen::Vector3d p, v, a;
  eval_quintic(c, T, 0.0, p, v, a);
  EXPECT_LT((p - p0).norm(), 1e-12);
  EXPECT_LT((v - v0).norm(), 1e-12);
  EXPECT_LT((a - a0).norm(), 1e-12);
  eval_quintic(c, T, T, p, v, a);
  EXPECT_LT((p - p1).norm(), 1e-12);
  EXPECT_LT((v - v1).norm(), 1e-12);
  EXPECT_LT((a - a1).norm(), 1e-11);
  // v and a are the derivatives of p (central differences, step 1e-5: error ~1e-9)
  for (double t : {0.3, 1.1, 2.2}) {
    Eigen::Vector3d pp, vp, ap, pm, vm, am;
    eval_quintic(c, T, t + 1e-5, pp, vp, ap);
    eval_quintic(c, T, t - 1e-5, pm, vm, am);
    eval_quintic(c, T, t, p, v, a);
    EXPECT_LT(((pp - pm) / 2e-5 - v).norm(), 1e-8);
    EXPECT_LT(((vp - vm) / 2e-5 - a).norm(), 1e-7);
  }
  // outside [0, T] it is clamped (pass_offset continues it after T)
  eval_quintic(c, T, T + 0.5, p, v, a);
  EXPECT_LT((p - p1).norm(), 1e-12);
  EXPECT_LT((v - v1).norm(), 1e-12);
}

namespace {
// a ball at constant velocity (no swing), the vehicle matched behind and below it
GuidanceInput straight_ball_input(const GuidanceSettings& gs, double t) {
  GuidanceInput in;
  in.time_s = t;
  in.ball.valid = true;
  in.ball.age_s = 0.0;
  in.ball.position_sigma = 0.1;
  in.ball.velocity = {8, 0, 0};
  in.ball.position = Eigen::Vector3d(10, 5, 10) + in.ball.velocity * t;
  in.target = in.ball;
  in.target.position.z() += gs.tether_length;
  return in;
}
}  // namespace

TEST(GuidanceTest, ChaseStartsAtTheVehicleAndEntersDiagonallyFromBehindBelow) {
  GuidanceSettings gs;
  ChaseStrategy chase;
  GuidanceInput in = straight_ball_input(gs, 0.0);
  in.position = in.ball.position - Eigen::Vector3d(4, 0.4, 1.2 + gs.gripper_height);
  in.velocity = in.ball.velocity + Eigen::Vector3d(0.3, 0, 0);
  CatchPlan plan;
  chase.begin(in, gs, plan);
  ASSERT_GE(plan.duration, gs.catch_plan_min_time);
  ASSERT_LE(plan.duration, gs.catch_plan_max_time);
  // bumpless: the goal at the start is the vehicle's own position and velocity
  const Goal g0 = chase.goal(in, gs, plan);
  EXPECT_LT((g0.position - in.position).norm(), 1e-9);
  EXPECT_LT((g0.velocity - in.velocity).norm(), 1e-9);
  EXPECT_EQ(chase.finished(in, gs, plan), PlanEnd::Running);
  // the plan does not depend on where the vehicle is later (no feedback through the guidance)
  GuidanceInput mid = straight_ball_input(gs, 0.5 * plan.duration);
  mid.position = in.position;  // a vehicle that did not move at all
  const Goal gm = chase.goal(mid, gs, plan);
  mid.position += Eigen::Vector3d(1, -1, 0.5);
  EXPECT_LT((chase.goal(mid, gs, plan).position - gm.position).norm(), 1e-12);
  // at T: the cage centre is on the ball, moving into it along and upwards at the entry speeds
  const GuidanceInput e = straight_ball_input(gs, plan.duration);
  const Goal ge = chase.goal(e, gs, plan);
  const Eigen::Vector3d cage = ge.position + Eigen::Vector3d(0, 0, gs.gripper_height);
  EXPECT_LT((cage - e.ball.position).norm(), 1e-9);
  const Eigen::Vector3d rel_v = ge.velocity - e.ball.velocity;
  EXPECT_NEAR(rel_v.x(), gs.catch_entry_along_speed, 1e-9);
  EXPECT_NEAR(rel_v.y(), 0.0, 1e-9);
  EXPECT_NEAR(rel_v.z(), gs.catch_entry_climb_speed, 1e-9);
  EXPECT_LT(rel_v.norm(), flytrap::sim::GripperConfig{}.max_capture_speed);  // a gentle entry
  // after the entry the climb turns into a descent (away from the tether and the target), and
  // the attempt ends pass_time after the entry
  const GuidanceInput after = straight_ball_input(gs, plan.duration + gs.catch_pass_time);
  const Goal ga = chase.goal(after, gs, plan);
  EXPECT_LT(ga.velocity.z() - after.ball.velocity.z(), 0.0);
  EXPECT_EQ(chase.finished(after, gs, plan), PlanEnd::Running);
  EXPECT_EQ(chase.finished(straight_ball_input(gs, plan.duration + gs.catch_pass_time + 0.02), gs, plan),
            PlanEnd::Completed);
  // the chase's goals carry the catch acceleration cap (see ReferenceCapsAreWithinTheTiltLimit)
  EXPECT_EQ(ga.max_accel, gs.ref_accel_catch);
}

TEST(GuidanceTest, ChaseStartsOnlyWithTheBallTrackedAtTheFollowPoseAndNoTurnComing) {
  GuidanceSettings gs;
  ChaseStrategy chase;
  GuidanceInput in = straight_ball_input(gs, 0.0);
  in.target.valid = true;
  in.position = follow_short_goal(in, gs).position;  // on the follow pose, moving with the target
  in.velocity = in.target.velocity;
  EXPECT_TRUE(chase.feasible(in, gs));  // no turn forecast (NaN): the start alone decides
  in.target_peak_accel_ahead = 0.9 * gs.catch_turn_max_accel;
  EXPECT_TRUE(chase.feasible(in, gs));
  in.target_peak_accel_ahead = 1.1 * gs.catch_turn_max_accel;  // a turn is coming: wait
  EXPECT_FALSE(chase.feasible(in, gs));
  in.target_peak_accel_ahead = NAN;
  GuidanceInput turning = in;  // in a hard turn now
  turning.target.acceleration = Eigen::Vector3d(0, 1.1 * gs.catch_max_target_accel, 0);
  EXPECT_FALSE(chase.feasible(turning, gs));
  GuidanceInput stale = in;  // the ball not measured for 0.3 s
  stale.ball.age_s = 0.3;
  EXPECT_FALSE(chase.feasible(stale, gs));
  GuidanceInput far = in;  // off the follow pose
  far.position += Eigen::Vector3d(0, 0, -1.1 * gs.catch_start_max_error);
  EXPECT_FALSE(chase.feasible(far, gs));
  GuidanceInput fast = in;  // not moving with the target
  fast.velocity += Eigen::Vector3d(1.1 * gs.catch_start_max_rel_speed, 0, 0);
  EXPECT_FALSE(chase.feasible(fast, gs));
}

TEST(GuidanceTest, ChasePreviewIsTheFutureGoal) {
  // for a ball at constant velocity, the preview tau ahead equals the goal computed at t + tau:
  // the reference generator integrates towards the plan's real future
  GuidanceSettings gs;
  ChaseStrategy chase;
  GuidanceInput in = straight_ball_input(gs, 0.0);
  in.position = in.ball.position - Eigen::Vector3d(3, 0, 1.0 + gs.gripper_height);
  in.velocity = in.ball.velocity;
  CatchPlan plan;
  chase.begin(in, gs, plan);
  const double t = 0.4;
  const Goal g = chase.goal(straight_ball_input(gs, t), gs, plan);
  ASSERT_NE(g.preview, nullptr);
  for (double tau : {0.1, 0.7, 1.5, 2.0}) {
    Eigen::Vector3d p, v, a;
    ASSERT_TRUE(g.preview(g.preview_ctx, tau, p, v, a));
    CatchPlan copy = plan;
    const Goal later = chase.goal(straight_ball_input(gs, t + tau), gs, copy);
    EXPECT_LT((p - later.position).norm(), 1e-9) << "tau " << tau;
    EXPECT_LT((v - later.velocity).norm(), 1e-9) << "tau " << tau;
  }
  // the stale ball: the plan continues on the ball's prediction, and ends after catch_max_stale
  GuidanceInput blind = straight_ball_input(gs, 1.0);
  blind.ball.age_s = 0.6;
  blind.ball.position = plan.last_ball.position;  // no new measurement since t = 0.4
  const Goal gb = chase.goal(blind, gs, plan);
  EXPECT_TRUE(gb.holds_plan);
  CatchPlan copy = plan;
  EXPECT_LT((gb.position - chase.goal(straight_ball_input(gs, 1.0), gs, copy).position).norm(), 1e-9);
  blind.time_s = 0.4 + gs.catch_max_stale + 0.05;
  EXPECT_EQ(chase.finished(blind, gs, plan), PlanEnd::Stale);
}

namespace {
// a goal that moves on a circle (radius 10 m, 8 m/s) and says so through its preview
struct CircleGoal {
  double t0 = 0.0;
  static bool preview(const void* ctx, double tau, Eigen::Vector3d& p, Eigen::Vector3d& v, Eigen::Vector3d& a) {
    const double t = static_cast<const CircleGoal*>(ctx)->t0 + tau, w = 0.8, r = 10.0;
    p = Eigen::Vector3d(r * std::cos(w * t), r * std::sin(w * t), 5.0);
    v = Eigen::Vector3d(-r * w * std::sin(w * t), r * w * std::cos(w * t), 0.0);
    a = Eigen::Vector3d(-r * w * w * std::cos(w * t), -r * w * w * std::sin(w * t), 0.0);
    return true;
  }
};
}  // namespace

TEST(ReferenceTest, FollowsAGoalPreviewOverTheHorizon) {
  // the quadratic extrapolation of a circling goal leaves the circle within the horizon (6.4 m/s^2
  // held 2 s: 3 m off); with the preview the whole tabulated horizon stays on it
  ReferenceGenerator r;
  CircleGoal c;
  Goal g;
  g.max_speed = 12;
  g.max_accel = 8;
  g.stiffness = 3.0;
  g.preview = &CircleGoal::preview;
  g.preview_ctx = &c;
  Eigen::Vector3d p, v, a;
  CircleGoal::preview(&c, 0.0, p, v, a);
  r.reset(0.0, p, v, 0.0);
  const double dt = 0.01;
  for (int k = 1; k <= 1000; ++k) {
    c.t0 = k * dt;
    CircleGoal::preview(&c, 0.0, g.position, g.velocity, g.acceleration);
    r.update(c.t0, dt, g, 2.0, 0.05);
  }
  double worst = 0.0;
  for (double tau = 0.0; tau <= 2.0; tau += 0.1) {
    CircleGoal::preview(&c, tau, p, v, a);
    worst = std::max(worst, (r.sample(c.t0 + tau).p - p).norm());
  }
  EXPECT_LT(worst, 0.05);  // integration error of the 0.05 s table steps, not a drift off the circle
  g.preview = nullptr;  // without it: the extrapolated goal drifts off the circle
  r.update(c.t0 + dt, dt, g, 2.0, 0.05);
  CircleGoal::preview(&c, 2.0 + dt, p, v, a);
  EXPECT_GT((r.sample(c.t0 + dt + 2.0).p - p).norm(), 1.0);
}
