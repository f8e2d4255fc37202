#pragma once
// Path learning: fit the target UAV's figure eight online from its filtered track, and predict
// where the target and its tethered ball will be.
//
// Model. The target flies a Bernoulli-type lemniscate in a tilted plane at (piecewise) constant
// speed along the curve:
//
//   in-plane:  L(t) = [ a cos t / (1 + sin^2 t),  b sin t cos t / (1 + sin^2 t) ],  t in [0, 2 pi)
//   3-D:       P(t) = c + E (Rot(theta) L(t)),   E = [e1 e2] an orthonormal basis of the plane
//
// (b = a is the classical lemniscate of Bernoulli; a free b absorbs figure eights of other aspect
// ratios.) Along the curve the target moves with arc length s(tau) = s0 + v (tau - tau_ref)
// (v signed: the direction of travel), so the prediction at any time is exact for the model.
//
// Fitting, every call of `fit()`:
//  1. Plane: principal axes of the stored points, refit once without the points whose distance
//     to the plane exceeds max(3 * 1.4826 MAD, plane_floor) (robust to detection outliers).
//  2. In-plane shape (c, theta, a, b): orthogonal-distance regression by Gauss-Newton on the
//     five shape parameters with each point's curve parameter t_i eliminated (variable
//     projection: at the closest point the residual is orthogonal to the tangent, so the partial
//     Jacobian is the reduced one to first order). t_i are tracked in time order with a window
//     around the previous point's parameter, so points near the crossing at the centre stay on
//     their own branch; a point left far from the curve at its parameter but close to it
//     elsewhere (on the wrong branch) takes the closest parameter, then gross outliers are
//     excluded. A cold fit starts from the points' robust extents in the plane.
//  3. Phase and speed: arc lengths s_i = S(t_i), unwrapped in time order, fitted by a line over
//     the last `speed_window_s` seconds (the target changes speed during a trial).
//  4. Quality: RMS and maximum orthogonal distance of the observations to the fitted curve (the
//     directed Hausdorff distance observations -> curve), the coverage of the curve by the
//     observations (fraction of arc-length bins hit), and the phase-fit residual. `accepted` is
//     true when all are inside the settings' limits.
//
// Ball. The ball hangs on a tether of length l under the target. In a steady turn it hangs along
// the effective gravity g_eff = -g e3 - a_target (quasi-static pendulum), so
//   ball = target + l * g_eff / |g_eff|,
// which reproduces the ~0.5 m swing-out of a 1.45 m tether in the turns at 8 m/s.
//
// Real time: all storage is allocated at construction; add() and fit() allocate nothing.

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"

namespace flytrap::est {

/// A lemniscate in a tilted plane (see the file comment for the equations).
struct Lemniscate {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX();  ///< plane basis, first axis
  Eigen::Vector3d e2 = Eigen::Vector3d::UnitY();  ///< plane basis, second axis
  double theta = 0.0;  ///< in-plane rotation of the long axis from e1 (rad)
  double a = 30.0;     ///< half length of the long axis (m)
  double b = 30.0;     ///< lateral scale (m); b = a for Bernoulli's lemniscate

  [[nodiscard]] Eigen::Vector3d normal() const { return e1.cross(e2); }
  /// Long axis and lateral axis in world frame.
  [[nodiscard]] Eigen::Vector3d axis_u() const { return std::cos(theta) * e1 + std::sin(theta) * e2; }
  [[nodiscard]] Eigen::Vector3d axis_v() const { return -std::sin(theta) * e1 + std::cos(theta) * e2; }

  /// In-plane unrotated shape and its first two derivatives with respect to t.
  static void shape(double t, double a, double b, Eigen::Vector2d& L, Eigen::Vector2d* dL = nullptr,
                    Eigen::Vector2d* ddL = nullptr) {
    const double s = std::sin(t), c = std::cos(t);
    const double D = 1.0 + s * s;
    L << a * c / D, b * s * c / D;
    if (dL || ddL) {
      // x = a c / D, y = b s c / D with D' = 2 s c, D'' = 2 (c^2 - s^2)
      const double Dp = 2 * s * c, Dpp = 2 * (c * c - s * s);
      const double fx = c, fxp = -s, fxpp = -c;                                // numerator x / a
      const double fy = s * c, fyp = c * c - s * s, fypp = -4 * s * c;         // numerator y / b
      auto q1 = [&](double f, double fp) { return (fp * D - f * Dp) / (D * D); };
      auto q2 = [&](double f, double fp, double fpp) {
        return fpp / D - 2 * fp * Dp / (D * D) - f * Dpp / (D * D) + 2 * f * Dp * Dp / (D * D * D);
      };
      if (dL) *dL << a * q1(fx, fxp), b * q1(fy, fyp);
      if (ddL) *ddL << a * q2(fx, fxp, fxpp), b * q2(fy, fyp, fypp);
    }
  }

