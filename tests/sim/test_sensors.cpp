// Sensor rates, delays and noise statistics; detector precision / recall / IOU / rate / range /
// frustum statistics against the configured (paper) values.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "flytrap/sim/detector.hpp"
#include "flytrap/sim/sensors.hpp"
#include "flytrap/sim/world.hpp"

using namespace flytrap;
using namespace flytrap::sim;

namespace {
struct Stats {
  double n = 0, sum = 0, sum2 = 0;
  void add(double x) { ++n; sum += x; sum2 += x * x; }
  double mean() const { return sum / n; }
  double sd() const { return std::sqrt(std::max(0.0, sum2 / n - mean() * mean())); }
};
InterceptorState hovering() {
  InterceptorState x;
  x.position = Vec3(20, 10, 3);
  x.mass = 4.8;
  x.on_ground = false;
  return x;
}
}  // namespace

TEST(SimSensors, RatesAndDelaysInTheWorld) {
  Scenario sc;
  World w;
  ASSERT_TRUE(w.reset(sc));
  Command c;
  int imu = 0, rtk = 0, vio = 0, sonar = 0;
  for (int i = 0; i < 1000; ++i) {  // 10 s
    ASSERT_TRUE(w.step(0.01, c));
    const StepOutput& o = w.outputs();
    imu += static_cast<int>(o.imu.size());
    for (const auto& s : o.rtk) {
      EXPECT_NEAR(s.arrival - s.stamp, sc.sensors.rtk_delay, 1e-9);
      EXPECT_GT(s.arrival, o.t_begin);
      EXPECT_LE(s.arrival, o.t_end + 1e-9);
      ++rtk;
    }
    for (const auto& s : o.vio) {
      EXPECT_NEAR(s.arrival - s.stamp, sc.sensors.vio_delay, 1e-9);
      ++vio;
    }
    for (const auto& s : o.sonar) {
      EXPECT_NEAR(s.arrival - s.stamp, sc.sensors.sonar_delay, 1e-9);
      EXPECT_FALSE(s.valid);  // landed: the ground is closer than the sonar's minimum range
      ++sonar;
    }
  }
  // Samples are taken at t = k / rate (k >= 1) and arrive `delay` later; by t = 10 s:
  EXPECT_EQ(imu, 4000);      // no delay
  EXPECT_EQ(rtk, 99);        // stamps 0.1 .. 9.9 (10.0 arrives at 10.1)
  EXPECT_EQ(vio, 498);       // stamps 0.02 .. 9.96 (30 ms delay)
  EXPECT_EQ(sonar, 199);     // stamps 0.05 .. 9.95 (10 ms delay)
}

TEST(SimSensors, NoiseStatisticsMatchTheConfiguration) {
  SensorConfig cfg;
  cfg.accel_bias_walk = 0.0;
  cfg.gyro_bias_walk = 0.0;
  SensorSuite s;
  s.setup(cfg, 400.0, 9.81, 77);
  const InterceptorState x = hovering();
  Stats ax, gz, rx, vy, son;
  StepOutput out;
  for (std::int64_t k = 1; k <= 400 * 200; ++k) {
    out.clear();
    s.sample(k, k / 400.0, x, out);
    for (const auto& m : out.imu) {
      ax.add(m.accel.x() - s.accel_bias().x());
      gz.add(m.gyro.z() - s.gyro_bias().z());
      EXPECT_NEAR(m.accel.z() - s.accel_bias().z(), 9.81, 6 * cfg.accel_noise);  // reads +g at rest
    }
    for (const auto& m : out.rtk) rx.add(m.position.x() - x.position.x());
    for (const auto& m : out.vio) vy.add(m.velocity.y());
    for (const auto& m : out.sonar) {
      EXPECT_TRUE(m.valid);
      son.add(m.range - 3.0);
    }
  }
  auto check = [](const Stats& st, double sigma, const char* what) {
    // mean within 4 standard errors, sd within 4 standard errors of a normal sample sd
    EXPECT_NEAR(st.mean(), 0.0, 4 * sigma / std::sqrt(st.n)) << what;
    EXPECT_NEAR(st.sd(), sigma, 4 * sigma / std::sqrt(2 * st.n)) << what;
  };
  check(ax, cfg.accel_noise, "accel");
  check(gz, cfg.gyro_noise, "gyro");
  check(rx, cfg.rtk_noise, "rtk");
  check(vy, cfg.vio_noise, "vio");
  check(son, cfg.sonar_noise, "sonar");
  EXPECT_EQ(rx.n, 1999);  // 2000 stamped, the last still in flight
}

