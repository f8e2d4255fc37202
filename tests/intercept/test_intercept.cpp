// Predictive interception: the planner picks a reachable intercept on a straight crossing of the
// learned figure eight, arrives exactly with the capture velocity from below, respects the
// limits and the target's body, and the guidance keeps (or aborts) its commitment as it should.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include "flytrap/mission/intercept_strategy.hpp"
#include "flytrap/mission/learned_path.hpp"
#include "flytrap/mission/predictive_intercept.hpp"
#include "support/alloc_guard.hpp"
#include "support/lemniscate_track.hpp"

using flytrap::Stamp;
using flytrap::Status;
using flytrap::est::PathLearner;
using flytrap::mission::InterceptCatchStrategy;
using flytrap::mission::InterceptGuidance;
using flytrap::mission::InterceptPlan;
using flytrap::mission::InterceptPlanner;
using flytrap::mission::InterceptSettings;
using flytrap::mission::InterceptStrategySettings;

namespace {

// A 35 x 35 m figure eight tilted by 8 degrees, and a well-tracked estimate on it.
flytrap::est::Lemniscate scene_curve() {
  return flytrap::test::tilted_lemniscate(8, 10, 35, 35, Eigen::Vector3d(50, 20, 11));
}
flytrap::mission::TrackEstimate tracked_target(double sigma = 0.2) {
  flytrap::mission::TrackEstimate e;
  e.valid = true;
  e.position_sigma = sigma;
  e.age_s = 0.0;
  return e;
}

struct Scene {
  flytrap::est::Lemniscate curve = scene_curve();
  flytrap::test::Track track;
  std::unique_ptr<PathLearner> learner = std::make_unique<PathLearner>();
  size_t cursor = 0;
  explicit Scene(double speed, double learn_s = 40.0) {
    track = flytrap::test::simulate_track(curve, speed, learn_s + 40.0, 15.0, 0.15, 0.02, 21);
    feed_until(learn_s);
  }
  void feed_until(double tau) {
    for (; cursor < track.tau.size() && track.tau[cursor] <= tau; ++cursor)
      learner->add(Stamp(track.tau[cursor]), track.measured[cursor]);
    learner->fit();
  }
  // true ball position at tau (quasi-static, truth acceleration), by nearest sample
  Eigen::Vector3d true_ball(double tau) const {
    const size_t j = static_cast<size_t>(std::lround(tau * 15.0));
    flytrap::est::PathPrediction t;
    t.p = track.truth[j];
    t.a = track.truth_acceleration[j];
    return PathLearner::ball_below(t, 1.45);
  }
};

// The guidance's first plan, from (50, 5, 4) at rest, 40 s into an 8 m/s track.
struct FirstPlan {
  Scene scene{8.0};
  InterceptGuidance guidance;
  double now = scene.track.tau[scene.cursor - 1];
  Eigen::Vector3d p{50, 5, 4}, v = Eigen::Vector3d::Zero(), a = Eigen::Vector3d::Zero();
  bool planned = guidance.update(*scene.learner, now, p, v, a);
};

}  // namespace

TEST(InterceptPlanner, PlansAReachableInterceptOnAStraightCrossing) {
  Scene scene(8.0);
  ASSERT_TRUE(scene.learner->last_fit().accepted);
  InterceptSettings st;
  InterceptPlanner planner(st);
  InterceptPlan plan;
  InterceptPlanner::reserve(plan);
  const double now = scene.track.tau[scene.cursor - 1];
  const Eigen::Vector3d p0(50, 5, 4), v0 = Eigen::Vector3d::Zero(), a0 = Eigen::Vector3d::Zero();
  ASSERT_TRUE(planner.plan(*scene.learner, now, p0, v0, a0, plan)) << plan.message.c_str();
  EXPECT_EQ(plan.status, Status::Ok);
  EXPECT_GE(plan.t_intercept - now, st.t_min - 1e-9);
  EXPECT_LE(plan.t_intercept - now, st.t_max + 1e-9);
  EXPECT_LE(plan.curvature, st.max_curvature);
  // exact boundary states
  Eigen::Vector3d p, v, a;
  plan.reference(now, p, v, a);
  EXPECT_LT((p - p0).norm(), 1e-6);
  EXPECT_LT((v - v0).norm(), 1e-6);
  plan.reference(plan.t_intercept, p, v, a);
  EXPECT_LT((p - plan.goal).norm(), 1e-6);
  EXPECT_LT((v - (plan.ball_velocity + st.rise_speed * Eigen::Vector3d::UnitZ())).norm(), 1e-6);
  // the gripper (gripper_offset above the CoM) meets the ball where the truth puts it
  const Eigen::Vector3d gripper = plan.goal + st.gripper_offset * Eigen::Vector3d::UnitZ();
  EXPECT_LT((gripper - scene.true_ball(plan.t_intercept)).norm(), 0.5);
  // the ball rises into the cage from below: just before capture the CoM is under the ball
  plan.reference(plan.t_intercept - 0.5 * st.pre_time, p, v, a);
  EXPECT_LT(p.z() + st.gripper_offset, scene.true_ball(plan.t_intercept - 0.5 * st.pre_time).z());
  // limits and clearance
  const auto m = flytrap::traj::trajectory_maxima(plan.trajectory);
  EXPECT_LE(m.speed, st.limit_margin * st.v_max + 1e-9);
  EXPECT_LE(m.acceleration, st.limit_margin * st.a_max + 1e-9);
  EXPECT_GE(plan.min_clearance, st.min_clearance);
  // relative speed at capture: the rise speed
  plan.reference(plan.t_intercept, p, v, a);
  EXPECT_NEAR((v - plan.ball_velocity).norm(), st.rise_speed, 1e-6);
}

