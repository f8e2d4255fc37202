// Closed-loop mission trials on the simulated Challenge 1 world (label: mission). Each trial is
// seeded and short: the target is found and the ball caught within ~2 simulated minutes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "flytrap/mission/mission.hpp"

using namespace flytrap;
using flytrap::mission::MissionRunner;
using flytrap::mission::MissionSettings;
using flytrap::mission::TrialResult;
using flytrap::mission::State;

namespace {
// seeds whose layouts put a catch inside the short trials (chosen once, fixed: regression runs)
// re-chosen when the behaviour changes (last: the follow goal's velocity from the seen ball,
// fifteenth session): the first seed with a clean catch inside 120 s in
// `flytrap-mission --trials 12 --target-speed 5|8 --wind calm --duration 120`
// (5 m/s: 10 of seeds 1-12 catch, none collides, the first seed 2; 8 m/s: 7 of seeds 1-12,
// none collides, the first seed 2). Re-checked with the follow pose's sink (sixteenth session):
// 5 m/s 8 of 12, none collides, seeds 1 and 2 catch (2 kept); 8 m/s 7 of 12, the first seed 2.
// Re-chosen with the target filter's vertical jerk density (nineteenth session): 5 m/s 8 of 12,
// none collides, the first seed 1 (seed 2 misses); 8 m/s 4 of 12, none collides, the first 3.
// Re-checked with the chase's turn guard (twentieth session): 5 m/s 9 of 12, none collides, the
// first seed 1; 8 m/s 6 of 12, none collides, the first 3. Re-chosen with the target track fed
// by box detections only (twenty-first session): 5 m/s 10 of 12, none collides, the first seed
// 1; 8 m/s 7 of 12, none collides, the first 1. Re-chosen with the learner sampling at 10 Hz
// (twenty-fourth session; the chase's turn guard reads it): 5 m/s 10 of 12, none collides, the
// first seed 1; 8 m/s 6 of 12, none collides, the first 2 (seed 1 misses its one attempt).
constexpr std::uint64_t kSeed5 = 1;
constexpr std::uint64_t kSeed8 = 2;
constexpr std::uint64_t kSeedBalloons = 1;
constexpr std::uint64_t kSeedTurns = 304;

sim::Scenario scenario(std::uint64_t seed, double speed, double duration,
                       sim::WindPreset wind = sim::WindPreset::Calm) {
  sim::Scenario sc;
  sc.seed = seed;
  sc.target.speed_fast = sc.target.speed_slow = speed;
  sc.duration = duration;
  sc.wind.preset = wind;
  return sc;
}

// Run a trial and keep the runner (its log).
std::unique_ptr<MissionRunner> run_runner(const sim::Scenario& sc, const MissionSettings& ms = {}) {
  auto runner = std::make_unique<MissionRunner>();
  const Result r = runner->setup(sc, ms);
  EXPECT_TRUE(r.ok()) << r.message.c_str();
  runner->run();
  return runner;
}

// Every attempt starts after a second in FOLLOW_SHORT_RANGE (the runner's settling rule in the
// FSM guard), also after a miss: the log (20 Hz) shows that state through the second before it.
// (A catch just after a missed pass has a record of its own, which no guard started.)
void expect_attempts_start_settled(const MissionRunner& runner) {
  const auto& log = runner.log();
  ASSERT_FALSE(log.empty());
  for (const auto& a : runner.result().attempt_log) {
    if (a.after_pass) continue;  // a catch just after a missed pass: not started by the guard
    int samples = 0;
    for (const auto& x : log) {
      if (x.t <= a.start_s - 0.95 || x.t >= a.start_s - 0.05) continue;
      ++samples;
      EXPECT_EQ(x.state, State::FOLLOW_SHORT_RANGE)
          << "attempt at " << a.start_s << " s: " << mission::to_string(x.state) << " at " << x.t << " s";
    }
    EXPECT_GE(samples, 15) << "attempt at " << a.start_s << " s";
  }
}

void expect_clean_catch(const TrialResult& r) {
  EXPECT_TRUE(r.caught) << "end: " << r.end_reason << ", attempts " << r.attempts;
  EXPECT_EQ(r.collisions, 0);
  EXPECT_GT(r.min_target_clearance, 0.0);
  EXPECT_EQ(r.geofence_violations, 0);
  EXPECT_GE(r.attempts, 1);
  EXPECT_GE(r.first_detection_s, 0.0);
  EXPECT_GT(r.time_to_catch_s, 0.0);
  EXPECT_EQ(r.hard_landings, 0);
}
}  // namespace