  /// 3-D point at curve parameter t, and optionally dP/dt, d2P/dt2.
  [[nodiscard]] Eigen::Vector3d point(double t, Eigen::Vector3d* dP = nullptr,
                                      Eigen::Vector3d* ddP = nullptr) const {
    Eigen::Vector2d L, dL, ddL;
    shape(t, a, b, L, &dL, &ddL);
    const Eigen::Vector3d u = axis_u(), v = axis_v();
    if (dP) *dP = dL.x() * u + dL.y() * v;
    if (ddP) *ddP = ddL.x() * u + ddL.y() * v;
    return center + L.x() * u + L.y() * v;
  }
};

struct PathLearnerSettings {
  int capacity = 4096;            ///< observations kept (oldest dropped)
  int min_points = 60;            ///< no fit below this many observations
  double speed_window_s = 20.0;   ///< phase/speed fitted over the most recent window
  int gauss_newton_iterations = 25;  ///< cold start (first fit)
  int warm_iterations = 4;           ///< later fits start from the previous one
  /// Until a fit is first accepted, the (cold) fits try this many starting shapes and keep the
  /// one closest to the data: the extents' shape, then 1.4 and 1.8 times as long, shifted either
  /// way along the axis. Before a full lap the track's extent is shorter than the curve and the
  /// extents' start fell into a shorter wrong shape (rms ~1.8 m) the fit kept for seconds.
  /// (Later cold fits, after a rejected one, have the whole track: one start.)
  int cold_starts = 1;
  /// Gauss-Newton stops when an iteration lowers the squared-distance sum by less than this
  /// fraction of it (0: runs every iteration). Without it a cold fit ran all 25 iterations and
  /// a warm one all 4: over 1200 samples 7.4 -> 5.5 ms cold, 1.9 -> 0.9 ms warm
  /// (bench_path_learning, docs/results.md twenty-second session), the fits within millimetres.
  double shape_tolerance = 1e-4;
  double max_speed = 15.0;        ///< plausible target speed (m/s), bounds parameter tracking
  double plane_floor = 0.3;       ///< minimum plane-outlier threshold (m)
  // acceptance
  double accept_rms = 0.6;        ///< RMS orthogonal distance (m)
  double accept_max = 2.5;        ///< max orthogonal distance (directed Hausdorff, m)
  double accept_coverage = 0.6;   ///< fraction of the curve seen
  double accept_phase_rms = 2.0;  ///< RMS of the arc-length line fit (m)
  double accept_outlier_fraction = 0.2;  ///< at most this fraction excluded as outliers
  double min_size = 3.0;          ///< smallest plausible a (m)
  double max_size = 200.0;        ///< largest plausible a (m)

  [[nodiscard]] Result validate() const {
    if (capacity < 16) return Result::error(Status::InvalidInput, "capacity must be >= 16 (got %d)", capacity);
    if (cold_starts < 1 || cold_starts > 16)
      return Result::error(Status::InvalidInput, "cold_starts must be in [1, 16] (got %d)", cold_starts);
    if (min_points < 10 || min_points > capacity)
      return Result::error(Status::InvalidInput, "min_points must be in [10, capacity] (got %d)", min_points);
    return first_error({check_positive(speed_window_s, "speed_window_s"), check_positive(max_speed, "max_speed"),
                        check_positive(accept_rms, "accept_rms"), check_positive(accept_max, "accept_max"),
                        check_in_range(accept_coverage, 0.0, 1.0, "accept_coverage"),
                        check_positive(accept_phase_rms, "accept_phase_rms"),
                        check_in_range(shape_tolerance, 0.0, 1.0, "shape_tolerance"),
                        check_positive(min_size, "min_size"), check_positive(max_size - min_size, "max_size - min_size")});
  }
};

/// The acceptance tests of a fit (bit flags of PathFit::failed).
enum FitTest : unsigned {
  kFitRms = 1u << 0,          ///< rms > accept_rms
  kFitMaxDistance = 1u << 1,  ///< max_distance > accept_max
  kFitCoverage = 1u << 2,     ///< coverage < accept_coverage
  kFitPhaseRms = 1u << 3,     ///< phase_rms > accept_phase_rms
  kFitOutliers = 1u << 4,     ///< outlier_fraction > accept_outlier_fraction
  kFitNonFinite = 1u << 5,    ///< the fit produced non-finite values
};

/// The fitted path and how much to trust it.
struct PathFit {
  Status status = Status::NotReady;
  Message message;
  Lemniscate curve;
  double perimeter = 0.0;    ///< arc length of one full figure eight (m)
  double speed = 0.0;        ///< signed speed along the arc (m/s)
  double s_ref = 0.0;        ///< arc length at tau_ref
  double tau_ref = 0.0;      ///< reference time (s), the newest observation
  double rms = 0.0;          ///< RMS orthogonal distance of observations to the curve (m)
  double max_distance = 0.0; ///< max orthogonal distance (directed Hausdorff obs -> curve, m)
  double coverage = 0.0;     ///< fraction of arc-length bins containing observations
  double phase_rms = 0.0;    ///< RMS residual of the arc-length line fit (m)
  double plane_rms = 0.0;    ///< RMS out-of-plane distance of the inliers (m)
  double outlier_fraction = 0.0;  ///< observations excluded as outliers (plane or shape)
  int points = 0;
  int iterations = 0;
  unsigned failed = 0;  ///< FitTest flags of the acceptance tests this fit failed (0 before assess)
  bool accepted = false;
};

/// Predicted kinematic state.
struct PathPrediction {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
};

class PathLearner {
 public:
  static constexpr int kTable = 1024;  ///< arc-length table resolution over one period
  static constexpr int kCoverageBins = 48;