TEST(SimSensors, BiasRandomWalkVarianceGrowsLinearly) {
  SensorConfig cfg;
  cfg.accel_noise = 0.0;
  cfg.gyro_noise = 0.0;
  const InterceptorState x = hovering();
  Stats db;
  const double T = 4.0;
  for (std::uint64_t seed = 1; seed <= 300; ++seed) {
    SensorSuite s;
    s.setup(cfg, 400.0, 9.81, seed);
    const Vec3 b0 = s.gyro_bias();
    StepOutput out;
    for (std::int64_t k = 1; k <= static_cast<std::int64_t>(400 * T); ++k) {
      out.clear();
      s.sample(k, k / 400.0, x, out);
    }
    for (int i = 0; i < 3; ++i) db.add(s.gyro_bias()[i] - b0[i]);
  }
  const double expected = cfg.gyro_bias_walk * std::sqrt(T);
  EXPECT_NEAR(db.sd(), expected, 4 * expected / std::sqrt(2 * db.n));
}

TEST(SimSensors, SonarOutOfRangeIsInvalid) {
  SensorSuite s;
  s.setup(SensorConfig{}, 400.0, 9.81, 3);
  InterceptorState x = hovering();
  x.position.z() = 12.0;
  StepOutput out;
  int n = 0;
  for (std::int64_t k = 1; k <= 400; ++k) {
    out.clear();
    s.sample(k, k / 400.0, x, out);
    for (const auto& m : out.sonar) {
      EXPECT_FALSE(m.valid);
      ++n;
    }
  }
  EXPECT_EQ(n, 19);
}

// ---- detectors ----------------------------------------------------------------------------------

namespace {
struct DetectorRun {
  int frames = 0, visible_frames = 0, tp = 0, fp = 0;
  Stats iou;
  double mean_miss_run = 0;
};

// A camera at the origin looking along +x; one object straight ahead at `range`.
DetectorRun run_detector(const DetectorConfig& cfg, DetectorKind kind, double range, int frames,
                         std::uint64_t seed, ObjectClass cls = ObjectClass::Uav,
                         const Mat3& R = Mat3::Identity()) {
  DetectorModel d;
  const CameraIntrinsics cam = CameraIntrinsics::from_config(CameraConfig{});
  EXPECT_TRUE(d.setup(cfg, kind, cam, Rng(make_stream(seed, Stream::ShortRange))));
  DetectableObject o{cls == ObjectClass::Uav ? 0 : 1, cls, Vec3(range, 0.3, 0.2), 0.25, 0.15};
  DetectorRun r;
  StaticVector<DetectionFrame, 4> out;
  int run = 0, runs = 0, run_sum = 0;
  for (int i = 0; i < frames; ++i) {
    const double t = i / cfg.rate;
    d.capture(t, R, Vec3::Zero(), &o, 1);
    out.clear();
    d.deliver(t + cfg.latency, 1e-9, out);
    EXPECT_EQ(out.size(), 1u);
    if (out.empty()) continue;
    const DetectionFrame& f = out[0];
    EXPECT_NEAR(f.arrival - f.stamp, cfg.latency, 1e-12);
    ++r.frames;
    Vec4 truth;
    Vec2 c;
    const bool vis = d.visible(o, R, Vec3::Zero(), truth, c);
    r.visible_frames += vis;
    bool hit = false;
    for (const Detection& det : f.detections) {
      if (det.truth_id >= 0) {
        ++r.tp;
        hit = true;
        if (kind == DetectorKind::ShortRange) r.iou.add(box_iou(det.box, truth));
      } else {
        ++r.fp;
      }
    }
    if (vis && !hit) {
      ++run;
    } else if (run > 0) {
      run_sum += run;
      ++runs;
      run = 0;
    }
  }
  r.mean_miss_run = runs ? double(run_sum) / runs : 0.0;
  return r;
}
}  // namespace