TEST(InterceptPlanner, InfeasibleAndNotReadyAreReported) {
  Scene scene(8.0);
  InterceptSettings st;
  st.a_max = 0.3;  // cannot reach anything in 14 s from a standstill far away
  InterceptPlanner planner(st);
  InterceptPlan plan;
  const double now = scene.track.tau[scene.cursor - 1];
  const Eigen::Vector3d p0(5, 35, 3);
  const auto r = planner.plan(*scene.learner, now, p0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), plan);
  EXPECT_EQ(r.status, Status::Infeasible);
  EXPECT_EQ(plan.status, Status::Infeasible);
  EXPECT_NE(plan.message.view().find("no reachable intercept"), std::string_view::npos);

  auto fresh = std::make_unique<PathLearner>();
  InterceptPlanner ok;
  EXPECT_EQ(ok.plan(*fresh, now, p0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), plan).status, Status::NotReady);
  EXPECT_EQ(ok.plan(*scene.learner, now, Eigen::Vector3d(NAN, 0, 0), Eigen::Vector3d::Zero(),
                    Eigen::Vector3d::Zero(), plan).status,
            Status::InvalidInput);
  InterceptSettings bad;
  bad.t_min = 0.5;  // below pre_time
  EXPECT_FALSE(bad.validate());
}

TEST(InterceptGuidance, CountsFailedPlansAndWhyTheirCandidatesWereRejected) {
  // The mission's attempt log reports these: a planning call that finds nothing is counted, and
  // the rejections of its candidates say why (here mostly the acceleration limit).
  Scene scene(8.0);
  InterceptSettings st;
  st.a_max = 0.3;
  InterceptGuidance guidance(st);
  const double now = scene.track.tau[scene.cursor - 1];
  const Eigen::Vector3d p0(5, 35, 3), z = Eigen::Vector3d::Zero();
  EXPECT_FALSE(guidance.update(*scene.learner, now, p0, z, z));
  EXPECT_FALSE(guidance.update(*scene.learner, now + 0.6, p0, z, z));  // after replan_period: tried again
  EXPECT_EQ(guidance.plan_failures(), 2);
  EXPECT_EQ(guidance.plans(), 0);
  EXPECT_EQ(guidance.aborts(), 0);  // nothing was committed, so nothing is aborted
  EXPECT_EQ(guidance.phase(), InterceptGuidance::Phase::Idle);
  const auto& r = guidance.last_rejections();
  InterceptPlanner planner(st);  // the same call, made directly
  InterceptPlan plan;
  ASSERT_FALSE(planner.plan(*scene.learner, now + 0.6, p0, z, z, plan));
  EXPECT_EQ(r[0] + r[1] + r[2] + r[3] + r[4], plan.candidates_tried);
  EXPECT_EQ(r[2], plan.rejected_limits);
  EXPECT_GT(r[2], plan.candidates_tried / 2) << "most candidates must fail on the limits";
  guidance.reset();
  EXPECT_EQ(guidance.plan_failures(), 0);
  EXPECT_EQ(guidance.last_rejections()[2], 0);
}

TEST(InterceptGuidance, KeepsItsCommitmentAndMeetsTheBall) {
  // The interceptor flies the plan perfectly (state taken from the reference); detections keep
  // arriving and the learner keeps refitting; the guidance re-plans at 2 Hz on the committed
  // intercept time and the vehicle ends where the true ball is.
  FirstPlan f;
  auto& [scene, guidance, now, p, v, a, planned] = f;
  ASSERT_TRUE(planned);
  const double t_capture = guidance.plan().t_intercept;
  int updates = 0;
  while (now < t_capture - 0.01) {
    now += 0.1;
    if (std::fmod(now, 0.5) < 0.1) scene.feed_until(now);
    guidance.plan().reference(now, p, v, a);
    ASSERT_TRUE(guidance.update(*scene.learner, now, p, v, a)) << guidance.last_abort();
    ++updates;
  }
  EXPECT_GT(updates, 10);
  EXPECT_EQ(guidance.plans(), 1) << guidance.last_replan_failure().c_str();  // one commitment, never replaced
  EXPECT_EQ(guidance.aborts(), 0);
  EXPECT_DOUBLE_EQ(guidance.plan().t_intercept, t_capture);
  guidance.plan().reference(t_capture, p, v, a);
  const Eigen::Vector3d gripper = p + guidance.planner().settings().gripper_offset * Eigen::Vector3d::UnitZ();
  EXPECT_LT((gripper - scene.true_ball(t_capture)).norm(), 0.4);
}