  explicit PathLearner(const PathLearnerSettings& settings = {}) : settings_(settings) {
    const int n = std::max(settings_.capacity, 16);
    stamps_.resize(n);
    points_.resize(n);
    local_.resize(n);
    param_.resize(n);
    dist_.resize(n);
    residual_.resize(n);
    best_param_.resize(n);
    inlier_.resize(n);
  }

  [[nodiscard]] const PathLearnerSettings& settings() const { return settings_; }
  [[nodiscard]] int size() const { return count_; }
  [[nodiscard]] long rejected() const { return gate_.rejected() + rejected_nan_; }
  [[nodiscard]] const PathFit& last_fit() const { return fit_; }

  void reset() {
    count_ = head_ = assigned_ = dropped_ = 0;
    gate_.reset();
    rejected_nan_ = 0;
    fit_ = PathFit{};
    ever_accepted_ = false;
  }

  /// Add a target observation (world frame). NaN, duplicated or out-of-order stamps are rejected.
  Result add(Stamp stamp, const Eigen::Vector3d& position) {
    if (!position.allFinite()) {
      ++rejected_nan_;
      return Result::error(Status::Rejected, "target position is not finite");
    }
    if (!gate_.accept(stamp)) return Result::error(Status::Rejected, "stamp %g is not newer than %g", stamp.sec, gate_.last().sec);
    const int cap = static_cast<int>(points_.size());
    const int idx = (head_ + count_) % cap;
    if (count_ < cap) {
      ++count_;
    } else {
      head_ = (head_ + 1) % cap;
      ++dropped_;  // the oldest observation (and its curve parameter) leaves the window
    }
    stamps_[idx] = stamp.sec;
    points_[idx] = position;
    return Result::success();
  }

  /// Refit the path to the stored observations. Allocation-free.
  const PathFit& fit() {
    PathFit out;
    out.points = count_;
    if (Result r = settings_.validate(); !r) {
      out.status = r.status;
      out.message = r.message;
      return fit_ = out;
    }
    if (count_ < settings_.min_points) {
      out.status = Status::NotReady;
      out.message.assign("%d observations, need %d", count_, settings_.min_points);
      return fit_ = out;
    }
    // Warm start: keep the curve parameters of the observations still stored (shifted by the
    // ones dropped from the window) and start from the previous curve, unless it was unusable.
    // (only from an accepted fit: warm-starting from a rejected one locks a bad early shape in)
    const bool warm = fit_.accepted && fit_.perimeter > 0.0 && std::isfinite(fit_.rms) && assigned_ > dropped_;
    if (warm) {
      const int keep = std::min(assigned_ - dropped_, count_);
      std::copy(param_.begin() + dropped_, param_.begin() + dropped_ + keep, param_.begin());
      assigned_ = keep;
    } else {
      assigned_ = 0;
    }
    dropped_ = 0;
    fit_plane(out);
    if (warm) {
      warm_shape(out, fit_.curve);
      fit_shape(out, settings_.warm_iterations);
    } else {
      cold_shape(out);
    }
    // points moved off the wrong branch, and the shape refitted; a few rounds, as each refit
    // brings more of a wrongly followed stretch under the test
    for (int round = 0; round < 3 && repair_branches(); ++round) fit_shape(out, settings_.warm_iterations);
    if (reject_shape_outliers()) fit_shape(out, settings_.warm_iterations);  // without gross outliers
    build_table(out.curve);
    out.perimeter = arc_[kTable];
    fit_phase(out);
    assess(out);
    ever_accepted_ = ever_accepted_ || out.accepted;
    return fit_ = out;
  }

  /// Target state predicted at time tau from the last fit (constant speed along the curve).
  [[nodiscard]] PathPrediction predict_target(double tau) const {
    PathPrediction pr;
    if (fit_.perimeter <= 0.0) return pr;
    const double L = fit_.perimeter;
    double s = std::fmod(fit_.s_ref + fit_.speed * (tau - fit_.tau_ref), L);
    if (s < 0) s += L;
    const double t = param_at_arc(s);
    Eigen::Vector3d dP, ddP;
    pr.p = fit_.curve.point(t, &dP, &ddP);
    const double n2 = std::max(dP.squaredNorm(), 1e-12);
    const Eigen::Vector3d T = dP / std::sqrt(n2);                        // dP/ds
    const Eigen::Vector3d K = (ddP - (dP.dot(ddP) / n2) * dP) / n2;      // d2P/ds2
    pr.v = fit_.speed * T;
    pr.a = fit_.speed * fit_.speed * K;
    return pr;
  }

