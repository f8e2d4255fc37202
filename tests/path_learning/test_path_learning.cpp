// Path learning: the fit recovers a known lemniscate (plane, size, phase, speed) from noisy,
// outlier-laden samples; the predictor's error at 0.5, 1, 2 and 4 s horizons is measured on
// simulated tracks; non-lemniscate tracks are rejected by the quality rule.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <numbers>
#include <random>

#include "flytrap/core/rotation.hpp"
#include "flytrap/estimation/path_learning.hpp"
#include "support/alloc_guard.hpp"
#include "support/lemniscate_track.hpp"

using flytrap::Stamp;
using flytrap::est::Lemniscate;
using flytrap::est::PathLearner;
using flytrap::est::PathLearnerSettings;

namespace {

Lemniscate truth_curve(double tilt_deg, double yaw_deg, double a, double b) {
  return flytrap::test::tilted_lemniscate(tilt_deg, yaw_deg, a, b);
}

using flytrap::test::Track;
Track simulate(const Lemniscate& c, double speed, double duration, double rate, double noise,
               double outlier_fraction, unsigned seed, double t0 = 0.3, double jitter = 0.0) {
  return flytrap::test::simulate_track(c, speed, duration, rate, noise, outlier_fraction, seed, t0, jitter);
}

// The mission's learner (LearnedPathSettings' defaults: 1200 samples kept, fits from 150 on) and
// a curve the size of 8 m/s light seed 92's (a 41 m, b 47.7 m).
PathLearnerSettings mission_learner() {
  PathLearnerSettings st;
  st.capacity = 1200;
  st.min_points = 150;
  return st;
}
Lemniscate seed92_curve() { return truth_curve(8, 25, 41, 47.7); }

double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized()))));
}

}  // namespace

TEST(Lemniscate, DerivativesMatchFiniteDifferences) {
  const Lemniscate c = truth_curve(12, 40, 30, 24);
  for (double t : {0.0, 0.4, 1.5707963, 2.9, 4.71238, 6.0}) {
    Eigen::Vector3d d1, d2;
    (void)c.point(t, &d1, &d2);
    const double h = 1e-5;
    const Eigen::Vector3d fd1 = (c.point(t + h) - c.point(t - h)) / (2 * h);
    Eigen::Vector3d a1, a2;
    (void)c.point(t + h, &a1);
    (void)c.point(t - h, &a2);
    const Eigen::Vector3d fd2 = (a1 - a2) / (2 * h);
    EXPECT_LT((d1 - fd1).norm(), 1e-6 * c.a) << t;
    EXPECT_LT((d2 - fd2).norm(), 1e-5 * c.a) << t;
  }
}

TEST(PathLearner, RecoversKnownLemniscateFromNoisySamples) {
  const Lemniscate c = truth_curve(10, 30, 35, 35);
  const Track tr = simulate(c, 8.0, 60.0, 15.0, 0.15, 0.03, 11);
  auto learner = std::make_unique<PathLearner>();
  for (size_t i = 0; i < tr.tau.size(); ++i) ASSERT_TRUE(learner->add(Stamp(tr.tau[i]), tr.measured[i]));
  const auto& fit = learner->fit();
  ASSERT_TRUE(fit.accepted) << fit.message.c_str();
  EXPECT_EQ(fit.status, flytrap::Status::Converged);
  EXPECT_EQ(fit.failed, 0u);
  // plane within 0.5 degrees, centre within 0.3 m, size within 1 %
  EXPECT_LT(angle_between(fit.curve.normal(), c.normal()) * 180 / std::numbers::pi, 0.5);
  EXPECT_LT((fit.curve.center - c.center).norm(), 0.3);
  EXPECT_NEAR(fit.curve.a, c.a, 0.01 * c.a);
  EXPECT_NEAR(fit.curve.b, c.b, 0.02 * c.b);
  // the long axis, up to the curve's own symmetry (u and -u describe the same figure eight)
  EXPECT_LT(angle_between(fit.curve.axis_u(), c.axis_u()) * 180 / std::numbers::pi, 1.0);
  // speed (magnitude; the sign is the direction of travel in the fitted parametrization)
  EXPECT_NEAR(std::abs(fit.speed), 8.0, 0.08);
  // perimeter of Bernoulli's lemniscate = 5.24411 a
  EXPECT_NEAR(fit.perimeter, 5.244115 * c.a, 0.01 * fit.perimeter);
  // phase: the predicted position now is close to the truth
  const auto now = learner->predict_target(tr.tau.back());
  EXPECT_LT((now.p - tr.truth.back()).norm(), 0.3);
  EXPECT_LT((now.v - tr.truth_velocity.back()).norm(), 0.3);
  EXPECT_LT(fit.rms, 0.35);
  EXPECT_GT(fit.coverage, 0.95);
}

