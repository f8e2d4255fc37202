// Every planning cost term against central finite differences (1e-6 relative), including points
// near and on the cylinder axis and exactly at dist = r, plus independent evaluations of the
// paper's formulas.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "flytrap/planning/bounds.hpp"
#include "flytrap/planning/obstacles.hpp"
#include "flytrap/planning/smoothness.hpp"
#include "support/finite_diff.hpp"

namespace fc = flytrap::chomp;
using flytrap::test::gradient_fd;
using flytrap::test::relative_error;

namespace {

template <int Dim>
Eigen::VectorXd flat(const fc::Path<Dim>& p) {
  return Eigen::Map<const Eigen::VectorXd>(p.data(), p.size());
}
template <int Dim>
fc::Path<Dim> unflat(const Eigen::VectorXd& v) {
  return Eigen::Map<const fc::Path<Dim>>(v.data(), Dim, v.size() / Dim);
}

/// Analytic gradient of a term (with weight w) vs central differences of its value.
template <int Dim, typename Term>
double term_gradient_error(const Term& term, typename Term::Data& data, const fc::Path<Dim>& x,
                           double w = 1.7) {
  fc::Path<Dim> g = fc::Path<Dim>::Zero(Dim, x.cols());
  const double f = term.add_gradient(x, data, w, g);
  EXPECT_NEAR(f, term.value(x, data), 1e-12 * std::max(1.0, std::abs(f)));
  auto fv = [&](const Eigen::VectorXd& v) { return w * term.value(unflat<Dim>(v), data); };
  const Eigen::VectorXd gfd = gradient_fd(fv, flat<Dim>(x));
  return relative_error(flat<Dim>(g), gfd);
}

fc::Path<3> random_path(std::mt19937& rng, int n, const Eigen::Vector3d& a,
                        const Eigen::Vector3d& b, double noise) {
  std::normal_distribution<double> nd(0.0, noise);
  fc::Path<3> p(3, n);
  fc::straight_line<3>(a, b, p);
  for (int i = 1; i + 1 < n; ++i)
    for (int k = 0; k < 3; ++k) p(k, i) += nd(rng);
  return p;
}

/// Independent evaluation of the paper's Eq. 5-6 with cos(atan(.)) spelled out.
double paper_cost_reference(const Eigen::Vector3d& e, double R) {
  const double dist = e.norm();
  const double r = R / std::cos(std::atan(e.z() / dist));
  if (dist > r) return 0.0;
  return r / 3.0 * std::pow(1.0 - dist / r, 3);
}

}  // namespace

TEST(PlanningTerms, SmoothnessValueAndGradient) {
  std::mt19937 rng(1);
  for (int n : {3, 7, 40}) {
    const fc::Path<3> x = random_path(rng, n, {0, 0, 1}, {10, 4, 3}, 0.5);
    fc::Smoothness<3> term;
    auto data = term.make_data(n);
    EXPECT_LT(term_gradient_error<3>(term, data, x), 1e-6) << n;
    // Straight line: f_s = |goal - start|^2 / 2 for every N (the continuous value).
    fc::Path<3> line(3, n);
    fc::straight_line<3>(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(10, 4, 3), line);
    EXPECT_NEAR(term.value(line, data), 0.5 * (100.0 + 16.0 + 4.0), 1e-9);
  }
  // Generic dimension.
  fc::Path<2> x2 = fc::Path<2>::Random(2, 9);
  fc::Smoothness<2> t2;
  auto d2 = t2.make_data(9);
  EXPECT_LT(term_gradient_error<2>(t2, d2, x2), 1e-6);
}