  /// Ball position predicted at time tau: quasi-static pendulum of length `tether` under the
  /// predicted target (hangs along -g e3 - a_target).
  [[nodiscard]] Eigen::Vector3d predict_ball(double tau, double tether, double gravity = 9.8066) const {
    const PathPrediction t = predict_target(tau);
    return ball_below(t, tether, gravity);
  }

  /// Quasi-static ball position for a given target state.
  static Eigen::Vector3d ball_below(const PathPrediction& target, double tether, double gravity = 9.8066) {
    Eigen::Vector3d g_eff = -gravity * Eigen::Vector3d::UnitZ() - target.a;
    const double n = g_eff.norm();
    if (n < 1e-6) g_eff = -Eigen::Vector3d::UnitZ(); else g_eff /= n;
    return target.p + tether * g_eff;
  }

  /// Closest curve parameter to a world point (global search + Newton); for diagnostics.
  [[nodiscard]] double closest_parameter(const Eigen::Vector3d& p) const {
    Eigen::Matrix<double, 5, 1> z;
    z << 0, 0, 0, fit_.curve.a, fit_.curve.b;  // to_local() already removed centre and rotation
    return closest_global_z(z, to_local(fit_.curve, p));
  }

 private:
  int index(int k) const { return (head_ + k) % static_cast<int>(points_.size()); }

  // ---- 1. plane ------------------------------------------------------------------------------
  void fit_plane(PathFit& out) {
    for (int k = 0; k < count_; ++k) inlier_[index(k)] = 1;
    Eigen::Vector3d mean;
    Eigen::Matrix3d axes;
    for (int pass = 0; pass < 2; ++pass) {
      mean.setZero();
      int n = 0;
      for (int k = 0; k < count_; ++k)
        if (inlier_[index(k)]) mean += points_[index(k)], ++n;
      mean /= std::max(n, 1);
      Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
      for (int k = 0; k < count_; ++k)
        if (inlier_[index(k)]) {
          const Eigen::Vector3d d = points_[index(k)] - mean;
          C.noalias() += d * d.transpose();
        }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
      axes = es.eigenvectors();  // ascending eigenvalues: col 0 is the normal
      if (pass == 1) break;
      // robust threshold from the median absolute out-of-plane distance
      const Eigen::Vector3d nrm = axes.col(0);
      for (int k = 0; k < count_; ++k) dist_[k] = std::abs(nrm.dot(points_[index(k)] - mean));
      std::nth_element(dist_.begin(), dist_.begin() + count_ / 2, dist_.begin() + count_);
      const double mad = dist_[count_ / 2];
      const double thr = std::max(3.0 * 1.4826 * mad, settings_.plane_floor);
      for (int k = 0; k < count_; ++k)
        inlier_[index(k)] = std::abs(nrm.dot(points_[index(k)] - mean)) <= thr;
    }
    Eigen::Vector3d nrm = axes.col(0);
    if (nrm.z() < 0) nrm = -nrm;  // normal points up (deterministic sign)
    Eigen::Vector3d e1 = axes.col(2);
    e1 -= e1.dot(nrm) * nrm;
    e1.normalize();
    out.curve.e1 = e1;
    out.curve.e2 = nrm.cross(e1);
    out.curve.center = mean;
    plane_origin_ = mean;
    double ss = 0;
    int n = 0;
    for (int k = 0; k < count_; ++k)
      if (inlier_[index(k)]) {
        const double d = nrm.dot(points_[index(k)] - mean);
        ss += d * d;
        ++n;
      }
    out.plane_rms = std::sqrt(ss / std::max(n, 1));
    for (int k = 0; k < count_; ++k) {
      const Eigen::Vector3d d = points_[index(k)] - mean;
      local_[k] = Eigen::Vector2d(d.dot(out.curve.e1), d.dot(out.curve.e2));  // chronological order
    }
  }

  static Eigen::Vector2d to_local(const Lemniscate& c, const Eigen::Vector3d& p) {
    const Eigen::Vector3d d = p - c.center;
    const double x = d.dot(c.e1), y = d.dot(c.e2);
    const double ct = std::cos(c.theta), st = std::sin(c.theta);
    return {ct * x + st * y, -st * x + ct * y};  // into the lemniscate's own axes
  }

