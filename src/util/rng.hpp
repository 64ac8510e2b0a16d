// Seeded random numbers. Our own draws (not std:: distributions) so that the same seed gives
// the same numbers with every standard library.
#pragma once
#include <cstdint>

namespace wmscene::util {

// SplitMix64-seeded xoshiro256** generator.
class Rng {
 public:
  explicit Rng(uint64_t seed = 1);
  uint64_t next();
  // Uniform in [0, 1).
  double uniform();
  // Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n), n > 0 (unbiased).
  uint64_t below(uint64_t n);
  // Standard normal (Box-Muller).
  double normal();
  bool bernoulli(double p) { return uniform() < p; }

 private:
  uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace wmscene::util