// The Gauss-Newton stop (shape_tolerance, relative decrease of the squared-distance sum): a
// cold fit stops well before its 25 iterations and lands where running all of them does. Near the
// minimum a cost left on the table of dC moves a parameter by about sqrt(2 dC / h), h ~ the
// number of points per m^2: here a few millimetres at most. A stop 200 times looser (2 % of
// the sum) already moves the centre by 1.2 cm and fails the 1 cm bound.
TEST(PathLearner, ColdFitStopsWhenConvergedWhereAllIterationsLand) {
  const Lemniscate c = truth_curve(10, 30, 35, 35);
  const Track tr = simulate(c, 8.0, 60.0, 15.0, 0.15, 0.03, 11);
  PathLearnerSettings all;
  all.shape_tolerance = 0.0;
  auto stopped = std::make_unique<PathLearner>();
  auto full = std::make_unique<PathLearner>(all);
  for (size_t i = 0; i < tr.tau.size(); ++i) {
    ASSERT_TRUE(stopped->add(Stamp(tr.tau[i]), tr.measured[i]));
    ASSERT_TRUE(full->add(Stamp(tr.tau[i]), tr.measured[i]));
  }
  const auto& a = stopped->fit();
  const auto& b = full->fit();
  ASSERT_TRUE(a.accepted) << a.message.c_str();
  ASSERT_TRUE(b.accepted) << b.message.c_str();
  EXPECT_LE(a.iterations + 8, b.iterations) << a.iterations << " against " << b.iterations;
  EXPECT_LT((a.curve.center - b.curve.center).norm(), 0.01);
  EXPECT_NEAR(a.curve.a, b.curve.a, 0.01);
  EXPECT_NEAR(a.curve.b, b.curve.b, 0.01);
  EXPECT_NEAR(a.rms, b.rms, 1e-3);
  EXPECT_NEAR(a.speed, b.speed, 1e-3);
}

// A cold fit starts from the samples' robust extents. A track that saw one lobe a quarter as
// often as the other (the interceptor follows the target around one end of the arena more)
// moved the centroid, the old start, metres towards the other lobe; from there the fit never
// found the curve: 0 of these 20 accepted (8 m/s light seed 92 flew 638 s without an accepted
// fit, docs/results.md). The curve is the size of that seed's (a 41 m, b 47.7 m), sampled as
// the mission samples it (10 Hz, 1200 kept, noise 0.3 m).
TEST(PathLearner, ColdFitFindsAFigureEightWhoseLobesWereSeenUnequally) {
  const PathLearnerSettings st = mission_learner();
  const Lemniscate c = seed92_curve();
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const Track tr = simulate(c, 8.0, 150.0, 10.0, 0.3, 0.0, seed);
    auto learner = std::make_unique<PathLearner>(st);
    int kept_b = 0;
    for (size_t i = 0; i < tr.tau.size(); ++i) {
      const bool lobe_b = (tr.truth[i] - c.center).dot(c.axis_u()) < 0;
      if (lobe_b && kept_b++ % 4 != 0) continue;
      ASSERT_TRUE(learner->add(Stamp(tr.tau[i]), tr.measured[i]));
    }
    const auto& fit = learner->fit();
    ASSERT_TRUE(fit.accepted) << "seed " << seed << ": " << fit.message.c_str();
    EXPECT_LT((fit.curve.center - c.center).norm(), 0.2) << seed;
    EXPECT_NEAR(fit.curve.a, c.a, 0.01 * c.a) << seed;
    EXPECT_NEAR(fit.curve.b, c.b, 0.01 * c.b) << seed;
  }
}