TEST(PlanningTerms, BoundsValueAndGradient) {
  std::mt19937 rng(2);
  const fc::Path<3> x = random_path(rng, 30, {-2, -1, -0.5}, {12, 6, 4}, 1.0);
  fc::BoxBoundary<3> box(0.0, 10.0, 0.0, 5.0);
  fc::AltitudeBand alt(0.5, 3.0);
  auto db = box.make_data(30);
  auto da = alt.make_data(30);
  EXPECT_GT(box.value(x, db), 0.0);
  EXPECT_GT(alt.value(x, da), 0.0);
  EXPECT_LT(term_gradient_error<3>(box, db, x), 1e-6);
  EXPECT_LT(term_gradient_error<3>(alt, da, x), 1e-6);
  // Value against a direct evaluation of the paper's c_xmax + c_xmin + ... times ds.
  double ref = 0.0, refz = 0.0;
  for (int i = 1; i + 1 < 30; ++i) {
    for (int k = 0; k < 2; ++k) {
      const double lo = k == 0 ? 0.0 : 0.0, hi = k == 0 ? 10.0 : 5.0, v = x(k, i);
      if (v >= hi) ref += (v - hi) * (v - hi);
      if (v <= lo) ref += (v - lo) * (v - lo);
    }
    if (x(2, i) >= 3.0) refz += (x(2, i) - 3.0) * (x(2, i) - 3.0);
    if (x(2, i) <= 0.5) refz += (x(2, i) - 0.5) * (x(2, i) - 0.5);
  }
  EXPECT_NEAR(box.value(x, db), ref / 29.0, 1e-12);
  EXPECT_NEAR(alt.value(x, da), refz / 29.0, 1e-12);
  // Projection and violation.
  fc::Point<3> p(-1.0, 7.0, 9.0);
  EXPECT_DOUBLE_EQ(box.violation(p), 2.0);
  EXPECT_DOUBLE_EQ(box.project(p), 2.0);
  EXPECT_DOUBLE_EQ(p.x(), 0.0);
  EXPECT_DOUBLE_EQ(p.y(), 5.0);
  EXPECT_DOUBLE_EQ(alt.project(p), 6.0);
  EXPECT_DOUBLE_EQ(p.z(), 3.0);
}

TEST(PlanningTerms, PaperCylinderCostMatchesFormula) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  const double R = 1.3;
  int inside = 0;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector3d e(u(rng), u(rng), u(rng));
    const double c = fc::paper_cylinder_cost(e, R, nullptr, 0.0);
    EXPECT_NEAR(c, paper_cost_reference(e, R), 1e-13);
    inside += c > 0.0;
  }
  EXPECT_GT(inside, 100);
  // Support: R in the horizontal plane, R sqrt(2) along the axis (3-D reading of "dist").
  EXPECT_GT(fc::paper_cylinder_cost({0.999 * R, 0, 0}, R, nullptr, 0), 0.0);
  EXPECT_EQ(fc::paper_cylinder_cost({1.001 * R, 0, 0}, R, nullptr, 0), 0.0);
  EXPECT_GT(fc::paper_cylinder_cost({0, 0, 1.41 * R}, R, nullptr, 0), 0.0);
  EXPECT_EQ(fc::paper_cylinder_cost({0, 0, 1.42 * R}, R, nullptr, 0), 0.0);
  // Centre: finite.
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  EXPECT_DOUBLE_EQ(fc::paper_cylinder_cost(Eigen::Vector3d::Zero(), R, &g, 1.0), R / 3.0);
  EXPECT_TRUE(g.allFinite());
}

TEST(PlanningTerms, PaperCylinderPointGradient) {
  const double R = 1.3;
  auto check = [&](const Eigen::Vector3d& e) {
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    fc::paper_cylinder_cost(e, R, &g, 1.0);
    auto f = [&](const Eigen::VectorXd& v) {
      return fc::paper_cylinder_cost(Eigen::Vector3d(v), R, nullptr, 0.0);
    };
    const Eigen::VectorXd gfd = gradient_fd(f, Eigen::VectorXd(e), 1e-7);
    EXPECT_LT(relative_error(Eigen::VectorXd(g), gfd), 1e-6)
        << "e = " << e.transpose() << " g = " << g.transpose() << " fd = " << gfd.transpose();
    EXPECT_TRUE(g.allFinite());
  };
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1.9, 1.9);
  for (int k = 0; k < 500; ++k) check({u(rng), u(rng), u(rng)});
  // Near and on the axis (rho -> 0, dz != 0).
  for (double rho : {0.0, 1e-9, 1e-6, 1e-4, 1e-2})
    for (double dz : {-1.5, -0.4, 0.3, 1.2}) check({rho, 0.5 * rho, dz});
  // Exactly at dist = r for several elevations theta: dist = R sqrt(1 + sin^2 theta).
  for (double th : {0.0, 0.3, 0.8, 1.2, 1.5707963}) {
    const double d = R * std::sqrt(1.0 + std::sin(th) * std::sin(th));
    const Eigen::Vector3d e(d * std::cos(th) * 0.6, d * std::cos(th) * 0.8, d * std::sin(th));
    EXPECT_NEAR(fc::paper_cylinder_cost(e, R, nullptr, 0.0), 0.0, 1e-15);
    check(e);
    check(0.999 * e);
    check(1.001 * e);
  }
  // Close to the centre (large but finite gradients).
  check({1e-3, 2e-3, -1e-3});
}

