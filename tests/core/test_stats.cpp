// core/stats.hpp: quantiles against hand-computed order statistics (NumPy's linear rule) and the
// Wilson interval against its closed form evaluated independently; core/time.hpp's
// PeriodicSchedule on ticked times.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "flytrap/core/stats.hpp"
#include "flytrap/core/time.hpp"

using namespace flytrap;

TEST(Stats, QuantileInterpolatesBetweenOrderStatistics) {
  EXPECT_DOUBLE_EQ(quantile({3.0, 1.0, 2.0}, 0.5), 2.0);
  EXPECT_DOUBLE_EQ(quantile({4.0, 1.0, 3.0, 2.0}, 0.5), 2.5);  // even n: mean of the middle two
  EXPECT_DOUBLE_EQ(quantile({1.0, 10.0, 100.0}, 0.25), 5.5);   // position 0.5 between 1 and 10
  std::vector<double> v;
  for (int i = 10; i >= 0; --i) v.push_back(i);
  EXPECT_DOUBLE_EQ(quantile(v, 0.9), 9.0);
  EXPECT_DOUBLE_EQ(quantile(v, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(quantile(v, 1.0), 10.0);
  EXPECT_DOUBLE_EQ(quantile(v, 2.0), 10.0);  // q is clamped to [0, 1]
  EXPECT_DOUBLE_EQ(v.front(), 10.0);         // the caller's vector is not sorted
  EXPECT_DOUBLE_EQ(quantile({7.0}, 0.3), 7.0);
}

TEST(Stats, QuantileOfNothingIsNaN) {
  EXPECT_TRUE(std::isnan(quantile({}, 0.5)));
  EXPECT_TRUE(std::isnan(quantile({1.0, 2.0}, NAN)));
}

TEST(Stats, WilsonIntervalMatchesTheClosedForm) {
  // (p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), z = 1.96, evaluated separately
  const Interval a = wilson_interval(8, 10);
  EXPECT_NEAR(a.lo, 0.490162, 1e-6);
  EXPECT_NEAR(a.hi, 0.943318, 1e-6);
  const Interval none = wilson_interval(0, 10);  // not empty at k = 0, unlike the normal approximation
  EXPECT_DOUBLE_EQ(none.lo, 0.0);
  EXPECT_NEAR(none.hi, 0.277533, 1e-6);
  const Interval all = wilson_interval(300, 300);
  EXPECT_NEAR(all.lo, 0.987357, 1e-6);
  EXPECT_LE(all.hi, 1.0);
  // symmetric: k successes and n - k failures
  const Interval b = wilson_interval(37, 100), c = wilson_interval(63, 100);
  EXPECT_NEAR(b.lo, 1.0 - c.hi, 1e-12);
  EXPECT_NEAR(b.hi, 1.0 - c.lo, 1e-12);
}

TEST(Stats, WilsonIntervalOfNoTrialsIsEverythingAndBadCountsAreNaN) {
  const Interval z = wilson_interval(0, 0);
  EXPECT_DOUBLE_EQ(z.lo, 0.0);
  EXPECT_DOUBLE_EQ(z.hi, 1.0);
  EXPECT_TRUE(std::isnan(wilson_interval(5, 4).lo));
  EXPECT_TRUE(std::isnan(wilson_interval(-1, 4).hi));
  EXPECT_TRUE(std::isnan(wilson_interval(0, -1).lo));
}

TEST(Time, PeriodicScheduleRunsEveryPeriodOnRoundedTicks) {
  // 0.1 s on 0.05 s ticks for 10 s: every other tick, 100 runs. Without the slack,
  // `t >= last + period` on the same ticks runs 95 times: tick * 0.05 lands below last + 0.1
  // by rounding, and that run waits a tick.
  PeriodicSchedule s(0.1);
  int runs = 0, naive = 0;
  double last = -INFINITY;
  for (int k = 0; k < 200; ++k) {
    const double t = k * 0.05;
    if (s.poll(t)) ++runs;
    if (t >= last + 0.1) ++naive, last = t;
  }
  EXPECT_EQ(runs, 100);
  EXPECT_LT(naive, 100);  // what the slack is for
}

TEST(Time, PeriodicScheduleIsDueAtOnceAfterResetAndNeverAtNaN) {
  PeriodicSchedule s(0.5);
  EXPECT_TRUE(s.due(-1e9));  // a new schedule is due at once
  EXPECT_FALSE(s.due(NAN));
  s.ran(1.0);
  EXPECT_FALSE(s.due(1.49));
  EXPECT_TRUE(s.due(1.5));
  EXPECT_TRUE(s.due(1.5 - 0.5e-6));  // within the slack
  EXPECT_FALSE(s.due(1.5 - 1e-3));
  EXPECT_FALSE(s.poll(1.2));  // not due: poll does not move the schedule
  EXPECT_TRUE(s.due(1.5));
  s.reset();
  EXPECT_TRUE(s.due(1.2));
  EXPECT_DOUBLE_EQ(s.period(), 0.5);
}
