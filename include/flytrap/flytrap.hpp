#pragma once
// Umbrella header: everything in flytrap that needs nothing but Eigen. Backends (Ipopt, NLopt,
// CHOLMOD) are included explicitly from flytrap/backends/<name>/.

#include "flytrap/core/ring_buffer.hpp"
#include "flytrap/core/rotation.hpp"
#include "flytrap/core/status.hpp"
#include "flytrap/core/time.hpp"
#include "flytrap/core/validate.hpp"
