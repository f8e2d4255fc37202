#pragma once
// Proof that the Ipopt backend links: builds an IpoptApplication and reports the library version.
// The NMPC backend lives beside this header (nmpc_ipopt.hpp).
#if !defined(FLYTRAP_HAS_IPOPT)
#error "link flytrap::ipopt to use flytrap/backends/ipopt headers"
#endif

#include <coin/IpIpoptApplication.hpp>
#include <coin/IpoptConfig.h>

#include <string>

namespace flytrap::backends::ipopt {

/// Ipopt's version string as compiled in (e.g. "3.11.9").
inline std::string version() { return IPOPT_VERSION; }

/// Creates and initializes an IpoptApplication (quietly); true when Ipopt is usable.
inline bool application_initializes() {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetIntegerValue("print_level", 0);
  app->Options()->SetStringValue("sb", "yes");
  return app->Initialize() == Ipopt::Solve_Succeeded;
}

}  // namespace flytrap::backends::ipopt
