// No heap allocation in any per-measurement call: counted operator new (AllocationGuard) and
// Eigen's own malloc check (this file is compiled with EIGEN_RUNTIME_NO_MALLOC; NDEBUG is undefined
// so that Eigen's check asserts even in Release builds).
#ifdef NDEBUG
#undef NDEBUG
#endif
#include <gtest/gtest.h>

#include <memory>

#include "flight_sim.hpp"
#include "flytrap/estimation/state_estimator.hpp"
#include "flytrap/estimation/target_filter.hpp"
#include "flytrap/perception/box_ranging.hpp"
#include "flytrap/perception/detector_policy.hpp"
#include "flytrap/perception/epnp.hpp"
#include "flytrap/perception/gimbal_controller.hpp"
#include "support/alloc_guard.hpp"

using flytrap::Stamp;
using namespace flytrap::est;
using namespace flytrap::perception;

namespace {
struct NoEigenMalloc {
  NoEigenMalloc() { Eigen::internal::set_is_malloc_allowed(false); }
  ~NoEigenMalloc() { Eigen::internal::set_is_malloc_allowed(true); }
};
}  // namespace

TEST(Realtime, StateEstimatorCallsDoNotAllocate) {
  StateEstimatorSettings s;
  s.rtk.delay = 0.1;
  auto ekf = std::make_unique<StateEstimator>(s);
  flytrap::test::FlightSim sim(3);
  const auto tr = flytrap::test::flight_truth(0);
  ekf->initialize(Stamp(0), tr.p, tr.v, tr.q);
  std::vector<ImuSample> imu;
  std::vector<Eigen::Vector3d> rtk, vio;
  std::vector<double> sonar;
  for (int k = 1; k <= 2000; ++k) {
    imu.push_back(sim.imu(k * 0.0025, 0.0025));
    rtk.push_back(sim.rtk(k * 0.0025));
    vio.push_back(sim.vio_body(k * 0.0025));
    sonar.push_back(sim.sonar(k * 0.0025));
  }
  flytrap::test::AllocationGuard guard;
  {
    NoEigenMalloc nm;
    for (int k = 1; k <= 2000; ++k) {
      ekf->predict(imu[k - 1]);
      if (k % 40 == 0 && k > 40) ekf->update_rtk({Stamp(k * 0.0025), rtk[k - 41]});  // delayed replay
      if (k % 8 == 0) ekf->update_vio({Stamp(k * 0.0025), vio[k - 1]});
      if (k % 20 == 0) ekf->update_sonar({Stamp(k * 0.0025), sonar[k - 1]});
      ekf->update_rtk({Stamp(NAN), rtk[0]});  // rejected paths too
      (void)ekf->odometry();
    }
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_GT(ekf->stats().repropagations, 40);
}

TEST(Realtime, TargetFilterAndPerceptionCallsDoNotAllocate) {
  TargetFilterSettings ts;
  ts.model = MotionModel::ConstantAcceleration;
  TargetFilter kf(ts);
  const Camera cam;
  TargetLocalizer loc(cam);
  GimbalController gc(cam);
  InterleavedDetectorPolicy policy;
  Eigen::Matrix<double, 3, 12> obj;
  obj.setRandom();
  Eigen::Matrix<double, 2, 12> px;
  for (int i = 0; i < 12; ++i) {
    Eigen::Vector2d uv;
    cam.project(obj.col(i) + Eigen::Vector3d(0, 0, 6), uv);
    px.col(i) = uv;
  }
  const Pose T = camera_pose(Eigen::Vector3d(0, 0, 3), Eigen::Quaterniond::Identity(), {0, -0.17, 0});
  flytrap::test::AllocationGuard guard;
  {
    NoEigenMalloc nm;
    for (int k = 0; k < 200; ++k) {
      const double t = 0.05 * k;
      const FramePlan plan = policy.begin_frame();
      const Detection d{Stamp(t), ObjectClass::Uav, 0.8, {600.0 + k % 7, 330, 680.0 + k % 5, 370}};
      TargetMeasurement m;
      if (plan.run_short_range && loc.localize(d, T, m)) kf.update(m.stamp, m.position, m.covariance);
      policy.end_frame(true);
      (void)kf.predict(Stamp(t + 0.5));
      const Eigen::Vector2d c = d.box.center();
      (void)gc.step(0.05, {0, 0.1, 0}, plan.mode, &c);
      const PnpResult r = solve_epnp(cam, obj, px);
      EXPECT_TRUE(r);
      PointDetection p{Stamp(t), ObjectClass::Uav, 0.5, c};
      loc.localize(p, T, m);
      loc.localize(Detection{Stamp(t), ObjectClass::Ball, 0.5, {0, 0, 0, 0}}, T, m);  // rejected
    }
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_GT(kf.stats().accepted, 100);
}
