// The DESIGN.md distance d(x, y) = ||hx - hy||_2 + ||tx - ty||_1 (Euclidean on the colour
// histogram, city-block on the texture) and its two terms: the one definition every exact path
// uses (features::distance, percepts::ExactDistance, index::QueryDistance). A histogram value
// is count / N^2, so the histogram term is the exact integer squared count difference, rooted
// and divided once; the texture term is texture_l1, in double.
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "features/feature_set.hpp"

namespace wmscene::features {

// ||hx - hy||_2 on count / N^2 values, from the exact squared count difference (pixels^2).
inline double hist_term(int64_t sq_count_diff, int window_pixels) {
  return std::sqrt(static_cast<double>(sq_count_diff)) / window_pixels;
}

// sum_k |a[k] - b[k]| over T floats in double, in eight lanes with a fixed reduction order
// (the same result on every target): the texture term.
double texture_l1(const float* a, const float* b, int T);

// The sum of the squared counts of row r.
int64_t hist_sq_norm(const FeatureSet& s, size_t r);

// The exact squared count difference of two rows (a merge of their ascending bins).
int64_t hist_sq_diff(const FeatureSet& a, size_t ra, const FeatureSet& b, size_t rb);

// d(row ra of a, row rb of b): hist_term(hist_sq_diff) + texture_l1.
double distance(const FeatureSet& a, size_t ra, const FeatureSet& b, size_t rb);

// One row's counts scattered into a dense array, so that its squared count difference to
// another row costs one gather over that row's non-zeros: |x|^2 + |y|^2 - 2 x.y, exact in
// integers (equal to hist_sq_diff). The fast paths keep one per thread.
class HistScatter {
 public:
  // Scatters row r of s, clearing the row loaded before.
  void load(const FeatureSet& s, size_t r);
  int64_t sq_norm() const { return sq_; }  // of the loaded row
  // The squared count difference to the n counts (bins[k], counts[k]) whose squared norm is
  // other_sq (bins below the hist_bins of the set loaded from).
  template <class Count>
  int64_t sq_diff(const int32_t* bins, const Count* counts, int64_t n, int64_t other_sq) const {
    const int32_t* dense = dense_.data();
    int64_t dot = 0;
    for (int64_t k = 0; k < n; ++k) dot += int64_t(dense[bins[k]]) * counts[k];
    return sq_ + other_sq - 2 * dot;
  }
  // ... to row r of s (same bins), whose squared norm is other_sq.
  int64_t sq_diff(const FeatureSet& s, size_t r, int64_t other_sq) const {
    const int64_t b = s.hist_indptr[r];
    return sq_diff(s.hist_indices.data() + b, s.hist_counts.data() + b, s.hist_indptr[r + 1] - b, other_sq);
  }

 private:
  std::vector<int32_t> dense_;
  std::vector<int32_t> touched_;
  int64_t sq_ = 0;
};

}  // namespace wmscene::features