TEST(InterceptGuidance, ReplansEveryReplanPeriodOnTheMissionsTicks) {
  // The mission calls update() every 0.05 s on a clock summed tick by tick, so "0.5 s later"
  // arrives as 0.49999999... or 0.50000001... A plain `now < next` gate re-planned after 0.5 s
  // or 0.55 s at random (the twenty-fourth and twenty-fifth sessions' PeriodicSchedule fix).
  FirstPlan f;
  auto& [scene, guidance, now, p, v, a, planned] = f;
  ASSERT_TRUE(planned);
  (void)scene;
  const double commit_at = guidance.plan().t_intercept - 1.0;  // InterceptGuidanceSettings::commit_time
  std::vector<double> starts{guidance.plan().t_start};
  while (now + 0.05 < commit_at - 1e-3) {  // every call before the commitment re-plans when due
    now += 0.05;
    guidance.plan().reference(now, p, v, a);
    ASSERT_TRUE(guidance.update(*scene.learner, now, p, v, a)) << guidance.last_abort();
    if (guidance.plan().t_start != starts.back()) starts.push_back(guidance.plan().t_start);
  }
  EXPECT_EQ(guidance.plans(), 1);
  EXPECT_EQ(guidance.replans_failed(), 0) << guidance.last_replan_failure().c_str();
  ASSERT_GE(starts.size(), 3u) << "the plan must run long enough to re-plan at least twice";
  for (size_t i = 1; i < starts.size(); ++i)
    EXPECT_NEAR(starts[i] - starts[i - 1], 0.5, 1e-6) << "re-plan " << i;
  // and none was skipped: one re-plan per 0.5 s up to the commitment
  EXPECT_EQ(static_cast<int>(starts.size()), 1 + static_cast<int>((now - starts.front()) / 0.5 + 1e-6));
}

TEST(InterceptGuidance, CountsWhyCommittedReplansFailed) {
  // The mission's attempt log sums, over an attempt's failed re-plans of its committed intercept
  // time, why each failed (replan_failure_rejections): one reason per failed re-plan, as
  // plan_at() tries one candidate. Here a state flying away at 20 m/s fails on the limits, and a
  // re-plan 1.1 s before the intercept (inside pre_time + 0.2 s) is "too close" (the others).
  Scene scene(8.0);
  InterceptGuidance guidance(InterceptSettings{}, flytrap::mission::InterceptGuidanceSettings{.keep_plan_on_replan_failure = true});
  double now = scene.track.tau[scene.cursor - 1];
  const Eigen::Vector3d p0(50, 5, 4), z = Eigen::Vector3d::Zero();
  ASSERT_TRUE(guidance.update(*scene.learner, now, p0, z, z)) << guidance.last_abort();
  const double t_intercept = guidance.plan().t_intercept;
  ASSERT_GT(t_intercept - now, 2.0) << "the test needs a re-plan before the commitment";
  Eigen::Vector3d p, v, a;
  now += 0.5;
  guidance.plan().reference(now, p, v, a);
  const Eigen::Vector3d away = -20.0 * (guidance.plan().goal - p).normalized();
  EXPECT_TRUE(guidance.update(*scene.learner, now, p, away, z)) << "the plan is kept";
  EXPECT_EQ(guidance.replans_failed(), 1) << guidance.last_replan_failure().c_str();
  EXPECT_EQ(guidance.replan_rejections()[2], 1) << guidance.last_replan_failure().c_str();
  EXPECT_DOUBLE_EQ(guidance.plan().t_intercept, t_intercept);

  now = t_intercept - 1.1;
  guidance.plan().reference(now, p, v, a);
  EXPECT_TRUE(guidance.update(*scene.learner, now, p, v, a));
  EXPECT_EQ(guidance.replans_failed(), 2);
  EXPECT_EQ(guidance.replan_rejections()[5], 1) << guidance.last_replan_failure().c_str();
  int sum = 0;
  for (int n : guidance.replan_rejections()) sum += n;
  EXPECT_EQ(sum, guidance.replans_failed());
  guidance.reset();
  EXPECT_EQ(guidance.replan_rejections()[2] + guidance.replan_rejections()[5], 0);
}

