// Downstream consumer: uses the core and, when the backends are linked, each backend.
#include <cstdio>
#include <flytrap/flytrap.hpp>

#if defined(FLYTRAP_HAS_IPOPT)
#include <flytrap/backends/ipopt/link_check.hpp>
#endif
#if defined(FLYTRAP_HAS_NLOPT)
#include <flytrap/backends/nlopt/link_check.hpp>
#endif
#if defined(FLYTRAP_HAS_SUITESPARSE)
#include <flytrap/backends/suitesparse/link_check.hpp>
#endif

int main() {
  const auto R = flytrap::rotation_from_euler(0.1, 0.2, 0.3);
  const auto e = flytrap::euler_from_rotation(R);
  int failures = std::abs(e.z() - 0.3) > 1e-12;
#if defined(FLYTRAP_HAS_IPOPT)
  failures += !flytrap::backends::ipopt::application_initializes();
#endif
#if defined(FLYTRAP_HAS_NLOPT)
  failures += std::abs(flytrap::backends::nlopt_link::minimize_quadratic() - 3.0) > 1e-6;
#endif
#if defined(FLYTRAP_HAS_SUITESPARSE)
  failures += !(flytrap::backends::suitesparse::poisson_residual(100) < 1e-9);
#endif
  std::printf("consumer: %s\n", failures ? "FAILED" : "ok");
  return failures;
}
