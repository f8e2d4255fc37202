#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "flytrap/perception/epnp.hpp"

using namespace flytrap::perception;
using flytrap::Status;

namespace {

struct Problem {
  Eigen::Matrix3Xd obj;
  Eigen::Matrix2Xd px;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
};

Problem make_problem(std::mt19937& rng, int n, bool planar, double noise_px, const Camera& cam) {
  std::uniform_real_distribution<double> U(-1, 1);
  std::normal_distribution<double> N(0, 1);
  Problem p;
  p.R = Eigen::Quaterniond(N(rng), N(rng), N(rng), N(rng)).normalized().toRotationMatrix();
  p.t = Eigen::Vector3d(1.5 * U(rng), 1.0 * U(rng), 7 + 3 * U(rng));
  p.obj.resize(3, n);
  p.px.resize(2, n);
  // Planar sets: a random plane through the origin (object frame), not just z = 0.
  const Eigen::Matrix3d Rp = Eigen::Quaterniond(N(rng), N(rng), N(rng), N(rng)).normalized().toRotationMatrix();
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d x(U(rng), U(rng), planar ? 0.0 : U(rng));
    if (planar) x = Rp * x;
    p.obj.col(i) = x + Eigen::Vector3d(0.3, -0.2, 0.1);
    Eigen::Vector2d uv;
    EXPECT_TRUE(cam.project(p.R * p.obj.col(i) + p.t, uv));
    p.px.col(i) = uv + noise_px * Eigen::Vector2d(N(rng), N(rng));
  }
  return p;
}

double cost(const Camera& cam, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const Problem& p) {
  double c = 0;
  for (int i = 0; i < p.obj.cols(); ++i) {
    Eigen::Vector2d uv;
    if (!cam.project(R * p.obj.col(i) + t, uv)) return 1e300;
    c += (uv - p.px.col(i)).squaredNorm();
  }
  return c;
}

}  // namespace

TEST(Epnp, ExactOnNoiseFreePointsRandomPoses) {
  const Camera cam;
  std::mt19937 rng(42);
  double worst_r = 0, worst_t = 0, worst_raw = 0;
  for (bool planar : {false, true})
    for (int n = 4; n <= 20; ++n)
      for (int trial = 0; trial < 10; ++trial) {
        const Problem p = make_problem(rng, n, planar, 0.0, cam);
        const PnpResult r = solve_epnp(cam, p.obj, p.px);
        ASSERT_TRUE(r) << r.message.c_str();
        EXPECT_EQ(r.planar, planar);
        const double er = (r.R - p.R).cwiseAbs().maxCoeff(), et = (r.t - p.t).cwiseAbs().maxCoeff();
        worst_r = std::max(worst_r, er);
        worst_t = std::max(worst_t, et);
        EXPECT_LT(er, 1e-9) << "n=" << n << " planar=" << planar;
        EXPECT_LT(et, 1e-9) << "n=" << n << " planar=" << planar;
        EXPECT_LT(r.reprojection_rms_px, 1e-7);
        if (!planar && n >= 6) {  // EPnP alone (no refinement) is already exact up to round-off
          EpnpSettings s;
          s.refine = false;
          const PnpResult raw = solve_epnp(cam, p.obj, p.px, s);
          worst_raw = std::max(worst_raw, (raw.t - p.t).cwiseAbs().maxCoeff());
          EXPECT_LT((raw.t - p.t).cwiseAbs().maxCoeff(), 1e-6);
        }
      }
  std::printf("EPnP noise-free: worst |R - R*| %.1e, |t - t*| %.1e (m); unrefined n>=6: %.1e\n",
              worst_r, worst_t, worst_raw);
}