TEST(InterceptGuidance, AbortsWhenTheFitIsLostAndRetriesLater) {
  Scene scene(8.0);
  InterceptGuidance guidance;
  const double now = scene.track.tau[scene.cursor - 1];
  const Eigen::Vector3d p(50, 5, 4), z = Eigen::Vector3d::Zero();
  ASSERT_TRUE(guidance.update(*scene.learner, now, p, z, z));
  // the track degrades: gross outliers everywhere, the fit gets rejected
  for (int i = 1; i <= 400; ++i)
    scene.learner->add(Stamp(now + 0.01 * i), Eigen::Vector3d(50 + 30 * std::sin(i), 20 + 15 * std::cos(3 * i), 11));
  scene.learner->fit();
  ASSERT_FALSE(scene.learner->last_fit().accepted);
  EXPECT_FALSE(guidance.update(*scene.learner, now + 4.1, p, z, z));
  EXPECT_EQ(guidance.phase(), InterceptGuidance::Phase::Aborted);
  EXPECT_EQ(guidance.aborts(), 1);
  EXPECT_STREQ(guidance.last_abort(), "path fit rejected");
  EXPECT_FALSE(guidance.update(*scene.learner, now + 4.5, p, z, z));  // inside the retry delay
}

TEST(InterceptCatchStrategy, RisesOnThroughTheBallAfterTheInterceptThenDrops) {
  // The plan puts the cage centre on the ball at t_intercept, rising at rise_speed; the ball is
  // inside the 0.24 m cage from 0.12 m below its centre to 0.12 m above, so the cage must go on
  // rising past t_intercept for as long as it rose into it (0.3 s at 0.4 m/s) before it drops
  // away. (It dropped at once before: the misses had the ball 0.13 m above the cage centre.)
  Scene scene(8.0, 0.0);
  InterceptStrategySettings st;
  st.planner = InterceptSettings{};  // the planner's defaults (intercepts up to 14 s ahead), as above
  const InterceptCatchStrategy strategy(st);
  flytrap::mission::GuidanceInput in;
  in.target.valid = true;
  in.target.position_sigma = 0.1;
  in.target.age_s = 0.0;
  for (size_t k = 0; k < scene.track.tau.size() && scene.track.tau[k] <= 40.0; ++k) {
    in.time_s = scene.track.tau[k];
    in.target.position = scene.track.measured[k];
    strategy.observe(in);
  }
  ASSERT_TRUE(strategy.learner().last_fit().accepted);
  in.position = Eigen::Vector3d(50, 5, 4);
  const flytrap::mission::GuidanceSettings gs;
  flytrap::mission::CatchPlan plan;
  strategy.begin(in, gs, plan);
  ASSERT_EQ(strategy.intercept_guidance().phase(), InterceptGuidance::Phase::Tracking);
  const InterceptPlan& p = strategy.intercept_guidance().plan();
  const double t_int = p.t_intercept;
  const Eigen::Vector3d e3 = Eigen::Vector3d::UnitZ(), vb = p.ball_velocity;
  const double rise = st.planner.rise_speed;
  in.time_s = t_int;  // inside commit_time the guidance flies its plan to the end (no re-plan)
  const Eigen::Vector3d g0 = strategy.goal(in, gs, plan).position;
  for (double past : {0.1, 0.2, 0.29}) {
    in.time_s = t_int + past;
    const flytrap::mission::Goal g = strategy.goal(in, gs, plan);
    EXPECT_LT((g.position - (g0 + (vb + rise * e3) * past)).norm(), 1e-6) << "past " << past;
    EXPECT_LT((g.velocity - (vb + rise * e3)).norm(), 1e-9);
  }
  in.time_s = t_int + st.rise_through + 0.15;  // then it drops at 2 m/s below the ball's path (0.3 m here)
  const flytrap::mission::Goal g = strategy.goal(in, gs, plan);
  const Eigen::Vector3d expected = g0 + vb * (st.rise_through + 0.15) + (rise * st.rise_through - 0.3) * e3 -
                                   rise * st.lead_time * e3;  // the lead term loses the rise
  EXPECT_LT((g.position - expected).norm(), 1e-6);
  EXPECT_LT((g.velocity - vb).norm(), 1e-9);
}

