#pragma once
// Umbrella header of the polynomial trajectory module (namespace flytrap::traj). Eigen only.
//
//   polynomial.hpp      PolynomialSegment<D>, PiecewiseTrajectory<D> (evaluate, state, sample)
//   min_derivative.hpp  MinDerivativeProblem<D>, BandedMinDerivativeSolver<D> (O(K)),
//                       solve_dense (oracle), trajectory_cost, analytic dJ/dT
//   segment_times.hpp   paper_segment_time (T_seg as printed), heuristic, trapezoidal ramp
//   feasibility.hpp     exact peak speed/acceleration/jerk, quadrotor thrust/tilt check,
//                       least-stretch time scaling
//   time_optimizer.hpp  TimeOptimizer<D>: min J + rho sum T with hard v/a limits
//   planner.hpp         plan_min_snap<D>(waypoints, PlanSettings) -> PlanResult<D>
// Backends: flytrap/backends/nlopt/trajectory_time_optimizer.hpp (NLopt),
//           flytrap/backends/suitesparse/min_snap_cholmod.hpp (CHOLMOD).
#include "flytrap/trajectory/polynomial.hpp"
#include "flytrap/trajectory/min_derivative.hpp"
#include "flytrap/trajectory/segment_times.hpp"
#include "flytrap/trajectory/feasibility.hpp"
#include "flytrap/trajectory/time_optimizer.hpp"
#include "flytrap/trajectory/planner.hpp"
