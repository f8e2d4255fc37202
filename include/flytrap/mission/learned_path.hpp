#pragma once
// LearnedTargetPath: the target's figure eight learned online from the filtered target track, at
// the guidance rate. Every guidance tick (any state) observe() feeds a well-tracked estimate to
// an est::PathLearner every `sample_period` and refits every `fit_period`. Two users:
//  - the predictive intercept (mission/intercept_strategy.hpp) plans on it;
//  - the chase's turn guard (GuidanceSettings::catch_turn_horizon) asks it how hard the target
//    will turn over the next seconds: peak_accel_ahead(). A chase attempt takes 2.3-3.2 s, and
//    the attempts that met a turn during it (the target's acceleration above 4 m/s^2 at its
//    peak) were a third of all attempts, all missed by more than 0.6 m (docs/results.md,
//    nineteenth session). Until a figure eight is fitted, TargetTurnTrend (below) answers the
//    same question from the last seconds of the track.
//
// observe() and peak_accel_ahead() of both allocate nothing (buffers sized at construction).

#include <Eigen/Core>
#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>

#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"
#include "flytrap/estimation/path_learning.hpp"
#include "flytrap/mission/guidance.hpp"

namespace flytrap::mission {

struct LearnedPathSettings {
  /// the chase's turn-guard path (mission.chase_path); the intercept's adds five cold starts
  /// (intercept_learner_settings(); InterceptStrategySettings::learner says why)
  est::PathLearnerSettings learner{.capacity = 1200, .min_points = 150};
  double sample_period = 0.1;    ///< target track samples fed to the learner [s]
  double fit_period = 0.5;       ///< refit period [s]
  double max_track_sigma = 1.0;  ///< only well-tracked target estimates are learned from [m]

  /// Positive periods and sigma, and the learner's own checks; messages start with the field.
  [[nodiscard]] Result validate() const {
    if (Result r = first_error({check_positive(sample_period, "sample_period"),
                                check_positive(fit_period, "fit_period"),
                                check_positive(max_track_sigma, "max_track_sigma")});
        !r)
      return r;
    if (Result r = learner.validate(); !r) return Result::error(r.status, "learner.%s", r.message.c_str());
    return Result::success();
  }
};

/// The intercept's learner (mission.intercept.learner): LearnedPathSettings' with five starting
/// shapes until its first accepted fit (InterceptStrategySettings::learner says why).
inline est::PathLearnerSettings intercept_learner_settings() {
  est::PathLearnerSettings l = LearnedPathSettings{}.learner;
  l.cold_starts = 5;
  return l;
}

/// Rejected refits counted by the acceptance test they failed (est::FitTest; a fit that fails
/// several tests counts in each); `other`: rejected before the tests (too few points, bad settings).
struct FitRejections {
  int rms = 0, max_distance = 0, coverage = 0, phase_rms = 0, outliers = 0, non_finite = 0, other = 0;

  void count(const est::PathFit& f) {
    if (f.accepted) return;
    rms += (f.failed & est::kFitRms) ? 1 : 0;
    max_distance += (f.failed & est::kFitMaxDistance) ? 1 : 0;
    coverage += (f.failed & est::kFitCoverage) ? 1 : 0;
    phase_rms += (f.failed & est::kFitPhaseRms) ? 1 : 0;
    outliers += (f.failed & est::kFitOutliers) ? 1 : 0;
    non_finite += (f.failed & est::kFitNonFinite) ? 1 : 0;
    other += f.failed == 0 ? 1 : 0;
  }
};

class LearnedTargetPath {
 public:
  explicit LearnedTargetPath(const LearnedPathSettings& s = {})
      : s_(s), learner_(s.learner), sample_(s.sample_period), fit_(s.fit_period) {}

  void reset() {
    learner_.reset();
    sample_.reset();
    fit_.reset();
    unfitted_ = false;
    last_sample_s_ = -INFINITY;
    fits_ = accepted_fits_ = 0;
    rejections_ = {};
  }

  /// One guidance tick at time t: sample the target estimate (valid, sigma under
  /// max_track_sigma, under 0.5 s old) and refit when due and a sample has been added since the
  /// last fit (while the track is lost a refit would fit the same samples to the same result).
  /// Both periods run on PeriodicSchedule, whose slack keeps them at 10 Hz and 2 Hz on the ticks.
  void observe(double t, const TrackEstimate& target) {
    if (target.valid && target.position_sigma < s_.max_track_sigma && target.age_s < 0.5 && sample_.due(t)) {
      if (learner_.add(Stamp(t), target.position)) {
        unfitted_ = true;
        last_sample_s_ = t;
      }
      sample_.ran(t);
    }
    if (unfitted_ && fit_.due(t) && learner_.size() >= s_.learner.min_points) {
      const est::PathFit& f = learner_.fit();
      accepted_fits_ += f.accepted ? 1 : 0;
      rejections_.count(f);
      ++fits_;
      unfitted_ = false;
      fit_.ran(t);
    }
  }

  [[nodiscard]] bool accepted() const { return learner_.last_fit().accepted; }
  /// The time of the last sample learned from (-inf: none since construction or reset()).
  [[nodiscard]] double last_sample_s() const { return last_sample_s_; }
  /// Refits since construction or reset(), and how many of them were accepted.
  [[nodiscard]] int fits() const { return fits_; }
  [[nodiscard]] int accepted_fits() const { return accepted_fits_; }
  /// The rejected refits since construction or reset(), by the test they failed.
  [[nodiscard]] const FitRejections& rejections() const { return rejections_; }

