#pragma once
// GoogleTest helpers for Eigen: EXPECT_THAT(a, EigenNear(b, tol)) compares element-wise with an
// absolute tolerance and prints both matrices and the worst entry on failure.

#include <gmock/gmock.h>

#include <Eigen/Core>
#include <cmath>
#include <sstream>

namespace flytrap::test {

template <typename Expected>
class EigenNearMatcher {
 public:
  using is_gtest_matcher = void;
  EigenNearMatcher(Expected expected, double tol) : expected_(std::move(expected)), tol_(tol) {}

  template <typename Actual>
  bool MatchAndExplain(const Actual& actual, std::ostream* os) const {
    if (actual.rows() != expected_.rows() || actual.cols() != expected_.cols()) {
      if (os) *os << "size " << actual.rows() << "x" << actual.cols() << " vs " << expected_.rows()
                  << "x" << expected_.cols();
      return false;
    }
    double worst = 0.0;
    Eigen::Index wi = 0, wj = 0;
    for (Eigen::Index j = 0; j < actual.cols(); ++j)
      for (Eigen::Index i = 0; i < actual.rows(); ++i) {
        const double d = std::abs(double(actual(i, j)) - double(expected_(i, j)));
        if (!(d <= worst)) {  // catches NaN too
          worst = std::isnan(d) ? INFINITY : d;
          wi = i;
          wj = j;
        }
      }
    if (worst <= tol_) return true;
    if (os) {
      std::ostringstream s;
      s << "worst |diff| = " << worst << " at (" << wi << "," << wj << ") > tol " << tol_
        << "\nactual:\n" << actual << "\nexpected:\n" << expected_;
      *os << s.str();
    }
    return false;
  }
  void DescribeTo(std::ostream* os) const { *os << "is element-wise within " << tol_ << " of\n" << expected_; }
  void DescribeNegationTo(std::ostream* os) const { *os << "is not within " << tol_; }

 private:
  Expected expected_;
  double tol_;
};

template <typename Derived>
auto EigenNear(const Eigen::MatrixBase<Derived>& expected, double tol) {
  using Plain = typename Derived::PlainObject;
  return EigenNearMatcher<Eigen::Matrix<double, Plain::RowsAtCompileTime, Plain::ColsAtCompileTime>>(
      expected.template cast<double>().eval(), tol);
}

}  // namespace flytrap::test
