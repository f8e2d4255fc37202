#pragma once
// Outcomes of every flytrap algorithm: a Status enum, a fixed-capacity message (no heap
// allocation, so hot paths can report errors), and the solve-info figures users log.

#include <array>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <string_view>

namespace flytrap {

/// What happened. `Ok` and `Converged` are successes; `MaxIterations` and `Timeout` return a
/// usable (but not converged) answer; everything else is a failure whose message says why.
enum class Status : std::uint8_t {
  Ok,              ///< the call did what was asked (non-iterative calls)
  Converged,       ///< an iterative solver met its tolerance
  MaxIterations,   ///< iteration budget spent; the best iterate is returned
  Timeout,         ///< time budget spent; the best iterate is returned
  Infeasible,      ///< the constraints cannot be met
  NumericalIssue,  ///< NaN/Inf or a singular factorization inside the solver
  InvalidInput,    ///< bad input at the boundary (NaN, sizes, bounds); nothing was computed
  Collision,       ///< a planned path still intersects an obstacle
  Rejected,        ///< a measurement was rejected (gating, out of order, stale)
  NotReady,        ///< called before setup / initialization
  Stale,           ///< no fresh data for longer than allowed
};

constexpr std::string_view to_string(Status s) noexcept {
  switch (s) {
    case Status::Ok: return "ok";
    case Status::Converged: return "converged";
    case Status::MaxIterations: return "max_iterations";
    case Status::Timeout: return "timeout";
    case Status::Infeasible: return "infeasible";
    case Status::NumericalIssue: return "numerical_issue";
    case Status::InvalidInput: return "invalid_input";
    case Status::Collision: return "collision";
    case Status::Rejected: return "rejected";
    case Status::NotReady: return "not_ready";
    case Status::Stale: return "stale";
  }
  return "unknown";
}

/// True for Ok and Converged.
constexpr bool succeeded(Status s) noexcept { return s == Status::Ok || s == Status::Converged; }
/// True when the answer can be used (success, or a budget ran out with a finite iterate).
constexpr bool usable(Status s) noexcept {
  return succeeded(s) || s == Status::MaxIterations || s == Status::Timeout;
}

/// A short message in a fixed buffer: formatting never allocates.
class Message {
 public:
  static constexpr std::size_t kCapacity = 176;
  constexpr Message() noexcept = default;
  Message(const char* text) noexcept { assign("%s", text); }  // NOLINT(implicit)

  [[gnu::format(printf, 2, 3)]] void assign(const char* fmt, ...) noexcept {
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(buf_.data(), buf_.size(), fmt, args);
    va_end(args);
  }
  [[nodiscard]] const char* c_str() const noexcept { return buf_.data(); }
  [[nodiscard]] std::string_view view() const noexcept { return {buf_.data()}; }
  [[nodiscard]] bool empty() const noexcept { return buf_[0] == '\0'; }

 private:
  std::array<char, kCapacity> buf_{};
};

/// Status plus message: the return type of every checked call.
struct Result {
  Status status = Status::Ok;
  Message message;

  constexpr explicit operator bool() const noexcept { return succeeded(status); }
  [[nodiscard]] bool ok() const noexcept { return succeeded(status); }

  static Result success() noexcept { return {}; }
  [[gnu::format(printf, 2, 3)]] static Result error(Status s, const char* fmt, ...) noexcept {
    Result r;
    r.status = s;
    va_list args;
    va_start(args, fmt);
    char tmp[Message::kCapacity];
    std::vsnprintf(tmp, sizeof tmp, fmt, args);
    va_end(args);
    r.message.assign("%s", tmp);
    return r;
  }
};

/// The figures an iterative solver reports (see style.md: Settings / Workspace / Result).
struct SolveInfo {
  Status status = Status::NotReady;
  Message message;
  int iterations = 0;
  double cost = 0.0;          ///< final objective value
  double residual = 0.0;      ///< final optimality / KKT residual (solver-defined, documented)
  double solve_time_s = 0.0;  ///< wall time of the call

  constexpr explicit operator bool() const noexcept { return succeeded(status); }
  void set(const Result& r) noexcept {
    status = r.status;
    message = r.message;
  }
};

}  // namespace flytrap