// The curve parameters follow each branch in time order; after a gap they start from the
// closest point. A track that resumes right at the crossing starts on either branch, and a
// start on the wrong one was followed outwards, metres off, fit after fit (a sample 3.9 m off at
// its parameter was 0.06 m from the curve on the other branch). Here the track is lost for
// 1.5 s before each pass of the crossing: without moving such points to their closest
// parameter none of these 10 fits is accepted, with one round of it 8, with the three rounds 10.
// The phase line skips the points whose arc length jumps further than the target can fly:
// without that, a jump of half the perimeter at the crossing gives seed 1 a phase rms of 60 m.
TEST(PathLearner, ColdFitRecoversTheBranchesWhenTheTrackResumesAtTheCrossing) {
  const PathLearnerSettings st = mission_learner();
  const Lemniscate c = seed92_curve();
  for (unsigned seed = 1; seed <= 10; ++seed) {
    const Track tr = simulate(c, 8.0, 150.0, 10.0, 0.2, 0.0, seed);
    std::vector<double> passes;
    for (size_t i = 0; i < tr.tau.size(); ++i)
      if ((tr.truth[i] - c.center).norm() < 0.45) passes.push_back(tr.tau[i]);
    ASSERT_GE(passes.size(), 8u);
    auto learner = std::make_unique<PathLearner>(st);
    for (size_t i = 0; i < tr.tau.size(); ++i) {
      const bool lost = std::any_of(passes.begin(), passes.end(),
                                    [&](double p) { return tr.tau[i] > p - 1.5 && tr.tau[i] < p - 0.01; });
      if (!lost) {
        ASSERT_TRUE(learner->add(Stamp(tr.tau[i]), tr.measured[i]));
      }
    }
    const auto& fit = learner->fit();
    ASSERT_TRUE(fit.accepted) << "seed " << seed << ": " << fit.message.c_str();
    EXPECT_LT((fit.curve.center - c.center).norm(), 0.2) << seed;
    EXPECT_LT(fit.phase_rms, 0.5) << seed;
    EXPECT_NEAR(std::abs(fit.speed), 8.0, 0.1) << seed;
  }
}

TEST(PathLearner, AspectRatioAndPartialCoverage) {
  // a flatter figure eight, observed for only 70 % of one loop: the fit still converges on the
  // shape but the coverage rule must flag insufficient coverage when it is below the limit.
  const Lemniscate c = truth_curve(-8, 110, 30, 22);
  const Track tr = simulate(c, 6.0, 0.7 * 5.0 * 30 / 6.0, 15.0, 0.1, 0.0, 5);
  PathLearnerSettings st;
  st.accept_coverage = 0.9;
  auto learner = std::make_unique<PathLearner>(st);
  for (size_t i = 0; i < tr.tau.size(); ++i) learner->add(Stamp(tr.tau[i]), tr.measured[i]);
  const auto& fit = learner->fit();
  EXPECT_LT(fit.coverage, 0.9);
  EXPECT_FALSE(fit.accepted);
  EXPECT_EQ(fit.status, flytrap::Status::Rejected);
  EXPECT_NE(fit.message.view().find("coverage"), std::string_view::npos);
  // the fit is otherwise good: coverage is the one test it fails
  EXPECT_EQ(fit.failed, flytrap::est::kFitCoverage);
}

