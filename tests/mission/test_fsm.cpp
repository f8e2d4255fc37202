// FSM, counters, search pattern and guidance: walked event by event (no simulator needed).
#include <gtest/gtest.h>

#include <cmath>

#include "flytrap/mission/events.hpp"
#include "flytrap/mission/fsm.hpp"
#include "flytrap/mission/guidance.hpp"
#include "flytrap/mission/reference.hpp"
#include "flytrap/mission/search_pattern.hpp"

using namespace flytrap::mission;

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

TEST(GuidanceTest, FollowLongRangeStepsFiveMetresInXY) {
  Arena arena;
  SearchPattern sp(arena, {});
  GuidanceSettings gs;
  ChaseStrategy chase;
  Guidance g(gs, sp, chase);
  GuidanceInput in;
  in.position = {0, 0, 3};
  const Goal goal = g.follow_long_range(in, Eigen::Vector3d(30, 40, 12));
  EXPECT_NEAR((goal.position - in.position).head<2>().norm(), 5.0, 1e-9);
  EXPECT_NEAR(goal.position.x(), 3.0, 1e-9);
  EXPECT_NEAR(goal.position.y(), 4.0, 1e-9);
  EXPECT_NEAR(goal.position.z(), gs.follow_altitude, 1e-12);
  EXPECT_NEAR(goal.max_speed, 4.0 / 6.5 * 15.0, 1e-9);  // the paper's f_v = 4 of f_maxv = 6.5
}

TEST(GuidanceTest, FollowShortRangeKeepsStandoffBehindAndBelow) {
  Arena arena;
  SearchPattern sp(arena, {});
  GuidanceSettings gs;
  ChaseStrategy chase;
  Guidance g(gs, sp, chase);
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

TEST(GuidanceTest, ChaseClosesLevelFromBehindAtTheClosingSpeed) {
  GuidanceSettings gs;
  ChaseStrategy chase;
  GuidanceInput in;
  in.ball.valid = true;
  in.ball.age_s = 0.0;
  in.ball.position_sigma = 0.1;
  in.ball.position = {10, 0, 10};
  in.ball.velocity = {8, 0, 0};
  in.target = in.ball;
  in.target.position.z() += gs.tether_length;
  in.position = in.ball.position - Eigen::Vector3d(4, 0, 1.2 + gs.gripper_height);
  in.velocity = in.ball.velocity;
  CatchPlan plan;
  chase.begin(in, gs, plan);
  EXPECT_NEAR(plan.start_back, 4.0, 1e-9);
  EXPECT_NEAR(plan.start_below, 1.2, 1e-9);
  // t = 0: the goal is the current pose, at the ball's velocity
  const Goal g0 = chase.goal(in, gs, plan);
  EXPECT_LT((g0.position - in.position).norm(), 1e-9);
  EXPECT_LT((g0.velocity - in.ball.velocity).norm(), 1e-9);
  // after the ramp the relative velocity along the motion is the closing speed
  // the vehicle follows the schedule exactly in x (the schedule may not lead the measured offset
  // by more than catch_max_lead: see ChaseDoesNotRunAheadOfALaggingVehicle)
  auto at = [&](double t) {
    GuidanceInput x = in;
    x.time_s = t;
    x.ball.position += in.ball.velocity * t;
    double off = 0, rate = 0;
    ChaseStrategy::along(gs, plan, t, off, rate);
    x.position.x() = x.ball.position.x() - off;
    return x;
  };
  const double tr = gs.catch_closing_ramp, vc = gs.catch_closing_speed;
  const Goal g1 = chase.goal(at(tr + 0.1), gs, plan);
  EXPECT_NEAR(g1.velocity.x() - 8.0, vc, 1e-9);
  // level with the ball (cage centre at the ball's height) once within L behind it
  const double t_level = tr + (4.0 - gs.catch_level_distance - 0.5 * vc * tr) / vc;
  const GuidanceInput xl = at(t_level + 0.05);
  const Goal gl = chase.goal(xl, gs, plan);
  EXPECT_NEAR(gl.position.z() + gs.gripper_height, xl.ball.position.z() + gs.catch_level_offset, 1e-9);
  EXPECT_LT(xl.ball.position.x() - gl.position.x(), gs.catch_level_distance);
  // passes through the ball, then the attempt is over (a miss) 0.6 m past it
  const double t_at = tr + (4.0 - 0.5 * vc * tr) / vc;
  const GuidanceInput xa = at(t_at);
  EXPECT_NEAR(chase.goal(xa, gs, plan).position.x(), xa.ball.position.x(), 1e-9);
  EXPECT_FALSE(chase.finished(at(t_at), gs, plan));
  const GuidanceInput xp = at(t_at + gs.catch_pass_distance / vc + 0.01);
  (void)chase.goal(xp, gs, plan);  // the guidance tick measures the offset
  EXPECT_TRUE(chase.finished(xp, gs, plan));
  // the ball out of view: the plan keeps flying the prediction, then gives up when stale
  GuidanceInput blind = at(1.0);
  blind.ball.valid = false;
  const Goal gb = chase.goal(blind, gs, plan);
  EXPECT_TRUE(gb.holds_plan);
  blind.time_s = plan.last_ball_time_s + gs.catch_max_stale + 0.01;
  EXPECT_TRUE(chase.finished(blind, gs, plan));
  // feasibility: a hard turn forbids an attempt
  GuidanceInput f = in;
  f.position = follow_short_goal(in, gs).position;
  EXPECT_TRUE(chase.feasible(f, gs));
  f.target.acceleration = {0, 5, 0};
  EXPECT_FALSE(chase.feasible(f, gs));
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

// A vehicle that lags its reference (8 m/s) still closes in order: the schedule leads the
// measured cage offset by at most catch_max_lead, and the attempt is not declared missed while
// the cage is still behind the ball (only after catch_overrun more metres of schedule).
TEST(GuidanceTest, ChaseDoesNotRunAheadOfALaggingVehicle) {
  GuidanceSettings gs;
  ChaseStrategy chase;
  GuidanceInput in;
  in.ball.valid = true;
  in.ball.age_s = 0.0;
  in.ball.position_sigma = 0.1;
  in.ball.position = {10, 0, 10};
  in.ball.velocity = {8, 0, 0};
  in.target = in.ball;
  in.target.position.z() += gs.tether_length;
  in.position = in.ball.position - Eigen::Vector3d(4, 0, 1.2 + gs.gripper_height);
  in.velocity = in.ball.velocity;
  CatchPlan plan;
  chase.begin(in, gs, plan);
  // the vehicle keeps 4 m behind the ball (it never closes)
  auto at = [&](double t) {
    GuidanceInput x = in;
    x.time_s = t;
    x.ball.position += in.ball.velocity * t;
    x.position += in.ball.velocity * t;
    return x;
  };
  const double t_sched_past = gs.catch_closing_ramp + (4.0 + gs.catch_pass_distance) / gs.catch_closing_speed + 0.2;
  const GuidanceInput x = at(t_sched_past);
  const Goal g = chase.goal(x, gs, plan);
  const double grip_x = x.position.x();
  EXPECT_NEAR(g.position.x() - grip_x, gs.catch_max_lead, 1e-9);  // leads the vehicle by max_lead
  EXPECT_FALSE(chase.finished(x, gs, plan));  // the schedule is past the ball, the cage is not
  const double t_overrun = t_sched_past + (gs.catch_overrun + 0.1) / gs.catch_closing_speed;
  const GuidanceInput y = at(t_overrun);
  (void)chase.goal(y, gs, plan);
  EXPECT_TRUE(chase.finished(y, gs, plan));  // but not forever
}
