// Synthetic window features for tests and benchmarks: clusters of similar colour and texture
// plus scattered noise, with the sparsity of real windows (N*N pixels binned by DESIGN.md).
// Test and benchmark support: built into wmscene_sim, not the core library (CMakeLists.txt).
#pragma once
#include <cstdint>
#include <vector>

#include "features/feature_set.hpp"

namespace wmscene::percepts {

struct SyntheticOptions {
  size_t rows = 1000;         // windows
  int clusters = 8;           // colour/texture classes
  double noise_share = 0.1;   // share of windows with a random colour and texture (label 0)
  int window = 15;            // N: N*N pixels per window
  int texture_dims = 40;      // T
  double colour_sd = 0.01;    // per-pixel spread of H, S and V around the class colour
  double texture_sd = 0.05;   // relative per-value spread of the texture around the class profile
  int run_length = 12;        // windows come in runs of one class (like neighbouring windows)
  uint64_t seed = 1;          // util::Rng seed
  void Check() const;         // throws InputError naming the field
};

// truth (optional): class per row, 1..clusters, 0 for noise.
features::FeatureSet synthetic_windows(const SyntheticOptions& options, std::vector<int>* truth = nullptr);

}  // namespace wmscene::percepts