TEST(PlanningTerms, CylinderTermGradientStaticMovingFaded) {
  std::mt19937 rng(5);
  fc::CylinderObstacles term;
  fc::Obstacle a;
  a.center = {5.0, 0.3, 2.0};
  a.radius = 1.0;
  fc::Obstacle b;
  b.center = {3.0, -1.0, 1.5};
  b.velocity = {1.0, 0.5, 0.0};
  b.radius = 0.7;
  const fc::Obstacle obs[] = {a, b};
  ASSERT_TRUE(term.set.set(obs).ok());
  term.set.timing.duration = 3.0;
  for (int n : {5, 25, 80}) {
    for (int rep = 0; rep < 5; ++rep) {
      const fc::Path<3> x = random_path(rng, n, {0, 0, 2}, {10, 1, 2}, 0.3);
      auto data = term.make_data(n);
      EXPECT_GT(term.value(x, data), 0.0);
      EXPECT_LT(term_gradient_error<3>(term, data, x), 1e-6) << n;
    }
  }
  // With fades (start inside the support of obstacle a).
  fc::Path<3> x = random_path(rng, 30, {4.8, 0.2, 2.1}, {10, 1, 2}, 0.2);
  auto data = term.make_data(30);
  term.prepare(x, data);
  EXPECT_GT(data.start[0], 0.0);
  EXPECT_LT(term_gradient_error<3>(term, data, x), 1e-6);
  // A path through the axis of obstacle a (points exactly on the axis, dz != 0).
  fc::Path<3> v(3, 11);
  fc::straight_line<3>(Eigen::Vector3d(5.0, 0.3, 0.0), Eigen::Vector3d(5.0, 0.3, 4.0), v);
  fc::CylinderObstacles only_a;
  ASSERT_TRUE(only_a.set.set(std::span<const fc::Obstacle>(&a, 1)).ok());
  v(0, 3) += 1e-7;  // one point just off the axis
  auto dv = only_a.make_data(11);
  fc::Path<3> gv = fc::Path<3>::Zero(3, 11);
  only_a.add_gradient(v, dv, 1.0, gv);
  EXPECT_TRUE(gv.allFinite());
  v.col(5) = a.center + Eigen::Vector3d(0, 0, 0.25);  // keep the centre itself off the grid
  EXPECT_LT(term_gradient_error<3>(only_a, dv, v), 1e-6);
}

TEST(PlanningTerms, HingeTermGradient) {
  std::mt19937 rng(6);
  fc::HingeObstacles term;
  fc::Obstacle a;
  a.center = {5.0, 0.3, 2.0};
  a.radius = 1.0;
  a.half_height = 0.6;
  a.velocity = {0.0, 0.4, 0.0};
  ASSERT_TRUE(term.set.set(std::span<const fc::Obstacle>(&a, 1)).ok());
  term.set.timing.duration = 2.0;
  // Point-wise: in every region (inside, margin band, outside corner), away from the kinks.
  const double eps = term.set.cost_radius(0) - a.radius;
  auto check = [&](const Eigen::Vector3d& e) {
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    fc::hinge_cylinder_cost(e, 1.0, 0.6, eps, &g, 1.0);
    auto f = [&](const Eigen::VectorXd& v) {
      return fc::hinge_cylinder_cost(Eigen::Vector3d(v), 1.0, 0.6, eps, nullptr, 0.0);
    };
    EXPECT_LT(relative_error(Eigen::VectorXd(g), gradient_fd(f, Eigen::VectorXd(e))), 1e-6)
        << e.transpose();
  };
  for (const Eigen::Vector3d& e :
       {Eigen::Vector3d(0.5, 0.1, 0.0), Eigen::Vector3d(1.2, 0.1, 0.1),
        Eigen::Vector3d(0.1, 0.2, 0.9), Eigen::Vector3d(1.1, 0.3, 0.8),
        Eigen::Vector3d(0.3, 0.0, -0.3), Eigen::Vector3d(0.0, 0.0, 0.95)})
    check(e);
  for (int rep = 0; rep < 5; ++rep) {
    const fc::Path<3> x = random_path(rng, 40, {0, 0, 2}, {10, 1, 2}, 0.3);
    auto data = term.make_data(40);
    EXPECT_GT(term.value(x, data), 0.0);
    EXPECT_LT(term_gradient_error<3>(term, data, x), 1e-6);
  }
}