TEST(InterceptCatchStrategy, AttemptsOnlyOnceTheFigureEightIsLearned) {
  // Before its first accepted fit the intercept cannot plan (the learner needs ~15 s of track and
  // most of a lap), so its guard says no even where the chase would attempt; once the fit is
  // accepted, an attempt is an intercept with a plan.
  Scene scene(8.0, 0.0);
  const flytrap::mission::GuidanceSettings gs;
  const flytrap::mission::ChaseStrategy chase;
  flytrap::mission::GuidanceInput in;
  in.time_s = scene.track.tau[0];
  in.target.valid = true;
  in.target.started = true;
  in.target.position_sigma = 0.1;
  in.target.age_s = 0.0;
  in.target.position = scene.track.measured[0];
  in.target.velocity = Eigen::Vector3d(8, 0, 0);
  in.ball = in.target;
  in.ball.position_sigma = 0.05;
  in.ball.position.z() -= 1.45;
  in.position = flytrap::mission::follow_short_goal(in, gs).position;  // on the follow pose, matched
  in.velocity = in.target.velocity;
  ASSERT_TRUE(chase.feasible(in, gs)) << "the premise: the chase would attempt now";

  InterceptStrategySettings settings;
  settings.planner = InterceptSettings{};  // intercepts up to 14 s ahead, as above
  const InterceptCatchStrategy strategy(settings);
  ASSERT_FALSE(strategy.learner().last_fit().accepted);
  EXPECT_FALSE(strategy.feasible(in, gs)) << "no attempt without a learned path";

  // learn the figure eight: the guard finds an intercept and the attempt plans it
  flytrap::mission::GuidanceInput obs = in;
  for (size_t k = 0; k < scene.track.tau.size() && scene.track.tau[k] <= 40.0; ++k) {
    obs.time_s = scene.track.tau[k];
    obs.target.position = scene.track.measured[k];
    strategy.observe(obs);
  }
  ASSERT_TRUE(strategy.learner().last_fit().accepted);
  obs.position = Eigen::Vector3d(50, 5, 4);
  obs.velocity.setZero();
  obs.ball = obs.target;
  obs.ball.position.z() -= 1.45;
  EXPECT_TRUE(strategy.feasible(obs, gs));
  flytrap::mission::CatchPlan plan;
  strategy.begin(obs, gs, plan);
  EXPECT_EQ(strategy.intercept_guidance().phase(), InterceptGuidance::Phase::Tracking);
  EXPECT_TRUE(strategy.plan_stats().reported);
  EXPECT_EQ(strategy.finished(obs, gs, plan), flytrap::mission::PlanEnd::Running);
}

TEST(InterceptPlanner, PlanAllocatesNothing) {
  Scene scene(6.0);
  InterceptPlanner planner;
  InterceptPlan plan;
  InterceptPlanner::reserve(plan);
  const double now = scene.track.tau[scene.cursor - 1];
  const Eigen::Vector3d p0(50, 5, 4), z = Eigen::Vector3d::Zero();
  ASSERT_TRUE(planner.plan(*scene.learner, now, p0, z, z, plan));  // warm-up
  flytrap::test::AllocationGuard guard;
  const auto r = planner.plan(*scene.learner, now + 0.1, p0, z, z, plan);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_TRUE(r) << r.message.c_str();
}

TEST(InterceptPlanner, PlansAroundTheTargetWhenTheDirectApproachIsBlocked) {
  // The interceptor hovers on the target's path 1 s ahead of it: the direct approach to any
  // intercept is hit by the target's body, so the planner must go around it with CHOMP.
  Scene scene(8.0);
  InterceptSettings st;
  st.t_min = 8.6;
  st.t_max = 8.7;
  st.v_max = 16.0;
  st.a_max = 12.0;
  st.arena_lower = Eigen::Vector3d::Constant(-1e3);  // this geometry leaves the arena: not the point here
  st.arena_upper = Eigen::Vector3d::Constant(1e3);
  const double now = scene.track.tau[scene.cursor - 1];
  const Eigen::Vector3d p0 = scene.learner->predict_target(now + 1.0).p;
  InterceptPlan plan;
  InterceptPlanner::reserve(plan);
  InterceptSettings direct_only = st;
  direct_only.use_chomp = false;
  InterceptPlanner direct(direct_only);
  const auto z = Eigen::Vector3d::Zero();
  EXPECT_EQ(direct.plan(*scene.learner, now, p0, z, z, plan).status, Status::Infeasible);
  EXPECT_EQ(plan.rejected_clearance, 1);
  InterceptPlanner planner(st);
  ASSERT_TRUE(planner.plan(*scene.learner, now, p0, z, z, plan)) << plan.message.c_str();
  EXPECT_TRUE(plan.around_target);
  EXPECT_GE(plan.min_clearance, st.min_clearance);
  // independent clearance check against the learner's prediction, finer than the planner's
  double clearance = INFINITY;
  Eigen::Vector3d p, v, a;
  for (double t = now; t <= plan.t_intercept; t += 0.01) {
    plan.reference(t, p, v, a);
    clearance = std::min(clearance, flytrap::chomp::cylinder_signed_distance(
                                        p - scene.learner->predict_target(t).p, st.target_radius, st.target_half_height));
  }
  EXPECT_GT(clearance, 0.5 * st.min_clearance);
}