TEST(MissionClosedLoop, CatchesTheBallAt5mpsCalm) {
  const auto runner = run_runner(scenario(kSeed5, 5.0, 120.0));
  const TrialResult& r = runner->result();
  expect_clean_catch(r);
  EXPECT_EQ(r.end_reason, "done");  // delivered and landed within the trial
  EXPECT_TRUE(r.delivered);
  expect_attempts_start_settled(*runner);
}

TEST(MissionClosedLoop, CatchesTheBallAt8mpsCalm) {
  const auto runner = run_runner(scenario(kSeed8, 8.0, 120.0));
  expect_clean_catch(runner->result());
  expect_attempts_start_settled(*runner);
}

// The balloon sub-mission: balloons popped by passes over the pole tops, never touching a pole.
// Two consecutive seeds (seeds 1-20 pop 2 to 6 with no pole contact, see docs/mission.md).
TEST(MissionClosedLoop, BalloonsArePopped) {
  for (const std::uint64_t seed : {kSeedBalloons, kSeedBalloons + 1}) {
    SCOPED_TRACE(testing::Message() << "seed " << seed);
    MissionSettings ms;
    ms.task = mission::Task::Balloons;
    sim::Scenario sc = scenario(seed, 5.0, 150.0);
    auto runner = std::make_unique<MissionRunner>();
    ASSERT_TRUE(runner->setup(sc, ms).ok());
    const TrialResult& r = runner->run();
    EXPECT_GE(r.balloons_popped, 2) << "of " << r.balloons_total;
    EXPECT_EQ(runner->world().stats().pole_collisions, 0);
    EXPECT_EQ(r.geofence_violations, 0);
    EXPECT_FALSE(r.caught);
  }
}

TEST(MissionClosedLoop, SameSeedSameResult) {
  // 40 s with 10 s kept for landing: 30 s of ball task (the default 40 s reserve left none: the
  // trial landed at once and compared 1 s of take-off)
  const sim::Scenario sc = scenario(kSeed5, 5.0, 40.0);
  MissionSettings ms;
  ms.landing_reserve = 10.0;
  auto a = std::make_unique<MissionRunner>();
  auto b = std::make_unique<MissionRunner>();
  ASSERT_TRUE(a->setup(sc, ms).ok());
  ASSERT_TRUE(b->setup(sc, ms).ok());
  a->run();
  b->run();
  ASSERT_GT(a->result().first_detection_s, 0.0);  // more than a take-off is compared
  EXPECT_EQ(a->result().attempts, b->result().attempts);
  EXPECT_EQ(a->result().first_detection_s, b->result().first_detection_s);
  EXPECT_EQ(a->result().transitions, b->result().transitions);
  ASSERT_EQ(a->log().size(), b->log().size());
  for (std::size_t i = 0; i < a->log().size(); ++i) {
    ASSERT_EQ(a->log()[i].interceptor, b->log()[i].interceptor) << "diverged at t = " << a->log()[i].t;
    ASSERT_EQ(a->log()[i].state, b->log()[i].state);
  }
  // a different seed gives a different world
  auto c = std::make_unique<MissionRunner>();
  ASSERT_TRUE(c->setup(scenario(kSeed5 + 1, 5.0, 40.0), ms).ok());
  c->run();
  EXPECT_NE(c->log().back().target, a->log().back().target);
}