TEST(PlanningTerms, SignedDistanceAndSegmentClearance) {
  EXPECT_DOUBLE_EQ(fc::cylinder_signed_distance({2.0, 0, 0}, 1.0, 1.0), 1.0);
  EXPECT_DOUBLE_EQ(fc::cylinder_signed_distance({0, 0, 3.0}, 1.0, 1.0), 2.0);
  EXPECT_DOUBLE_EQ(fc::cylinder_signed_distance({0.5, 0, 0}, 1.0, 1.0), -0.5);
  EXPECT_NEAR(fc::cylinder_signed_distance({4.0, 0, 5.0}, 1.0, 1.0), 5.0, 1e-15);
  // Aliasing: two waypoints on either side of a thin obstacle; the segment between them crosses.
  fc::ObstacleSet set;
  fc::Obstacle o;
  o.center = {5.0, 0.0, 0.0};
  o.radius = 0.2;
  ASSERT_TRUE(set.set(std::span<const fc::Obstacle>(&o, 1)).ok());
  fc::Path<3> x(3, 3);
  x.col(0) = Eigen::Vector3d(0, 0.1, 0);
  x.col(1) = Eigen::Vector3d(10, 0.1, 0);
  x.col(2) = Eigen::Vector3d(20, 0.1, 0);
  EXPECT_NEAR(fc::path_clearance(x, set, 0), -0.1, 1e-8);
  // Passing beside: exact clearance 0.3 - 0.2 at the closest point of the segment.
  x.row(1).setConstant(0.5);
  EXPECT_NEAR(fc::path_clearance(x, set, 0), 0.3, 1e-8);
  // Moving obstacle: crosses the segment's line at the time the path is there.
  fc::Obstacle m;
  m.center = {10.0, -4.5, 0.0};
  m.velocity = {0.0, 5.0, 0.0};  // at (10, 0.5, 0) at t = 1
  m.radius = 0.2;
  ASSERT_TRUE(set.set(std::span<const fc::Obstacle>(&m, 1)).ok());
  set.timing.duration = 2.0;  // x(s = 0.5) = (10, 0.5, 0) reached at t = 1: the centre itself
  EXPECT_NEAR(fc::path_clearance(x, set, 0), -0.2, 1e-6);
  set.timing.duration = 0.0;  // static: obstacle stays at y = -5
  EXPECT_GT(fc::path_clearance(x, set, 0), 4.5);
}

TEST(PlanningTerms, ObstacleSetValidation) {
  fc::ObstacleSet set;
  fc::Obstacle o;
  o.radius = -1.0;
  EXPECT_EQ(set.set(std::span<const fc::Obstacle>(&o, 1)).status, flytrap::Status::InvalidInput);
  o.radius = 1.0;
  o.center.x() = std::nan("");
  EXPECT_EQ(set.set(std::span<const fc::Obstacle>(&o, 1)).status, flytrap::Status::InvalidInput);
  std::vector<fc::Obstacle> many(fc::kMaxObstacles + 1);
  EXPECT_EQ(set.set(many).status, flytrap::Status::InvalidInput);
  EXPECT_EQ(set.count, 0);
  // Cost radius: R_p + max(margin, ratio R_p).
  fc::Obstacle big;
  big.radius = 5.0;
  ASSERT_TRUE(set.set(std::span<const fc::Obstacle>(&big, 1)).ok());
  EXPECT_DOUBLE_EQ(set.cost_radius(0), 6.5);  // 5 + max(0.5, 0.3 * 5)
}