TEST(InterceptCatchStrategy, BadSettingsAreNamed) {
  EXPECT_TRUE(InterceptStrategySettings{}.validate().ok());
  const auto named = [](const InterceptStrategySettings& st, const char* key) {
    const flytrap::Result r = st.validate();
    EXPECT_EQ(r.status, Status::InvalidInput) << key;
    EXPECT_NE(r.message.view().find(key), std::string_view::npos) << r.message.c_str();
  };
  InterceptStrategySettings st;
  st.rise_through = st.pass_time + 0.1;  // would rise past the attempt's end
  named(st, "rise_through");
  st = {};
  st.pass_time = 0.0;
  named(st, "pass_time");
  st = {};
  st.lead_time = NAN;
  named(st, "lead_time");
  st = {};
  st.correction_fresh = -1.0;
  named(st, "correction_fresh");
  st = {};
  st.sample_period = INFINITY;
  named(st, "sample_period");
}

TEST(LearnedTargetPath, PeakAccelAheadIsTheTurnComingOnTheFittedFigureEight) {
  // The chase's turn guard: the learned path's peak horizontal acceleration over the next 3 s
  // against the truth's (the same curve integrated independently). A 35 x 35 m lemniscate at
  // 8 m/s turns at up to 3 v^2 / a = 5.5 m/s^2 at its lobes' tips and flies straight at the
  // crossing, so a 3 s window's peak is anything from ~2 to 5.5 m/s^2. The acceleration changes
  // at most 3 v^3 / a^2 = 1.3 m/s^3 along the curve, so the fit's phase error (~0.3 m, 0.04 s)
  // and the 0.1 s sampling of the window move the peak by ~0.1 m/s^2 at most.
  const flytrap::test::Track track = flytrap::test::simulate_track(scene_curve(), 8.0, 90.0, 20.0, 0.15, 0.0, 5);
  flytrap::mission::LearnedTargetPath path;
  flytrap::mission::TrackEstimate target = tracked_target();
  const double horizon = 3.0;
  auto truth_peak = [&](size_t k) {
    double peak = 0.0;
    for (size_t j = k; j < track.tau.size() && track.tau[j] <= track.tau[k] + horizon + 1e-9; ++j)
      peak = std::max(peak, track.truth_acceleration[j].head<2>().norm());
    return peak;
  };
  double lo = INFINITY, hi = 0.0, worst = 0.0;
  int compared = 0;
  for (size_t k = 0; k < 1700; ++k) {  // 85 s at 20 Hz
    target.position = track.measured[k];
    path.observe(track.tau[k], target);
    if (track.tau[k] < 5.0) {
      EXPECT_FALSE(path.accepted());
      EXPECT_TRUE(std::isnan(path.peak_accel_ahead(track.tau[k], horizon)));  // no fit yet: no opinion
    }
    if (k < 800 || k % 10 != 0) continue;  // every 0.5 s from 40 s on
    ASSERT_TRUE(path.accepted()) << "t " << track.tau[k];
    const double truth = truth_peak(k), learned = path.peak_accel_ahead(track.tau[k], horizon);
    lo = std::min(lo, truth);
    hi = std::max(hi, truth);
    worst = std::max(worst, std::abs(learned - truth));
    ++compared;
  }
  EXPECT_EQ(compared, 90);
  EXPECT_LT(lo, 2.5);  // the windows span straight and turning stretches
  EXPECT_GT(hi, 5.0);
  EXPECT_LT(worst, 0.15);  // measured 0.02
  // a sample every sample_period (0.1 s: every other 20 Hz tick, whatever the ticks' rounding;
  // `t >= last + period` alone took about 8 a second) and a refit every fit_period (0.5 s) once
  // min_points (150) samples are in, at 14.9 s: 850 samples and 141 refits by 84.95 s; every
  // one from 40 s on was accepted (above)
  EXPECT_EQ(path.learner().size(), 850);
  EXPECT_EQ(path.fits(), 141);
  EXPECT_GE(path.accepted_fits(), 90);
  EXPECT_LE(path.accepted_fits(), path.fits());
  // a target estimate too uncertain is not learned from; a zero horizon is the current point
  const int before = path.learner().size();
  target.position_sigma = 2.0;
  path.observe(86.0, target);
  EXPECT_EQ(path.learner().size(), before);
  EXPECT_NEAR(path.peak_accel_ahead(80.0, 0.0), path.learner().predict_target(80.0).a.head<2>().norm(), 1e-12);
  path.reset();
  EXPECT_EQ(path.fits(), 0);
  EXPECT_EQ(path.accepted_fits(), 0);
}

