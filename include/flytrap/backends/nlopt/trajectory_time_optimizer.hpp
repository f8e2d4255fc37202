#pragma once
#if !defined(FLYTRAP_HAS_NLOPT)
#error "link flytrap::nlopt to use this header"
#endif
// Segment-time optimization with NLopt: the smooth phase (minimize J(T) + rho sum T over
// y = log T, analytic gradient T .* (dJ/dT + rho), no finite differences) runs NLopt's L-BFGS
// (NLOPT_LD_LBFGS, bounds on y); the hard velocity / acceleration limits are then enforced by the
// same least-stretch projection and feasible descent as the core optimizer (time_optimizer.hpp),
// so the result is feasible by construction. Allocates (NLopt does); not for hard real time.

#include <nlopt.hpp>

#include <cmath>
#include <exception>
#include <new>
#include <vector>

#include "flytrap/trajectory/time_optimizer.hpp"

namespace flytrap::traj::nlopt_backend {

template <int D>
class NloptTimeOptimizer {
 public:
  Result setup(const MinDerivativeSettings& s, int max_segments) { return core_.setup(s, max_segments); }

  /// pb.durations: initial guess on entry, optimized feasible times on exit.
  TimeOptimizationInfo optimize(MinDerivativeProblem<D>& pb, const TimeOptimizationSettings& st,
                                PiecewiseTrajectory<D>& out, ::nlopt::algorithm algorithm = ::nlopt::LD_LBFGS) {
    TimeOptimizationInfo info;
    if (!core_.ready()) { info.status = Status::NotReady; info.message = "call setup() first"; return info; }
    if (Result r = st.validate(); !r) { info.status = r.status; info.message = r.message; return info; }
    if (Result r = validate_problem(pb, core_.solver().settings()); !r) { info.status = r.status; info.message = r.message; return info; }
    const int K = pb.num_segments();
    if (K > core_.solver().capacity()) {
      info.status = Status::InvalidInput;
      info.message.assign("K = %d exceeds the capacity %d set up", K, core_.solver().capacity());
      return info;
    }
    core_.reset_counters();
    std::vector<double> y(static_cast<std::size_t>(K)), lb(y.size()), ub(y.size());
    for (int i = 0; i < K; ++i) {
      y[i] = std::log(pb.durations[i]);
      lb[i] = std::log(st.min_duration);
      ub[i] = std::max(y[i] + std::log(1e3), lb[i] + 1.0);
    }
    struct Ctx { NloptTimeOptimizer* self; MinDerivativeProblem<D>* pb; const TimeOptimizationSettings* st; int evals; };
    Ctx ctx{this, &pb, &st, 0};
    auto fun = [](unsigned, const double* x, double* grad, void* data) -> double {
      auto* c = static_cast<Ctx*>(data);
      ++c->evals;
      const double F = c->self->core_.eval(*c->pb, x, grad, c->st->rho, c->st->min_duration);
      return std::isfinite(F) ? F : HUGE_VAL;
    };
    int iterations = 0;
    if (st.max_iterations > 0) {
      try {
        ::nlopt::opt opt(algorithm, static_cast<unsigned>(K));
        opt.set_min_objective(fun, &ctx);
        opt.set_lower_bounds(lb);
        opt.set_upper_bounds(ub);
        opt.set_ftol_rel(1e-12);
        opt.set_xtol_rel(1e-9);
        opt.set_maxeval(3 * st.max_iterations);
        double f = 0.0;
        opt.optimize(y, f);
      } catch (const std::bad_alloc&) {
        info.status = Status::NumericalIssue;
        info.message = "nlopt: out of memory";
        return info;
      } catch (const std::exception&) {
        // roundoff_limited / generic failure (e.g. a line search ending on a kink created by the
        // min_duration clamp): nlopt has written its best point into y; continue from there, the
        // projection below makes it feasible in any case.
      }
      iterations = ctx.evals;
    }
    for (int i = 0; i < K; ++i) pb.durations[i] = std::max(std::exp(y[i]), st.min_duration);
    return core_.finish(pb, st, out, iterations);
  }

 private:
  detail::TimeOptimizationCore<D> core_;
};

}  // namespace flytrap::traj::nlopt_backend
