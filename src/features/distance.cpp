#include "features/distance.hpp"

namespace wmscene::features {

double texture_l1(const float* a, const float* b, int T) {
  typedef float F8 __attribute__((vector_size(32)));
  typedef double D8 __attribute__((vector_size(64)));
  D8 acc = {};
  int k = 0;
  for (; k + 8 <= T; k += 8) {
    F8 x, y;
    __builtin_memcpy(&x, a + k, sizeof x);
    __builtin_memcpy(&y, b + k, sizeof y);
    const D8 d = __builtin_convertvector(x, D8) - __builtin_convertvector(y, D8);
    acc += d < 0 ? -d : d;
  }
  double t = ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]));
  for (; k < T; ++k) t += std::fabs(double(a[k]) - double(b[k]));
  return t;
}

int64_t hist_sq_norm(const FeatureSet& s, size_t r) {
  int64_t sq = 0;
  for (int64_t k = s.hist_indptr[r]; k < s.hist_indptr[r + 1]; ++k) sq += int64_t(s.hist_counts[k]) * s.hist_counts[k];
  return sq;
}

int64_t hist_sq_diff(const FeatureSet& a, size_t ra, const FeatureSet& b, size_t rb) {
  int64_t ia = a.hist_indptr[ra], ea = a.hist_indptr[ra + 1];
  int64_t ib = b.hist_indptr[rb], eb = b.hist_indptr[rb + 1];
  int64_t sq = 0;
  while (ia < ea || ib < eb) {
    if (ib >= eb || (ia < ea && a.hist_indices[ia] < b.hist_indices[ib])) {
      sq += int64_t(a.hist_counts[ia]) * a.hist_counts[ia];
      ++ia;
    } else if (ia >= ea || b.hist_indices[ib] < a.hist_indices[ia]) {
      sq += int64_t(b.hist_counts[ib]) * b.hist_counts[ib];
      ++ib;
    } else {
      const int64_t d = int64_t(a.hist_counts[ia]) - b.hist_counts[ib];
      sq += d * d;
      ++ia;
      ++ib;
    }
  }
  return sq;
}

double distance(const FeatureSet& a, size_t ra, const FeatureSet& b, size_t rb) {
  return hist_term(hist_sq_diff(a, ra, b, rb), a.window_pixels) +
         texture_l1(a.texture_row(ra), b.texture_row(rb), a.texture_dims);
}

void HistScatter::load(const FeatureSet& s, size_t r) {
  if (dense_.size() < static_cast<size_t>(s.hist_bins)) {
    dense_.assign(static_cast<size_t>(s.hist_bins), 0);
  } else {
    for (int32_t b : touched_) dense_[static_cast<size_t>(b)] = 0;
  }
  touched_.clear();
  sq_ = 0;
  for (int64_t k = s.hist_indptr[r]; k < s.hist_indptr[r + 1]; ++k) {
    dense_[static_cast<size_t>(s.hist_indices[k])] = s.hist_counts[k];
    touched_.push_back(s.hist_indices[k]);
    sq_ += int64_t(s.hist_counts[k]) * s.hist_counts[k];
  }
}

}  // namespace wmscene::features
