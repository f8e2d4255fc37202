#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "flytrap/core/status.hpp"
#include "flytrap/core/validate.hpp"

using namespace flytrap;

TEST(Status, NamesAndPredicates) {
  EXPECT_EQ(to_string(Status::InvalidInput), "invalid_input");
  EXPECT_TRUE(succeeded(Status::Converged));
  EXPECT_TRUE(succeeded(Status::Ok));
  EXPECT_FALSE(succeeded(Status::MaxIterations));
  EXPECT_TRUE(usable(Status::Timeout));
  EXPECT_FALSE(usable(Status::NumericalIssue));
}

TEST(Status, MessageIsTruncatedNotOverflowed) {
  const std::string long_text(1000, 'x');
  const Result r = Result::error(Status::InvalidInput, "%s", long_text.c_str());
  EXPECT_FALSE(r);
  EXPECT_EQ(r.message.view().size(), Message::kCapacity - 1);
}

TEST(Validate, FiniteNamesTheField) {
  Eigen::Vector3d v(1, std::numeric_limits<double>::quiet_NaN(), 3);
  const Result r = check_finite(v, "waypoint");
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NE(r.message.view().find("waypoint[1]"), std::string_view::npos) << r.message.c_str();
  EXPECT_TRUE(check_finite(Eigen::Vector3d(1, 2, 3), "p"));
  Eigen::Matrix2d M = Eigen::Matrix2d::Identity();
  M(1, 0) = INFINITY;
  const Result rm = check_finite(M, "Q");
  EXPECT_NE(rm.message.view().find("Q(1,0)"), std::string_view::npos) << rm.message.c_str();
  EXPECT_FALSE(check_finite(std::nan(""), "dt"));
}

TEST(Validate, SizesPositivityAndBounds) {
  EXPECT_TRUE(check_size(3, 3, "x"));
  const Result r = check_size(2, 3, "segment_times");
  EXPECT_NE(r.message.view().find("segment_times"), std::string_view::npos);
  EXPECT_FALSE(check_min_size(1, 2, "waypoints"));
  EXPECT_FALSE(check_positive(0.0, "dt"));
  EXPECT_FALSE(check_positive(-1.0, "dt"));
  EXPECT_FALSE(check_positive(std::nan(""), "dt"));
  EXPECT_TRUE(check_positive(1e-9, "dt"));
  EXPECT_FALSE(check_non_negative(-1e-12, "w"));
  EXPECT_TRUE(check_in_range(0.5, 0, 1, "f"));
  EXPECT_FALSE(check_in_range(1.5, 0, 1, "f"));
  EXPECT_TRUE(check_bounds(-1.0, 1.0, "roll"));
  EXPECT_TRUE(check_bounds(-INFINITY, INFINITY, "free"));
  const Result rb = check_bounds(2.0, 1.0, "thrust");
  EXPECT_NE(rb.message.view().find("min 2 > max 1"), std::string_view::npos) << rb.message.c_str();
  EXPECT_FALSE(check_bounds(std::nan(""), 1.0, "thrust"));
  EXPECT_FALSE(check_bounds(Eigen::Vector2d(0, 3), Eigen::Vector2d(1, 2), "u"));
  EXPECT_FALSE(check_bounds(Eigen::Vector2d(0, 0), Eigen::Vector3d(1, 1, 1), "u"));
  EXPECT_TRUE(check_bounds(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), "u"));
  const Result first = first_error({check_positive(1, "a"), check_positive(-1, "b"), check_positive(-2, "c")});
  EXPECT_NE(first.message.view().find("b must"), std::string_view::npos);
}