TEST(SimDetector, ShortRangeMatchesPaperPrecisionRecallIou) {
  const DetectorConfig cfg = default_short_range_detector();
  const DetectorRun r = run_detector(cfg, DetectorKind::ShortRange, 10.0, 40000, 11);
  ASSERT_EQ(r.visible_frames, 40000);
  const double recall = double(r.tp) / r.visible_frames;
  const double precision = double(r.tp) / (r.tp + r.fp);
  // Sampling error: bursty misses inflate the variance of the recall estimate (~x5 here).
  EXPECT_NEAR(recall, 0.81, 0.015);
  EXPECT_NEAR(precision, 0.90, 0.01);
  EXPECT_NEAR(r.iou.mean(), 0.573, 4 * r.iou.sd() / std::sqrt(r.iou.n) + 0.005);
  EXPECT_GT(r.mean_miss_run, 1.6);  // i.i.d. misses would give 1 / (1 - 0.19) = 1.23 frames
}

TEST(SimDetector, LongRangeMatchesPaperPrecisionRecall) {
  const DetectorConfig cfg = default_long_range_detector();
  const DetectorRun r = run_detector(cfg, DetectorKind::LongRange, 40.0, 40000, 12);
  ASSERT_EQ(r.visible_frames, 40000);
  EXPECT_NEAR(double(r.tp) / r.visible_frames, 0.497, 0.02);
  EXPECT_NEAR(double(r.tp) / (r.tp + r.fp), 0.477, 0.015);
}

TEST(SimDetector, RangeAndFrustumGateDetections) {
  const DetectorConfig cfg = default_short_range_detector();
  const DetectorRun far = run_detector(cfg, DetectorKind::ShortRange, 25.0, 2000, 13);
  EXPECT_EQ(far.tp, 0);  // beyond 18 m
  EXPECT_EQ(far.visible_frames, 0);
  // background false positives only, at the configured rate
  EXPECT_NEAR(double(far.fp) / far.frames, cfg.background_fp_rate, 4 * std::sqrt(cfg.background_fp_rate / far.frames));
  const Mat3 behind = rotation_from_euler(0.0, 0.0, 3.14159);  // camera turned around
  const DetectorRun back = run_detector(cfg, DetectorKind::ShortRange, 10.0, 2000, 14, ObjectClass::Uav, behind);
  EXPECT_EQ(back.tp, 0);
  // Long-range sees the UAV only, never the ball.
  const DetectorRun ball = run_detector(default_long_range_detector(), DetectorKind::LongRange, 30.0, 2000, 15, ObjectClass::Ball);
  EXPECT_EQ(ball.tp, 0);
}

TEST(SimDetector, IouCalibrationIsMonotone) {
  const double s1 = DetectorModel::calibrate_box_sigma(0.8), s2 = DetectorModel::calibrate_box_sigma(0.573),
               s3 = DetectorModel::calibrate_box_sigma(0.4);
  EXPECT_LT(s1, s2);
  EXPECT_LT(s2, s3);
}

TEST(SimDetector, FrameRatesInTheWorld) {
  Scenario sc;
  World w;
  ASSERT_TRUE(w.reset(sc));
  Command c;
  int n_short = 0, n_long = 0;
  for (int i = 0; i < 2000; ++i) {  // 20 s
    ASSERT_TRUE(w.step(0.01, c));
    for (const auto& f : w.outputs().frames) (f.kind == DetectorKind::ShortRange ? n_short : n_long)++;
  }
  EXPECT_NEAR(n_short, 22.5 * 20, 2);
  EXPECT_NEAR(n_long, 15.2 * 20, 2);
  c.short_range_detector = false;  // the FSM switches detectors off
  for (int i = 0; i < 200; ++i) {
    ASSERT_TRUE(w.step(0.01, c));
    for (const auto& f : w.outputs().frames) {
      if (f.kind == DetectorKind::ShortRange) {
        EXPECT_LT(f.stamp, 20.0 + 1e-9);  // only frames captured before the switch
      }
    }
  }
}
