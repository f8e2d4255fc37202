#pragma once
// Proof that the NLopt backend links: reports the library version and minimizes a 1-D quadratic.
#if !defined(FLYTRAP_HAS_NLOPT)
#error "link flytrap::nlopt to use flytrap/backends/nlopt headers"
#endif

#include <nlopt.hpp>

#include <array>
#include <vector>

namespace flytrap::backends::nlopt_link {

/// {major, minor, bugfix} of the NLopt library actually linked.
inline std::array<int, 3> version() {
  std::array<int, 3> v{};
  nlopt::version(v[0], v[1], v[2]);
  return v;
}

/// argmin (x - 3)^2 by LD_LBFGS: 3 when NLopt works.
inline double minimize_quadratic() {
  nlopt::opt opt(nlopt::LD_LBFGS, 1);
  opt.set_min_objective(
      [](const std::vector<double>& x, std::vector<double>& g, void*) {
        if (!g.empty()) g[0] = 2 * (x[0] - 3);
        return (x[0] - 3) * (x[0] - 3);
      },
      nullptr);
  opt.set_xtol_abs(1e-12);
  std::vector<double> x{0.0};
  double f = 0;
  opt.optimize(x, f);
  return x[0];
}

}  // namespace flytrap::backends::nlopt_link