TEST(MissionClosedLoop, AReusedRunnerFliesASeedAsAFreshOne) {
  // The app's campaign workers reuse one runner for many trials. Setup left some of the last
  // trial's state behind (its last detections, the balloon estimate, the last goal), so a
  // seed's result depended on the seed flown before it on the same worker: at 8 m/s in light
  // wind seed 535 missed 4 times and collided after seed 534, and missed once alone (sixteenth
  // session). This pair diverged without the fix.
  MissionSettings ms;
  ms.landing_reserve = 10.0;
  const sim::Scenario sc = scenario(535, 8.0, 40.0, sim::WindPreset::Light);
  auto fresh = run_runner(sc, ms);
  auto reused = run_runner(scenario(534, 8.0, 40.0, sim::WindPreset::Light), ms);
  ASSERT_GT(reused->result().first_detection_s, 0.0);  // it saw the target: there was state to leave
  ASSERT_TRUE(reused->setup(sc, ms).ok());
  reused->run();
  EXPECT_EQ(reused->result().attempts, fresh->result().attempts);
  EXPECT_EQ(reused->result().transitions, fresh->result().transitions);
  ASSERT_EQ(reused->log().size(), fresh->log().size());
  for (std::size_t i = 0; i < fresh->log().size(); ++i)
    ASSERT_EQ(reused->log()[i].interceptor, fresh->log()[i].interceptor)
        << "the reused runner diverged at t = " << fresh->log()[i].t;
}

// A ball that swings into the cage just after a missed pass, in FOLLOW_SHORT_RANGE, is a catch the
// FSM counts as an attempt of its own (actions::record_lucky_catch); the attempt log has a record
// for it, so it holds one record per counted attempt. Seed 524 at 8 m/s in light wind is one
// (found in `flytrap-mission --seed 301 --trials 300 --target-speed 8 --wind light --duration 150
// --end-at-catch --json`: 9 of those 300 trials end so within 45 s; seed 226 until the track
// was fed by box detections only, twenty-first session).
TEST(MissionClosedLoop, ACatchJustAfterAMissedPassHasARecordOfItsOwn) {
  MissionSettings ms;
  ms.end_at_catch = true;
  const auto runner = run_runner(scenario(524, 8.0, 150.0, sim::WindPreset::Light), ms);
  const TrialResult& r = runner->result();
  ASSERT_TRUE(r.caught) << r.end_reason;
  ASSERT_GE(r.attempt_log.size(), 2u);
  EXPECT_EQ(static_cast<std::size_t>(r.attempts), r.attempt_log.size());
  const auto& lucky = r.attempt_log.back();
  const auto& missed = r.attempt_log[r.attempt_log.size() - 2];
  EXPECT_TRUE(lucky.after_pass);
  EXPECT_TRUE(lucky.caught);
  EXPECT_EQ(lucky.start_s, lucky.end_s);
  EXPECT_NEAR(lucky.end_s, r.catch_time_s, 0.05);
  EXPECT_FALSE(missed.caught);
  EXPECT_FALSE(missed.after_pass);
  EXPECT_LT(lucky.start_s - missed.end_s, 1.0);  // just after the pass
  EXPECT_GE(lucky.start_s, missed.end_s);
}

