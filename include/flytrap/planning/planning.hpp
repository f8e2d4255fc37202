#pragma once
// Umbrella header of the CHOMP planner (namespace flytrap::chomp). Eigen only.
#include "flytrap/planning/bounds.hpp"
#include "flytrap/planning/chomp.hpp"
#include "flytrap/planning/cost_term.hpp"
#include "flytrap/planning/obstacles.hpp"
#include "flytrap/planning/paper_planner.hpp"
#include "flytrap/planning/path.hpp"
#include "flytrap/planning/smoothness.hpp"
#include "flytrap/planning/path_to_trajectory.hpp"
