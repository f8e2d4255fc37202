// Against the reference data (mav_trajectory_generation, cross-checked with MINCO) and between
// the banded and dense solvers.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "flytrap/trajectory/trajectory.hpp"

namespace {
using flytrap::traj::MinDerivativeProblem;
using flytrap::traj::MinDerivativeSettings;
using flytrap::traj::PiecewiseTrajectory;
using Traj = PiecewiseTrajectory<3>;

nlohmann::json load_cases(bool& ok) {
  const std::filesystem::path p = std::filesystem::path(FLYTRAP_SHARED_DIR) / "reference" / "polytraj" / "cases.json";
  ok = std::filesystem::exists(p);
  if (!ok) return {};
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

struct Variant {
  const char* name;
  int degree, derivative, fixed_up_to;
};
constexpr Variant kVariants[] = {{"minsnap_N10_ends_v_a_j_s_zero", 9, 4, 4},
                                 {"minsnap_N10_ends_v_a_j_zero", 9, 4, 3},
                                 {"minjerk_N8_ends_v_a_zero", 7, 3, 2}};

MinDerivativeProblem<3> make_problem(const nlohmann::json& c, int fixed_up_to) {
  const auto& w = c["waypoints"];
  Eigen::Matrix<double, 3, Eigen::Dynamic> wp(3, static_cast<Eigen::Index>(w.size()));
  for (std::size_t j = 0; j < w.size(); ++j)
    for (int d = 0; d < 3; ++d) wp(d, static_cast<Eigen::Index>(j)) = w[j][d].get<double>();
  const std::vector<double> T = c["segment_times"].get<std::vector<double>>();
  return MinDerivativeProblem<3>::waypoints(wp, T, fixed_up_to);
}

void check_against(const Traj& tr, double J, const nlohmann::json& c, const nlohmann::json& res,
                   const char* who) {
  const double Jref = res["J"].get<double>();
  EXPECT_NEAR(J, Jref, 1e-8 * std::abs(Jref)) << who;
  const auto ts = c["sample_times"].get<std::vector<double>>();
  double max_err[3] = {0, 0, 0};
  for (std::size_t s = 0; s < ts.size(); ++s) {
    Eigen::Vector3d p, v, a;
    tr.state(ts[s], p, v, a);
    for (int d = 0; d < 3; ++d) {
      max_err[0] = std::max(max_err[0], std::abs(p(d) - res["positions"][s][d].get<double>()));
      max_err[1] = std::max(max_err[1], std::abs(v(d) - res["velocities"][s][d].get<double>()));
      max_err[2] = std::max(max_err[2], std::abs(a(d) - res["accelerations"][s][d].get<double>()));
    }
  }
  EXPECT_LT(max_err[0], 1e-6) << who << " positions";
  EXPECT_LT(max_err[1], 1e-6) << who << " velocities";
  EXPECT_LT(max_err[2], 1e-6) << who << " accelerations";
}

TEST(TrajectoryReference, BandedAndDenseMatchMavTrajectoryGeneration) {
  bool ok = false;
  const auto data = load_cases(ok);
  if (!ok) GTEST_SKIP() << "reference data absent: " << FLYTRAP_SHARED_DIR << "/reference/polytraj/cases.json";
  int checked = 0;
  for (const auto& c : data["cases"]) {
    for (const auto& var : kVariants) {
      SCOPED_TRACE(std::string(var.name) + " case " + std::to_string(c["case_id"].get<int>()));
      const auto pb = make_problem(c, var.fixed_up_to);
      MinDerivativeSettings s{var.derivative, var.degree};
      flytrap::traj::BandedMinDerivativeSolver<3> solver;
      ASSERT_TRUE(solver.setup(s, pb.num_segments()).ok());
      Traj tb, td;
      tb.reserve(pb.durations.size());
      auto ib = solver.solve(pb, tb);
      ASSERT_TRUE(ib) << ib.message.c_str();
      auto id = flytrap::traj::solve_dense(pb, s, td);
      ASSERT_TRUE(id) << id.message.c_str();
      const auto& res = c["results"][var.name];
      check_against(tb, ib.cost, c, res, "banded");
      check_against(td, id.cost, c, res, "dense");
      // the cost recomputed from the coefficients agrees with the solver's
      EXPECT_NEAR(flytrap::traj::trajectory_cost(tb, var.derivative), ib.cost, 1e-8 * ib.cost);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 24);
}

}  // namespace