// The target track is never confidently wrong: whenever its sigma is under 1 m (what the path
// learners and the turn trend accept), it is within 4 m of the truth (box ranging's along-ray
// error at the follow distance is 16 % of a 4-10 m range). Before the track was fed by box-ranged
// detections only, long-range false positives in different directions, each a ray through the
// camera with a pseudo-range, pulled it onto the interceptor itself: on this seed from 5.5 s
// on, 67 m from the target with a sigma of 0.44 m (docs/results.md, twenty-first session).
TEST(MissionClosedLoop, TheTargetTrackIsNeverConfidentlyWrong) {
  const auto runner = run_runner(scenario(29, 8.0, 60.0, sim::WindPreset::Light));
  int confident = 0;
  for (const auto& x : runner->log()) {
    if (!(x.target_estimate_sigma < 1.0)) continue;  // NaN: no valid track
    ++confident;
    EXPECT_LT((x.target_estimate - x.target).norm(), 4.0)
        << "at " << x.t << " s (" << mission::to_string(x.state) << "), sigma " << x.target_estimate_sigma;
  }
  EXPECT_GT(confident, 40);  // the target is tracked for a few seconds at least (20 Hz log)
}

// The chase's turn guard is wired to the runner's forecast: no attempt starts while the target's
// peak acceleration over the next catch_turn_horizon seconds (the learned figure eight once it is
// fitted, the track's trend before: MissionRunner::turn_ahead) is forecast over
// catch_turn_max_accel. (Compiled with the forecast left out of the guard's input, this seed
// starts an attempt at 99.3 s into a forecast of 4.27 m/s^2. The seed: 6 attempts with a forecast
// and no catch in `flytrap-mission --seed 301 --trials 300 --target-speed 8 --wind light
// --duration 150 --end-at-catch`, twenty-second session.)
TEST(MissionClosedLoop, NoChaseAttemptStartsIntoAForecastTurn) {
  const MissionSettings ms;
  const auto runner = run_runner(scenario(kSeedTurns, 8.0, 150.0, sim::WindPreset::Light), ms);
  int forecast = 0;
  for (const auto& a : runner->result().attempt_log) {
    if (a.after_pass) continue;  // not started by the guard
    if (!std::isfinite(a.start_turn_forecast)) continue;  // neither forecast could tell
    ++forecast;
    EXPECT_LE(a.start_turn_forecast, ms.guidance.catch_turn_max_accel) << "attempt at " << a.start_s << " s";
  }
  EXPECT_GE(forecast, 3);
  // the guard's learner ran and its counts reached the trial's result
  ASSERT_NE(runner->chase_path(), nullptr);
  EXPECT_EQ(runner->result().path_fits, runner->chase_path()->fits());
  EXPECT_GT(runner->result().path_fits, 0);
}

TEST(MissionClosedLoop, BadInputIsReportedNotCrashed) {
  auto runner = std::make_unique<MissionRunner>();
  sim::Scenario sc = scenario(1, 5.0, 30.0);
  sc.target.coverage = 2.0;
  Result r = runner->setup(sc, {});
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("target.coverage"), std::string_view::npos) << r.message.c_str();
  MissionSettings ms;
  ms.control_rate = 1000;
  r = runner->setup(scenario(1, 5.0, 30.0), ms);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("control_rate"), std::string_view::npos) << r.message.c_str();
  ms = MissionSettings{};
  ms.guidance.break_away_drop = NAN;
  r = runner->setup(scenario(1, 5.0, 30.0), ms);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("break_away_drop"), std::string_view::npos) << r.message.c_str();
  ms = MissionSettings{};
  ms.intercept.rise_through = 1.0;  // longer than the attempt's pass_time
  r = runner->setup(scenario(1, 5.0, 30.0), ms);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("rise_through"), std::string_view::npos) << r.message.c_str();
  ms = MissionSettings{};
  ms.nmpc_bounds_weight = NAN;
  r = runner->setup(scenario(1, 5.0, 30.0), ms);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("nmpc_bounds_weight"), std::string_view::npos) << r.message.c_str();
  ms = MissionSettings{};
  ms.nmpc_geofence_margin = ms.geofence_margin + 0.1;  // the NMPC's bound inside the reference's
  r = runner->setup(scenario(1, 5.0, 30.0), ms);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("nmpc_geofence_margin"), std::string_view::npos) << r.message.c_str();
  ms = MissionSettings{};
  ms.target_keepout_sink = -1.0;
  r = runner->setup(scenario(1, 5.0, 30.0), ms);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("target_keepout_sink"), std::string_view::npos) << r.message.c_str();
  ms = MissionSettings{};
  ms.target_keepout_max_climb = NAN;
  r = runner->setup(scenario(1, 5.0, 30.0), ms);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("target_keepout_max_climb"), std::string_view::npos) << r.message.c_str();
  EXPECT_FALSE(runner->step());  // never set up: no trial to run
}

