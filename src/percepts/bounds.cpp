#include "percepts/bounds.hpp"

#include <cmath>
#include <string>

#include "util/error.hpp"

namespace wmscene::percepts {

int hist_group_of(int bin, int groups) {
  const uint32_t h = static_cast<uint32_t>(bin) * 2654435761u;
  return static_cast<int>((static_cast<uint64_t>(h) * static_cast<uint64_t>(groups)) >> 32);
}

BoundSummaries summarise(const features::FeatureSet& set, int hist_groups, int texture_groups) {
  util::require(hist_groups >= 1, "hist_groups", "must be at least 1");
  util::require(texture_groups >= 1, "texture_groups", "must be at least 1");
  BoundSummaries s;
  const size_t n = set.rows();
  const int T = set.texture_dims;
  s.hist_groups = hist_groups;
  s.texture_groups = T == 0 ? 1 : std::min(texture_groups, T);
  s.hist_norm.assign(n * hist_groups, 0.0f);
  s.texture_sum.assign(n * s.texture_groups, 0.0f);
  s.sq_norm.assign(n, 0);
  std::vector<int64_t> group_sq(hist_groups);
  std::vector<double> group_sum(s.texture_groups);
  for (size_t r = 0; r < n; ++r) {
    std::fill(group_sq.begin(), group_sq.end(), 0);
    int64_t total = 0;
    for (int64_t k = set.hist_indptr[r]; k < set.hist_indptr[r + 1]; ++k) {
      const int64_t c = set.hist_counts[k];
      group_sq[hist_group_of(set.hist_indices[k], hist_groups)] += c * c;
      total += c * c;
    }
    s.sq_norm[r] = total;
    for (int g = 0; g < hist_groups; ++g)
      s.hist_norm[r * hist_groups + g] = static_cast<float>(std::sqrt(static_cast<double>(group_sq[g])));
    std::fill(group_sum.begin(), group_sum.end(), 0.0);
    const float* t = set.texture_row(r);
    for (int k = 0; k < T; ++k) group_sum[static_cast<size_t>(k) * s.texture_groups / T] += t[k];
    for (int g = 0; g < s.texture_groups; ++g)
      s.texture_sum[r * s.texture_groups + g] = static_cast<float>(group_sum[g]);
  }
  return s;
}

ExactDistance::ExactDistance(const features::FeatureSet& set, const std::vector<int64_t>& sq_norm)
    : set_(set), sq_norm_(sq_norm), dense_(set.hist_bins, 0) {}

void ExactDistance::load(size_t row) {
  if (row_ != static_cast<size_t>(-1))
    for (int64_t k = set_.hist_indptr[row_]; k < set_.hist_indptr[row_ + 1]; ++k) dense_[set_.hist_indices[k]] = 0;
  row_ = row;
  for (int64_t k = set_.hist_indptr[row]; k < set_.hist_indptr[row + 1]; ++k)
    dense_[set_.hist_indices[k]] = set_.hist_counts[k];
}

int64_t ExactDistance::hist_sq(size_t other) const {
  int64_t dot = 0;
  for (int64_t k = set_.hist_indptr[other]; k < set_.hist_indptr[other + 1]; ++k)
    dot += static_cast<int64_t>(dense_[set_.hist_indices[k]]) * set_.hist_counts[k];
  return sq_norm_[row_] + sq_norm_[other] - 2 * dot;
}

double ExactDistance::hist(size_t other) const {
  return std::sqrt(static_cast<double>(hist_sq(other))) / set_.window_pixels;
}

double ExactDistance::texture(size_t other) const {
  const float* a = set_.texture_row(row_);
  const float* b = set_.texture_row(other);
  double t = 0.0;
  for (int k = 0; k < set_.texture_dims; ++k) t += std::fabs(static_cast<double>(a[k]) - static_cast<double>(b[k]));
  return t;
}

}  // namespace wmscene::percepts