  /// The largest horizontal acceleration of the target on the fitted path over [t, t + horizon]
  /// (sampled every `step` seconds, both ends included); NaN without an accepted fit.
  [[nodiscard]] double peak_accel_ahead(double t, double horizon, double step = 0.1) const {
    if (!accepted() || !(horizon >= 0.0) || !(step > 0.0)) return NAN;
    const int n = static_cast<int>(std::ceil(horizon / step - 1e-9));
    double peak = 0.0;
    for (int k = 0; k <= n; ++k)
      peak = std::max(peak, learner_.predict_target(t + std::min(k * step, horizon)).a.head<2>().norm());
    return peak;
  }

  [[nodiscard]] const est::PathLearner& learner() const { return learner_; }
  [[nodiscard]] const LearnedPathSettings& settings() const { return s_; }

 private:
  LearnedPathSettings s_;
  est::PathLearner learner_;
  PeriodicSchedule sample_, fit_;
  bool unfitted_ = false;  ///< a sample was added since the last fit
  double last_sample_s_ = -INFINITY;
  int fits_ = 0, accepted_fits_ = 0;
  FitRejections rejections_;
};

/// The target's coming turn from its recent track alone, for when no figure eight is fitted yet
/// (the first 15-30 s of a track, when most chase attempts start): the filtered horizontal
/// velocity over the last `window` seconds is fitted by a quadratic in time, v(tau) = v0 + a tau +
/// j tau^2 / 2, and the acceleration normal to v0 is extrapolated linearly: the peak over the
/// next `horizon` seconds is max(|a_n|, |a_n + j_n horizon|). On a figure eight the normal
/// acceleration grows steadily from the crossing to a lobe's tip (v^2 times a curvature that is
/// proportional to the distance from the centre), so its rate says whether a turn is coming.
/// Offline, on 10 chase trials' logs (8 m/s, light wind, the guard off;
/// scripts/turn_forecast_offline.py), a 2 s window flagged 83 % of the moments with a turn over
/// 3.5 m/s^2 in the next 3 s (none flagged by the current acceleration) and 10 % of the straight
/// ones (peak under 2.5) at a 3 m/s^2 threshold; 56 % and none at the guard's 4 m/s^2.
class TargetTurnTrend {
 public:
  static constexpr int kCapacity = 128;  ///< samples kept (6.4 s at the 20 Hz guidance rate)

  explicit TargetTurnTrend(double window_s = 2.0) : window_(window_s) {}

  void reset() { count_ = head_ = 0; }

  /// A guidance tick: keeps the estimate's horizontal velocity if it is well tracked (valid,
  /// sigma under max_sigma, under 0.5 s old) and newer than the last sample.
  void observe(double t, const TrackEstimate& target, double max_sigma) {
    if (!(target.valid && target.position_sigma < max_sigma && target.age_s < 0.5)) return;
    if (!std::isfinite(t) || !target.velocity.head<2>().allFinite()) return;
    if (count_ > 0 && !(t > stamp_[(head_ + kCapacity - 1) % kCapacity])) return;  // out of order
    stamp_[head_] = t;
    velocity_[head_] = target.velocity.head<2>();
    head_ = (head_ + 1) % kCapacity;
    count_ = std::min(count_ + 1, kCapacity);
  }

  /// The peak horizontal acceleration over [t, t + horizon] extrapolated from the samples in
  /// (t - window, t]; NaN when they span less than 80 % of the window (or are fewer than 8),
  /// or the target moves slower than 2 m/s (no direction to turn from).
  [[nodiscard]] double peak_accel_ahead(double t, double horizon) const {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Matrix<double, 3, 2> B = Eigen::Matrix<double, 3, 2>::Zero();
    int n = 0;
    double oldest = t;
    for (int k = 0; k < count_; ++k) {
      const int i = (head_ + kCapacity - 1 - k) % kCapacity;  // newest first
      const double tau = stamp_[i] - t;
      if (tau > 0.0) continue;
      if (tau <= -window_) break;
      const Eigen::Vector3d phi(1.0, tau, 0.5 * tau * tau);
      A.noalias() += phi * phi.transpose();
      B.noalias() += phi * velocity_[i].transpose();
      oldest = stamp_[i];
      ++n;
    }
    if (n < 8 || t - oldest < 0.8 * window_) return NAN;
    const Eigen::Matrix<double, 3, 2> c = A.ldlt().solve(B);  // rows: v0, a, j
    const Eigen::Vector2d v0 = c.row(0).transpose();
    if (!(v0.norm() >= 2.0)) return NAN;
    const Eigen::Vector2d normal(-v0.y() / v0.norm(), v0.x() / v0.norm());
    const double a_n = c.row(1).dot(normal), j_n = c.row(2).dot(normal);
    return std::max(std::abs(a_n), std::abs(a_n + j_n * horizon));
  }

  [[nodiscard]] double window() const { return window_; }

 private:
  double window_;
  std::array<double, kCapacity> stamp_{};
  std::array<Eigen::Vector2d, kCapacity> velocity_{};
  int count_ = 0, head_ = 0;
};

}  // namespace flytrap::mission
