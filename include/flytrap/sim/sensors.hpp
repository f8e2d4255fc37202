#pragma once
// Own-state sensors of the interceptor: IMU, RTK, VIO velocity and sonar, each with its rate,
// noise, bias (IMU) and transport delay. A measurement taken at `stamp` (truth of that tick) is
// delivered at `arrival = stamp + delay` through a fixed-capacity queue.
//   IMU   f_m = R^T (a + g e3) + b_a + n_a,   w_m = w_body + b_g + n_g,
//         b(t + dt) = b(t) + sigma_walk sqrt(dt) N(0, I)     (random walk per sample)
//   RTK   p_m = p + N(0, sigma^2 I)
//   VIO   v_m = v + N(0, sigma^2 I)                          (world frame)
//   sonar r_m = z / (cos phi cos theta) + N(0, sigma^2), valid if r in [min, max] and tilt < 60 deg

#include <cmath>
#include <cstdint>

#include "flytrap/core/ring_buffer.hpp"
#include "flytrap/sim/random.hpp"
#include "flytrap/sim/scenario.hpp"
#include "flytrap/sim/types.hpp"

namespace flytrap::sim {

class SensorSuite {
 public:
  void setup(const SensorConfig& cfg, double physics_rate, double gravity, std::uint64_t seed) {
    cfg_ = cfg;
    g_ = gravity;
    rate_ = physics_rate;
    imu_div_ = divider(cfg.imu_rate);
    rtk_div_ = divider(cfg.rtk_rate);
    vio_div_ = divider(cfg.vio_rate);
    sonar_div_ = divider(cfg.sonar_rate);
    rng_imu_ = Rng(make_stream(seed, Stream::Imu));
    rng_rtk_ = Rng(make_stream(seed, Stream::Rtk));
    rng_vio_ = Rng(make_stream(seed, Stream::Vio));
    rng_sonar_ = Rng(make_stream(seed, Stream::Sonar));
    for (int i = 0; i < 3; ++i) {
      accel_bias_[i] = rng_imu_.normal(cfg.accel_bias_initial);
      gyro_bias_[i] = rng_imu_.normal(cfg.gyro_bias_initial);
    }
    rtk_q_.clear();
    vio_q_.clear();
    sonar_q_.clear();
  }

  /// Samples the sensors due at physics tick `tick` (time t) and delivers everything that has
  /// arrived by t into `out`.
  void sample(std::int64_t tick, double t, const InterceptorState& x, StepOutput& out) noexcept {
    if (tick % imu_div_ == 0) {
      ImuSample s;
      s.stamp = s.arrival = t;
      const double dt = imu_div_ / rate_;
      for (int i = 0; i < 3; ++i) {
        accel_bias_[i] += rng_imu_.normal(cfg_.accel_bias_walk * std::sqrt(dt));
        gyro_bias_[i] += rng_imu_.normal(cfg_.gyro_bias_walk * std::sqrt(dt));
      }
      const Vec3 f = x.rotation.transpose() * (x.acceleration + Vec3(0, 0, g_));
      for (int i = 0; i < 3; ++i) {
        s.accel[i] = f[i] + accel_bias_[i] + rng_imu_.normal(cfg_.accel_noise);
        s.gyro[i] = x.body_rates[i] + gyro_bias_[i] + rng_imu_.normal(cfg_.gyro_noise);
      }
      out.imu.push_back(s);
    }
    if (tick % rtk_div_ == 0) {
      RtkSample s;
      s.stamp = t;
      s.arrival = t + cfg_.rtk_delay;
      s.sigma = cfg_.rtk_noise;
      for (int i = 0; i < 3; ++i) s.position[i] = x.position[i] + rng_rtk_.normal(cfg_.rtk_noise);
      rtk_q_.push_back(s);
    }
    if (tick % vio_div_ == 0) {
      VioSample s;
      s.stamp = t;
      s.arrival = t + cfg_.vio_delay;
      s.sigma = cfg_.vio_noise;
      for (int i = 0; i < 3; ++i) s.velocity[i] = x.velocity[i] + rng_vio_.normal(cfg_.vio_noise);
      vio_q_.push_back(s);
    }
    if (tick % sonar_div_ == 0) {
      SonarSample s;
      s.stamp = t;
      s.arrival = t + cfg_.sonar_delay;
      const double c = std::cos(x.roll) * std::cos(x.pitch);
      const double r = (c > 0.5 ? x.position.z() / c : 1e9) + rng_sonar_.normal(cfg_.sonar_noise);
      s.valid = r >= cfg_.sonar_min_range && r <= cfg_.sonar_max_range;
      s.range = s.valid ? r : cfg_.sonar_max_range;
      sonar_q_.push_back(s);
    }
    const double eps = 0.25 / rate_;
    while (!rtk_q_.empty() && rtk_q_.front().arrival <= t + eps) {
      out.rtk.push_back(rtk_q_.front());
      rtk_q_.pop_front();
    }
    while (!vio_q_.empty() && vio_q_.front().arrival <= t + eps) {
      out.vio.push_back(vio_q_.front());
      vio_q_.pop_front();
    }
    while (!sonar_q_.empty() && sonar_q_.front().arrival <= t + eps) {
      out.sonar.push_back(sonar_q_.front());
      sonar_q_.pop_front();
    }
  }

  [[nodiscard]] const Vec3& accel_bias() const noexcept { return accel_bias_; }
  [[nodiscard]] const Vec3& gyro_bias() const noexcept { return gyro_bias_; }

 private:
  [[nodiscard]] std::int64_t divider(double r) const noexcept {
    return std::max<std::int64_t>(1, std::llround(rate_ / r));
  }

  SensorConfig cfg_;
  double g_ = 9.81, rate_ = 400.0;
  std::int64_t imu_div_ = 1, rtk_div_ = 40, vio_div_ = 8, sonar_div_ = 20;
  Rng rng_imu_, rng_rtk_, rng_vio_, rng_sonar_;
  Vec3 accel_bias_ = Vec3::Zero(), gyro_bias_ = Vec3::Zero();
  RingBuffer<RtkSample, 64> rtk_q_;
  RingBuffer<VioSample, 256> vio_q_;
  RingBuffer<SonarSample, 256> sonar_q_;
};

}  // namespace flytrap::sim