// The keep-out's catch relaxation takes the cage height of the scenario's gripper, not the
// guidance settings' default (a scratch build once used the default 0.35 m against the
// scenario's 0.30 m), and its clearances from the scenario's hull and body.
TEST(MissionClosedLoop, KeepOutIsSetUpFromTheScenario) {
  auto runner = std::make_unique<MissionRunner>();
  sim::Scenario sc = scenario(1, 5.0, 30.0);
  sc.gripper.cage_center_body.z() = 0.22;
  sc.interceptor.hull_height = 0.5;
  sc.target.body_height = 0.3;
  MissionSettings ms;
  ms.target_keepout_catch_margin = 0.4;
  ms.target_keepout_max_climb = 0.5;
  ms.target_keepout_sink = 0.7;
  ms.guidance.min_altitude = 2.0;
  ASSERT_TRUE(runner->setup(sc, ms).ok());
  const auto& k = runner->keepout().settings();
  EXPECT_DOUBLE_EQ(k.gripper_height, 0.22);
  EXPECT_DOUBLE_EQ(k.catch_below, 0.5 * (0.5 + 0.3) + 0.4);
  EXPECT_DOUBLE_EQ(k.radius,
                   sc.interceptor.hull_radius + sc.target.body_radius + ms.target_keepout + 1.0);
  EXPECT_DOUBLE_EQ(k.below, ms.target_keepout_below);
  EXPECT_DOUBLE_EQ(k.max_unseen_climb, 0.5);
  EXPECT_DOUBLE_EQ(k.unseen_sink, 0.7);
  EXPECT_DOUBLE_EQ(k.min_altitude, 2.0);
}

TEST(MissionClosedLoop, ATrialWithoutProgressIsEndedAndReported) {
  MissionSettings ms;
  ms.max_wall_s = 1e-3;  // a budget no trial can meet: the watchdog must end it
  auto runner = std::make_unique<MissionRunner>();
  ASSERT_TRUE(runner->setup(scenario(1, 5.0, 600.0), ms).ok());
  const TrialResult& r = runner->run();
  EXPECT_NE(r.end_reason.find("wall-clock"), std::string::npos) << r.end_reason;
  EXPECT_LT(r.sim_time_s, 600.0);
}

// ---- issue 9: the predictive intercept strategy ----------------------------------------------
namespace {
MissionSettings intercept_settings() {
  MissionSettings ms;
  ms.strategy = mission::InterceptStrategy::Intercept;
  ms.end_at_catch = true;
  return ms;
}
// the first of seeds 1-12 the intercept catches cleanly within an attempt under 2 m/s
// (re-checked when the turbulence got a random stream of its own, twelfth session: 8 of seeds
// 1-12 catch; seed 2 within its first attempt at 1.75 m/s; re-checked with the follow pose's
// sink, sixteenth session, `--trials 12 --target-speed 8 --wind light --duration 150
// --strategy intercept --end-at-catch`: 8 of 12 catch, none collides, seed 2 misses twice,
// seed 3 catches on its first attempt at 0.61 m/s; re-checked with the sink's 5 m clearance,
// seventeenth session: 5 of 12 catch, none collides, seed 2 catches on its second attempt at
// 0.51 m/s, seed 3 misses once; re-checked with the vertical jerk density, nineteenth session:
// 9 of 12 catch, none collides, seeds 1 and 2 on their first attempt at 1.68 and 0.74 m/s, 2 kept)
constexpr std::uint64_t kSeedIntercept8 = 2;
}  // namespace