TEST(LearnedTargetPath, CountsTheRejectedRefitsByTheTestTheyFailed) {
  // A target circling (radius 20 m, 8 m/s, 0.1 m noise): no figure eight fits a circle, every
  // refit is rejected, and each is counted under the tests it failed (the per-trial JSON's
  // path_fit_rejections). The circle's best lemniscate leaves points metres off: every refit
  // fails the rms and max-distance tests (60 of 60 here; 52 also fail coverage, none outliers).
  flytrap::mission::LearnedTargetPath path;
  flytrap::mission::TrackEstimate target = tracked_target();
  std::mt19937 rng(9);
  std::normal_distribution<double> n01(0, 0.1);
  for (int k = 0; k < 900; ++k) {  // 45 s at 20 Hz: refits from 15 s (150 samples at 10 Hz) on
    const double t = k / 20.0, ang = 8.0 * t / 20.0;
    target.position = Eigen::Vector3d(50 + 20 * std::cos(ang) + n01(rng), 20 + 20 * std::sin(ang) + n01(rng), 12);
    path.observe(t, target);
  }
  const flytrap::mission::FitRejections& rj = path.rejections();
  ASSERT_GT(path.fits(), 40);
  EXPECT_EQ(path.accepted_fits(), 0);
  EXPECT_EQ(rj.max_distance, path.fits());
  EXPECT_EQ(rj.rms, path.fits());
  EXPECT_LE(rj.coverage, path.fits());
  EXPECT_EQ(rj.outliers + rj.non_finite + rj.other, 0);
  std::printf("%d refits rejected: rms %d, max distance %d, coverage %d, phase rms %d, outliers %d\n", path.fits(),
              rj.rms, rj.max_distance, rj.coverage, rj.phase_rms, rj.outliers);
  path.reset();
  EXPECT_EQ(path.rejections().max_distance + path.rejections().rms + path.rejections().coverage, 0);
}

namespace {
// Feeds the track's measured positions from sample k until tau reaches `until`; the next k.
size_t observe_until(flytrap::mission::LearnedTargetPath& path, const flytrap::test::Track& track,
                     flytrap::mission::TrackEstimate& target, size_t k, double until) {
  for (; k < track.tau.size() && track.tau[k] < until; ++k) {
    target.position = track.measured[k];
    path.observe(track.tau[k], target);
  }
  return k;
}
}  // namespace

TEST(LearnedTargetPath, RefitsOnlyWhenASampleHasArrivedSinceTheLastFit) {
  // While the track is lost (or too uncertain to learn from) no sample arrives, and a refit
  // would fit the same samples to the same result: none is made, the last fit stands, and the
  // refits resume with the samples.
  const flytrap::test::Track track = flytrap::test::simulate_track(scene_curve(), 8.0, 60.0, 20.0, 0.15, 0.0, 8);
  flytrap::mission::LearnedTargetPath path;
  flytrap::mission::TrackEstimate target = tracked_target();
  size_t k = observe_until(path, track, target, 0, 30.0);
  ASSERT_TRUE(path.accepted());
  int fits = -1, samples = -1;
  double tau_ref = NAN;
  for (; track.tau[k] < 40.0; ++k) {  // 5 s lost, then 5 s too uncertain to learn from
    if (fits < 0 && track.tau[k] >= 30.6) {  // the last sample's refit (due by 30.5 s) is made
      fits = path.fits(), samples = path.learner().size();
      tau_ref = path.learner().last_fit().tau_ref;
    }
    target.position = track.measured[k];
    target.valid = track.tau[k] >= 35.0;
    target.position_sigma = target.valid ? 2.0 : 0.15;
    path.observe(track.tau[k], target);
  }
  ASSERT_GT(fits, 20);
  EXPECT_EQ(path.fits(), fits);
  EXPECT_EQ(path.learner().size(), samples);
  EXPECT_TRUE(path.accepted());
  EXPECT_EQ(path.learner().last_fit().tau_ref, tau_ref);
  EXPECT_LT(path.last_sample_s(), 30.0 + 1e-9);  // what SEARCH's trust in the path ages from
  EXPECT_GT(path.last_sample_s(), 29.9 - 1e-9);
  target = tracked_target();
  observe_until(path, track, target, k, 45.0);
  EXPECT_GT(path.last_sample_s(), 44.8);
  EXPECT_EQ(path.fits(), fits + 10);  // 40.0, 40.5, ..., 44.5 s
  EXPECT_TRUE(path.accepted());
  path.reset();
  EXPECT_EQ(path.last_sample_s(), -INFINITY);
}