  // ---- 2. shape --------------------------------------------------------------------------------
  void init_shape(const PathFit&) {
    // In-plane principal axis is e1 (largest variance) -> theta = 0. Centre and size from the
    // robust extents (2 % and 98 % quantiles per axis): the centre is their midpoint, a the half
    // range of x and b / (2 sqrt 2) the half range of y. Not the centroid: a track that saw one
    // lobe more often than the other moves the centroid towards it, and from a centre metres
    // off the time-continuous parameters followed the wrong branches and the fit never
    // recovered (8 m/s light seed 92: no fit accepted in 638 s, docs/results.md).
    const int lo = std::max(0, static_cast<int>(0.02 * count_));
    const int hi = std::min(count_ - 1, static_cast<int>(0.98 * count_));
    auto extent = [&](int axis, double& mid, double& half) {
      for (int k = 0; k < count_; ++k) dist_[k] = local_[k][axis];
      std::nth_element(dist_.begin(), dist_.begin() + lo, dist_.begin() + count_);
      const double low = dist_[lo];
      std::nth_element(dist_.begin(), dist_.begin() + hi, dist_.begin() + count_);
      mid = 0.5 * (low + dist_[hi]);
      half = 0.5 * (dist_[hi] - low);
    };
    double cx = 0, hx = 0, cy = 0, hy = 0;
    extent(0, cx, hx);
    extent(1, cy, hy);
    const double a0 = std::clamp(hx, settings_.min_size, settings_.max_size);
    const double b0 = std::clamp(2.0 * std::sqrt(2.0) * hy, 0.2 * a0, 5.0 * a0);
    shape_ << cx, cy, 0.0, a0, b0;  // cx, cy, theta, a, b (in the plane basis)
  }

  // point of the model for shape parameters z at curve parameter t, in plane coordinates
  static Eigen::Vector2d model(const Eigen::Matrix<double, 5, 1>& z, double t, Eigen::Vector2d* dt = nullptr,
                               Eigen::Matrix<double, 2, 5>* J = nullptr) {
    Eigen::Vector2d L, dL;
    Lemniscate::shape(t, z(3), z(4), L, &dL);
    const double c = std::cos(z(2)), s = std::sin(z(2));
    Eigen::Matrix2d Rot;
    Rot << c, -s, s, c;
    if (dt) *dt = Rot * dL;
    if (J) {
      Eigen::Matrix2d dRot;
      dRot << -s, -c, c, -s;
      J->col(0) = Eigen::Vector2d::UnitX();
      J->col(1) = Eigen::Vector2d::UnitY();
      J->col(2) = dRot * L;
      const double sn = std::sin(t), cs = std::cos(t), D = 1 + sn * sn;
      J->col(3) = Rot.col(0) * (cs / D);
      J->col(4) = Rot.col(1) * (sn * cs / D);
    }
    return z.head<2>() + Rot * L;
  }

  // Newton on d(t) = |model(t) - q|^2, kept within +-window of t0
  static double refine(const Eigen::Matrix<double, 5, 1>& z, const Eigen::Vector2d& q, double t0, double window) {
    const double c = std::cos(z(2)), s = std::sin(z(2));
    Eigen::Matrix2d Rot;
    Rot << c, -s, s, c;
    double t = t0;
    for (int it = 0; it < 8; ++it) {
      Eigen::Vector2d L, dL, ddL;
      Lemniscate::shape(t, z(3), z(4), L, &dL, &ddL);
      const Eigen::Vector2d r = z.head<2>() + Rot * L - q;
      const Eigen::Vector2d d1 = Rot * dL, d2 = Rot * ddL;
      const double g = r.dot(d1);
      const double h = std::max(d1.squaredNorm() + r.dot(d2), 1e-9 * (1 + d1.squaredNorm()));
      double step = -g / h;
      step = std::clamp(step, -0.25, 0.25);
      t = std::clamp(t + step, t0 - window, t0 + window);
      if (std::abs(step) < 1e-9) break;
    }
    return t;
  }

  // local search in a window around a predicted parameter (branch continuity at the crossing)
  static double closest_local(const Eigen::Matrix<double, 5, 1>& z, const Eigen::Vector2d& q, double t_center,
                              double window) {
    constexpr int kScan = 24;
    double best_t = t_center, best = INFINITY;
    for (int i = 0; i <= kScan; ++i) {
      const double t = t_center - window + 2 * window * i / kScan;
      const double d = (model(z, t) - q).squaredNorm();
      if (d < best) best = d, best_t = t;
    }
    return refine(z, q, best_t, 2 * window / kScan);
  }

  // Curve parameters of every observation for shape z. Points that already have one refine it
  // by Newton within a small window (so each stays on its own branch of the figure eight); new
  // points follow the previous point in time order within the parameter window reachable at
  // max_speed since then (a global scan for the first point or after a long gap).
  void assign_parameters(const Eigen::Matrix<double, 5, 1>& z) {
    const double a = std::max(std::abs(z(3)), 1e-3);
    const double dtds = 2.6 / a;  // |dt/ds| <= ~1.5 / a on the lemniscate; generous
    for (int k = 0; k < count_; ++k) {
      const Eigen::Vector2d& q = local_[k];
      if (k < assigned_) {
        param_[k] = refine(z, q, param_[k], 0.3);
        continue;
      }
      const double gap = k == 0 ? INFINITY : stamps_[index(k)] - stamps_[index(k - 1)];
      const double window = gap * settings_.max_speed * dtds + 0.05;
      param_[k] = (k == 0 || window > 1.2) ? closest_global_z(z, q) : closest_local(z, q, param_[k - 1], window);
    }
    assigned_ = count_;
  }