// Measured: ~30-50 % of 8 m/s light-wind trials end in a catch within the 110 s ball time (see
// docs/results.md), so this asserts one seeded catch, low relative speed, no collision.
TEST(MissionClosedLoop, InterceptCatchesAt8mpsLightWind) {
  const auto runner = run_runner(scenario(kSeedIntercept8, 8.0, 150.0, sim::WindPreset::Light), intercept_settings());
  const TrialResult& r = runner->result();
  expect_clean_catch(r);
  expect_attempts_start_settled(*runner);
  // the guard let each attempt start only with the path learned: its planner ran (before the
  // guard's fix, a detector's BALL_DETECTED started attempts with no fit, which never planned)
  for (const auto& a : r.attempt_log)
    EXPECT_GE(a.plan_stats.plans + a.plan_stats.plan_failures, 1) << "attempt at " << a.start_s << " s";
  // ... and the trial's fit counts say so (the counters are the runner's learner's)
  EXPECT_GE(r.path_fits_accepted, 1);
  EXPECT_LE(r.path_fits_accepted, r.path_fits);
  EXPECT_EQ(r.end_reason, "caught");
  ASSERT_FALSE(r.attempt_log.empty());
  EXPECT_TRUE(r.attempt_log.back().caught);
  EXPECT_GE(r.capture_relative_speed, 0.0);
  EXPECT_LT(r.capture_relative_speed, 2.0);  // arrives with the ball's velocity (+0.4 m/s rise)
  // the attempt log carries what the planner did: the catch flew a plan found at the start (the
  // FSM guard had just found one)
  const mission::AttemptPlanStats& ps = r.attempt_log.back().plan_stats;
  EXPECT_TRUE(ps.reported);
  EXPECT_GE(ps.plans, 1);
  ASSERT_TRUE(std::isfinite(ps.first_plan_s));
  EXPECT_LT(ps.first_plan_s, 0.1);
}

// After a missed pass the track is lost (the target flies on overhead, out of view) and the FSM
// goes to SEARCH. With the figure eight learned, SEARCH flies towards the target's predicted
// position and the camera looks at it (guidance.reacquire_max_age): on this seed the target is
// seen again 0.65 s later and the next attempt starts 7 s after the miss. The paper's search
// pattern (reacquire_max_age 0) flies the semi-ellipse by the border: 12 s of SEARCH, FOLLOW and
// SEARCH again before the track is back, and the next attempt 21.6 s after the miss.
TEST(MissionClosedLoop, AfterAMissedPassSearchFindsTheTargetOnItsLearnedPath) {
  constexpr std::uint64_t kSeed = 5;  // the seed whose log docs/results.md reads (twenty-fifth session)
  // seconds in SEARCH from the first missed attempt's end to the next attempt's start, and that gap
  auto after_miss = [](const MissionRunner& runner, double& search_s, double& gap_s) {
    const auto& att = runner.result().attempt_log;
    ASSERT_GE(att.size(), 2u);
    ASSERT_FALSE(att[0].caught);
    gap_s = att[1].start_s - att[0].end_s;
    search_s = 0.0;
    for (const auto& x : runner.log())
      if (x.t > att[0].end_s && x.t < att[1].start_s && x.state == State::SEARCH) search_s += 0.05;  // 20 Hz log
  };
  MissionSettings ms = intercept_settings();
  ms.end_at_catch = true;
  const auto found = run_runner(scenario(kSeed, 8.0, 150.0, sim::WindPreset::Light), ms);
  double search_s = NAN, gap_s = NAN;
  after_miss(*found, search_s, gap_s);
  EXPECT_LT(search_s, 2.0);
  EXPECT_LT(gap_s, 10.0);
  expect_clean_catch(found->result());
  ms.guidance.reacquire_max_age = 0.0;  // the paper's search pattern after the miss
  const auto pattern = run_runner(scenario(kSeed, 8.0, 150.0, sim::WindPreset::Light), ms);
  double pattern_search_s = NAN, pattern_gap_s = NAN;
  after_miss(*pattern, pattern_search_s, pattern_gap_s);
  EXPECT_GT(pattern_search_s, 5.0);
  EXPECT_GT(pattern_gap_s, 15.0);
}

