#pragma once
// Time: seconds as double (docs/conventions.md). `Stamp` is a point on a monotonic time line
// (simulation or sensor time); `MonotonicGate` rejects out-of-order and duplicated stamps;
// `PeriodicSchedule` runs a task every so many seconds on a ticked clock; `Stopwatch` measures
// wall time for solver budgets and solve-time statistics.

#include <chrono>
#include <cmath>
#include <compare>

namespace flytrap {

/// A time stamp in seconds. A plain value type: arithmetic with durations (double seconds).
struct Stamp {
  double sec = 0.0;

  constexpr Stamp() noexcept = default;
  constexpr explicit Stamp(double seconds) noexcept : sec(seconds) {}

  [[nodiscard]] bool valid() const noexcept { return std::isfinite(sec); }
  constexpr auto operator<=>(const Stamp&) const noexcept = default;
  constexpr Stamp operator+(double dt) const noexcept { return Stamp(sec + dt); }
  constexpr Stamp operator-(double dt) const noexcept { return Stamp(sec - dt); }
  constexpr double operator-(Stamp other) const noexcept { return sec - other.sec; }
  constexpr Stamp& operator+=(double dt) noexcept {
    sec += dt;
    return *this;
  }
};

/// Accepts stamps that are finite and strictly later than the last accepted one.
class MonotonicGate {
 public:
  /// True (and remembers t) when t is finite and newer than every stamp accepted so far.
  bool accept(Stamp t) noexcept {
    if (!t.valid() || (has_last_ && !(t > last_))) {
      ++rejected_;
      return false;
    }
    last_ = t;
    has_last_ = true;
    return true;
  }
  [[nodiscard]] bool has_last() const noexcept { return has_last_; }
  [[nodiscard]] Stamp last() const noexcept { return last_; }
  [[nodiscard]] long rejected() const noexcept { return rejected_; }
  void reset() noexcept {
    has_last_ = false;
    rejected_ = 0;
  }

 private:
  Stamp last_{};
  bool has_last_ = false;
  long rejected_ = 0;
};

/// A task due every `period` seconds of a ticked clock, counted from when it last ran: due from
/// `last + period - kSlack` on, and at once after construction or reset().
///
/// The slack is the point. A tick's time carries rounding (t = tick * h), so `last + period` lands
/// a few ulps above the tick that should run it about half the time, and `t >= last + period` alone
/// waits for the next tick: a 0.1 s task on 0.05 s ticks then runs every 0.1 or 0.15 s (about 8 Hz).
/// A non-finite t is never due.
class PeriodicSchedule {
 public:
  static constexpr double kSlack = 1e-6;  ///< [s], far above a tick time's rounding, far below a tick

  explicit PeriodicSchedule(double period = 0.0) noexcept : period_(period) {}

  [[nodiscard]] bool due(double t) const noexcept { return std::isfinite(t) && t >= next_ - kSlack; }
  /// The task ran at t: the next run is due `period` later.
  void ran(double t) noexcept { next_ = t + period_; }
  /// due(t), and if so ran(t): the one-call form for a task that always runs when due.
  bool poll(double t) noexcept {
    if (!due(t)) return false;
    ran(t);
    return true;
  }
  void reset() noexcept { next_ = -INFINITY; }
  [[nodiscard]] double period() const noexcept { return period_; }

 private:
  double period_;
  double next_ = -INFINITY;
};

/// Wall-clock stopwatch on std::chrono::steady_clock (monotonic).
class Stopwatch {
 public:
  using Clock = std::chrono::steady_clock;
  Stopwatch() noexcept : start_(Clock::now()) {}
  void restart() noexcept { start_ = Clock::now(); }
  [[nodiscard]] double elapsed_s() const noexcept {
    return std::chrono::duration<double>(Clock::now() - start_).count();
  }
  [[nodiscard]] double elapsed_us() const noexcept { return elapsed_s() * 1e6; }

 private:
  Clock::time_point start_;
};

}  // namespace flytrap
