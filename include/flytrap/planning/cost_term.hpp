#pragma once
// The cost-term concept of the CHOMP planner (style.md: crocoddyl's Model / Data split without the
// virtual call). A term is a small const value type; its scratch data is created once by
// `make_data(N)` (at planner construction), then every evaluation reuses it.
//
//   double f = term.value(path, data);                        // f_k(xi), unweighted
//   double f = term.add_gradient(path, data, weight, grad);   // grad += weight * d f_k / d xi
//
// `grad` has the shape of the path (Dim x N) and receives the exact gradient of the discrete cost
// with respect to every column, the fixed ends included (the planner ignores those columns).
// `kName` names the term in logs and JSON; `kDefaultWeight` is the paper's weight.
//
// Optional hooks, detected with `requires`:
//   term.prepare(initial_path, data)     once per solve, before the first iteration
//   term.obstacles()                     the term has obstacles (clearance check, escalation)
//   term.project(point) / term.violation(point)   the term is a bound (clamping, final check)

#include <concepts>
#include <string_view>

#include "flytrap/planning/path.hpp"

namespace flytrap::chomp {

template <typename T, int Dim>
concept CostTerm = requires(const T& term, typename T::Data& data, const Path<Dim>& path,
                            Path<Dim>& grad, Eigen::Index num_points, double weight) {
  typename T::Data;
  { term.make_data(num_points) } -> std::same_as<typename T::Data>;
  { term.value(path, data) } -> std::same_as<double>;
  { term.add_gradient(path, data, weight, grad) } -> std::same_as<double>;
  { T::kName } -> std::convertible_to<std::string_view>;
  { T::kDefaultWeight } -> std::convertible_to<double>;
};

/// Terms with a per-solve preparation step (fades near ends inside an obstacle, ...).
template <typename T, int Dim>
concept PreparedTerm = CostTerm<T, Dim> && requires(const T& term, typename T::Data& data,
                                                    const Path<Dim>& path) {
  term.prepare(path, data);
};

/// Terms that carry obstacles: the planner checks the final path against their physical bodies
/// and escalates their weight when it still intersects one.
template <typename T, int Dim>
concept ObstacleTerm = CostTerm<T, Dim> && requires(const T& term) { term.obstacles(); };

/// Terms that are bounds: the planner clamps the goal into them and projects the final path.
template <typename T, int Dim>
concept BoundTerm = CostTerm<T, Dim> && requires(const T& term, Point<Dim>& p) {
  { term.project(p) } -> std::same_as<double>;  // clamps p, returns how far it moved (max-norm)
};

}  // namespace flytrap::chomp