TEST(PathLearner, ColdStartsFindTheShapeFromHalfALap) {
  // 14 s of track at 8 m/s on a 41 x 43 m figure eight (the size of 8 m/s light seed 301's):
  // about half a lap. The extents see a shorter curve than the true one, and from their start
  // alone Gauss-Newton settles on a wrong, shorter shape (rms 2-6 m); among the longer,
  // shifted starts one reaches the true shape (rms at the 0.15 m noise).
  const Lemniscate c = flytrap::test::tilted_lemniscate(8, 10, 41, 43, Eigen::Vector3d(50, 20, 11));
  for (double t0 : {1.0, 2.0, 4.0, 5.0}) {
    const Track tr = simulate(c, 8.0, 14.0, 10.0, 0.15, 0.0, 7, t0);
    auto fit_with = [&](int starts) {
      PathLearnerSettings st;
      st.min_points = 60;
      st.cold_starts = starts;
      auto learner = std::make_unique<PathLearner>(st);
      for (size_t i = 0; i < tr.tau.size(); ++i) learner->add(Stamp(tr.tau[i]), tr.measured[i]);
      return learner->fit();
    };
    const auto one = fit_with(1);
    const auto five = fit_with(5);
    EXPECT_GT(one.rms, 1.5) << "t0 " << t0 << ": the premise, one start fails";
    EXPECT_LT(five.rms, 0.3) << "t0 " << t0;
    EXPECT_NEAR(five.curve.a, 41.0, 1.5) << "t0 " << t0;
    EXPECT_NEAR(five.curve.b, 43.0, 2.5) << "t0 " << t0;
    EXPECT_LT((five.curve.center - c.center).norm(), 1.5) << "t0 " << t0;
    EXPECT_GT(five.coverage, 0.45);  // half a lap: accepted once accept_coverage allows it
  }
  PathLearnerSettings bad;
  bad.cold_starts = 0;
  EXPECT_FALSE(bad.validate());
}

TEST(PathLearner, PredictionErrorAtHorizons) {
  // Simulated tracks: 3 seeds, random plane and size, speed 8 m/s with +-3 % jitter, detections
  // at 15 Hz with 0.2 m noise and 3 % outliers; learn for 45 s, then predict 0.5 .. 4 s ahead at
  // 40 instants of the next 20 s (refitting every 0.5 s). The errors are printed (the figures in
  // docs/interception.md) and bounded.
  const double horizons[4] = {0.5, 1.0, 2.0, 4.0};
  double sum[4] = {}, worst[4] = {};
  int n = 0;
  for (unsigned seed : {1u, 2u, 3u}) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> tilt(-15, 15), yaw(0, 180), size(28, 40);
    const Lemniscate c = truth_curve(tilt(rng), yaw(rng), size(rng), size(rng));
    const Track tr = simulate(c, 8.0, 70.0, 15.0, 0.2, 0.03, 100 + seed, 0.3, 0.03);
    auto learner = std::make_unique<PathLearner>();
    size_t i = 0;
    for (; tr.tau[i] < 45.0; ++i) learner->add(Stamp(tr.tau[i]), tr.measured[i]);
    for (int q = 0; q < 40; ++q) {
      const double now = 45.0 + 0.5 * q;
      for (; tr.tau[i] <= now; ++i) learner->add(Stamp(tr.tau[i]), tr.measured[i]);
      ASSERT_TRUE(learner->fit().accepted) << learner->last_fit().message.c_str();
      for (int h = 0; h < 4; ++h) {
        const size_t j = i - 1 + static_cast<size_t>(std::lround(horizons[h] * 15.0));
        const double e = (learner->predict_target(tr.tau[j]).p - tr.truth[j]).norm();
        sum[h] += e;
        worst[h] = std::max(worst[h], e);
      }
      ++n;
    }
  }
  const double bound[4] = {0.6, 0.8, 1.2, 2.0};  // metres; the gripper cage is ~0.5 m across
  for (int h = 0; h < 4; ++h) {
    std::printf("prediction horizon %.1f s: mean error %.3f m, max %.3f m\n", horizons[h], sum[h] / n, worst[h]);
    EXPECT_LT(sum[h] / n, bound[h]) << horizons[h];
  }
}

TEST(PathLearner, BallHangsAlongEffectiveGravity) {
  flytrap::est::PathPrediction target;
  target.p = Eigen::Vector3d(0, 0, 10);
  target.a = Eigen::Vector3d(4.8, 0, 0);  // turning at 8 m/s on a ~13 m radius
  const Eigen::Vector3d ball = PathLearner::ball_below(target, 1.45);
  EXPECT_NEAR((ball - target.p).norm(), 1.45, 1e-12);
  EXPECT_LT(ball.x(), -0.5);  // swings out, away from the centre of the turn
  EXPECT_NEAR(std::atan2(-ball.x(), target.p.z() - ball.z()), std::atan2(4.8, 9.8066), 1e-12);
  target.a.setZero();
  EXPECT_NEAR(PathLearner::ball_below(target, 1.45).z(), 10 - 1.45, 1e-12);
}

