#include "percepts/synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "util/error.hpp"
#include "util/rng.hpp"

namespace wmscene::percepts {

void SyntheticOptions::Check() const {
  util::require(clusters >= 1, "SyntheticOptions.clusters", "must be at least 1");
  util::require(noise_share >= 0.0 && noise_share <= 1.0, "SyntheticOptions.noise_share", "must be in [0, 1]");
  util::require(window >= 1 && window <= 255, "SyntheticOptions.window", "must be in 1..255");
  util::require(texture_dims >= 0, "SyntheticOptions.texture_dims", "must not be negative");
  util::require(colour_sd >= 0.0 && texture_sd >= 0.0, "SyntheticOptions.colour_sd", "spreads must not be negative");
  util::require(run_length >= 1, "SyntheticOptions.run_length", "must be at least 1");
}

features::FeatureSet synthetic_windows(const SyntheticOptions& o, std::vector<int>* truth) {
  o.Check();
  util::Rng rng(o.seed);
  struct Class {
    double h, s, v;
    std::vector<double> tex;
  };
  auto random_profile = [&]() {
    std::vector<double> t(o.texture_dims);
    for (double& x : t) x = 0.2 + rng.uniform();
    return t;
  };
  std::vector<Class> classes(o.clusters);
  for (auto& c : classes) c = {rng.uniform(), rng.uniform(0.2, 0.9), rng.uniform(0.2, 0.9), random_profile()};
  features::FeatureSet fs;
  fs.hist_bins = 10000;
  fs.texture_dims = o.texture_dims;
  fs.window_pixels = o.window * o.window;
  if (truth) truth->clear();
  std::map<int, int> bins;
  size_t r = 0;
  while (r < o.rows) {
    const bool noise = rng.bernoulli(o.noise_share);
    const int label = noise ? 0 : 1 + static_cast<int>(rng.below(o.clusters));
    const size_t run = noise ? 1 : 1 + rng.below(o.run_length);
    for (size_t k = 0; k < run && r < o.rows; ++k, ++r) {
      const Class c = noise ? Class{rng.uniform(), rng.uniform(), rng.uniform(), random_profile()} : classes[label - 1];
      const double sd = noise ? 0.1 : o.colour_sd;
      bins.clear();
      for (int p = 0; p < fs.window_pixels; ++p) {
        double h = c.h + sd * rng.normal();
        h -= std::floor(h);
        const double s = std::clamp(c.s + sd * rng.normal(), 0.0, 1.0);
        const double v = std::clamp(c.v + sd * rng.normal(), 0.0, 1.0);
        const int hb = std::min(static_cast<int>(h * 100), 99), sb = std::min(static_cast<int>(s * 10), 9),
                  vb = std::min(static_cast<int>(v * 10), 9);
        ++bins[hb * 100 + sb * 10 + vb];
      }
      for (const auto& [b, n] : bins) {
        fs.hist_indices.push_back(b);
        fs.hist_counts.push_back(static_cast<uint16_t>(n));
      }
      fs.hist_indptr.push_back(static_cast<int64_t>(fs.hist_indices.size()));
      double sum = 0.0;
      std::vector<double> t(o.texture_dims);
      for (int d = 0; d < o.texture_dims; ++d) {
        t[d] = std::max(0.0, c.tex[d] * (1.0 + (noise ? 0.3 : o.texture_sd) * rng.normal()));
        sum += t[d];
      }
      for (int d = 0; d < o.texture_dims; ++d) fs.texture.push_back(static_cast<float>(sum > 0 ? t[d] / sum : 0.0));
      if (truth) truth->push_back(label);
    }
  }
  return fs;
}

}  // namespace wmscene::percepts