  // closest parameter by a coarse scan over the whole period, then Newton
  static double closest_global_z(const Eigen::Matrix<double, 5, 1>& z, const Eigen::Vector2d& q) {
    double best_t = 0, best = INFINITY;
    constexpr int kScan = 72;
    for (int i = 0; i < kScan; ++i) {
      const double t = 2 * std::numbers::pi * i / kScan;
      const double d = (model(z, t) - q).squaredNorm();
      if (d < best) best = d, best_t = t;
    }
    return refine(z, q, best_t, 2 * std::numbers::pi / kScan);
  }

  // previous curve expressed in the new plane basis: z = (cx, cy, theta, a, b)
  void warm_shape(const PathFit& out, const Lemniscate& prev) {
    const Eigen::Vector3d d = prev.center - plane_origin_;
    const Eigen::Vector3d u = prev.axis_u();
    shape_ << d.dot(out.curve.e1), d.dot(out.curve.e2), std::atan2(u.dot(out.curve.e2), u.dot(out.curve.e1)),
        prev.a, prev.b;
  }

  // Cold start: Gauss-Newton from the extents' shape, and until a fit has been accepted from
  // cold_starts - 1 longer ones too; the cheapest kept.
  void cold_shape(PathFit& out) {
    init_shape(out);
    const Eigen::Matrix<double, 5, 1> base = shape_;
    double best = fit_shape(out, settings_.gauss_newton_iterations);
    if (ever_accepted_ || settings_.cold_starts <= 1) return;
    Eigen::Matrix<double, 5, 1> best_shape = shape_;
    std::copy(param_.begin(), param_.begin() + count_, best_param_.begin());
    for (int i = 1; i < settings_.cold_starts; ++i) {
      const double scale = 1.0 + 0.4 * ((i + 1) / 2);  // 1.4, 1.4, 1.8, 1.8, 2.2, ...
      const double sign = i % 2 ? 1.0 : -1.0;
      shape_ = base;
      shape_(3) = std::clamp(base(3) * scale, settings_.min_size, settings_.max_size);
      shape_(0) += sign * (shape_(3) - base(3));  // the seen stretch at one end of the longer curve
      assigned_ = 0;
      const double c = fit_shape(out, settings_.gauss_newton_iterations);
      if (c < best) {
        best = c;
        best_shape = shape_;
        std::copy(param_.begin(), param_.begin() + count_, best_param_.begin());
      }
    }
    shape_ = best_shape;
    std::copy(best_param_.begin(), best_param_.begin() + count_, param_.begin());
    assigned_ = count_;
    set_curve(out, shape_);
  }

  void set_curve(PathFit& out, const Eigen::Matrix<double, 5, 1>& z) const {
    out.curve.center = plane_origin_ + z(0) * out.curve.e1 + z(1) * out.curve.e2;
    out.curve.theta = z(2);
    out.curve.a = z(3);
    out.curve.b = z(4);
  }

  // Levenberg-Marquardt from shape_; returns the final cost (sum of squared inlier residuals).
  double fit_shape(PathFit& out, int max_iterations) {
    Eigen::Matrix<double, 5, 1> z = shape_;
    double lambda = 1e-3;
    double cost = residual_cost(z);
    int it = 0;
    bool stopped = false;
    for (; it < max_iterations; ++it) {
      Eigen::Matrix<double, 5, 5> H = Eigen::Matrix<double, 5, 5>::Zero();
      Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
      for (int k = 0; k < count_; ++k) {
        if (!inlier_[index(k)]) continue;
        Eigen::Matrix<double, 2, 5> J;
        const Eigen::Vector2d r = model(z, param_[k], nullptr, &J) - local_[k];
        H.noalias() += J.transpose() * J;
        g.noalias() += J.transpose() * r;
      }
      bool improved = false;
      for (int tries = 0; tries < 8; ++tries) {
        Eigen::Matrix<double, 5, 5> A = H;
        A.diagonal() += lambda * (H.diagonal().array() + 1e-9).matrix();
        const Eigen::Matrix<double, 5, 1> dz = -A.ldlt().solve(g);
        Eigen::Matrix<double, 5, 1> zn = z + dz;
        zn(3) = std::clamp(zn(3), settings_.min_size, settings_.max_size);
        zn(4) = std::clamp(zn(4), 0.1 * zn(3), 10.0 * zn(3));
        // keep the parameters of the accepted iterate: save, reassign, compare
        save_params();
        const double c = residual_cost(zn);
        if (c < cost) {
          z = zn;
          lambda = std::max(lambda * 0.3, 1e-9);
          improved = cost - c > std::max(settings_.shape_tolerance * cost, 1e-12 * (1 + cost));
          cost = c;
          break;
        }
        restore_params();
        lambda *= 10;
      }
      if (!improved) {
        stopped = true;
        break;
      }
    }
    shape_ = z;
    out.iterations += stopped ? it + 1 : it;  // the stopping iteration was solved too
    set_curve(out, z);  // in world terms: in-plane centre offset and rotation
    return cost;
  }