TEST(PathLearner, RejectsNonLemniscateTrack) {
  // a circle of radius 20 m: no figure eight fits it within the acceptance limits
  auto learner = std::make_unique<PathLearner>();
  std::mt19937 rng(9);
  std::normal_distribution<double> n01(0, 0.1);
  for (int i = 0; i < 900; ++i) {
    const double tau = i / 15.0, ang = 8.0 * tau / 20.0;
    learner->add(Stamp(tau), Eigen::Vector3d(50 + 20 * std::cos(ang) + n01(rng), 20 + 20 * std::sin(ang), 12));
  }
  const auto& fit = learner->fit();
  EXPECT_FALSE(fit.accepted);
  EXPECT_GT(fit.max_distance, 2.5);
  EXPECT_EQ(fit.status, flytrap::Status::Rejected);
  EXPECT_TRUE(fit.failed & flytrap::est::kFitMaxDistance) << fit.failed;
  EXPECT_FALSE(fit.failed & flytrap::est::kFitNonFinite);
}

TEST(PathLearner, BadInputAndNotReady) {
  auto learner = std::make_unique<PathLearner>();
  EXPECT_EQ(learner->fit().status, flytrap::Status::NotReady);
  EXPECT_TRUE(learner->add(Stamp(1.0), Eigen::Vector3d(1, 2, 3)));
  EXPECT_EQ(learner->add(Stamp(1.0), Eigen::Vector3d(1, 2, 3)).status, flytrap::Status::Rejected);
  EXPECT_EQ(learner->add(Stamp(0.5), Eigen::Vector3d(1, 2, 3)).status, flytrap::Status::Rejected);
  EXPECT_EQ(learner->add(Stamp(2.0), Eigen::Vector3d(NAN, 2, 3)).status, flytrap::Status::Rejected);
  EXPECT_EQ(learner->add(Stamp(NAN), Eigen::Vector3d(1, 2, 3)).status, flytrap::Status::Rejected);
  EXPECT_EQ(learner->rejected(), 4);
  EXPECT_EQ(learner->size(), 1);
  PathLearnerSettings bad;
  bad.min_points = 1;
  auto b = std::make_unique<PathLearner>(bad);
  for (int i = 0; i < 20; ++i) b->add(Stamp(i), Eigen::Vector3d(i, 0, 0));
  EXPECT_EQ(b->fit().status, flytrap::Status::InvalidInput);
  // a prediction before any fit is finite (zeros), never NaN
  EXPECT_TRUE(learner->predict_target(3.0).p.allFinite());
}

TEST(PathLearner, AddAndFitAllocateNothing) {
  const Lemniscate c = truth_curve(5, 20, 30, 30);
  const Track tr = simulate(c, 8.0, 40.0, 15.0, 0.1, 0.0, 3);
  for (const int starts : {1, 5}) {  // one cold start, and the intercept's five
    SCOPED_TRACE(starts);
    PathLearnerSettings st;
    st.cold_starts = starts;
    auto learner = std::make_unique<PathLearner>(st);
    size_t i = 0;
    for (; i < tr.tau.size() / 2; ++i) learner->add(Stamp(tr.tau[i]), tr.measured[i]);
    flytrap::test::AllocationGuard guard;
    Eigen::internal::set_is_malloc_allowed(false);
    for (; i < tr.tau.size() - 10; ++i) learner->add(Stamp(tr.tau[i]), tr.measured[i]);
    const flytrap::est::PathFit cold = learner->fit();  // the first fit is cold, from every start
    for (; i < tr.tau.size(); ++i) learner->add(Stamp(tr.tau[i]), tr.measured[i]);
    const auto& fit = learner->fit();  // warm from the accepted one
    const auto pr = learner->predict_target(tr.tau.back() + 1.0);
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(guard.allocations(), 0u);
    EXPECT_TRUE(cold.accepted) << cold.message.c_str();
    EXPECT_TRUE(fit.accepted) << fit.message.c_str();
    EXPECT_TRUE(pr.p.allFinite());
  }
}
