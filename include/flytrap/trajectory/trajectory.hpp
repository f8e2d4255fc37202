#pragma once
// Umbrella header of the polynomial trajectory module (namespace flytrap::traj). Eigen only.
#include "flytrap/trajectory/polynomial.hpp"
#include "flytrap/trajectory/min_derivative.hpp"