  // Every inlier's in-plane residual at its parameter into residual_[k] (in time order), and
  // their median (from a copy in dist_); NaN under 10 inliers.
  double inlier_residuals() {
    int n = 0;
    for (int k = 0; k < count_; ++k)
      if (inlier_[index(k)]) dist_[n++] = residual_[k] = (model(shape_, param_[k]) - local_[k]).norm();
    if (n < 10) return NAN;
    std::nth_element(dist_.begin(), dist_.begin() + n / 2, dist_.begin() + n);
    return dist_[n / 2];
  }

  // Points far from the curve at their parameter (beyond max(2 * 1.4826 MAD, plane_floor)) but
  // close to it elsewhere are on the wrong branch: the time-continuous assignment follows a
  // branch from the shape it started with, and Newton within its window cannot leave it (a
  // point 3.9 m off at its parameter was 0.06 m from the curve elsewhere, and its max distance
  // rejected fit after fit). Each takes the closest parameter when that halves its distance.
  // True when any moved.
  bool repair_branches() {
    const double median = inlier_residuals();
    if (!(median >= 0)) return false;
    const double thr = std::max(2.0 * 1.4826 * median, settings_.plane_floor);
    bool moved = false;
    for (int k = 0; k < count_; ++k) {
      if (!inlier_[index(k)]) continue;
      const double d = residual_[k];
      if (d <= thr) continue;
      const double t = closest_global_z(shape_, local_[k]);
      if ((model(shape_, t) - local_[k]).norm() < 0.5 * d) {
        param_[k] = t;
        moved = true;
      }
    }
    return moved;
  }

  // Marks points whose in-plane residual exceeds max(3 * 1.4826 MAD, plane_floor) as outliers;
  // true when any was newly excluded.
  bool reject_shape_outliers() {
    const double median = inlier_residuals();
    if (!(median >= 0)) return false;
    const double thr = std::max(3.0 * 1.4826 * median, settings_.plane_floor);
    bool changed = false;
    for (int k = 0; k < count_; ++k)
      if (inlier_[index(k)] && residual_[k] > thr) {
        inlier_[index(k)] = 0;
        changed = true;
      }
    return changed;
  }

  double residual_cost(const Eigen::Matrix<double, 5, 1>& z) {
    assign_parameters(z);
    double c = 0;
    for (int k = 0; k < count_; ++k)
      if (inlier_[index(k)]) c += (model(z, param_[k]) - local_[k]).squaredNorm();
    return c;
  }

  void save_params() { std::copy(param_.begin(), param_.begin() + count_, dist_.begin()); }
  void restore_params() { std::copy(dist_.begin(), dist_.begin() + count_, param_.begin()); }

  // ---- 3. arc length and phase -----------------------------------------------------------------
  void build_table(const Lemniscate& c) {
    // trapezoid on |dP/dt| over kTable intervals (error ~1e-6 relative at this resolution)
    arc_[0] = 0;
    double prev = speed_at(c, 0.0);
    for (int i = 1; i <= kTable; ++i) {
      const double t = 2 * std::numbers::pi * i / kTable;
      const double cur = speed_at(c, t);
      arc_[i] = arc_[i - 1] + 0.5 * (prev + cur) * (2 * std::numbers::pi / kTable);
      prev = cur;
    }
  }
  static double speed_at(const Lemniscate& c, double t) {
    Eigen::Vector2d L, dL;
    Lemniscate::shape(t, c.a, c.b, L, &dL);
    return dL.norm();
  }
  [[nodiscard]] double arc_at_param(double t) const {
    constexpr double two_pi = 2 * std::numbers::pi;
    double w = std::fmod(t, two_pi);
    if (w < 0) w += two_pi;
    const double x = w / two_pi * kTable;
    const int i = std::min(static_cast<int>(x), kTable - 1);
    return arc_[i] + (x - i) * (arc_[i + 1] - arc_[i]);
  }
  [[nodiscard]] double param_at_arc(double s) const {
    const int i = static_cast<int>(std::upper_bound(arc_.begin(), arc_.end(), s) - arc_.begin()) - 1;
    const int j = std::clamp(i, 0, kTable - 1);
    const double ds = arc_[j + 1] - arc_[j];
    const double f = ds > 0 ? (s - arc_[j]) / ds : 0.0;
    return 2 * std::numbers::pi * (j + f) / kTable;
  }