TEST(Epnp, NoisyPointsMatchBruteForceMinimum) {
  // Brute force: a coordinate pattern search over the 6 pose parameters around the true pose,
  // shrinking the step; an independent minimizer of the same reprojection error.
  const Camera cam;
  std::mt19937 rng(7);
  for (int trial = 0; trial < 12; ++trial) {
    const bool planar = trial % 3 == 0;
    const Problem p = make_problem(rng, 6 + trial, planar, 1.0, cam);
    const PnpResult r = solve_epnp(cam, p.obj, p.px);
    ASSERT_TRUE(r);
    Eigen::Matrix3d R = p.R;
    Eigen::Vector3d t = p.t;
    double best = cost(cam, R, t, p);
    for (double step = 0.05; step > 1e-9; step *= 0.5) {
      bool moved = true;
      while (moved) {
        moved = false;
        for (int k = 0; k < 6; ++k)
          for (double sgn : {-1.0, 1.0}) {
            Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
            d[k] = sgn * step;
            const Eigen::Matrix3d Rn = flytrap::quaternion_exp(Eigen::Vector3d(d.head<3>())).toRotationMatrix() * R;
            const Eigen::Vector3d tn = t + d.tail<3>();
            const double c = cost(cam, Rn, tn, p);
            if (c < best) {
              best = c;
              R = Rn;
              t = tn;
              moved = true;
            }
          }
      }
    }
    const double ce = cost(cam, r.R, r.t, p);
    EXPECT_LE(ce, best * (1 + 1e-6) + 1e-12) << "trial " << trial;
    EXPECT_LT((r.t - t).norm(), 1e-4) << "trial " << trial;
    EXPECT_LT((r.R - R).norm(), 1e-5) << "trial " << trial;
    EXPECT_NEAR(r.reprojection_rms_px, std::sqrt(ce / p.obj.cols()), 1e-9);
  }
}

TEST(Epnp, BoxCornerCaseExactForFrontoParallelRectangle) {
  const Camera cam;
  for (const Eigen::Vector3d& c : {Eigen::Vector3d(0, 0, 5), Eigen::Vector3d(3, -1.5, 9), Eigen::Vector3d(-6, 2, 12)}) {
    const double w = 0.65, h = 0.3;
    Eigen::Vector2d a, b;
    ASSERT_TRUE(cam.project(c + Eigen::Vector3d(-w / 2, -h / 2, 0), a));
    ASSERT_TRUE(cam.project(c + Eigen::Vector3d(w / 2, h / 2, 0), b));
    const BoundingBox box{a.x(), a.y(), b.x(), b.y()};
    const PnpResult r = box_corner_pnp(cam, box, w, h);
    ASSERT_TRUE(r);
    EXPECT_LT((r.t - c).norm(), 1e-9);
    EXPECT_LT(r.reprojection_rms_px, 1e-6);
    const PnpResult full = box_corner_pnp(cam, box, w, h, BoxPnpMethod::FullEpnp);
    ASSERT_TRUE(full) << full.message.c_str();
    EXPECT_LT((full.t - c).norm(), 1e-6);
  }
}

TEST(Epnp, BadInputRejected) {
  const Camera cam;
  Eigen::Matrix3Xd obj(3, 3);
  obj.setRandom();
  Eigen::Matrix2Xd px(2, 3);
  px.setRandom();
  EXPECT_EQ(solve_epnp(cam, obj, px).status, Status::InvalidInput);  // n = 3
  Eigen::Matrix3Xd line(3, 5);
  Eigen::Matrix2Xd px5(2, 5);
  for (int i = 0; i < 5; ++i) {
    line.col(i) = Eigen::Vector3d(i, 2 * i, 3 * i);
    px5.col(i) = Eigen::Vector2d(600 + i, 300 + i);
  }
  EXPECT_EQ(solve_epnp(cam, line, px5).status, Status::InvalidInput);  // collinear
  Eigen::Matrix3Xd ok(3, 5);
  ok.setRandom();
  ok.row(2).array() += 5;
  px5(0, 2) = NAN;
  EXPECT_EQ(solve_epnp(cam, ok, px5).status, Status::InvalidInput);
  Eigen::Matrix2Xd px4(2, 4);
  px4.setZero();
  EXPECT_EQ(solve_epnp(cam, ok, px4).status, Status::InvalidInput);  // size mismatch
  EXPECT_EQ(box_corner_pnp(cam, {10, 10, 10, 20}, 0.5, 0.5).status, Status::InvalidInput);
}