TEST(LearnedTargetPath, ObserveAndPeakAccelAheadAllocateNothingNorDoesTheTurnTrend) {
  const flytrap::test::Track track = flytrap::test::simulate_track(scene_curve(), 8.0, 60.0, 20.0, 0.15, 0.0, 6);
  flytrap::mission::LearnedTargetPath path;
  flytrap::mission::TrackEstimate target = tracked_target();
  size_t k = observe_until(path, track, target, 0, 30.0);
  ASSERT_TRUE(path.accepted());
  flytrap::mission::TargetTurnTrend trend;
  flytrap::test::AllocationGuard guard;
  double sum = 0.0;
  for (; k < track.tau.size(); ++k) {  // 30 s: samples, 60 refits, peak queries every tick
    target.position = track.measured[k];
    target.velocity = track.truth_velocity[k];
    path.observe(track.tau[k], target);
    trend.observe(track.tau[k], target, 1.0);
    sum += path.peak_accel_ahead(track.tau[k], 3.0);
    if (track.tau[k] > 32.0) sum += trend.peak_accel_ahead(track.tau[k], 3.0);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_TRUE(std::isfinite(sum));
}

TEST(TargetTurnTrend, FlagsTheTurnsAheadFromTheRecentVelocityAlone) {
  // Before the figure eight is fitted, the turn guard extrapolates the normal acceleration of
  // the last 2 s of filtered velocity (0.1 m/s noise, what the mission's track filter gives
  // following at 4 m). Moments with a turn above 3.5 m/s^2 in the next 3 s but under 3 now
  // must mostly be flagged (peak > 3), the straight ones (peak under 2.5) mostly not.
  const flytrap::test::Track track = flytrap::test::simulate_track(scene_curve(), 8.0, 100.0, 20.0, 0.0, 0.0, 7);
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.1);
  flytrap::mission::TargetTurnTrend trend(2.0);
  flytrap::mission::TrackEstimate target = tracked_target(0.3);
  int turns = 0, turns_flagged = 0, straights = 0, straights_flagged = 0;
  for (size_t k = 0; k + 60 < track.tau.size(); ++k) {
    const double t = track.tau[k];
    target.velocity = track.truth_velocity[k] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    trend.observe(t, target, 1.0);
    const double predicted = trend.peak_accel_ahead(t, 3.0);
    if (t < 1.5) {
      EXPECT_TRUE(std::isnan(predicted)) << t;  // under 80 % of the window seen
    }
    if (t < 1.65) continue;
    ASSERT_TRUE(std::isfinite(predicted)) << t;
    double peak = 0.0;
    for (size_t j = k; j <= k + 60; ++j) peak = std::max(peak, track.truth_acceleration[j].head<2>().norm());
    const double now = track.truth_acceleration[k].head<2>().norm();
    if (peak > 3.5 && now < 3.0) {
      ++turns;
      turns_flagged += predicted > 3.0;
    } else if (peak < 2.5) {
      ++straights;
      straights_flagged += predicted > 3.0;
    }
  }
  ASSERT_GT(turns, 100);
  ASSERT_GT(straights, 100);
  EXPECT_GT(turns_flagged, 0.8 * turns);          // measured 428 of 430
  EXPECT_LT(straights_flagged, 0.1 * straights);  // measured 3 of 187
}

TEST(TargetTurnTrend, IgnoresPoorStaleOutOfOrderAndSlowEstimates) {
  flytrap::mission::TargetTurnTrend trend(1.0);
  flytrap::mission::TrackEstimate target = tracked_target(0.3);
  target.velocity = Eigen::Vector3d(8, 0, 0);
  for (int k = 0; k <= 20; ++k) trend.observe(0.05 * k, target, 1.0);  // straight at 8 m/s for 1 s
  EXPECT_NEAR(trend.peak_accel_ahead(1.0, 3.0), 0.0, 1e-9);
  // a late sample (older than the newest), a poor one, a stale one and a NaN are not kept
  target.velocity = Eigen::Vector3d(0, 8, 0);
  trend.observe(0.5, target, 1.0);
  target.position_sigma = 2.0;
  trend.observe(1.05, target, 1.0);
  target.position_sigma = 0.3;
  target.age_s = 0.8;
  trend.observe(1.10, target, 1.0);
  target.age_s = 0.0;
  target.velocity.x() = NAN;
  trend.observe(1.15, target, 1.0);
  EXPECT_NEAR(trend.peak_accel_ahead(1.0, 3.0), 0.0, 1e-9);
  // a gap: nothing newer than 1 s, so at 2.5 s the window is empty
  EXPECT_TRUE(std::isnan(trend.peak_accel_ahead(2.5, 3.0)));
  // a slow target has no direction to turn from
  flytrap::mission::TargetTurnTrend slow(1.0);
  target.velocity = Eigen::Vector3d(1.0, 0.5, 0);
  for (int k = 0; k <= 20; ++k) slow.observe(0.05 * k, target, 1.0);
  EXPECT_TRUE(std::isnan(slow.peak_accel_ahead(1.0, 3.0)));
  // a steady turn (normal acceleration 2 m/s^2 at 8 m/s) reads about 2: the fitted jerk is the
  // window's mean, w^2 v half a window back, whose normal part (w^2 |v| sin(w / 2) = 0.06 m/s^3)
  // extrapolated over 3 s adds 0.19
  flytrap::mission::TargetTurnTrend steady(1.0);
  const double w = 2.0 / 8.0;
  for (int k = 0; k <= 20; ++k) {
    const double t = 0.05 * k;
    target.velocity = Eigen::Vector3d(8 * std::cos(w * t), 8 * std::sin(w * t), 0);
    steady.observe(t, target, 1.0);
  }
  EXPECT_NEAR(steady.peak_accel_ahead(1.0, 3.0), 2.0 + 3.0 * w * w * 8.0 * std::sin(0.5 * w), 0.02);
}