  void fit_phase(PathFit& out) {
    // Unwrap arc lengths in time order, then a line over the recent window. A point whose arc
    // length moved further from the last one kept than the target can fly in between (max_speed,
    // + 1 m of noise) sits on the other branch at the crossing: it is left out (NaN), or its
    // jump of about half the perimeter, rounded either way, would shift every later point.
    const double L = out.perimeter;
    const double t_new = stamps_[index(count_ - 1)];
    double s_prev = arc_at_param(param_[0]), unwrapped = s_prev, t_prev = stamps_[index(0)];
    int first = 0;
    while (first < count_ - 1 && stamps_[index(first)] < t_new - settings_.speed_window_s) ++first;
    double S = 0, St = 0, Ss = 0, Stt = 0, Sts = 0;
    for (int k = 0; k < count_; ++k) {
      const double s = arc_at_param(param_[k]);
      double d = s - s_prev;
      d -= L * std::round(d / L);
      if (std::abs(d) > settings_.max_speed * (stamps_[index(k)] - t_prev) + 1.0) {
        dist_[k] = NAN;
        continue;
      }
      unwrapped += d;
      s_prev = s;
      t_prev = stamps_[index(k)];
      dist_[k] = unwrapped;  // keep for residuals
      if (k >= first && inlier_[index(k)]) {
        const double t = stamps_[index(k)] - t_new;
        S += 1, St += t, Ss += unwrapped, Stt += t * t, Sts += t * unwrapped;
      }
    }
    const double det = S * Stt - St * St;
    if (S < 3 || det <= 1e-12) {
      out.speed = 0;
      out.s_ref = s_prev;
      out.tau_ref = t_new;
      out.phase_rms = INFINITY;
      return;
    }
    const double v = (S * Sts - St * Ss) / det;
    const double s0 = (Ss - v * St) / S;
    double ss = 0;
    for (int k = first; k < count_; ++k)
      if (inlier_[index(k)] && std::isfinite(dist_[k])) {
        const double r = dist_[k] - (s0 + v * (stamps_[index(k)] - t_new));
        ss += r * r;
      }
    out.speed = v;
    out.s_ref = std::fmod(std::fmod(s0, L) + L, L);
    out.tau_ref = t_new;
    out.phase_rms = std::sqrt(ss / S);
  }

  // ---- 4. quality ------------------------------------------------------------------------------
  void assess(PathFit& out) {
    std::array<bool, kCoverageBins> hit{};
    double ss = 0, mx = 0;
    int n = 0;
    Eigen::Matrix<double, 5, 1> z = shape_;
    for (int k = 0; k < count_; ++k) {
      if (!inlier_[index(k)]) continue;
      const double d = (model(z, param_[k]) - local_[k]).norm();
      ss += d * d;
      mx = std::max(mx, d);
      ++n;
      const int bin = std::min(kCoverageBins - 1, static_cast<int>(arc_at_param(param_[k]) / out.perimeter * kCoverageBins));
      hit[std::max(bin, 0)] = true;
    }
    out.rms = std::sqrt(ss / std::max(n, 1));
    out.max_distance = mx;
    out.outlier_fraction = 1.0 - static_cast<double>(n) / std::max(count_, 1);
    out.coverage = static_cast<double>(std::count(hit.begin(), hit.end(), true)) / kCoverageBins;
    const bool finite = out.curve.center.allFinite() && std::isfinite(out.speed) && std::isfinite(out.rms);
    // written so that a NaN figure fails its test
    out.failed = (finite ? 0u : kFitNonFinite) | (out.rms <= settings_.accept_rms ? 0u : kFitRms) |
                 (out.max_distance <= settings_.accept_max ? 0u : kFitMaxDistance) |
                 (out.coverage >= settings_.accept_coverage ? 0u : kFitCoverage) |
                 (out.phase_rms <= settings_.accept_phase_rms ? 0u : kFitPhaseRms) |
                 (out.outlier_fraction <= settings_.accept_outlier_fraction ? 0u : kFitOutliers);
    out.accepted = out.failed == 0;
    if (!finite) {
      out.status = Status::NumericalIssue;
      out.message = "fit produced non-finite values";
    } else if (out.accepted) {
      out.status = Status::Converged;
    } else {
      out.status = Status::Rejected;
      out.message.assign("fit rejected: rms %.2f m, max %.2f m, coverage %.2f, phase rms %.2f m, outliers %.2f",
                         out.rms, out.max_distance, out.coverage, out.phase_rms, out.outlier_fraction);
    }
  }

  PathLearnerSettings settings_;
  std::vector<double> stamps_;
  std::vector<Eigen::Vector3d> points_;
  std::vector<Eigen::Vector2d> local_;  // chronological, in the plane basis
  std::vector<double> param_;           // chronological curve parameters
  std::vector<double> dist_;            // scratch
  std::vector<double> residual_;        // scratch: the inliers' residuals (inlier_residuals())
  std::vector<double> best_param_;      // scratch: the best cold start's curve parameters
  std::vector<char> inlier_;            // ring-indexed
  std::array<double, kTable + 1> arc_{};
  Eigen::Matrix<double, 5, 1> shape_ = Eigen::Matrix<double, 5, 1>::Zero();
  bool ever_accepted_ = false;  // a fit has been accepted since the last reset()
  Eigen::Vector3d plane_origin_ = Eigen::Vector3d::Zero();
  int count_ = 0, head_ = 0;
  int assigned_ = 0;  // leading observations (chronological) whose param_ is valid
  int dropped_ = 0;   // observations dropped from the window since the last fit
  MonotonicGate gate_;
  long rejected_nan_ = 0;
  PathFit fit_;
};

}  // namespace flytrap::est