TEST(MissionClosedLoop, LandKeepsMinAltitudeUntilItIsOverItsSpot) {
  // Chase, 8 m/s, moderate wind, seed 303: the time runs out at 110 s with the vehicle 45 m from
  // the pad, descending. The reference's one acceleration cap went to the horizontal transit and
  // nothing braked the descent: the vehicle flew on along the ground (z 0 at x 50) and then out
  // of the geofence (3 violations; docs/results.md, twenty-fifth session). LAND's goal floor is
  // min_altitude until the goal is over the spot.
  constexpr std::uint64_t kSeed = 303;
  const sim::Scenario sc = scenario(kSeed, 8.0, 150.0, sim::WindPreset::Moderate);
  const MissionSettings ms;
  const auto runner = run_runner(sc, ms);
  const TrialResult& r = runner->result();
  ASSERT_FALSE(r.caught) << "the premise: LAND flies back to the pad";
  EXPECT_EQ(r.geofence_violations, 0);
  EXPECT_EQ(r.hard_landings, 0);
  int in_transit = 0;
  double lowest = INFINITY;
  for (const auto& x : runner->log()) {
    if (x.state != State::LAND) continue;
    const Eigen::Vector2d pad = sc.arena.takeoff_pad_center;
    if ((x.interceptor.head<2>() - pad).norm() < 2.0) continue;
    ++in_transit;
    lowest = std::min(lowest, x.interceptor.z());
  }
  ASSERT_GT(in_transit, 100) << "the premise: LAND starts far from the pad";
  EXPECT_GT(lowest, ms.guidance.min_altitude - 0.3);  // 1.47 m with the floor, 0 without
}

TEST(MissionClosedLoop, InterceptSameSeedSameResult) {
  const sim::Scenario sc = scenario(kSeedIntercept8, 8.0, 150.0, sim::WindPreset::Light);
  auto a = std::make_unique<MissionRunner>();
  auto b = std::make_unique<MissionRunner>();
  ASSERT_TRUE(a->setup(sc, intercept_settings()).ok());
  // b is reused: it first flies another seed (its learner, tracks and plan left behind)
  MissionSettings first = intercept_settings();
  first.landing_reserve = 5.0;  // 25 s of ball task
  ASSERT_TRUE(b->setup(scenario(kSeedIntercept8 + 1, 8.0, 30.0, sim::WindPreset::Light), first).ok());
  b->run();
  ASSERT_GT(b->result().first_detection_s, 0.0);
  ASSERT_TRUE(b->setup(sc, intercept_settings()).ok());
  a->run();
  b->run();
  ASSERT_NE(a->intercept(), nullptr);
  // the figure eight was learned: the first attempt flew plans on it (the learner's last fit,
  // at the catch, need not be accepted: with seed 3 and the sixteenth session's code it was not)
  ASSERT_FALSE(a->result().attempt_log.empty());
  EXPECT_GE(a->result().attempt_log.front().plan_stats.plans, 1);
  EXPECT_EQ(a->result().attempts, b->result().attempts);
  EXPECT_EQ(a->result().transitions, b->result().transitions);
  ASSERT_EQ(a->log().size(), b->log().size());
  for (std::size_t i = 0; i < a->log().size(); ++i) {
    ASSERT_EQ(a->log()[i].interceptor, b->log()[i].interceptor) << "diverged at t = " << a->log()[i].t;
    ASSERT_EQ(a->log()[i].state, b->log()[i].state);
  }
}
