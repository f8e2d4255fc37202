#pragma once
// Seeded randomness for the simulator: one scenario seed, one std::mt19937 sub-stream per
// component (seeded with seed_seq{seed_lo, seed_hi, stream id}), so adding draws to one
// component never changes another's sequence and every run with the same seed is identical.

#include <cmath>
#include <cstdint>
#include <random>

namespace flytrap::sim {

enum class Stream : std::uint32_t {
  TargetLayout = 1,
  TargetJitter = 2,
  Balloons = 3,
  Imu = 4,
  Rtk = 5,
  Vio = 6,
  Sonar = 7,
  ShortRange = 8,
  LongRange = 9,
  Wind = 10,
  Calibration = 11,  ///< fixed-seed stream for the IOU calibration (independent of the seed)
  Turbulence = 12,   ///< the two Dryden generators' seeds (the gusts draw from Wind)
};

inline std::mt19937 make_stream(std::uint64_t seed, Stream s) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed & 0xffffffffu),
                    static_cast<std::uint32_t>(seed >> 32), static_cast<std::uint32_t>(s),
                    0x666c7974u /* "flyt" */};
  return std::mt19937(seq);
}

/// Uniform in [lo, hi) and standard normal draws, owning their engine.
class Rng {
 public:
  Rng() = default;
  explicit Rng(std::mt19937 engine) : engine_(engine) {}
  double uniform(double lo = 0.0, double hi = 1.0) {
    return lo + (hi - lo) * std::generate_canonical<double, 53>(engine_);
  }
  /// Standard normal (Box-Muller on the engine's own draws: identical on every standard library).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 1e-300) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(6.283185307179586 * u2);
    has_spare_ = true;
    return r * std::cos(6.283185307179586 * u2);
  }
  double normal(double sigma) { return sigma * normal(); }
  bool bernoulli(double p) { return uniform() < p; }
  /// Poisson draw (Knuth's product method: fine for the small rates used here).
  int poisson(double lambda) {
    if (!(lambda > 0.0)) return 0;
    const double L = std::exp(-lambda);
    int k = 0;
    double p = uniform();
    while (p > L && k < 1000) {
      ++k;
      p *= uniform();
    }
    return k;
  }
  std::mt19937& engine() { return engine_; }

 private:
  std::mt19937 engine_{1u};
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace flytrap::sim
